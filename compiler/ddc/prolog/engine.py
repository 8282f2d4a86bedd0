"""A small Prolog engine for DDC's static knowledge base.

HYPE evaluates the static predicates of a domain (facts, rules with ``,``
``;`` ``->`` ``\\+``, ``is``, comparisons, ``member/2``, ``between/3``,
``findall/3`` ...) with Prolog's depth-first, left-to-right strategy, and a
domain's first-match semantics depends on that order. This engine reproduces
it: solutions come in Prolog's order. The grounder uses it to order ground
clause instances, to evaluate what ASP cannot express (floats, ``findall``,
if-then-else), and to build distribution terms such as ``finite(L)`` from
computed lists. It is not a general Prolog: no assert, no I/O, no exceptions.
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from typing import Iterator

from ....errors import GroundingError, Location
from .terms import NOWHERE, Atom, Number, String, Struct, Term, Var, location
from ...ir.values import Compound, Value

MAX_DEPTH = 2000
MAX_SOLUTIONS = 1_000_000

TRUE_ATOM = Atom("true")
NIL = Atom("[]")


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


# --- conversion to IR values ---------------------------------------------------------


def to_value(t: Term) -> Value:
    """A ground syntax term as an IR value (atoms become ``str``)."""
    if isinstance(t, Atom):
        return t.name
    if isinstance(t, Number):
        return t.value
    if isinstance(t, String):
        return t.value
    if isinstance(t, Struct):
        return Compound(t.functor, tuple(to_value(a) for a in t.args))
    raise GroundingError(f"variable {t} is not bound to a value", location(t))


def from_value(v: Value, loc: Location = NOWHERE) -> Term:
    if isinstance(v, Compound):
        return Struct(v.functor, tuple(from_value(a, loc) for a in v.args), loc)
    if isinstance(v, bool):
        return Atom("true" if v else "false", loc)
    if isinstance(v, (int, float)):
        return Number(v, loc)
    return Atom(v, loc)


def make_list(items: list[Term], tail: Term = NIL) -> Term:
    out = tail
    for item in reversed(items):
        out = Struct(".", (item, out))
    return out


def list_items(t: Term, env: Env) -> list[Term] | None:
    """The items of a proper list, or None."""
    items = []
    t = env.deref(t)
    while isinstance(t, Struct) and t.functor == "." and len(t.args) == 2:
        items.append(t.args[0])
        t = env.deref(t.args[1])
    if isinstance(t, Atom) and t.name == "[]":
        return items
    return None


# --- arithmetic ------------------------------------------------------------------------


_ARITH2 = {
    "+": lambda a, b: a + b,
    "-": lambda a, b: a - b,
    "*": lambda a, b: a * b,
    "//": lambda a, b: int(a / b) if isinstance(a, int) and isinstance(b, int) else _bad("//"),
    "mod": lambda a, b: a % b,
    "rem": lambda a, b: math.fmod(a, b) if isinstance(a, float) or isinstance(b, float) else a - b * int(a / b),
    "min": min,
    "max": max,
    "**": lambda a, b: float(a) ** b if isinstance(a, float) or isinstance(b, float) else a**b,
    "^": lambda a, b: a**b,
    "atan2": math.atan2,
    "atan": math.atan2,
    ">>": lambda a, b: a >> b,
    "<<": lambda a, b: a << b,
    "/\\": lambda a, b: a & b,
    "\\/": lambda a, b: a | b,
    "xor": lambda a, b: a ^ b,
    "log": lambda a, b: math.log(b) / math.log(a),
}

_ARITH1 = {
    "-": lambda a: -a,
    "+": lambda a: a,
    "abs": abs,
    "sign": lambda a: (a > 0) - (a < 0) if isinstance(a, int) else math.copysign(1.0, a) if a else 0.0,
    "sqrt": math.sqrt,
    "exp": math.exp,
    "log": math.log,
    "log2": math.log2,
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "asin": math.asin,
    "acos": math.acos,
    "atan": math.atan,
    "float": float,
    "integer": lambda a: int(round(a)),
    "float_integer_part": lambda a: float(math.trunc(a)),
    "float_fractional_part": lambda a: a - math.trunc(a),
    "truncate": math.trunc,
    "round": lambda a: int(math.floor(a + 0.5)) if a >= 0 else -int(math.floor(-a + 0.5)),
    "ceiling": math.ceil,
    "floor": math.floor,
    "\\": lambda a: ~a,
}

_ARITH0 = {"pi": math.pi, "e": math.e, "inf": math.inf, "nan": math.nan, "max_tagged_integer": (1 << 60) - 1}


def _bad(op):
    raise TypeError(op)


def evaluate(t: Term, env: Env):
    """The value of an arithmetic expression (Prolog ``is``)."""
    t = env.deref(t)
    if isinstance(t, Number):
        return t.value
    if isinstance(t, Var):
        raise GroundingError(f"arguments are not sufficiently instantiated in arithmetic ({t.name})", location(t))
    if isinstance(t, Atom):
        if t.name in _ARITH0:
            return _ARITH0[t.name]
        if t.name == "[]":
            raise GroundingError("[] is not a number", t.loc)
        raise GroundingError(f"{t.name} is not a number or an arithmetic function", t.loc)
    if isinstance(t, Struct):
        try:
            if len(t.args) == 2 and t.functor == "/":
                a, b = evaluate(t.args[0], env), evaluate(t.args[1], env)
                if isinstance(a, int) and isinstance(b, int) and b != 0 and a % b == 0:
                    return a // b
                return a / b
            if len(t.args) == 2 and t.functor in _ARITH2:
                return _ARITH2[t.functor](evaluate(t.args[0], env), evaluate(t.args[1], env))
            if len(t.args) == 1 and t.functor in _ARITH1:
                return _ARITH1[t.functor](evaluate(t.args[0], env))
            if t.functor == "." and len(t.args) == 2 and list_items(t.args[1], env) == []:
                return evaluate(t.args[0], env)
        except ZeroDivisionError:
            raise GroundingError("division by zero", t.loc) from None
        except (TypeError, ValueError, OverflowError) as exc:
            raise GroundingError(f"arithmetic error in {t.functor}/{len(t.args)}: {exc}", t.loc) from None
        raise GroundingError(f"unknown arithmetic function {t.functor}/{len(t.args)}", t.loc)
    raise GroundingError(f"{t} is not a number", location(t))


_COMPARE = {
    "=:=": lambda a, b: a == b,
    "=\\=": lambda a, b: a != b,
    "<": lambda a, b: a < b,
    ">": lambda a, b: a > b,
    "=<": lambda a, b: a <= b,
    ">=": lambda a, b: a >= b,
}

_ORDER = {
    "@<": lambda a, b: a < b,
    "@>": lambda a, b: a > b,
    "@=<": lambda a, b: a <= b,
    "@>=": lambda a, b: a >= b,
}


# --- the engine -------------------------------------------------------------------------


class Engine:
    """Solves goals against a static program, in Prolog's solution order.

    ``clauses`` maps ``name/arity`` to the ordered list of (head, body) terms.
    ``dynamic`` lists indicators the engine must not evaluate (timed
    predicates): calling one is a GroundingError that names it.
    """

    def __init__(self, clauses: dict[str, list[tuple[Term, Term]]], dynamic: set[str] = frozenset()):
        self.clauses = clauses
        self.dynamic = set(dynamic)
        self._fresh = itertools.count()
        self.builtins = {
            "true/0", "fail/0", "false/0", "otherwise/0", "!/0", ",/2", ";/2", "->/2", "*->/2", "\\+/1", "not/1",
            "call/1", "call/2", "call/3", "call/4", "=/2", "\\=/2", "==/2", "\\==/2", "is/2", "findall/3",
            "forall/2", "aggregate_all/3", "between/3", "member/2", "memberchk/2", "append/3", "length/2",
            "nth0/3", "nth1/3", "last/2", "reverse/2", "msort/2", "sort/2", "sum_list/2", "sumlist/2",
            "max_list/2", "min_list/2", "list_to_set/2", "var/1", "nonvar/1", "atom/1", "number/1",
            "integer/1", "float/1", "atomic/1", "compound/1", "callable/1", "is_list/1", "ground/1",
            "compare/3", "succ/2", "plus/3", "dif/2", "select/3", "exclude/3", "include/3", "numlist/3",
            "nb_getval/2", "b_getval/2", "ignore/1", "once/1",
        } | {f"{op}/2" for op in _COMPARE} | {f"{op}/2" for op in _ORDER}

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

    def answers(self, goal: Term, template: Term | None = None, limit: int = MAX_SOLUTIONS) -> list[Term]:
        """The resolved template (default: the goal) of every solution, in order."""
        template = goal if template is None else template
        return [env.resolve(template) for env in self.solve(goal, Env(), limit)]

    # -- the solver ------------------------------------------------------------------

    def _rename(self, head: Term, body: Term) -> tuple[Term, Term]:
        return rename_apart((head, body), f"#{next(self._fresh)}")

    def _solve(self, goal: Term, env: Env, depth: int, cut_token) -> Iterator[None]:
        if depth > MAX_DEPTH:
            raise GroundingError(f"recursion deeper than {MAX_DEPTH} solving {_short(goal)}", location(goal))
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
            if not self._succeeds(args[0], env, depth):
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

        builtin = _BUILTINS.get(ind)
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

    def _succeeds(self, goal, env, depth) -> bool:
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
        out = []
        mark = env.mark()
        for _ in self._opaque(goal, env, depth):
            out.append(env.resolve(template))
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


# --- builtins --------------------------------------------------------------------------------

_BUILTINS: dict = {}


def builtin(*indicators):
    def deco(fn):
        for ind in indicators:
            _BUILTINS[ind] = fn
        return fn

    return deco


def _det(ok: bool):
    if ok:
        yield


def _unify_yield(a, b, env):
    mark = env.mark()
    if unify(a, b, env):
        yield
    env.undo(mark)


@builtin("=/2")
def _b_unify(eng, args, env, depth):
    yield from _unify_yield(args[0], args[1], env)


@builtin("\\=/2", "dif/2")
def _b_not_unify(eng, args, env, depth):
    mark = env.mark()
    ok = unify(args[0], args[1], env)
    env.undo(mark)
    if not ok:
        yield


@builtin("==/2")
def _b_identical(eng, args, env, depth):
    yield from _det(order_key(args[0], env) == order_key(args[1], env))


@builtin("\\==/2")
def _b_not_identical(eng, args, env, depth):
    yield from _det(order_key(args[0], env) != order_key(args[1], env))


for _op, _fn in _ORDER.items():
    def _mk(fn):
        return lambda eng, args, env, depth: _det(fn(order_key(args[0], env), order_key(args[1], env)))

    _BUILTINS[f"{_op}/2"] = _mk(_fn)

for _op, _fn in _COMPARE.items():
    def _mk_cmp(fn):
        return lambda eng, args, env, depth: _det(fn(evaluate(args[0], env), evaluate(args[1], env)))

    _BUILTINS[f"{_op}/2"] = _mk_cmp(_fn)


@builtin("is/2")
def _b_is(eng, args, env, depth):
    value = evaluate(args[1], env)
    if isinstance(value, bool):
        value = int(value)
    yield from _unify_yield(args[0], Number(value), env)


@builtin("compare/3")
def _b_compare(eng, args, env, depth):
    a, b = order_key(args[1], env), order_key(args[2], env)
    yield from _unify_yield(args[0], Atom("<" if a < b else ">" if a > b else "="), env)


@builtin("findall/3")
def _b_findall(eng, args, env, depth):
    items = eng.collect(args[0], args[1], env, depth)
    yield from _unify_yield(args[2], make_list(items), env)


@builtin("forall/2")
def _b_forall(eng, args, env, depth):
    test = Struct(",", (args[0], Struct("\\+", (args[1],))))
    if not eng._succeeds(test, env, depth):
        yield


@builtin("aggregate_all/3")
def _b_aggregate_all(eng, args, env, depth):
    spec = env.deref(args[0])
    if isinstance(spec, Atom) and spec.name == "count":
        yield from _unify_yield(args[2], Number(len(eng.collect(TRUE_ATOM, args[1], env, depth))), env)
        return
    if isinstance(spec, Struct) and len(spec.args) == 1 and spec.functor in ("count", "sum", "max", "min", "bag", "set"):
        items = eng.collect(spec.args[0], args[1], env, depth)
        if spec.functor == "count":
            result: Term = Number(len(items))
        elif spec.functor == "bag":
            result = make_list(items)
        elif spec.functor == "set":
            result = make_list(_dedupe_sorted(items, env))
        else:
            values = [evaluate(i, env) for i in items]
            if spec.functor == "sum":
                result = Number(sum(values))
            elif not values:
                return
            else:
                result = Number(max(values) if spec.functor == "max" else min(values))
        yield from _unify_yield(args[2], result, env)
        return
    raise GroundingError("aggregate_all/3 supports count, sum, max, min, bag and set", location(spec))


def _dedupe_sorted(items, env):
    keyed = sorted(items, key=lambda t: order_key(t, env))
    out = []
    for t in keyed:
        if not out or order_key(out[-1], env) != order_key(t, env):
            out.append(t)
    return out


@builtin("between/3")
def _b_between(eng, args, env, depth):
    low, high = evaluate(args[0], env), env.deref(args[1])
    high_v = math.inf if isinstance(high, Atom) and high.name in ("inf", "infinite") else evaluate(high, env)
    x = env.deref(args[2])
    if not isinstance(x, Var):
        v = evaluate(x, env)
        yield from _det(isinstance(v, int) and low <= v <= high_v)
        return
    i = low
    while i <= high_v:
        yield from _unify_yield(x, Number(i), env)
        i += 1


@builtin("numlist/3")
def _b_numlist(eng, args, env, depth):
    low, high = evaluate(args[0], env), evaluate(args[1], env)
    yield from _unify_yield(args[2], make_list([Number(i) for i in range(low, high + 1)]), env)


@builtin("succ/2")
def _b_succ(eng, args, env, depth):
    a = env.deref(args[0])
    if isinstance(a, Number):
        yield from _unify_yield(args[1], Number(a.value + 1), env)
    else:
        b = evaluate(args[1], env)
        if b > 0:
            yield from _unify_yield(args[0], Number(b - 1), env)


@builtin("plus/3")
def _b_plus(eng, args, env, depth):
    a, b, c = (env.deref(x) for x in args)
    if isinstance(c, Var):
        yield from _unify_yield(c, Number(evaluate(a, env) + evaluate(b, env)), env)
    elif isinstance(b, Var):
        yield from _unify_yield(b, Number(evaluate(c, env) - evaluate(a, env)), env)
    else:
        yield from _unify_yield(a, Number(evaluate(c, env) - evaluate(b, env)), env)


def _walk_list(t, env):
    """Items of a (possibly partial) list, and its tail."""
    items = []
    t = env.deref(t)
    while isinstance(t, Struct) and t.functor == "." and len(t.args) == 2:
        items.append(t.args[0])
        t = env.deref(t.args[1])
    return items, t


@builtin("member/2")
def _b_member(eng, args, env, depth):
    items, tail = _walk_list(args[1], env)
    if isinstance(tail, Var):
        raise GroundingError("member/2 of a partial list", location(args[1]))
    for item in items:
        yield from _unify_yield(args[0], item, env)


@builtin("memberchk/2")
def _b_memberchk(eng, args, env, depth):
    items, _ = _walk_list(args[1], env)
    for item in items:
        mark = env.mark()
        if unify(args[0], item, env):
            yield
            env.undo(mark)
            return
        env.undo(mark)


@builtin("select/3")
def _b_select(eng, args, env, depth):
    items, _ = _walk_list(args[1], env)
    for i, item in enumerate(items):
        mark = env.mark()
        if unify(args[0], item, env) and unify(args[2], make_list(items[:i] + items[i + 1 :]), env):
            yield
        env.undo(mark)


@builtin("append/3")
def _b_append(eng, args, env, depth):
    a_items, a_tail = _walk_list(args[0], env)
    if isinstance(a_tail, Atom) and a_tail.name == "[]":
        yield from _unify_yield(args[2], _concat(a_items, args[1]), env)
        return
    c_items, c_tail = _walk_list(args[2], env)
    if not (isinstance(c_tail, Atom) and c_tail.name == "[]"):
        raise GroundingError("append/3 needs its first or third argument to be a list", location(args[0]))
    for i in range(len(c_items) + 1):
        mark = env.mark()
        if unify(args[0], make_list(c_items[:i]), env) and unify(args[1], make_list(c_items[i:]), env):
            yield
        env.undo(mark)


def _concat(items, tail):
    return make_list(items, tail)


@builtin("length/2")
def _b_length(eng, args, env, depth):
    items, tail = _walk_list(args[0], env)
    if isinstance(tail, Atom) and tail.name == "[]":
        yield from _unify_yield(args[1], Number(len(items)), env)
        return
    n = evaluate(args[1], env)
    fresh = [Var(f"_L{next(eng._fresh)}") for _ in range(max(n - len(items), 0))]
    yield from _unify_yield(tail, make_list(fresh), env)


def _nth(base):
    def fn(eng, args, env, depth):
        items, _ = _walk_list(args[1], env)
        idx = env.deref(args[0])
        if isinstance(idx, Number):
            k = idx.value - base
            if 0 <= k < len(items):
                yield from _unify_yield(args[2], items[k], env)
            return
        for k, item in enumerate(items):
            mark = env.mark()
            if unify(idx, Number(k + base), env) and unify(args[2], item, env):
                yield
            env.undo(mark)

    return fn


_BUILTINS["nth0/3"] = _nth(0)
_BUILTINS["nth1/3"] = _nth(1)


@builtin("last/2")
def _b_last(eng, args, env, depth):
    items = list_items(args[0], env)
    if items:
        yield from _unify_yield(args[1], items[-1], env)


@builtin("reverse/2")
def _b_reverse(eng, args, env, depth):
    items = list_items(args[0], env)
    if items is None:
        raise GroundingError("reverse/2 of a partial list", location(args[0]))
    yield from _unify_yield(args[1], make_list(items[::-1]), env)


@builtin("msort/2")
def _b_msort(eng, args, env, depth):
    items = list_items(args[0], env) or []
    yield from _unify_yield(args[1], make_list(sorted(items, key=lambda t: order_key(t, env))), env)


@builtin("sort/2", "list_to_set/2")
def _b_sort(eng, args, env, depth):
    items = list_items(args[0], env) or []
    yield from _unify_yield(args[1], make_list(_dedupe_sorted(items, env)), env)


@builtin("sum_list/2", "sumlist/2")
def _b_sum_list(eng, args, env, depth):
    items = list_items(args[0], env) or []
    yield from _unify_yield(args[1], Number(sum(evaluate(i, env) for i in items)), env)


def _extreme(pick):
    def fn(eng, args, env, depth):
        items = list_items(args[0], env) or []
        if items:
            yield from _unify_yield(args[1], Number(pick(evaluate(i, env) for i in items)), env)

    return fn


_BUILTINS["max_list/2"] = _extreme(max)
_BUILTINS["min_list/2"] = _extreme(min)


def _type_check(pred):
    return lambda eng, args, env, depth: _det(pred(env.deref(args[0]), env))


_BUILTINS.update(
    {
        "var/1": _type_check(lambda t, e: isinstance(t, Var)),
        "nonvar/1": _type_check(lambda t, e: not isinstance(t, Var)),
        "atom/1": _type_check(lambda t, e: isinstance(t, Atom)),
        "number/1": _type_check(lambda t, e: isinstance(t, Number)),
        "integer/1": _type_check(lambda t, e: isinstance(t, Number) and isinstance(t.value, int)),
        "float/1": _type_check(lambda t, e: isinstance(t, Number) and isinstance(t.value, float)),
        "atomic/1": _type_check(lambda t, e: isinstance(t, (Atom, Number, String))),
        "compound/1": _type_check(lambda t, e: isinstance(t, Struct)),
        "callable/1": _type_check(lambda t, e: isinstance(t, (Atom, Struct))),
        "is_list/1": _type_check(lambda t, e: list_items(t, e) is not None),
        "ground/1": _type_check(lambda t, e: is_ground(t, e)),
    }
)


def _include_exclude(keep: bool):
    def fn(eng, args, env, depth):
        items = list_items(args[1], env) or []
        out = []
        for item in items:
            goal = env.deref(args[0])
            call = Struct(goal.functor, goal.args + (item,)) if isinstance(goal, Struct) else Struct(goal.name, (item,))
            if eng._succeeds(call, env, depth) == keep:
                out.append(item)
        yield from _unify_yield(args[2], make_list(out), env)

    return fn


_BUILTINS["include/3"] = _include_exclude(True)
_BUILTINS["exclude/3"] = _include_exclude(False)


def index_clauses(pairs) -> dict[str, list[tuple[Term, Term]]]:
    """Group (head, body) pairs by predicate indicator, keeping text order."""
    out: dict[str, list] = defaultdict(list)
    for head, body in pairs:
        if isinstance(head, Atom):
            out[f"{head.name}/0"].append((head, body))
        elif isinstance(head, Struct):
            out[head.indicator].append((head, body))
    return dict(out)
