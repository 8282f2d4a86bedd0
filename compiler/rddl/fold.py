"""Smart constructors for IR expressions: build and constant-fold in one step.

Grounding an RDDL formula substitutes objects for variables and values for
non-fluents; most of the result is then constant (``CONNECTED(c1, c2)`` is
false for most pairs, so most of a ``sum`` vanishes). These constructors fold
as they build, so a grounded expression is small from the start.

Kinds follow the evaluator: ``bool``, ``num`` (ints and reals) and ``sym``
(objects and enum literals); RDDL casts booleans to 0/1 in arithmetic and
numbers to ``!= 0`` in logic, as the evaluator does.
"""

from __future__ import annotations

import math

import numpy as np

from ..ir.expr import FALSE, TRUE, And, Arith, Call, Cmp, Const, Defined, Expr, Ite, Neg, Not, Or, Ref, conj, disj
from ..ir.values import is_numeric

BOOL, NUM, SYM = "bool", "num", "sym"
ZERO = Const(0)
ONE = Const(1)


def kind(e: Expr, ref_kind) -> str:
    """The kind of ``e``; ``ref_kind(ref)`` gives the kind of a variable."""
    if isinstance(e, Const):
        v = e.value
        if isinstance(v, bool):
            return BOOL
        return NUM if is_numeric(v) else SYM
    if isinstance(e, Ref):
        return ref_kind(e)
    if isinstance(e, (Not, And, Or, Cmp, Defined)):
        return BOOL
    if isinstance(e, (Arith, Neg, Call)):
        return NUM
    if isinstance(e, Ite):
        a, b = kind(e.then_, ref_kind), kind(e.else_, ref_kind)
        return a if a == b else NUM
    raise TypeError(f"not an expression: {e!r}")


def number(value) -> Const:
    """A numeric constant; integral floats become ints so equal values compare equal."""
    if isinstance(value, bool):
        return Const(int(value))
    if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
        return Const(int(value))
    return Const(value)


def truth(c: Const) -> bool:
    return bool(c.value)


def as_const_number(e: Expr):
    """The numeric value of a constant expression, or None."""
    if isinstance(e, Const) and is_numeric(e.value):
        return int(e.value) if isinstance(e.value, bool) else e.value
    return None


def mk_not(a: Expr) -> Expr:
    if isinstance(a, Const):
        return Const(not truth(a))
    if isinstance(a, Not):
        return a.arg
    if isinstance(a, Cmp) and a.op in _NEGATED:
        return Cmp(_NEGATED[a.op], a.left, a.right)
    return Not(a)


_NEGATED = {"==": "!=", "!=": "=="}


def mk_and(*args: Expr) -> Expr:
    return conj(*args)


def mk_or(*args: Expr) -> Expr:
    return disj(*args)


def mk_implies(a: Expr, b: Expr) -> Expr:
    return mk_or(mk_not(a), b)


def mk_equiv(a: Expr, b: Expr) -> Expr:
    if isinstance(a, Const) and isinstance(b, Const):
        return Const(truth(a) == truth(b))
    if isinstance(a, Const):
        return b if truth(a) else mk_not(b)
    if isinstance(b, Const):
        return a if truth(b) else mk_not(a)
    return mk_or(mk_and(a, b), mk_and(mk_not(a), mk_not(b)))


def _fold_arith(op: str, x, y):
    if op == "+":
        return x + y
    if op == "-":
        return x - y
    if op == "*":
        return x * y
    with np.errstate(all="ignore"):
        return float(np.divide(float(x), float(y)))


def mk_arith(op: str, a: Expr, b: Expr) -> Expr:
    """``a op b`` folded; sums and products are kept n-ary with one constant."""
    x, y = as_const_number(a), as_const_number(b)
    if x is not None and y is not None:
        return number(_fold_arith(op, x, y))
    if op == "+":
        return _sum([a, b])
    if op == "-":
        if y == 0:
            return a
        if x == 0:
            return mk_neg(b)
        return _sum([a, mk_neg(b)])
    if op == "*":
        return _product([a, b])
    if op == "/":
        if y == 1:
            return a
        if x == 0:
            return ZERO
        return Arith("/", (a, b))
    raise ValueError(op)


