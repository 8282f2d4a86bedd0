"""Sound bounds of IR expressions over sets of possible variable values.

``bounds(e, ref_bounds)`` over-approximates the values ``e`` can take when
each variable ranges over what ``ref_bounds(ref)`` allows: an interval
``(lo, hi)`` for numbers and booleans (false = 0, true = 1), a frozenset for
objects and enum literals. A condition whose bounds are ``(0, 0)`` is false
whatever the variables are; ``(1, 1)``, true. Joint-action enumeration uses it
to prune action combinations no state can allow; integer-domain derivation,
to bound values it cannot enumerate.
"""

from __future__ import annotations

import math

from .expr import And, Arith, Call, Cmp, Const, Defined, Expr, Ite, Layer, Neg, Not, Or, Ref
from .values import is_numeric

INF = math.inf
UNKNOWN_BOOL = (0, 1)


def truth(b) -> tuple[int, int]:
    """(can be false ? 0 : 1, can be true ? 1 : 0) of bounds used as a condition."""
    if isinstance(b, frozenset):
        return UNKNOWN_BOOL
    lo, hi = b
    can_false = lo <= 0 <= hi
    can_true = not (lo == 0 and hi == 0)
    return (0 if can_false else 1, 1 if can_true else 0)


def bounds(e: Expr, ref_bounds, cache: dict | None = None):
    """Interval or value set of ``e`` (see the module docstring)."""
    if cache is not None:
        hit = cache.get(e)
        if hit is not None:
            return hit
    out = _bounds(e, ref_bounds, cache)
    if cache is not None:
        cache[e] = out
    return out


def ref_bounds_for(domains):
    """``ref -> bounds`` given ``domains(ref)``, the values a variable takes: their interval where they are all
    numbers (or booleans), else the set of them; unbounded for an empty domain. A next-state reference shares
    its current-state variable's entry."""
    cache: dict = {}

    def rb(ref: Ref):
        key = (ref.layer if ref.layer is not Layer.NEXT else Layer.CUR, ref.index)
        hit = cache.get(key)
        if hit is None:
            dom = domains(ref)
            if dom and all(is_numeric(v) for v in dom):
                nums = [float(v) for v in dom]
                hit = (min(nums), max(nums))
            elif not dom:
                hit = (-INF, INF)
            else:
                hit = frozenset(dom)
            cache[key] = hit
        return hit

    return rb


def _bounds(e, rb, cache):
    if isinstance(e, Const):
        v = e.value
        if isinstance(v, bool):
            return (int(v), int(v))
        if is_numeric(v):
            return (v, v)
        return frozenset((v,))
    if isinstance(e, Ref):
        return rb(e)
    if isinstance(e, Defined):
        return (1, 1)
    if isinstance(e, Not):
        lo, hi = truth(bounds(e.arg, rb, cache))
        return (1 - hi, 1 - lo)
    if isinstance(e, And):
        lo, hi = 1, 1
        for a in e.args:
            alo, ahi = truth(bounds(a, rb, cache))
            lo, hi = min(lo, alo), min(hi, ahi)
            if hi == 0:
                break
        return (lo, hi)
    if isinstance(e, Or):
        lo, hi = 0, 0
        for a in e.args:
            alo, ahi = truth(bounds(a, rb, cache))
            lo, hi = max(lo, alo), max(hi, ahi)
            if lo == 1:
                break
        return (lo, hi)
    if isinstance(e, Cmp):
        return _compare(e.op, bounds(e.left, rb, cache), bounds(e.right, rb, cache))
    if isinstance(e, Arith):
        acc = _numeric(bounds(e.args[0], rb, cache))
        for a in e.args[1:]:
            acc = _arith(e.op, acc, _numeric(bounds(a, rb, cache)))
        return acc
    if isinstance(e, Neg):
        lo, hi = _numeric(bounds(e.arg, rb, cache))
        return (-hi, -lo)
    if isinstance(e, Ite):
        lo, hi = truth(bounds(e.cond, rb, cache))
        if lo == 1:
            return bounds(e.then_, rb, cache)
        if hi == 0:
            return bounds(e.else_, rb, cache)
        return _hull(bounds(e.then_, rb, cache), bounds(e.else_, rb, cache))
    if isinstance(e, Call):
        return _call(e.fn, [_numeric(bounds(a, rb, cache)) for a in e.args])
    raise TypeError(f"not an expression: {e!r}")


