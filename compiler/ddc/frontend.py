"""The DDC front end: HYPE planning domains to the IR.

Phases, each timed: read (the program and its includes, the observations),
normalise (classify the timed clauses, inline derived timed predicates,
shift per-step variables), ground (relaxed reachability: clingo, with
Python for what ASP cannot express), lower (instances to IR entries, frame
axioms, the root state).

Per-step variables ``h:t ~ D := Body`` come in two kinds. One whose rules
never read the action (``near(X)``) is sampled at the start of step t, before
the robot chooses: it is part of the decision state, so symbio makes it a
state variable whose rule, read one step later, reads step-t+1 values; at
the real step it is copied from the observations like any variable. One
whose rules read the action (``effect_navigate(X)``) is an intermediate of
step t.
"""

from __future__ import annotations

import math
import os

from ...errors import GroundingError
from .prolog.engine import Engine, index_clauses
from .asp import Inexact
from .budget import Budget, growing_rules
from .ground import ground
from .lint import misread_clause, misread_clauses, no_reward_warning
from .lower import lower
from .program import (
    BuiltinDecl,
    DetClause,
    DistClause,
    PrClause,
    StaticClause,
    SymbioDefault,
    SymbioUndefined,
    Time,
    load_program,
)
from .options import DdcOptions
from .rules import (
    ADM,
    MAXV,
    NEXT,
    PRIOR,
    REWARD,
    STEP,
    STOP,
    ActionTest,
    BodyNormalizer,
    NormalisedProgram,
    ObsTest,
    Recursion,
    TimedRule,
    ValueTest,
    Wanted,
    literals,
    shift_body,
)
from .prolog.terms import Atom, Number, Struct, Term, Var, indicator, list_items, to_text
from .root import observation_hint
from ..ir.values import Compound, format_value
from ..timers import phase

DEFAULT_DISCOUNT = 0.9  # the seed paper's settings
DEFAULT_HORIZON = 10

_RESERVED = {"adm/1", "stop/0", "reward/0", "maxV/2", "maxV/1"}


def compile_ddc(path: str, options: DdcOptions, timings: dict) -> tuple:
    """Compile a DDC domain (with ``options.observations``) to a Model."""
    from .observations import parse_observations, read_observations

    notes: list[str] = []
    warnings: list[str] = []
    with phase(timings, "read"):
        program = load_program(path)
        if options.observations:
            observations = read_observations(options.observations)
        elif options.observation_text:
            observations = parse_observations(options.observation_text, "<observations>")
        else:
            observations = ()
    notes.extend(program.notes)
    warnings.extend(misread_clauses(program))
    with phase(timings, "normalise"):
        spec = normalise(program, notes)
    obs_values = [(_v(o.key), _v(o.value)) for o in observations]
    budget = Budget(options.max_ground_values, options.max_ground_instances)
    with phase(timings, "ground"):
        asp = None
        if options.grounder == "asp":
            from .asp import AspGrounder

            asp = AspGrounder(spec.engine, spec.rules, _has_floats(program, obs_values),
                              growing_rules(spec.rules, spec.engine))
            for rid, reason in sorted(asp.python.items()):
                rule = spec.rules[rid]
                notes.append(f"{rule.loc}: grounded in Python, not ASP: {reason}")
        try:
            grounding = ground(spec.rules, spec.engine, obs_values,
                               asp_rules=set(asp.asp_ids) if asp else None, asp=asp, budget=budget)
        except Inexact as exc:
            # clingo's integers are 32-bit; Python's are exact: the same model, later
            notes.append(f"{exc.location}: {exc.reason}: the domain is grounded in Python")
            grounding = ground(spec.rules, spec.engine, obs_values, budget=budget)
    world = _fact_arguments(program)
    for var, loc in grounding.undefined_reads():
        # only variables about things the world declares (object(coke) -> located(coke))
        if isinstance(var, Compound) and not all(a in world for a in var.args):
            continue
        warnings.append(
            f"{loc}: {format_value(var)} is read here but never gets a value"
            " (no observation, prior or reachable rule sets it); the rules reading it never apply"
            + observation_hint(spec.rules, var)
        )
    warnings.extend(unnormalised_warnings(spec.rules, grounding))
    with phase(timings, "lower"):
        model = lower(spec, grounding, observations, options)
    idle = no_reward_warning(model, spec.rules)
    if idle:
        warnings.append(idle)
    warnings.extend(unknown_observed_values(program, observations))
    return model, notes, warnings


