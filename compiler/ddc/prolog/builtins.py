"""The builtin predicates of the static engine, and Prolog arithmetic.

Each builtin is a generator ``fn(engine, args, env, depth)`` that yields once
per solution, leaving its bindings in ``env`` while the caller runs the
continuation and undoing them before it returns, as the clauses of a user
predicate do in :class:`~.engine.Engine`. :data:`BUILTINS` maps ``name/arity``
to them; :func:`evaluate` is ``is/2``'s arithmetic, shared with the grounder.
"""

from __future__ import annotations

import math

from ....errors import GroundingError
from ...ir.values import MAX_INT_DIGITS, allow_int_digits
from .engine import Env, is_ground, order_key, unify
from .terms import Atom, Number, String, Struct, Term, Var, list_items, location, make_list, proper_list

TRUE_ATOM = Atom("true")

# --- arithmetic ------------------------------------------------------------------------


_ARITH2 = {
    "+": lambda a, b: a + b,
    "-": lambda a, b: a - b,
    "*": lambda a, b: _sized(a, b, a.bit_length() + b.bit_length()) * b if _ints(a, b) else a * b,
    "//": lambda a, b: _truncated(a, b) if isinstance(a, int) and isinstance(b, int) else _bad("//"),
    "mod": lambda a, b: a % b,
    "rem": lambda a, b: math.fmod(a, b) if isinstance(a, float) or isinstance(b, float) else a - b * _truncated(a, b),
    "min": min,
    "max": max,
    "**": lambda a, b: float(a) ** b if isinstance(a, float) or isinstance(b, float) else _power(a, b),
    "^": lambda a, b: _power(a, b) if _ints(a, b) else a**b,
    "atan2": math.atan2,
    "atan": math.atan2,
    ">>": lambda a, b: a >> b,
    "<<": lambda a, b: _sized(a, b, a.bit_length() + b) << b if _ints(a, b) else a << b,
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
    "integer": lambda a: _round(a),
    "float_integer_part": lambda a: float(math.trunc(a)),
    "float_fractional_part": lambda a: a - math.trunc(a),
    "truncate": math.trunc,
    "round": lambda a: _round(a),
    "ceiling": math.ceil,
    "floor": math.floor,
    "\\": lambda a: ~a,
}

_ARITH0 = {"pi": math.pi, "e": math.e, "inf": math.inf, "nan": math.nan, "max_tagged_integer": (1 << 60) - 1}


def _bad(op):
    raise TypeError(op)


# Integers are exact and unbounded, but symbio prints and converts them: a result
# past MAX_INT_DIGITS decimal digits is refused before it is computed.
MAX_INT_BITS = int(MAX_INT_DIGITS * math.log2(10))


class IntegerTooLarge(ArithmeticError):
    """An integer result past MAX_INT_DIGITS digits."""


def _ints(a, b) -> bool:
    return isinstance(a, int) and isinstance(b, int)


def _sized(a: int, b, bits: int) -> int:
    """``a``, once the result of the operation (of about ``bits`` bits) is known to fit."""
    if bits > MAX_INT_BITS:
        raise IntegerTooLarge()
    return a


def _fits(r):
    """``r``, an integer past Python's default conversion limit allowed to print."""
    if isinstance(r, int) and r.bit_length() > 14_000:   # about 4,200 digits
        if r.bit_length() > MAX_INT_BITS:
            raise IntegerTooLarge()
        allow_int_digits(MAX_INT_DIGITS)
    return r


def _power(a, b):
    if isinstance(a, int) and isinstance(b, int) and b > 0 and abs(a) > 1:
        _sized(a, b, b * (abs(a).bit_length() - 1))
    return a**b


def _truncated(a: int, b: int) -> int:
    """``a / b`` rounded toward zero, exactly (int(a / b) goes through a float)."""
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b >= 0) else -q


