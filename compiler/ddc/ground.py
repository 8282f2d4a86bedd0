"""Grounding DDC timed clauses by relaxed reachability of values and actions.

The relaxed view (Fast Downward's Datalog reachability): a variable *can*
take a value when some ground instance of one of its clauses, whose value
tests ask only for values already reachable, gives it that value; negative
tests are ignored. Starting from the observations, this fixpoint yields the
finite domain of every variable, the ground actions (``adm`` instances) and
the ground instances of every clause. clingo computes it (:mod:`.ddc_asp`)
for the clauses ASP can express; the others are grounded here in Python, in
the same fixpoint. Instances come out in HYPE's first-match order: clause
order, then the Prolog solution order of the body.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ...errors import GroundingError
from .prolog.bridge import from_value, instantiate, to_value
from .prolog.engine import Engine, Env, unify
from .rules import (
    ADM,
    NEXT,
    PRIOR,
    STEP,
    ActionTest,
    Body,
    Disj,
    Negation,
    ObsTest,
    StaticGoal,
    TimedRule,
    ValueTest,
)
from .prolog.terms import Atom, Struct, Term, Var
from ..ir.values import Compound, Value, sort_key


@dataclass
class Reach:
    """What is reachable so far: variables with their values, actions, observations."""

    values: dict[Value, dict[Value, None]] = field(default_factory=dict)  # var -> ordered value set
    actions: dict[Value, None] = field(default_factory=dict)
    observations: tuple[tuple[Value, Value], ...] = ()
    _sorted: dict = field(default_factory=dict, repr=False, compare=False)

    def add_value(self, var: Value, value: Value) -> bool:
        vals = self.values.setdefault(var, {})
        if value in vals:
            return False
        vals[value] = None
        return True

    def add_action(self, action: Value) -> bool:
        if action in self.actions:
            return False
        self.actions[action] = None
        return True

    def size(self) -> int:
        return sum(len(v) for v in self.values.values()) + len(self.actions)

    # the standard order of terms, cached until something is added
    def sorted_values(self, var: Value) -> list:
        key = ("v", var, len(self.values[var]))
        hit = self._sorted.get(key)
        if hit is None:
            hit = self._sorted[key] = sorted(self.values[var], key=sort_key)
        return hit

    def sorted_vars(self) -> list:
        key = ("vars", len(self.values))
        hit = self._sorted.get(key)
        if hit is None:
            hit = self._sorted[key] = sorted(self.values, key=sort_key)
        return hit

    def actions_like(self, t: Term) -> list:
        """(rank, action) of the actions that may unify with ``t`` (same functor)."""
        key = ("like", len(self.actions))
        index = self._sorted.get(key)
        if index is None:
            index = {}
            for i, a in enumerate(self.sorted_actions()):
                sig = (a.functor, len(a.args)) if isinstance(a, Compound) else (a, 0)
                index.setdefault(sig, []).append((i, a))
            self._sorted[key] = index
        if isinstance(t, Var):
            return list(enumerate(self.sorted_actions()))
        if isinstance(t, Struct):
            return index.get((t.functor, len(t.args)), [])
        if isinstance(t, Atom):
            return index.get((t.name, 0), [])
        return []

    def sorted_actions(self) -> list:
        key = ("actions", len(self.actions))
        hit = self._sorted.get(key)
        if hit is None:
            hit = self._sorted[key] = sorted(self.actions, key=sort_key)
        return hit


@dataclass(frozen=True)
class Instance:
    """A ground instance of a rule: its bindings and the literals its solution used."""

    rule: TimedRule
    env: Env
    path: tuple  # the body's literals along this solution (disjunctions resolved)
    rank: tuple  # the Prolog order of this solution among the rule's solutions
    values: dict = field(default_factory=dict, compare=False, repr=False)  # var name -> Value (a cache)

    def resolve(self, t: Term) -> Term:
        return self.env.resolve(t)

    def value_of(self, t: Term) -> Value:
        """The ground value of template ``t`` under this instance's bindings."""
        return instantiate(t, self._binding)

    def _binding(self, name: str) -> Value:
        v = self.values.get(name)
        if v is None:
            v = self.values[name] = to_value(self.env.resolve(Var(name)))
        return v