def unnormalised_warnings(rules, grounding) -> list[str]:
    """A warning per clause whose ``finite/1`` probabilities do not sum to one.

    The weights are renormalised (DDC's meaning), but probabilities written as
    ``[0.9:a, 0.05:b, 1.7:c]`` are more likely a slip than weights. A clause
    with its weights written out is checked once, one that computes them, per
    ground instance.
    """
    from .dist import unnormalised_sum
    from .prolog.engine import Env, is_ground

    out, seen = [], set()
    for rid, insts in sorted(grounding.instances.items()):
        rule = rules[rid]
        if rule.kind not in (NEXT, STEP, PRIOR) or rule.clause in seen:
            continue
        if not (isinstance(rule.dist, Struct) and rule.dist.functor == "finite"):
            continue
        items, _ = list_items(rule.dist.args[0]) if len(rule.dist.args) == 1 else ([], None)
        written = items and all(isinstance(i, Struct) and i.functor == ":" and len(i.args) == 2
                                and is_ground(i.args[0], Env()) for i in items)
        dists = [rule.dist] if written else (inst.resolve(rule.dist) for inst in insts)
        for dist in dists:
            total = unnormalised_sum(dist)
            if total is not None:
                seen.add(rule.clause)
                out.append(f"{rule.loc}: the probabilities of this finite/1 sum to {total:.6g}, not 1;"
                           " they are renormalised")
                break
    return out


def unknown_observed_values(program, observations) -> list[str]:
    """Warnings for observed values with a name that appears nowhere in the domain.

    An observation rule such as ``located(X):t+1 ~ val(R) := observation(camera(X)) ~= R``
    accepts any value, so a misspelt ``sofaa`` becomes a state value that no rule
    or fact mentions: the domain quietly plans with a place that does not exist.
    Every atom and functor of an observed value must occur in some clause (numbers
    and strings are not checked).
    """
    names: set[str] = set()
    stack = [c.term for c in program.clauses]
    while stack:
        t = stack.pop()
        if isinstance(t, Atom):
            names.add(t.name)
        elif isinstance(t, Struct):
            names.add(t.functor)
            stack.extend(t.args)
    out = []
    for obs in observations:
        unknown, todo = [], [obs.value]
        while todo:
            t = todo.pop()
            if isinstance(t, Atom) and t.name not in names:
                unknown.append(t.name)
            elif isinstance(t, Struct):
                if t.functor not in names and t.functor != ",":
                    unknown.append(t.functor)
                todo.extend(t.args)
        if unknown:
            out.append(f"{obs.loc}: {', '.join(sorted(set(unknown)))} in the observed value "
                       f"{to_text(obs.value)} of {to_text(obs.key)} appears in no clause of the domain (a typo?)")
    return out


def _fact_arguments(program) -> set:
    """The ground arguments of the static facts: the things the domain talks about."""
    from .prolog.bridge import to_value
    from .prolog.engine import is_ground, Env

    out = set()
    for clause in program.clauses:
        if isinstance(clause, StaticClause) and clause.is_fact and isinstance(clause.head, Struct):
            for a in clause.head.args:
                if is_ground(a, Env()):
                    out.add(to_value(a))
    return out


def _has_floats(program, obs_values) -> bool:
    """Is there a float in the static knowledge base or the observations?"""
    def walk(t):
        stack = [t]
        while stack:
            x = stack.pop()
            if isinstance(x, Number) and isinstance(x.value, float):
                return True
            if isinstance(x, Struct):
                stack.extend(x.args)
        return False

    for clause in program.clauses:
        if isinstance(clause, StaticClause) and (walk(clause.head) or walk(clause.body)):
            return True
    from ..ir.values import Compound

    def vwalk(v):
        if isinstance(v, float):
            return True
        return isinstance(v, Compound) and any(vwalk(a) for a in v.args)

    return any(vwalk(k) or vwalk(v) for k, v in obs_values)


def _v(t: Term):
    from .prolog.bridge import to_value

    return to_value(t)


