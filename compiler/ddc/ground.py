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
from .budget import Budget, Guard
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
    Wanted,
    literals,
)
from .prolog.terms import Atom, Struct, Term, Var
from ..ir.values import Compound, Value, sort_key


@dataclass
class Reach:
    """What is reachable so far: variables with their values, actions, observations."""

    # var -> its values in the order they were reached, each with its stamp (when it was added)
    values: dict[Value, dict[Value, int]] = field(default_factory=dict)
    actions: dict[Value, int] = field(default_factory=dict)
    observations: tuple[tuple[Value, Value], ...] = ()
    clock: int = 0   # one tick per value or action added: stamps order what is new
    last_value: int = 0    # the tick of the last value added
    last_action: int = 0   # and of the last action
    _log: list = field(default_factory=list, repr=False, compare=False)    # (var, value) per tick
    _keys: dict = field(default_factory=dict, repr=False, compare=False)
    _sorted: dict = field(default_factory=dict, repr=False, compare=False)

    def add_value(self, var: Value, value: Value) -> bool:
        vals = self.values.setdefault(var, {})
        if value in vals:
            return False
        self.clock += 1
        vals[value] = self.last_value = self.clock
        self._log.append((var, value))
        return True

    def add_action(self, action: Value) -> bool:
        if action in self.actions:
            return False
        self.clock += 1
        self.actions[action] = self.last_action = self.clock
        self._log.append((_ACTION, action))
        return True

    def new_values(self, var: Value, since: int) -> list:
        """The values of ``var`` added after tick ``since`` (oldest first)."""
        out = []
        for value, stamp in reversed(self.values.get(var, {}).items()):
            if stamp <= since:
                break
            out.append(value)
        out.reverse()
        return out

    def new_vars(self, since: int) -> list:
        """(variable, its values added after tick ``since``) for the variables that have some,
        in the standard order of terms."""
        out: dict = {}
        for var, value in self._log[since:]:
            if var is not _ACTION:
                out.setdefault(var, []).append(value)
        return sorted(out.items(), key=lambda kv: self.key(kv[0]))

    def new_actions(self, since: int) -> list:
        """The actions added after tick ``since``."""
        return [a for var, a in self._log[since:] if var is _ACTION]

    def size(self) -> int:
        return sum(len(v) for v in self.values.values()) + len(self.actions)

    def key(self, v: Value):
        """``sort_key(v)``, remembered."""
        k = self._keys.get(v)
        if k is None:
            k = self._keys[v] = sort_key(v)
        return k

    # the standard order of terms, cached until something is added
    def _cached(self, name, size: int, make):
        hit = self._sorted.get(name)
        if hit is None or hit[0] != size:
            hit = self._sorted[name] = (size, make())
        return hit[1]

    def sorted_values(self, var: Value) -> list:
        return self._cached(("v", var), len(self.values[var]), lambda: sorted(self.values[var], key=self.key))

    def sorted_vars(self) -> list:
        return self._cached("vars", len(self.values), lambda: sorted(self.values, key=self.key))

    def actions_like(self, t: Term) -> list:
        """(rank, action) of the actions that may unify with ``t`` (same functor)."""
        def make():
            index = {}
            for i, a in enumerate(self.sorted_actions()):
                index.setdefault(_signature(a), []).append((i, a))
            return index

        index = self._cached("like", len(self.actions), make)
        if isinstance(t, Var):
            return list(enumerate(self.sorted_actions()))
        if isinstance(t, Struct):
            return index.get((t.functor, len(t.args)), [])
        if isinstance(t, Atom):
            return index.get((t.name, 0), [])
        return []

    def sorted_actions(self) -> list:
        return self._cached("actions", len(self.actions), lambda: sorted(self.actions, key=self.key))


_ACTION = object()   # the log's mark of an action


