"""A small Prolog engine for DDC's static knowledge base.

HYPE evaluates the static predicates of a domain (facts, rules with ``,``
``;`` ``->`` ``\\+``, ``is``, comparisons, ``member/2``, ``between/3``,
``findall/3`` ...) with Prolog's depth-first, left-to-right strategy, and a
domain's first-match semantics depends on that order. This engine reproduces
it: solutions come in Prolog's order. The grounder uses it to order ground
clause instances, to evaluate what ASP cannot express (floats, ``findall``,
if-then-else), and to build distribution terms such as ``finite(L)`` from
computed lists. It is not a general Prolog: no assert, no I/O, no exceptions.

This module is the core: environments, unification, the standard order of
terms, the solver loop with its control constructs (``,`` ``;`` ``->``
``*->`` ``\\+`` ``call/N`` ``once`` ``ignore`` and cut) and clause indexing.
The builtin predicates and arithmetic live in :mod:`.builtins`.
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from typing import Iterator

from ....errors import GroundingError
from .terms import Atom, Number, String, Struct, Term, Var, location

# The control constructs the solver runs itself (everything else a goal can
# call is a clause of the program or a builtin of :mod:`.builtins`).
CONTROL = frozenset((
    "true/0", "fail/0", "false/0", "otherwise/0", "!/0", ",/2", ";/2", "->/2", "*->/2", "\\+/1", "not/1",
    "call/1", "call/2", "call/3", "call/4", "once/1", "ignore/1",
))

MAX_DEPTH = 2000


class _TooDeep(GroundingError):
    """The solver's depth bound, at the innermost goal; :meth:`Engine.solve` reports it at the goal asked."""
MAX_SOLUTIONS = 1_000_000


class _Cut(Exception):
    """Backtracking into a cut: stop the clause alternatives of ``token``'s call."""

    def __init__(self, token):
        self.token = token


class Env:
    """Variable bindings with a trail, undone on backtracking."""

    __slots__ = ("bindings", "trail")

    def __init__(self, bindings: dict | None = None):
        self.bindings = dict(bindings or {})
        self.trail: list[str] = []

    def deref(self, t: Term) -> Term:
        b = self.bindings
        while isinstance(t, Var):
            nxt = b.get(t.name)
            if nxt is None:
                return t
            t = nxt
        return t

    def bind(self, name: str, value: Term):
        self.bindings[name] = value
        self.trail.append(name)

    def mark(self) -> int:
        return len(self.trail)

    def undo(self, mark: int):
        trail, b = self.trail, self.bindings
        while len(trail) > mark:
            del b[trail.pop()]

    def resolve(self, t: Term) -> Term:
        """``t`` with every bound variable replaced (recursively)."""
        t = self.deref(t)
        if isinstance(t, Struct):
            return Struct(t.functor, tuple(self.resolve(a) for a in t.args), t.loc)
        return t


def _same_number(a: Number, b: Number) -> bool:
    return type(a.value) is type(b.value) and a.value == b.value


def unify(a: Term, b: Term, env: Env) -> bool:
    a, b = env.deref(a), env.deref(b)
    if isinstance(a, Var):
        if isinstance(b, Var) and a.name == b.name:
            return True
        env.bind(a.name, b)
        return True
    if isinstance(b, Var):
        env.bind(b.name, a)
        return True
    if isinstance(a, Atom):
        return isinstance(b, Atom) and a.name == b.name
    if isinstance(a, Number):
        return isinstance(b, Number) and _same_number(a, b)
    if isinstance(a, String):
        return isinstance(b, String) and a.value == b.value
    if isinstance(a, Struct):
        if not (isinstance(b, Struct) and a.functor == b.functor and len(a.args) == len(b.args)):
            return False
        return all(unify(x, y, env) for x, y in zip(a.args, b.args))
    return False


def is_ground(t: Term, env: Env) -> bool:
    t = env.deref(t)
    if isinstance(t, Var):
        return False
    if isinstance(t, Struct):
        return all(is_ground(a, env) for a in t.args)
    return True


# --- standard order of terms (Var < Number < Atom < String < Compound) -----------


def order_key(t: Term, env: Env | None = None):
    if env is not None:
        t = env.deref(t)
    if isinstance(t, Var):
        return (0, t.name)
    if isinstance(t, Number):
        return (1, float(t.value), 0 if isinstance(t.value, float) else 1)
    if isinstance(t, Atom):
        return (3, t.name)
    if isinstance(t, String):
        return (4, t.value)
    return (5, len(t.args), t.functor, tuple(order_key(a, env) for a in t.args))


# --- the engine -------------------------------------------------------------------------