def normalise(program, notes: list[str]) -> NormalisedProgram:
    """The program's timed clauses as rules in normal form, with its static engine and settings."""
    defaults, undefined = [], []
    facts: dict[str, DetClause] = {}   # timed deterministic facts h:t+1 := Body, by indicator
    derived_clauses: list[tuple[int, DetClause]] = []   # h:t := Body (not reserved), in text order
    static_pairs = []
    derived: dict[str, list] = {}
    timed: list[tuple[int, object]] = []
    for i, clause in enumerate(program.clauses):
        if isinstance(clause, PrClause):
            notes.append(f"{clause.loc}: pr clause read without its priority")
            clause = clause.clause
        if isinstance(clause, StaticClause):
            static_pairs.append((clause.head, clause.body))
        elif isinstance(clause, BuiltinDecl):
            pass
        elif isinstance(clause, SymbioDefault):
            defaults.append((clause.pattern, clause.value, clause.loc))
        elif isinstance(clause, SymbioUndefined):
            undefined.append((clause.pattern, clause.loc))
        elif isinstance(clause, DetClause):
            ind = indicator(clause.head) if clause.head is not None else None
            if clause.time is None:
                if misread_clause(clause) is None:   # else a warning (lint)
                    notes.append(f"{clause.loc}: untimed DC rule {to_text(clause.head)} <- ... read as a static rule")
                    static_pairs.append((clause.head, clause.body))
            elif ind in _RESERVED:
                timed.append((i, clause))
                if clause.time is Time.NOW:  # stop:t may also be called (reward:t ... := stop:t)
                    derived.setdefault(f"{ind}@t", []).append((clause.head, clause.body, clause.loc))
            elif clause.time is Time.NOW:
                derived.setdefault(f"{ind}@t", []).append((clause.head, clause.body, clause.loc))
                derived_clauses.append((i, clause))
            else:
                # h:t+1 := Body (h:0 := Body): HYPE asserts the fact h at t+1 when the body
                # holds; otherwise h is absent there. A state variable whose only value is
                # true, undefined (never persisting) when no clause matches.
                timed.append((i, DistClause(clause.head, clause.time, Struct("val", (Atom("true"),)), clause.body,
                                            clause.arrow, clause.loc, clause.term, clause.text)))
                facts.setdefault(ind, clause)
        elif isinstance(clause, DistClause):
            timed.append((i, clause))
    engine = Engine(index_clauses(static_pairs), dynamic=set())
    static_inds = set(engine.clauses) | engine.builtins
    dynamic_inds = {k.split("@")[0] for k in derived}

    def is_static(goal: Term) -> bool:
        return _is_static(goal, static_inds, dynamic_inds)

    for ind, clause in facts.items():
        # never a generated frame axiom: absent at t+1 unless a clause asserts it
        undefined.append((_pattern(ind), clause.loc))
    # a derived predicate that calls itself beyond what inlining unfolds is computed:
    # each of its clauses a per-step variable p(Args):t ~ val(true) := Body, absent
    # (so \+ p:t holds) where no clause holds; calls read p(Args):t ~= true
    materialised: set[str] = set()
    while True:
        normalizer = BodyNormalizer(derived, is_static, frozenset(facts) | _state_indicators(timed),
                                    frozenset(materialised))
        computed = [(i, DistClause(c.head, Time.NOW, Struct("val", (Atom("true"),)), c.body, c.arrow, c.loc,
                                   c.term, c.text))
                    for i, c in derived_clauses if indicator(c.head) in materialised]
        attempt: list[str] = []   # the notes of this attempt (a retry would repeat them)
        try:
            raw = [rule for i, clause in sorted(timed + computed, key=lambda x: x[0])
                   if (rule := _rule(i, clause, normalizer, attempt)) is not None]
            notes.extend(attempt)
            break
        except Recursion as exc:
            cycle = [ind for ind, _loc in exc.chain if ind != "\\+"]
            new = set(cycle) - materialised - _RESERVED
            if not new:
                raise GroundingError(f"derived timed predicates call each other in a cycle: {_chain(exc.chain)}",
                                     exc.chain[-1][1]) from None
            materialised |= new
    for ind in sorted(materialised):
        first = next(c for _i, c in derived_clauses if indicator(c.head) == ind)
        notes.append(f"{first.loc}: {ind} is recursive: computed at each step as a variable"
                     " (true where a clause holds, absent otherwise)")
    # classify per-step variables: post-action if any rule reads the action (transitively)
    step_inds = {_head_ind(r) for r in raw if r.kind == STEP}
    post = set()
    changed = True
    while changed:
        changed = False
        for r in raw:
            ind = _head_ind(r)
            if r.kind != STEP or ind in post:
                continue
            for lit in literals(r.body):
                if isinstance(lit, ActionTest) or (
                    isinstance(lit, ValueTest) and lit.time == "t" and _term_ind(lit.var) in post
                ):
                    post.add(ind)
                    changed = True
                    break
    shifted = step_inds - post
    rules = []
    for r in raw:
        if r.kind == STEP and _head_ind(r) in shifted:
            rules.append(TimedRule(NEXT, r.head, r.dist, shift_body(r.body), r.clause, True, r.loc, r.text))
        else:
            rules.append(r)
    discount, horizon, static_max_value = _hype_settings(program, notes)
    return NormalisedProgram(
        rules=tuple(rules),
        engine=engine,
        defaults=tuple(defaults),
        undefined=tuple(undefined),
        shifted=frozenset(shifted),
        interm=frozenset(post),
        discount=discount,
        horizon=horizon,
        static_max_value=static_max_value,
        n_timed=len(raw),
        frame_rules=sum(1 for r in raw if _is_frame_rule(r)),
        name=os.path.splitext(os.path.basename(program.path))[0],
        sources=program.files or (program.path,),
    )