def _signature(a: Value) -> tuple:
    return (a.functor, len(a.args)) if isinstance(a, Compound) else (a, 0)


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
        self.also_wanted: list[dict] = []       # the ASP grounder's (see Wanted)

    def term(self, v: Value) -> Term:
        t = self._term_cache.get(v)
        if t is None:
            t = self._term_cache[v] = from_value(v)
        return t

    def instances(self, rule: TimedRule, reach: Reach, guard: Guard | None = None, before: int = 0
                  ) -> list[Instance]:
        """Distinct instances in Prolog order (a repeated solution adds nothing); ``guard``
        checks them with the ``before`` instances of other rules."""
        out, seen = [], set()
        for env, rank, path in self.solutions(rule.body, Env(), reach):
            key = instance_key(rule, env, path)
            if key in seen:
                continue
            seen.add(key)
            out.append(Instance(rule, Env(dict(env.bindings)), path, rank))
            if guard is not None and before + len(out) > guard.budget.max_instances:
                guard.instances(before + len(out), rule)
        return out

    def solutions(self, body: Body, env: Env, reach: Reach, rank: tuple = (), path: tuple = (),
                  since: int | None = None, fresh: bool = False):
        """(env, rank, path) for each relaxed solution of ``body``; ``env`` is live.

        With ``since`` (a tick of ``reach.clock``), only the solutions that read
        at least one value or action added after it (semi-naive evaluation: the
        others gave nothing new before); ``fresh`` says one was read already.
        """
        if not body:
            if since is None or fresh:
                yield env, rank, path
            return
        lit, rest = body[0], body[1:]
        if isinstance(lit, StaticGoal):
            k = 0
            for _ in self.engine.solve(lit.goal, env):
                yield from self.solutions(rest, env, reach, rank + (k,), path + (lit,), since, fresh)
                k += 1
        elif isinstance(lit, ValueTest):
            var_t = env.resolve(lit.var)
            if _is_ground(var_t):
                self.wanted.setdefault(to_value(var_t), lit.loc)
            only_new = since is not None and not fresh and not _may_read_new(rest, reach, since)
            for vi, (var, values) in enumerate(self._candidates(var_t, reach, since if only_new else None)):
                mark = env.mark()
                if unify(var_t, self.term(var), env):
                    stamps = reach.values[var]
                    for xi, value in enumerate(values):
                        m2 = env.mark()
                        if unify(lit.value, self.term(value), env):
                            yield from self.solutions(rest, env, reach, rank + ((vi, xi),), path + (lit,), since,
                                                      fresh or (since is not None and stamps[value] > since))
                        env.undo(m2)
                env.undo(mark)
        elif isinstance(lit, ActionTest):
            action_t = env.resolve(lit.action)
            only_new = since is not None and not fresh and not _may_read_new(rest, reach, since)
            if only_new:
                like = _signature(to_value(action_t)) if _is_ground(action_t) else None
                candidates = [(0, a) for a in reach.new_actions(since)
                              if like is None or _signature(a) == like]
            else:
                candidates = reach.actions_like(action_t)
            for ai, action in candidates:
                new = since is not None and reach.actions[action] > since
                if only_new and not new:
                    continue
                mark = env.mark()
                if unify(lit.action, self.term(action), env):
                    yield from self.solutions(rest, env, reach, rank + (ai,), path + (lit,), since, fresh or new)
                env.undo(mark)
        elif isinstance(lit, ObsTest):
            for oi, (key, value) in enumerate(reach.observations):
                mark = env.mark()
                if unify(lit.key, self.term(key), env) and unify(lit.value, self.term(value), env):
                    yield from self.solutions(rest, env, reach, rank + (oi,), path + (lit,), since, fresh)
                env.undo(mark)
        elif isinstance(lit, Disj):
            for ai, alt in enumerate(lit.alternatives):
                yield from self.solutions(alt + rest, env, reach, rank + (ai,), path, since, fresh)
        elif isinstance(lit, Negation):
            # relaxed: a negative test may hold; the condition keeps it exactly
            yield from self.solutions(rest, env, reach, rank + (0,), path + (lit,), since, fresh)
        elif isinstance(lit, Wanted):
            # the ground variables other bodies ask for (evaluated in full every round)
            asked = dict(self.wanted)
            for other in self.also_wanted:
                for var in other:
                    asked.setdefault(var, None)
            for wi, var in enumerate(sorted(asked, key=sort_key)):
                mark = env.mark()
                if unify(lit.var, self.term(var), env):
                    yield from self.solutions(rest, env, reach, rank + (wi,), path + (lit,), since, True)
                env.undo(mark)
        else:  # pragma: no cover - inlining removed TimedCalls
            raise GroundingError(f"internal: unexpected literal {lit!r}", lit.loc)

    def new_outcomes(self, rule: TimedRule, reach: Reach, since: int):
        """Instances of ``rule`` that read something added after tick ``since`` (unordered, repeats
        possible): what a semi-naive round of the fixpoint applies."""
        for env, rank, path in self.solutions(rule.body, Env(), reach, since=since):
            yield Instance(rule, Env(dict(env.bindings)), path, rank)

    def _candidates(self, var_t: Term, reach: Reach, since: int | None = None):
        """Reachable variables that may match ``var_t`` (all, if it is open), values
        in the standard order of terms (the order ranks use; see ddc_asp); with
        ``since``, only the values added after that tick."""
        if _is_ground(var_t):
            v = to_value(var_t)
            vals = reach.values.get(v)
            if not vals:
                return []
            return [(v, reach.sorted_values(v) if since is None else reach.new_values(v, since))]
        if since is None:
            return [(var, reach.sorted_values(var)) for var in reach.sorted_vars()]
        return reach.new_vars(since)