class Engine:
    """Solves goals against a static program, in Prolog's solution order.

    ``clauses`` maps ``name/arity`` to the ordered list of (head, body) terms.
    ``dynamic`` lists indicators the engine must not evaluate (timed
    predicates): calling one is a GroundingError that names it.
    """

    def __init__(self, clauses: dict[str, list[tuple[Term, Term]]], dynamic: set[str] = frozenset()):
        # The builtins are written against this module's core (unify, Env), so
        # they are imported when an engine is made, not when this module loads.
        from .builtins import BUILTINS, RESERVED

        self.clauses = clauses
        self.dynamic = set(dynamic)
        self._fresh = itertools.count()
        self.library = BUILTINS
        self.builtins = CONTROL | set(BUILTINS) | RESERVED

    def fresh_id(self) -> int:
        """A number no variable renamed by this engine has used yet."""
        return next(self._fresh)

    def defines(self, indicator: str) -> bool:
        return indicator in self.clauses or indicator in self.builtins

    # -- entry points ------------------------------------------------------------

    def solve(self, goal: Term, env: Env | None = None, limit: int = MAX_SOLUTIONS) -> Iterator[Env]:
        """Yield ``env`` (bindings extended) once per solution, in order."""
        env = env if env is not None else Env()
        count = 0
        try:
            for _ in self._solve(goal, env, 0, object()):
                count += 1
                if count > limit:
                    raise GroundingError(
                        f"more than {limit} solutions for {_short(goal)}", location(goal)
                    )
                yield env
        except _Cut:
            return
        except RecursionError:
            raise GroundingError(
                f"recursion too deep while solving {_short(goal)} (left recursion?)", location(goal)
            ) from None
        except _TooDeep as exc:  # the engine's own bound: named at the goal that started it, as above
            raise GroundingError(
                f"recursion too deep while solving {_short(goal)} (left recursion?)", location(goal),
                (f"deeper than {MAX_DEPTH} levels at {exc.location}: {exc.message}",),
            ) from None
        except GroundingError as exc:
            if exc.location is not None and exc.location.line:
                raise
            # raised at a goal of no place (a fact's body, a term built here): at the goal asked
            raise GroundingError(exc.message, location(goal), exc.notes) from None

    def answers(self, goal: Term, template: Term | None = None, limit: int = MAX_SOLUTIONS) -> list[Term]:
        """The resolved template (default: the goal) of every solution, in order."""
        template = goal if template is None else template
        return [env.resolve(template) for env in self.solve(goal, Env(), limit)]

    # -- the solver ------------------------------------------------------------------

    def _rename(self, head: Term, body: Term) -> tuple[Term, Term]:
        return rename_apart((head, body), f"#{next(self._fresh)}")

    def _solve(self, goal: Term, env: Env, depth: int, cut_token) -> Iterator[None]:
        if depth > MAX_DEPTH:
            raise _TooDeep(f"recursion deeper than {MAX_DEPTH} solving {_short(goal)}", location(goal))
        goal = env.deref(goal)
        if isinstance(goal, Var):
            raise GroundingError(f"unbound goal {goal.name}", goal.loc)
        if isinstance(goal, Atom):
            name, args = goal.name, ()
        elif isinstance(goal, Struct):
            name, args = goal.functor, goal.args
        else:
            raise GroundingError(f"{goal} is not callable", location(goal))
        ind = f"{name}/{len(args)}"

        # control constructs
        if ind == ",/2":
            for _ in self._solve(args[0], env, depth + 1, cut_token):
                yield from self._solve(args[1], env, depth + 1, cut_token)
            return
        if ind == "true/0" or ind == "otherwise/0":
            yield
            return
        if ind in ("fail/0", "false/0"):
            return
        if ind == "!/0":
            yield
            raise _Cut(cut_token)
        if ind == ";/2":
            left = env.deref(args[0])
            if isinstance(left, Struct) and left.functor == "->" and len(left.args) == 2:
                yield from self._if_then_else(left.args[0], left.args[1], args[1], env, depth, cut_token)
                return
            if isinstance(left, Struct) and left.functor == "*->" and len(left.args) == 2:
                yield from self._soft_cut(left.args[0], left.args[1], args[1], env, depth, cut_token)
                return
            mark = env.mark()
            yield from self._solve(left, env, depth + 1, cut_token)
            env.undo(mark)
            yield from self._solve(args[1], env, depth + 1, cut_token)
            return
        if ind == "->/2":
            yield from self._if_then_else(args[0], args[1], Atom("fail"), env, depth, cut_token)
            return
        if ind == "*->/2":
            yield from self._soft_cut(args[0], args[1], Atom("fail"), env, depth, cut_token)
            return
        if ind in ("\\+/1", "not/1"):
            if not self.succeeds(args[0], env, depth):
                yield
            return
        if name == "call" and args:
            target = env.deref(args[0])
            extra = args[1:]
            if extra:
                if isinstance(target, Atom):
                    target = Struct(target.name, tuple(extra), target.loc)
                elif isinstance(target, Struct):
                    target = Struct(target.functor, target.args + tuple(extra), target.loc)
            yield from self._opaque(target, env, depth)
            return
        if ind in ("once/1", "ignore/1"):
            mark = env.mark()
            found = False
            for _ in self._opaque(args[0], env, depth):
                found = True
                yield
                break
            if not found:
                env.undo(mark)
                if ind == "ignore/1":
                    yield
            return

        builtin = self.library.get(ind)
        if builtin is not None:
            yield from builtin(self, args, env, depth)
            return
        if ind in self.dynamic:
            raise GroundingError(
                f"{ind} is a timed predicate; a static rule cannot call it without a time tag", location(goal)
            )
        clauses = self.clauses.get(ind)
        if clauses is None:
            raise GroundingError(f"unknown static predicate {ind}", location(goal))
        token = object()
        mark = env.mark()
        try:
            for head, body in clauses:
                h, b = self._rename(head, body)
                if unify(h, goal, env):
                    yield from self._solve(b, env, depth + 1, token)
                env.undo(mark)
        except _Cut as cut:
            env.undo(mark)
            if cut.token is not token:
                raise

    def _opaque(self, goal, env, depth):
        """Solve ``goal`` with its own cut barrier (call/1, \\+, findall)."""
        token = object()
        mark = env.mark()
        try:
            yield from self._solve(goal, env, depth + 1, token)
        except _Cut as cut:
            env.undo(mark)
            if cut.token is not token:
                raise

    def succeeds(self, goal, env, depth) -> bool:
        """Whether ``goal`` has a solution; its bindings are undone either way."""
        mark = env.mark()
        for _ in self._opaque(goal, env, depth):
            env.undo(mark)
            return True
        env.undo(mark)
        return False

    def _if_then_else(self, cond, then, other, env, depth, cut_token):
        mark = env.mark()
        gen = self._opaque(cond, env, depth)
        try:
            next(gen)
        except StopIteration:
            env.undo(mark)
            yield from self._solve(other, env, depth + 1, cut_token)
            return
        gen.close()
        yield from self._solve(then, env, depth + 1, cut_token)

    def _soft_cut(self, cond, then, other, env, depth, cut_token):
        mark = env.mark()
        found = False
        for _ in self._opaque(cond, env, depth):
            found = True
            yield from self._solve(then, env, depth + 1, cut_token)
        if not found:
            env.undo(mark)
            yield from self._solve(other, env, depth + 1, cut_token)

    def collect(self, template, goal, env, depth) -> list[Term]:
        """The resolved ``template`` of every solution of ``goal``, in order (findall/3).

        Each copy gets its own variables, as findall/3 copies the template:
        ``findall(f(X, Y), member(X, [1, 2]), L)`` has two different ``Y``.
        """
        out = []
        mark = env.mark()
        for _ in self._opaque(goal, env, depth):
            item = env.resolve(template)
            if not is_ground(item, env):
                item = rename_apart((item,), f"#{self.fresh_id()}")[0]
            out.append(item)
            if len(out) > MAX_SOLUTIONS:
                raise GroundingError(f"findall over more than {MAX_SOLUTIONS} solutions", location(goal))
        env.undo(mark)
        return out


def rename_apart(terms, suffix: str) -> tuple:
    """``terms`` with every variable renamed ``name + suffix`` (one clause's variables)."""
    mapping: dict[str, Var] = {}

    def ren(t):
        if isinstance(t, Var):
            v = mapping.get(t.name)
            if v is None:
                v = mapping[t.name] = Var(t.name + suffix, t.loc)
            return v
        if isinstance(t, Struct):
            return Struct(t.functor, tuple(ren(a) for a in t.args), t.loc)
        return t

    return tuple(ren(t) for t in terms)


def _short(t: Term) -> str:
    from .terms import to_text

    text = to_text(t) if isinstance(t, Struct) else str(t)
    return text if len(text) < 80 else text[:77] + "..."




def index_clauses(pairs) -> dict[str, list[tuple[Term, Term]]]:
    """Group (head, body) pairs by predicate indicator, keeping text order."""
    out: dict[str, list] = defaultdict(list)
    for head, body in pairs:
        if isinstance(head, Atom):
            out[f"{head.name}/0"].append((head, body))
        elif isinstance(head, Struct):
            out[head.indicator].append((head, body))
    return dict(out)