class PythonGrounder:
    """Enumerates relaxed solutions of rule bodies in Prolog order."""

    def __init__(self, engine: Engine):
        self.engine = engine
        self._term_cache: dict[Value, Term] = {}
        self.wanted: dict[Value, object] = {}  # ground variables a body tested, with where

    def term(self, v: Value) -> Term:
        t = self._term_cache.get(v)
        if t is None:
            t = self._term_cache[v] = from_value(v)
        return t

    def instances(self, rule: TimedRule, reach: Reach) -> list[Instance]:
        """Distinct instances in Prolog order (a repeated solution adds nothing)."""
        out, seen = [], set()
        for env, rank, path in self.solutions(rule.body, Env(), reach):
            key = instance_key(rule, env, path)
            if key in seen:
                continue
            seen.add(key)
            out.append(Instance(rule, Env(dict(env.bindings)), path, rank))
        return out

    def solutions(self, body: Body, env: Env, reach: Reach, rank: tuple = (), path: tuple = ()):
        """(env, rank, path) for each relaxed solution of ``body``; ``env`` is live."""
        if not body:
            yield env, rank, path
            return
        lit, rest = body[0], body[1:]
        if isinstance(lit, StaticGoal):
            k = 0
            for _ in self.engine.solve(lit.goal, env):
                yield from self.solutions(rest, env, reach, rank + (k,), path + (lit,))
                k += 1
        elif isinstance(lit, ValueTest):
            var_t = env.resolve(lit.var)
            if _is_ground(var_t):
                self.wanted.setdefault(to_value(var_t), lit.loc)
            for vi, (var, values) in enumerate(self._candidates(var_t, reach)):
                mark = env.mark()
                if unify(var_t, self.term(var), env):
                    for xi, value in enumerate(values):
                        m2 = env.mark()
                        if unify(lit.value, self.term(value), env):
                            yield from self.solutions(rest, env, reach, rank + ((vi, xi),), path + (lit,))
                        env.undo(m2)
                env.undo(mark)
        elif isinstance(lit, ActionTest):
            action_t = env.resolve(lit.action)
            for ai, action in reach.actions_like(action_t):
                mark = env.mark()
                if unify(lit.action, self.term(action), env):
                    yield from self.solutions(rest, env, reach, rank + (ai,), path + (lit,))
                env.undo(mark)
        elif isinstance(lit, ObsTest):
            for oi, (key, value) in enumerate(reach.observations):
                mark = env.mark()
                if unify(lit.key, self.term(key), env) and unify(lit.value, self.term(value), env):
                    yield from self.solutions(rest, env, reach, rank + (oi,), path + (lit,))
                env.undo(mark)
        elif isinstance(lit, Disj):
            for ai, alt in enumerate(lit.alternatives):
                yield from self.solutions(alt + rest, env, reach, rank + (ai,), path)
        elif isinstance(lit, Negation):
            # relaxed: a negative test may hold; the condition keeps it exactly
            yield from self.solutions(rest, env, reach, rank + (0,), path + (lit,))
        else:  # pragma: no cover - inlining removed TimedCalls
            raise GroundingError(f"internal: unexpected literal {lit!r}", lit.loc)

    def _candidates(self, var_t: Term, reach: Reach):
        """Reachable variables that may match ``var_t`` (all, if it is open), values
        in the standard order of terms (the order ranks use; see ddc_asp)."""
        if _is_ground(var_t):
            v = to_value(var_t)
            vals = reach.values.get(v)
            return [(v, reach.sorted_values(v))] if vals else []
        return [(var, reach.sorted_values(var)) for var in reach.sorted_vars()]


def instance_key(rule: TimedRule, env: Env, path: tuple):
    """What identifies an instance: its path and its ground head, value and literals."""
    parts = [tuple(id(lit) for lit in path), _text(env.resolve(rule.head))]
    if rule.dist is not None:
        parts.append(_text(env.resolve(rule.dist)))
    for lit in path:
        for t in literal_terms(lit):
            parts.append(_text(env.resolve(t)))
    return tuple(parts)