def _chain(chain) -> str:
    """A cycle of derived predicates, each at its clause: ``p/1 (f.pl:3:1) -> \\+ q/1 (f.pl:5:1) -> ...``."""
    out, negated = [], False
    for ind, loc in chain:
        if ind == "\\+":
            negated = True
            continue
        out.append(f"{'not ' if negated else ''}{ind} ({loc})")
        negated = False
    return " -> ".join(out)


def _pattern(ind: str) -> Term:
    """The most general term of ``name/arity``."""
    name, arity = ind.rsplit("/", 1)
    if int(arity) == 0:
        return Atom(name)
    return Struct(name, tuple(Var(f"_P{k}") for k in range(int(arity))))


def _state_indicators(timed) -> frozenset[str]:
    """The indicators of the variables a distributional t+1 or :0 clause defines: a body's
    ``h:t`` on them reads ``h:t ~= true`` (HYPE's fact h, asserted as val(true))."""
    out = set()
    for _i, clause in timed:
        if isinstance(clause, DistClause) and clause.time in (Time.NEXT, Time.INIT) \
                and not isinstance(clause.head, Var):
            out.add(indicator(clause.head))
    return frozenset(out - _RESERVED)


def _rule(i: int, clause, normalizer: BodyNormalizer, notes) -> TimedRule | None:
    head = clause.head
    ind = indicator(head) if not isinstance(head, Var) else None
    body = normalizer.inline(normalizer.body(clause.body))
    if isinstance(clause, DetClause):
        if ind == "stop/0":
            return TimedRule(STOP, head, None, body, i, False, clause.loc, clause.text)
        if ind == "adm/1":
            inner = head.args[0]
            if not (isinstance(inner, Struct) and inner.functor == "action" and len(inner.args) == 1):
                raise GroundingError("adm/1 expects adm(action(A)):t", clause.loc)
            return TimedRule(ADM, inner.args[0], None, body, i, False, clause.loc, clause.text)
        if ind in ("maxV/2", "maxV/1"):
            return TimedRule(MAXV, head.args[-1], None, body, i, False, clause.loc, clause.text)
        return None
    # distributional clauses
    if ind == "reward/0":
        dist = clause.dist
        if not (isinstance(dist, Struct) and dist.functor == "val" and len(dist.args) == 1):
            raise GroundingError("a reward clause must be reward:t ~ val(R) := Body", clause.loc)
        return TimedRule(REWARD, dist.args[0], None, body, i, False, clause.loc, clause.text)
    if ind == "observation/1":
        notes.append(f"{clause.loc}: sensor model {to_text(head)} skipped (planning reads observations directly)")
        return None
    if clause.time is Time.NEXT:
        return TimedRule(NEXT, head, clause.dist, body, i, False, clause.loc, clause.text)
    if clause.time is Time.NOW:
        for lit in literals(body):
            if isinstance(lit, ObsTest):
                raise GroundingError("a per-step (h:t) rule cannot read observations; use h:t+1", lit.loc)
        if not set(_term_vars(head)) <= _bound_vars(body):
            # HYPE samples h:t when a body asks for it: the callers bind the head
            body = (Wanted(head, loc=clause.loc),) + body
        return TimedRule(STEP, head, clause.dist, body, i, False, clause.loc, clause.text)
    if clause.time is Time.INIT:
        return TimedRule(PRIOR, head, clause.dist, body, i, False, clause.loc, clause.text)
    raise GroundingError(
        f"untimed random variable {to_text(head)} ~ ... is not supported in a planning domain", clause.loc
    )


def _term_vars(t: Term) -> list[str]:
    from .rules import term_variables

    return [v for v in term_variables(t) if not v.startswith("_")]


def _bound_vars(body) -> set[str]:
    """The variables a body's positive literals mention (negations bind nothing)."""
    from .ground import literal_terms
    from .rules import Disj, Negation, term_variables

    out: dict = {}
    for lit in body:
        if isinstance(lit, Negation):
            continue
        if isinstance(lit, Disj):
            for alt in lit.alternatives:
                out.update(dict.fromkeys(_bound_vars(alt)))
            continue
        for t in literal_terms(lit):
            term_variables(t, out)
    return set(out)