def mk_sum(items: list[Expr]) -> Expr:
    return _sum(list(items)) if items else ZERO


def mk_product(items: list[Expr]) -> Expr:
    return _product(list(items)) if items else ONE


def _sum(items: list[Expr]) -> Expr:
    flat, const = [], 0
    stack = list(reversed(items))
    while stack:
        e = stack.pop()
        if isinstance(e, Arith) and e.op == "+":
            stack.extend(reversed(e.args))
            continue
        c = as_const_number(e)
        if c is not None:
            const += c
        else:
            flat.append(e)
    if const != 0 or not flat:
        flat.append(number(const))
    return flat[0] if len(flat) == 1 else Arith("+", tuple(flat))


def _product(items: list[Expr]) -> Expr:
    flat, const = [], 1
    stack = list(reversed(items))
    while stack:
        e = stack.pop()
        if isinstance(e, Arith) and e.op == "*":
            stack.extend(reversed(e.args))
            continue
        c = as_const_number(e)
        if c is not None:
            const *= c
        else:
            flat.append(e)
    if const == 0:
        return ZERO
    if not flat:
        return number(const)
    if const != 1:
        flat.insert(0, number(const))
    return flat[0] if len(flat) == 1 else Arith("*", tuple(flat))


def mk_neg(a: Expr) -> Expr:
    x = as_const_number(a)
    if x is not None:
        return number(-x)
    if isinstance(a, Neg):
        return a.arg
    if isinstance(a, Arith) and a.op == "*" and as_const_number(a.args[0]) is not None:
        return _product([number(-as_const_number(a.args[0])), *a.args[1:]])
    return _product([Const(-1), a])


_CMP = {
    "==": lambda x, y: x == y, "!=": lambda x, y: x != y, "<": lambda x, y: x < y,
    "<=": lambda x, y: x <= y, ">": lambda x, y: x > y, ">=": lambda x, y: x >= y,
}


def mk_cmp(op: str, a: Expr, b: Expr) -> Expr:
    if isinstance(a, Const) and isinstance(b, Const):
        x, y = a.value, b.value
        if is_numeric(x) and is_numeric(y):
            return Const(bool(_CMP[op](float(x), float(y))))
        if op in ("==", "!="):
            return Const((x == y) == (op == "=="))
        raise ValueError(f"objects cannot be compared with {op}")
    if isinstance(a, Const) and not isinstance(b, Const):
        return mk_cmp(_SWAPPED[op], b, a)
    return Cmp(op, a, b)


_SWAPPED = {"==": "==", "!=": "!=", "<": ">", "<=": ">=", ">": "<", ">=": "<="}


def mk_ite(c: Expr, t: Expr, e: Expr, kind_of) -> Expr:
    """``if c then t else e``; ``kind_of(expr)`` tells booleans from numbers."""
    if isinstance(c, Const):
        return t if truth(c) else e
    if t == e:
        return t
    kt, ke = kind_of(t), kind_of(e)
    if kt == BOOL and ke == BOOL:
        if isinstance(t, Const) and isinstance(e, Const):
            return c if truth(t) else mk_not(c)
        if isinstance(t, Const):
            return mk_or(c, e) if truth(t) else mk_and(mk_not(c), e)
        if isinstance(e, Const):
            return mk_and(c, t) if not truth(e) else mk_or(mk_not(c), t)
    return Ite(c, t, e)


_MATH = {
    "exp": np.exp, "ln": np.log, "sqrt": np.sqrt, "abs": np.abs, "sgn": np.sign,
    "floor": np.floor, "ceil": np.ceil, "round": np.round,
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin, "acos": np.arccos, "atan": np.arctan,
    "sinh": np.sinh, "cosh": np.cosh, "tanh": np.tanh,
    "pow": np.power, "log": lambda x, b: np.log(x) / np.log(b), "mod": np.mod, "div": np.floor_divide,
    "min": np.minimum, "max": np.maximum,
}
_INTEGRAL = {"sgn", "floor", "ceil", "round", "div", "mod"}