def _may_read_new(body: Body, reach: Reach, since: int) -> bool:
    """Can a literal of ``body`` read a value or an action added after tick ``since``?
    (When none can, the literal before it must read one: semi-naive evaluation.)"""
    for lit in body:
        if isinstance(lit, ValueTest) and reach.last_value > since:
            return True
        if isinstance(lit, ActionTest) and reach.last_action > since:
            return True
        if isinstance(lit, Disj) and any(_may_read_new(alt, reach, since) for alt in lit.alternatives):
            return True
    return False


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
    if isinstance(lit, Wanted):
        return (lit.var,)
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


JOINT_ROUNDS = 12  # clingo and Python handing values back and forth past this: Python finishes alone


def ground(rules: list[TimedRule], engine: Engine, observations, asp_rules: set[int] | None = None,
           asp=None, budget: Budget | None = None) -> Grounding:
    """Relaxed-reachability fixpoint over ``rules``; ASP for ``asp_rules`` if given.

    Each joint round runs clingo on its rules (their whole fixpoint over what is
    known), then the Python rules to theirs, semi-naively: a rule is evaluated
    again only on solutions that read something new. ``budget`` bounds the
    values per variable and the instances (a LimitError at the clause past it).
    When the two keep handing each other values, Python grounds everything.
    Instances come from one last full evaluation, in Prolog order.
    """
    budget = budget or Budget()
    guard = Guard(budget)
    reach = Reach(observations=tuple(observations))
    py = PythonGrounder(engine)
    if asp is not None:
        py.also_wanted.append(asp.wanted)
    asp_rules = set() if asp is None else set(asp_rules or ())
    python_rules = [i for i in range(len(rules)) if i not in asp_rules]
    callers_bound = {rid for rid, rule in enumerate(rules) if any(isinstance(x, Wanted) for x in literals(rule.body))}
    instances: dict[int, list[Instance]] = {}
    since: dict[int, int | None] = {rid: None for rid in python_rules}
    rounds = 0
    while True:
        rounds += 1
        if asp_rules and rounds > JOINT_ROUNDS:
            asp_rules = set()
            python_rules = list(range(len(rules)))
            for rid in python_rules:
                since.setdefault(rid, None)
        if asp_rules:
            # clingo computes the whole fixpoint of its rules in one go
            for rid, insts in asp.solve(rules, sorted(asp_rules), reach, py, guard).items():
                instances[rid] = insts
                for inst in insts:
                    _apply(inst, reach, guard)
        after_asp = reach.clock
        while True:   # the Python rules to their fixpoint
            start, asked = reach.clock, len(py.wanted)
            for rid in python_rules:
                last, since[rid] = since[rid], reach.clock
                if rid in callers_bound:
                    last = None
                found = []
                for inst in py.new_outcomes(rules[rid], reach, last):
                    found.append(inst)
                    if len(found) > budget.max_instances:
                        guard.instances(len(found), rules[rid])
                for inst in found:
                    _apply(inst, reach, guard)
            if reach.clock == start and len(py.wanted) == asked:
                break
        # clingo saturated its rules on everything known before it ran; when the
        # Python rules add nothing after it, both are at the joint fixpoint
        if reach.clock == after_asp:
            break
    total = sum(len(v) for rid, v in instances.items() if rid in asp_rules)
    for rid in python_rules:
        insts = py.instances(rules[rid], reach, guard, total)
        instances[rid] = insts
        total += len(insts)
    wanted = dict(py.wanted)
    if asp is not None:
        for var, loc in asp.wanted.items():
            wanted.setdefault(var, loc)
    return Grounding(reach, instances, tuple(python_rules), rounds, wanted)


def _apply(inst: Instance, reach: Reach, guard: Guard | None = None) -> None:
    """Add what ``inst`` makes reachable (rewards, stop and maxV add nothing), within the budget."""
    kind = inst.rule.kind
    if kind in (NEXT, STEP, PRIOR):
        var = head_value(inst)
        if guard is not None and var not in reach.values:
            guard.new_variable(var, inst.rule)
        for value in outcome_values(inst):
            if reach.add_value(var, value) and guard is not None:
                guard.value_added(var, value, len(reach.values[var]), inst.rule)
    elif kind == ADM:
        action = head_value(inst)
        if reach.add_action(action) and guard is not None:
            guard.actions_added(action, len(reach.actions), inst.rule)