def literal_terms(lit):
    if isinstance(lit, StaticGoal):
        return (lit.goal,)
    if isinstance(lit, ValueTest):
        return (lit.var, lit.value)
    if isinstance(lit, ActionTest):
        return (lit.action,)
    if isinstance(lit, ObsTest):
        return (lit.key, lit.value)
    return ()


def _text(t: Term) -> str:
    from .prolog.terms import to_text

    return to_text(t)


def _is_ground(t: Term) -> bool:
    from .prolog.engine import is_ground

    return is_ground(t, Env())


# --- consequences of an instance -------------------------------------------------------


def outcome_values(inst: Instance, evaluate_weights: bool = False) -> list:
    """The values a NEXT/STEP/PRIOR instance can give its variable (with weights)."""
    from .dist import distribution

    dist = distribution(inst.resolve(inst.rule.dist), inst.rule)
    return dist if evaluate_weights else [v for _, v in dist]


def head_value(inst: Instance) -> Value:
    try:
        return inst.value_of(inst.rule.head)
    except GroundingError:
        head = inst.resolve(inst.rule.head)
        raise GroundingError(
            f"the head {head} is not ground after the body (a variable the body never binds)", inst.rule.loc
        ) from None


MAX_ROUNDS = 1000  # of the joint clingo/Python fixpoint


@dataclass
class Grounding:
    """The result: reachable sets and ordered instances of every rule."""

    reach: Reach
    instances: dict[int, list[Instance]]  # rule id -> instances in first-match order
    python_rules: tuple[int, ...] = ()     # rules grounded in Python, not ASP
    rounds: int = 0
    wanted: dict = field(default_factory=dict)  # variables some body tests -> where

    def undefined_reads(self) -> list:
        """(variable, location) of variables a body tests that never get a value."""
        return [(v, loc) for v, loc in self.wanted.items() if v not in self.reach.values]


def ground(rules: list[TimedRule], engine: Engine, observations, asp_rules: set[int] | None = None,
           asp=None) -> Grounding:
    """Relaxed-reachability fixpoint over ``rules``; ASP for ``asp_rules`` if given."""
    reach = Reach(observations=tuple(observations))
    py = PythonGrounder(engine)
    asp_rules = set() if asp is None else set(asp_rules or ())
    python_rules = [i for i in range(len(rules)) if i not in asp_rules]
    instances: dict[int, list[Instance]] = {}
    rounds = 0
    growing = None  # (rule, what it added) first in the last round
    while True:
        rounds += 1
        if rounds > MAX_ROUNDS:  # each round adds a value or an action: some rule keeps adding
            rule, added = growing
            raise GroundingError(
                f"grounding did not reach a fixpoint: after {MAX_ROUNDS} rounds this clause still adds"
                f" values ({added}); bound what it computes", rule.loc)
        growing = None
        if asp_rules:
            # clingo computes the whole fixpoint of its rules in one go
            for rid, insts in asp.solve(rules, sorted(asp_rules), reach, py).items():
                instances[rid] = insts
                for inst in insts:
                    _apply(inst, reach)
        after_asp = reach.size()
        for rid in python_rules:
            insts = py.instances(rules[rid], reach)
            instances[rid] = insts
            for inst in insts:
                added = _apply(inst, reach)
                if added and growing is None:
                    growing = (rules[rid], added)
        # clingo saturated its rules on everything known before it ran; when the
        # Python rules add nothing after it, both are at the joint fixpoint
        if reach.size() == after_asp:
            break
    wanted = dict(py.wanted)
    if asp is not None:
        for var, loc in asp.wanted.items():
            wanted.setdefault(var, loc)
    return Grounding(reach, instances, tuple(python_rules), rounds, wanted)


def _apply(inst: Instance, reach: Reach) -> str | None:
    """Add what ``inst`` makes reachable (rewards, stop and maxV add nothing); what it
    added first, shown, or None."""
    from ..ir.values import format_value

    kind = inst.rule.kind
    added = None
    if kind in (NEXT, STEP, PRIOR):
        var = head_value(inst)
        for value in outcome_values(inst):
            if reach.add_value(var, value) and added is None:
                added = f"{format_value(var)} = {format_value(value)}"[:200]
    elif kind == ADM:
        action = head_value(inst)
        if reach.add_action(action):
            added = f"the action {format_value(action)}"[:200]
    return added