def _round(a):
    """The nearest integer, halves away from zero (ISO round/1 and integer/1).

    Python's round() takes halves to even, and adding 0.5 before flooring
    loses the integer part of large numbers; this does neither.
    """
    if isinstance(a, int):
        return a
    whole = math.floor(abs(a))
    if abs(a) - whole >= 0.5:   # exact: a float minus its floor
        whole += 1
    return whole if a >= 0 else -whole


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
                return _fits(_ARITH2[t.functor](evaluate(t.args[0], env), evaluate(t.args[1], env)))
            if len(t.args) == 1 and t.functor in _ARITH1:
                return _ARITH1[t.functor](evaluate(t.args[0], env))
            if t.functor == "." and len(t.args) == 2 and proper_list(t.args[1], env.deref) == []:
                return evaluate(t.args[0], env)
        except ZeroDivisionError:
            raise GroundingError("division by zero", t.loc) from None
        except IntegerTooLarge:
            raise GroundingError(f"the integer result of {t.functor}/{len(t.args)} would have more than"
                                 f" {MAX_INT_DIGITS} digits", t.loc) from None
        except (TypeError, ValueError, OverflowError) as exc:
            raise GroundingError(f"arithmetic error in {t.functor}/{len(t.args)}: {exc}", t.loc) from None
        raise GroundingError(f"unknown arithmetic function {t.functor}/{len(t.args)}", t.loc)
    raise GroundingError(f"{t} is not a number", location(t))


COMPARE = {
    "=:=": lambda a, b: a == b,
    "=\\=": lambda a, b: a != b,
    "<": lambda a, b: a < b,
    ">": lambda a, b: a > b,
    "=<": lambda a, b: a <= b,
    ">=": lambda a, b: a >= b,
}

ORDER = {
    "@<": lambda a, b: a < b,
    "@>": lambda a, b: a > b,
    "@=<": lambda a, b: a <= b,
    "@>=": lambda a, b: a >= b,
}

# --- builtins --------------------------------------------------------------------------------

BUILTINS: dict = {}

# Indicators the engine reports as defined although no builtin runs them (no
# global variables in a static knowledge base): calling one is an error.
RESERVED = frozenset(("nb_getval/2", "b_getval/2"))


def builtin(*indicators):
    """Register the decorated generator as the builtin of each ``name/arity``."""
    def deco(fn):
        for ind in indicators:
            BUILTINS[ind] = fn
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


for _op, _fn in ORDER.items():
    def _mk(fn):
        return lambda eng, args, env, depth: _det(fn(order_key(args[0], env), order_key(args[1], env)))

    BUILTINS[f"{_op}/2"] = _mk(_fn)

for _op, _fn in COMPARE.items():
    def _mk_cmp(fn):
        return lambda eng, args, env, depth: _det(fn(evaluate(args[0], env), evaluate(args[1], env)))

    BUILTINS[f"{_op}/2"] = _mk_cmp(_fn)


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
    if not eng.succeeds(test, env, depth):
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


@builtin("member/2")
def _b_member(eng, args, env, depth):
    items, tail = list_items(args[1], env.deref)
    if isinstance(tail, Var):
        raise GroundingError("member/2 of a partial list", location(args[1]))
    for item in items:
        yield from _unify_yield(args[0], item, env)


@builtin("memberchk/2")
def _b_memberchk(eng, args, env, depth):
    items, _ = list_items(args[1], env.deref)
    for item in items:
        mark = env.mark()
        if unify(args[0], item, env):
            yield
            env.undo(mark)
            return
        env.undo(mark)


@builtin("select/3")
def _b_select(eng, args, env, depth):
    items, _ = list_items(args[1], env.deref)
    for i, item in enumerate(items):
        mark = env.mark()
        if unify(args[0], item, env) and unify(args[2], make_list(items[:i] + items[i + 1 :]), env):
            yield
        env.undo(mark)