def _head_ind(rule: TimedRule) -> str | None:
    return _term_ind(rule.head)


def _term_ind(t: Term) -> str | None:
    if isinstance(t, Var):
        return None
    return indicator(t)


def _is_frame_rule(rule: TimedRule) -> bool:
    """``x:t+1 ~ val(V) := ..., x:t ~= V, ...``: a hand-written 'stays the same'."""
    if rule.kind != NEXT or not isinstance(rule.dist, Struct) or rule.dist.functor != "val":
        return False
    value = rule.dist.args[0]
    for lit in rule.body:
        if isinstance(lit, ValueTest) and lit.time == "t" and lit.var == rule.head and lit.value == value:
            return True
    return False


_CONTROL = {",/2", ";/2", "->/2", "*->/2", "\\+/1", "not/1", "findall/3", "forall/2", "aggregate_all/3"}


def _is_static(goal: Term, static_inds: set, dynamic_inds: set) -> bool:
    """No literal of ``goal`` reads the state, the action or an observation."""
    if isinstance(goal, Var):
        return False
    ind = indicator(goal)
    if ind is None:
        return False
    if ind in ("~=/2", "action/1") or (isinstance(goal, Struct) and goal.functor in (":", "+") and _timed(goal)):
        return False
    if ind in _CONTROL:
        args = goal.args
        if ind in ("findall/3", "aggregate_all/3"):
            args = (args[1],)
        elif ind == "forall/2":
            args = args
        return all(_is_static(a, static_inds, dynamic_inds) for a in args)
    if ind in dynamic_inds and ind not in static_inds:
        return False
    return True


def _timed(t: Term) -> bool:
    from .rules import split_time

    return split_time(t) is not None


def _hype_settings(program, notes: list[str]) -> tuple[float, int, float | None]:
    """Discount, horizon and the static maxV from HYPE's own settings, when the domain has them.

    A setting symbio cannot use (a discount outside (0, 1], a horizon that is
    not a positive integer, a maxV that is not a finite number) is an error at
    the value: HYPE's planner would misbehave on it, and symbio used to fall back
    to its defaults without a word.
    """
    discount, horizon, static_max_value = DEFAULT_DISCOUNT, DEFAULT_HORIZON, None
    for clause in program.clauses:
        if not isinstance(clause, StaticClause):
            continue
        stack = [clause.body]
        while stack:
            t = stack.pop()
            if isinstance(t, Struct):
                if t.functor == "setparam" and len(t.args) == 19:
                    d = t.args[6]
                    if not isinstance(d, Var):
                        discount = _setting(d, clause, "the discount of HYPE's setparam/19",
                                            lambda x: 0 < x <= 1, "a number in (0, 1]")
                        notes.append(f"{clause.loc}: discount {d.value} from HYPE's setparam/19")
                elif t.functor == "=" and len(t.args) == 2 and isinstance(t.args[0], Var) \
                        and t.args[0].name == "UsedD" and not isinstance(t.args[1], Var):
                    h = _setting(t.args[1], clause, "the horizon UsedD of HYPE's par/4",
                                 lambda x: x >= 1 and float(x).is_integer(), "a positive integer")
                    horizon = int(h)
                    notes.append(f"{clause.loc}: horizon {t.args[1].value} from HYPE's par/4 (UsedD)")
                stack.extend(t.args)
        if isinstance(clause.head, Struct) and clause.head.functor == "maxV" and clause.body == Atom("true"):
            v = clause.head.args[-1]
            if isinstance(v, Number) and static_max_value is None:
                static_max_value = _setting(v, clause, "the value bound maxV", lambda x: True, "a finite number")
    return discount, horizon, static_max_value


def _setting(t: Term, clause, what: str, ok, expected: str) -> float:
    """The number ``t`` of a HYPE setting as a float, or an error at it unless ``ok``."""
    from .prolog.terms import location

    value = t.value if isinstance(t, Number) else None
    try:
        number = float(value) if value is not None else None
    except OverflowError:
        number = None
    if number is None or not math.isfinite(number) or not ok(value):
        shown = to_text(t)
        shown = shown if len(shown) <= 40 else f"{shown[:12]}...({len(shown)} characters)"
        where = location(t)
        raise GroundingError(f"{what} must be {expected} (got {shown})", where if where.line else clause.loc)
    return number