def _numeric(b):
    if isinstance(b, frozenset):
        return (-INF, INF)  # an object used as a number: the evaluator refuses it anyway
    return b


def _hull(a, b):
    if isinstance(a, frozenset) and isinstance(b, frozenset):
        return a | b
    a, b = _numeric(a), _numeric(b)
    return (min(a[0], b[0]), max(a[1], b[1]))


def _compare(op, a, b):
    if isinstance(a, frozenset) or isinstance(b, frozenset):
        if not (isinstance(a, frozenset) and isinstance(b, frozenset)):
            return (0, 0) if op == "==" else (1, 1) if op == "!=" else UNKNOWN_BOOL
        if op not in ("==", "!="):
            return UNKNOWN_BOOL
        if len(a) == 1 and a == b:
            eq = (1, 1)
        elif not (a & b):
            eq = (0, 0)
        else:
            eq = UNKNOWN_BOOL
        return eq if op == "==" else (1 - eq[1], 1 - eq[0])
    (alo, ahi), (blo, bhi) = a, b
    if op == "<":
        return (int(ahi < blo), int(alo < bhi))
    if op == "<=":
        return (int(ahi <= blo), int(alo <= bhi))
    if op == ">":
        return (int(alo > bhi), int(ahi > blo))
    if op == ">=":
        return (int(alo >= bhi), int(ahi >= blo))
    point = alo == ahi == blo == bhi
    overlap = not (ahi < blo or bhi < alo)
    eq = (int(point), int(overlap))
    return eq if op == "==" else (1 - eq[1], 1 - eq[0])


def _mul(x, y):
    if x == 0 or y == 0:
        return 0  # 0 * inf is 0 for bounds: a zero factor zeroes the product
    return x * y


def _arith(op, a, b):
    (alo, ahi), (blo, bhi) = a, b
    if op == "+":
        return (alo + blo, ahi + bhi)
    if op == "-":
        return (alo - bhi, ahi - blo)
    if op == "*":
        products = [_mul(x, y) for x in (alo, ahi) for y in (blo, bhi)]
        return (min(products), max(products))
    if blo <= 0 <= bhi:
        return (-INF, INF)
    quotients = [x / y for x in (alo, ahi) for y in (blo, bhi) if math.isfinite(y) or math.isfinite(x)]
    if not quotients:
        return (-INF, INF)
    return (min(quotients), max(quotients))


_MONOTONE = {"exp": math.exp, "sqrt": math.sqrt, "floor": math.floor, "ceil": math.ceil, "round": round,
             "atan": math.atan, "tanh": math.tanh, "sinh": math.sinh}


def _call(fn, args):
    if fn in ("min", "max"):
        pick = min if fn == "min" else max
        return (pick(a[0] for a in args), pick(a[1] for a in args))
    if fn == "abs":
        lo, hi = args[0]
        if lo >= 0:
            return (lo, hi)
        if hi <= 0:
            return (-hi, -lo)
        return (0, max(-lo, hi))
    if fn == "sgn":
        lo, hi = args[0]
        return (-1 if lo < 0 else 0 if lo == 0 else 1, 1 if hi > 0 else 0 if hi == 0 else -1)
    if fn in _MONOTONE:
        lo, hi = args[0]
        f = _MONOTONE[fn]
        try:
            return (f(lo) if math.isfinite(lo) else (-INF if lo < 0 else INF),
                    f(hi) if math.isfinite(hi) else (INF if hi > 0 else -INF))
        except (ValueError, OverflowError):
            return (-INF, INF)
    if fn in ("sin", "cos", "tanh"):
        return (-1, 1)
    return (-INF, INF)