@builtin("append/3")
def _b_append(eng, args, env, depth):
    a_items, a_tail = list_items(args[0], env.deref)
    if isinstance(a_tail, Atom) and a_tail.name == "[]":
        yield from _unify_yield(args[2], make_list(a_items, args[1]), env)
        return
    c_items, c_tail = list_items(args[2], env.deref)
    if not (isinstance(c_tail, Atom) and c_tail.name == "[]"):
        raise GroundingError("append/3 needs its first or third argument to be a list", location(args[0]))
    for i in range(len(c_items) + 1):
        mark = env.mark()
        if unify(args[0], make_list(c_items[:i]), env) and unify(args[1], make_list(c_items[i:]), env):
            yield
        env.undo(mark)


@builtin("length/2")
def _b_length(eng, args, env, depth):
    items, tail = list_items(args[0], env.deref)
    if isinstance(tail, Atom) and tail.name == "[]":
        yield from _unify_yield(args[1], Number(len(items)), env)
        return
    n = evaluate(args[1], env)
    fresh = [Var(f"_L{eng.fresh_id()}") for _ in range(max(n - len(items), 0))]
    yield from _unify_yield(tail, make_list(fresh), env)


def _nth(base):
    def fn(eng, args, env, depth):
        items, _ = list_items(args[1], env.deref)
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


BUILTINS["nth0/3"] = _nth(0)
BUILTINS["nth1/3"] = _nth(1)


@builtin("last/2")
def _b_last(eng, args, env, depth):
    items = proper_list(args[0], env.deref)
    if items:
        yield from _unify_yield(args[1], items[-1], env)


@builtin("reverse/2")
def _b_reverse(eng, args, env, depth):
    items = proper_list(args[0], env.deref)
    if items is None:
        raise GroundingError("reverse/2 of a partial list", location(args[0]))
    yield from _unify_yield(args[1], make_list(items[::-1]), env)


@builtin("msort/2")
def _b_msort(eng, args, env, depth):
    items = proper_list(args[0], env.deref) or []
    yield from _unify_yield(args[1], make_list(sorted(items, key=lambda t: order_key(t, env))), env)


@builtin("sort/2")
def _b_sort(eng, args, env, depth):
    items = proper_list(args[0], env.deref) or []
    yield from _unify_yield(args[1], make_list(_dedupe_sorted(items, env)), env)


@builtin("list_to_set/2")
def _b_list_to_set(eng, args, env, depth):
    """The first occurrence of each element (by ==), in list order: no sorting."""
    items = proper_list(args[0], env.deref) or []
    seen, out = set(), []
    for item in items:
        key = order_key(item, env)
        if key not in seen:
            seen.add(key)
            out.append(item)
    yield from _unify_yield(args[1], make_list(out), env)


@builtin("sum_list/2", "sumlist/2")
def _b_sum_list(eng, args, env, depth):
    items = proper_list(args[0], env.deref) or []
    yield from _unify_yield(args[1], Number(sum(evaluate(i, env) for i in items)), env)


def _extreme(pick):
    def fn(eng, args, env, depth):
        items = proper_list(args[0], env.deref) or []
        if items:
            yield from _unify_yield(args[1], Number(pick(evaluate(i, env) for i in items)), env)

    return fn


BUILTINS["max_list/2"] = _extreme(max)
BUILTINS["min_list/2"] = _extreme(min)


def _type_check(pred):
    return lambda eng, args, env, depth: _det(pred(env.deref(args[0]), env))


BUILTINS.update(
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
        "is_list/1": _type_check(lambda t, e: proper_list(t, e.deref) is not None),
        "ground/1": _type_check(lambda t, e: is_ground(t, e)),
    }
)


def _include_exclude(keep: bool):
    def fn(eng, args, env, depth):
        items = proper_list(args[1], env.deref) or []
        out = []
        for item in items:
            goal = env.deref(args[0])
            call = Struct(goal.functor, goal.args + (item,)) if isinstance(goal, Struct) else Struct(goal.name, (item,))
            if eng.succeeds(call, env, depth) == keep:
                out.append(item)
        yield from _unify_yield(args[2], make_list(out), env)

    return fn


BUILTINS["include/3"] = _include_exclude(True)
BUILTINS["exclude/3"] = _include_exclude(False)
