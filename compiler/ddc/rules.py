"""DDC timed clauses in normal form: literals the grounder understands.

A timed clause body becomes an ordered list of *alternatives* (``;`` splits
a body, and so does inlining a derived timed predicate defined by several
clauses), each a tuple of literals:

* :class:`StaticGoal` — a goal of the static knowledge base (Prolog);
* :class:`ValueTest`  — ``x:t ~= v`` / ``x:t+1 ~= v`` on a random variable;
* :class:`ActionTest` — ``action(A)``;
* :class:`ObsTest`    — ``observation(o) ~= v`` (only at the real step);
* :class:`Negation`   — ``\\+`` of a body that reads the state (the static
  ones stay StaticGoals).

Derived timed predicates (``helping(P):t := Body``) are inlined: a call
unifies with each defining clause in text order. Per-step variables that do
not depend on the action are *shifted*: their ``:t`` rule, evaluated at the
start of step t+1, reads step-t+1 values (see :mod:`.ddc`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ...errors import GroundingError, Location
from .program import split_time as program_split_time
from .prolog.terms import NOWHERE, Atom, Struct, Term, Var, location, to_text

if TYPE_CHECKING:
    from .prolog.engine import Engine

T, T1, T0 = "t", "t+1", "0"


@dataclass(frozen=True)
class Literal:
    loc: Location = field(default=NOWHERE, compare=False, repr=False, kw_only=True)


@dataclass(frozen=True)
class StaticGoal(Literal):
    goal: Term


@dataclass(frozen=True)
class ValueTest(Literal):
    var: Term
    time: str
    value: Term


@dataclass(frozen=True)
class ActionTest(Literal):
    action: Term


@dataclass(frozen=True)
class ObsTest(Literal):
    key: Term
    value: Term


@dataclass(frozen=True)
class Negation(Literal):
    body: tuple[Literal, ...]


@dataclass(frozen=True)
class Disj(Literal):
    """``(A ; B ; ...)``: the alternatives are tried in order (Prolog's order)."""

    alternatives: tuple[tuple[Literal, ...], ...]


@dataclass(frozen=True)
class Wanted(Literal):
    """The head ``var`` of a per-step rule takes the instances other bodies ask for:
    ``neb1(Obj):t ~ val(V) := \\+ nb1(Obj, _):t`` leaves Obj to the caller
    (``neb1(o1):t ~= V``), as HYPE samples such a variable when a body asks for it."""

    var: Term


@dataclass(frozen=True)
class TimedCall(Literal):
    """A call to a derived timed predicate (removed by inlining)."""

    goal: Term
    time: str


Body = tuple[Literal, ...]


# --- clause kinds -----------------------------------------------------------------

NEXT, STEP, PRIOR, ADM, REWARD, STOP, MAXV = "next", "step", "prior", "adm", "reward", "stop", "maxv"


@dataclass(frozen=True)
class TimedRule:
    """One timed clause in normal form."""

    kind: str            # NEXT (h:t+1 ~ D), STEP (h:t ~ D), PRIOR (h:0 ~ D), ADM, REWARD, STOP, MAXV
    head: Term           # the variable (NEXT/STEP/PRIOR), the action (ADM), the value (REWARD/MAXV)
    dist: Term | None    # the distribution term (NEXT/STEP/PRIOR)
    body: Body
    clause: int          # index of the clause in the program (text order)
    late: bool = False   # a shifted per-step rule: after the variable's own t+1 rules
    loc: Location = field(default=NOWHERE, compare=False)
    text: str = field(default="", compare=False, repr=False)

    def with_body(self, body: Body, kind: str | None = None, late: bool = False) -> "TimedRule":
        return TimedRule(kind or self.kind, self.head, self.dist, body, self.clause, self.late or late, self.loc, self.text)


def split_time(t: Term) -> tuple[Term, str] | None:
    """``h:t`` -> (h, 't'); ``h:t+1`` -> (h, 't+1'); ``h:0`` -> (h, '0'); else None."""
    inner, time = program_split_time(t)
    return None if time is None else (inner, time.value)


# --- bodies --------------------------------------------------------------------------

# how often one derived timed predicate may be unfolded inside itself: recursion
# on distinct constants (map(X,Y,no_object) calling map(X,Y,obj0)) ends sooner
MAX_UNFOLD = 8


class Recursion(Exception):
    """Inlining met a derived predicate that keeps calling itself.

    ``chain`` is the cycle as ``(indicator, loc)`` pairs, ``("\\+", loc)`` marking
    a negation on the way; the front end computes those predicates instead.
    """

    def __init__(self, chain: tuple):
        super().__init__("recursive derived timed predicates")
        self.chain = chain



class BodyNormalizer:
    """Turns body terms into literals; inlines derived timed predicates."""

    def __init__(self, derived: dict[str, list[tuple[Term, Term, Location]]], is_static,
                 facts: frozenset[str] = frozenset(), materialised: frozenset[str] = frozenset()):
        self.derived = derived          # "name/arity@t" -> [(head, body term, loc)] in text order
        self.is_static = is_static      # callable(goal term) -> bool
        self.facts = facts              # state variables a body may call as h:t (read: h:t ~= true)
        self.materialised = materialised  # recursive derived predicates, computed as per-step variables
        self._fresh = itertools.count()

    def body(self, term: Term) -> Body:
        """The literals of a body term, in order."""
        if isinstance(term, Atom) and term.name == "true":
            return ()
        if isinstance(term, Struct) and term.functor == "," and len(term.args) == 2:
            return self.body(term.args[0]) + self.body(term.args[1])
        if self.is_static(term):
            return (StaticGoal(term, loc=location(term)),)
        if isinstance(term, Struct) and term.functor == ";" and len(term.args) == 2:
            left = term.args[0]
            if isinstance(left, Struct) and left.functor in ("->", "*->") and len(left.args) == 2:
                # ( C -> T ; E ): T where C holds, else E; (C, T ; \+ C, E) in normal form
                # (exact where C has one solution in a state, as Prolog commits to the first)
                cond, then = left.args
                return (Disj((self.body(cond) + self.body(then),
                              (Negation(self.body(cond), loc=location(cond)),) + self.body(term.args[1])),
                             loc=location(left)),)
            alts = []
            while isinstance(term, Struct) and term.functor == ";" and len(term.args) == 2:
                alts.append(self.body(term.args[0]))
                term = term.args[1]
            alts.append(self.body(term))
            return (Disj(tuple(alts), loc=location(left)),)
        if isinstance(term, Struct) and term.functor in ("\\+", "not") and len(term.args) == 1:
            return (Negation(self.body(term.args[0]), loc=location(term)),)
        if isinstance(term, Struct) and term.functor in ("->", "*->") and len(term.args) == 2:
            return self.body(term.args[0]) + self.body(term.args[1])   # ( C -> T ): fails where C does
        return (self.literal(term),)

    def literal(self, goal: Term) -> Literal:
        loc = location(goal)
        if isinstance(goal, Struct) and goal.functor == "~=" and len(goal.args) == 2:
            lhs, value = goal.args
            if isinstance(lhs, Struct) and lhs.functor == "observation" and len(lhs.args) == 1:
                return ObsTest(lhs.args[0], value, loc=loc)
            timed = split_time(lhs)
            if timed is None or timed[1] == T0:
                raise GroundingError(
                    f"cannot read {to_text(lhs)} ~= ...: expected x:t ~= V, x:t+1 ~= V or observation(o) ~= V", loc
                )
            return ValueTest(timed[0], timed[1], value, loc=loc)
        if isinstance(goal, Struct) and goal.functor == "action" and len(goal.args) == 1:
            return ActionTest(goal.args[0], loc=loc)
        timed = split_time(goal)
        if timed is not None:
            return TimedCall(timed[0], timed[1], loc=loc)
        return StaticGoal(goal, loc=loc)

    # -- inlining ------------------------------------------------------------------

    def inline(self, body: Body, stack: tuple = ()) -> Body:
        """Replace every TimedCall by a Disj over its defining clauses (those whose head
        unifies with the call); ``stack`` holds the calls being expanded, outermost first."""
        out = []
        for lit in body:
            if isinstance(lit, TimedCall):
                out.append(self._expand_call(lit, stack))
            elif isinstance(lit, Negation):
                out.append(Negation(self.inline(lit.body, stack + (("\\+", lit.loc),)), loc=lit.loc))
            elif isinstance(lit, Disj):
                out.append(Disj(tuple(self.inline(a, stack) for a in lit.alternatives), loc=lit.loc))
            else:
                out.append(lit)
        return tuple(out)

    def _expand_call(self, call: TimedCall, stack: tuple, facts: bool = True) -> Literal:
        from .prolog.engine import Env, unify
        from .prolog.terms import indicator

        ind = indicator(call.goal)
        defs = self.derived.get(f"{ind}@{T}")
        if facts and (ind in self.facts or ind in self.materialised):
            # the fact h asserted at that step (h:t+1 := Body, h:t+1 ~ val(true)), or a
            # recursive derived predicate computed as a per-step variable
            test = ValueTest(call.goal, call.time, Atom("true"), loc=call.loc)
            if defs is None or ind in self.materialised:
                return test
            alts = [(test,)] + list(self._expand_call(call, stack, facts=False).alternatives)
            return Disj(tuple(alts), loc=call.loc)
        if defs is None:
            raise GroundingError(
                f"no clause defines the timed predicate {ind} (called as {to_text(call.goal)}:{call.time})", call.loc
            )
        calls = [entry for entry in stack if entry[0] != "\\+"]
        if sum(1 for entry in calls if entry[0] == ind) >= MAX_UNFOLD or len(calls) > 4 * MAX_UNFOLD:
            # the same predicate keeps calling itself: a recursion inlining cannot unfold
            first = next(k for k, entry in enumerate(stack) if entry[0] == ind)
            raise Recursion(stack[first:] + ((ind, call.loc),))
        alts = []
        for head, body_term, loc in defs:
            head, body_term = self._rename(head, body_term)
            if not unify(call.goal, head, Env()):
                continue   # this clause defines other instances (p(a) does not call p(b)'s clauses)
            unify_head = StaticGoal(Struct("=", (call.goal, head), loc), loc=call.loc)
            alt = (unify_head,) + self.inline(self.body(body_term), stack + ((ind, loc),))
            if call.time == T1:
                alt = shift_body(alt)
            alts.append(alt)
        return Disj(tuple(alts), loc=call.loc)

    def _rename(self, head: Term, body: Term) -> tuple[Term, Term]:
        from .prolog.engine import rename_apart

        return rename_apart((head, body), f"~{next(self._fresh)}")


def shift_body(body: Body) -> Body:
    """Read step t+1 where the body reads step t (for shifted per-step variables)."""
    out = []
    for lit in body:
        if isinstance(lit, ValueTest):
            if lit.time == T1:
                raise GroundingError("a per-step variable's rule cannot read step t+1", lit.loc)
            out.append(ValueTest(lit.var, T1, lit.value, loc=lit.loc))
        elif isinstance(lit, TimedCall):
            out.append(TimedCall(lit.goal, T1, loc=lit.loc))
        elif isinstance(lit, Negation):
            out.append(Negation(shift_body(lit.body), loc=lit.loc))
        elif isinstance(lit, Disj):
            out.append(Disj(tuple(shift_body(a) for a in lit.alternatives), loc=lit.loc))
        elif isinstance(lit, ActionTest):
            raise GroundingError("internal: a shifted per-step rule reads the action", lit.loc)
        else:
            out.append(lit)
    return tuple(out)


def literals(body: Body):
    """Every literal of ``body``, negations and disjunctions opened."""
    for lit in body:
        yield lit
        if isinstance(lit, Negation):
            yield from literals(lit.body)
        elif isinstance(lit, Disj):
            for alt in lit.alternatives:
                yield from literals(alt)


def term_variables(t: Term, out: dict | None = None) -> dict:
    out = {} if out is None else out
    stack = [t]
    while stack:
        x = stack.pop()
        if isinstance(x, Var):
            out.setdefault(x.name, None)
        elif isinstance(x, Struct):
            stack.extend(reversed(x.args))
    return out


# --- the program in normal form ----------------------------------------------------


@dataclass(frozen=True)
class NormalisedProgram:
    """What normalising a DDC program hands to grounding and lowering.

    ``rules`` are the timed clauses in normal form (a rule's id is its index);
    ``engine`` solves the static knowledge base. ``shifted`` and ``interm`` are
    the indicators of the per-step variables that do not and that do read the
    action (see :mod:`.frontend`). ``defaults`` and ``undefined`` are the frame
    declarations (``symbio_default/2``, ``symbio_undefined/1``); ``discount``,
    ``horizon`` and ``static_max_value`` come from HYPE's settings when the
    domain has them. ``name`` and ``sources`` name the model and its files.
    """

    rules: tuple[TimedRule, ...]
    engine: "Engine"
    defaults: tuple[tuple[Term, Term, Location], ...]   # (pattern, value, loc)
    undefined: tuple[tuple[Term, Location], ...]        # (pattern, loc)
    shifted: frozenset[str]
    interm: frozenset[str]
    discount: float
    horizon: int
    static_max_value: float | None
    n_timed: int              # timed clauses read as rules
    frame_rules: int          # of them, hand-written frame axioms
    name: str
    sources: tuple[str, ...]