def mk_call(fn: str, args: list[Expr]) -> Expr:
    values = [as_const_number(a) for a in args]
    if all(v is not None for v in values):
        with np.errstate(all="ignore"):
            if fn in ("min", "max"):
                out = min(values) if fn == "min" else max(values)
            else:
                out = _MATH[fn](*[float(v) for v in values])
        out = float(out)
        if fn in _INTEGRAL and math.isfinite(out):
            out = int(out)
        return number(out)
    if fn in ("min", "max"):
        consts = [v for v in values if v is not None]
        rest = [a for a, v in zip(args, values) if v is None]
        if consts:
            rest.append(number(min(consts) if fn == "min" else max(consts)))
        return rest[0] if len(rest) == 1 else Call(fn, tuple(rest))
    return Call(fn, tuple(args))


def conjuncts(e: Expr) -> list[Expr]:
    """The top-level conjuncts of ``e``."""
    if isinstance(e, And):
        out = []
        for a in e.args:
            out.extend(conjuncts(a))
        return out
    if e == TRUE:
        return []
    return [e]


def contradictory(items: list[Expr]) -> bool:
    """True when the conjunction of ``items`` is unsatisfiable on its face.

    Catches ``x`` with ``~x``, and ``v == a`` with ``v == b`` (a != b) or with
    ``v != a``: what constraint conjunctions of joint actions produce.
    """
    positive, negative = set(), set()
    equal: dict[Expr, object] = {}
    unequal: dict[Expr, set] = {}
    for e in items:
        if e == FALSE:
            return True
        if isinstance(e, Not):
            negative.add(e.arg)
        else:
            positive.add(e)
        if isinstance(e, Cmp) and isinstance(e.right, Const):
            if e.op == "==":
                prev = equal.setdefault(e.left, e.right.value)
                if prev != e.right.value:
                    return True
            elif e.op == "!=":
                unequal.setdefault(e.left, set()).add(e.right.value)
    if positive & negative:
        return True
    return any(v in unequal.get(k, ()) for k, v in equal.items())


__all__ = [
    "BOOL", "NUM", "SYM", "ONE", "ZERO", "TRUE", "FALSE", "kind", "number", "mk_not", "mk_and", "mk_or",
    "mk_implies", "mk_equiv", "mk_arith", "mk_sum", "mk_product", "mk_neg", "mk_cmp", "mk_ite", "mk_call",
    "conjuncts", "contradictory", "as_const_number",
]


def evaluate(e: Expr, values: dict):
    """The value of ``e`` when every ``Ref`` it reads has a value in ``values`` (Python, no numpy)."""
    if isinstance(e, Const):
        return e.value
    if isinstance(e, Ref):
        return values[e]
    if isinstance(e, Not):
        return not evaluate(e.arg, values)
    if isinstance(e, And):
        return all(evaluate(a, values) for a in e.args)
    if isinstance(e, Or):
        return any(evaluate(a, values) for a in e.args)
    if isinstance(e, Cmp):
        x, y = evaluate(e.left, values), evaluate(e.right, values)
        if is_numeric(x) and is_numeric(y):
            return bool(_CMP[e.op](float(x), float(y)))
        return (x == y) == (e.op == "==") if e.op in ("==", "!=") else False
    if isinstance(e, Arith):
        acc = evaluate(e.args[0], values)
        for a in e.args[1:]:
            acc = _fold_arith(e.op, acc, evaluate(a, values))
        return acc
    if isinstance(e, Neg):
        return -evaluate(e.arg, values)
    if isinstance(e, Ite):
        return evaluate(e.then_ if evaluate(e.cond, values) else e.else_, values)
    if isinstance(e, Call):
        out = mk_call(e.fn, [number(evaluate(a, values)) for a in e.args])
        return out.value
    if isinstance(e, Defined):
        return True
    raise TypeError(f"not an expression: {e!r}")
