"""What a robot's sensors would report for a state: DDC's observation rules run backwards.

A DDC domain reads its real step from observations through rules such as
``located(X):t+1 ~ val(R) := observation(camera_tracker(X)) ~= R``. To start
a domain in a state known only as variable values (the state another domain
of the robot's hierarchy ended in, or a simulated world's), a session needs
the observations that give those values: for each variable, the first such
rule (a ``val(V)`` head and a body of one observation test) whose head
matches the variable and value gives the observation key and value.
Variables no such rule sets (priors, the domain's own derived values) are
left to the domain.
"""

from __future__ import annotations

from typing import Mapping

from ..ir.values import Value
from .frontend import normalise
from .program import load_program
from .prolog.bridge import from_value
from .prolog.engine import Env, is_ground, unify
from .prolog.terms import Struct, to_text
from .rules import NEXT, ObsTest


def observation_rules(path: str) -> list:
    """The rules of ``path`` that copy one observation into a variable, in program order."""
    spec = normalise(load_program(path), [])
    out = []
    for rule in spec.rules:
        if (rule.kind == NEXT and len(rule.body) == 1 and isinstance(rule.body[0], ObsTest)
                and isinstance(rule.dist, Struct) and rule.dist.functor == "val" and len(rule.dist.args) == 1):
            out.append(rule)
    return out


def observations_for(rules: list, values: Mapping[Value, Value]) -> dict[str, str]:
    """Observation key text -> value text that give each variable of ``values`` its value."""
    out: dict[str, str] = {}
    for var, value in values.items():
        for rule in rules:
            env = Env()
            if not (unify(rule.head, from_value(var), env) and unify(rule.dist.args[0], from_value(value), env)):
                continue
            obs = rule.body[0]
            key, seen = env.resolve(obs.key), env.resolve(obs.value)
            if is_ground(key, env) and is_ground(seen, env):
                out.setdefault(to_text(key), to_text(seen))
                break
    return out
