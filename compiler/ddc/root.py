"""The root state of a lowered DDC model: what the real step gives.

At the real step the observations are known, there is no previous state and
no action (DDC.md section 4): every state variable takes what its ``t+1``
(and prior) rules give there, evaluated in the model's evaluation order. The
distinct outcomes are the model's initial states.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ...errors import GroundingError, ModelError, UnreadObservationError
from .prolog.bridge import from_value, to_value
from .prolog.engine import Env, unify
from .prolog.terms import to_text
from .rules import NEXT, ObsTest, TimedRule
from ..ir.expr import Layer
from ..ir.model import CPD, UNDEF, Default, DefaultKind, InitialState, Model, Rule
from ..ir.values import Value


def root_states(model: Model, root_rules: Mapping[Value, Sequence[Rule]],
                rules: Sequence[TimedRule]) -> tuple[InitialState, ...]:
    """The initial states: the real step's rules (``root_rules``, by state variable) applied.

    ``rules`` (the program's) only serve the hint of an error.
    """
    from ..mdp.evaluate import Batch, Compiler, CPDEvaluator, Tables
    from ..mdp.flatten import branch_on

    tables = Tables(model)
    compiler = Compiler(tables)
    n = len(model.state_vars)

    def describe(batch, row):
        return "the real step"

    cur = np.array([[len(v.domain) for v in model.state_vars]], dtype=np.int64)
    batch = Batch(cur, None, np.zeros((1, len(model.interm_vars)), np.int64), np.zeros((1, n), np.int64))
    base, prob = np.zeros(1, dtype=np.int64), np.ones(1)
    for j, var in enumerate(model.state_vars):
        cpd = CPD(tuple(root_rules[var.name]), Default(DefaultKind.UNDEF))
        ev = CPDEvaluator(compiler, cpd, tables.state[j], Layer.NEXT, j, describe)
        try:
            batch, base, prob = branch_on(ev, batch, base, prob, Layer.NEXT, j)
        except ModelError as exc:
            raise GroundingError(f"at the real step: {exc.message}", exc.location) from None
    merged: dict[tuple, float] = {}
    for row, p in zip(batch.nxt, prob):
        key = tuple(int(x) for x in row)
        merged[key] = merged.get(key, 0.0) + float(p)
    out = []
    for key, p in merged.items():
        values = tuple(UNDEF if k == len(v.domain) else v.domain[k] for v, k in zip(model.state_vars, key))
        for var, cpd, value in zip(model.state_vars, model.next_cpds, values):
            if value is UNDEF and cpd.default.kind is not DefaultKind.UNDEF:
                raise GroundingError(
                    f"the real step gives {var} no value: no observation or prior sets it"
                    + observation_hint(rules, var.name),
                    var.source,
                )
        out.append(InitialState(p, values))
    total = sum(i.prob for i in out)
    if abs(total - 1.0) > 1e-12 and out:
        out = [InitialState(i.prob / total, i.values) for i in out]
    return tuple(out)


def check_observations(observations, read: frozenset) -> None:
    """Every observation is tested by some rule at the real step (else: a typo?)."""
    unread = []
    for obs in observations:
        key = (to_value(obs.key), to_value(obs.value))
        if key not in read:
            unread.append((f"{to_text(obs.key)} ~= {to_text(obs.value)}", obs.loc))
    if unread:
        text, loc = unread[0]
        raise UnreadObservationError(
            f"no rule reads the observation {text} (a typo in its name, or a value no observation rule accepts?)",
            loc, unread=tuple(unread))


def observation_hint(rules: Sequence[TimedRule], var: Value) -> str:
    """``; observe KEY?`` when an observation-copy rule would give ``var`` a value."""
    for rule in rules:
        if rule.kind != NEXT:
            continue
        for lit in rule.body:
            if isinstance(lit, ObsTest):
                env = Env()
                if unify(rule.head, from_value(var), env):
                    return f"; observe {to_text(env.resolve(lit.key))}?"
    return ""
