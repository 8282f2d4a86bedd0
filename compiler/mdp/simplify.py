"""Partial evaluation of IR expressions.

Used to specialise a model to one ground action (action variables become
constants, so rules about other actions fold to ``false`` and drop out of the
decision list) and to evaluate terminal rewards with no action at all.
"""

from __future__ import annotations

import math
import operator

from ..ir.expr import (
    FALSE,
    TRUE,
    And,
    Arith,
    Call,
    Cmp,
    Const,
    Defined,
    Expr,
    Ite,
    Layer,
    Neg,
    Not,
    Or,
    Ref,
    conj,
    disj,
)
from ..ir.model import UNDEF
from ..ir.values import is_numeric

_CMP = {
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
}


def _arith(op: str, values: list):
    acc = values[0]
    for v in values[1:]:
        if op == "+":
            acc = acc + v
        elif op == "-":
            acc = acc - v
        elif op == "*":
            acc = acc * v
        else:
            acc = acc / v if v != 0 else (math.copysign(math.inf, acc) if acc else math.nan)
    return acc


def substitute(expr: Expr, bindings: dict) -> Expr:
    """Replace refs found in ``bindings`` ({Ref: value or UNDEF}) and fold constants."""
    return _Folder(bindings).fold(expr)


def specialize(expr: Expr, action_values: tuple | None, action_domains) -> Expr:
    """Fix the action variables (``None``: no action, every action test fails)."""
    return Specializer(action_values, action_domains).fold(expr)


class _Folder:
    """Folds constants; memoised by node identity (a model's nodes are shared)."""

    def __init__(self, bindings: dict):
        self.bindings = bindings
        self.cache: dict[int, tuple[Expr, Expr]] = {}

    def fold(self, e: Expr) -> Expr:
        hit = self.cache.get(id(e))
        if hit is not None and hit[0] is e:
            return hit[1]
        out = self._fold(e)
        self.cache[id(e)] = (e, out)
        return out

    def _fold(self, e: Expr) -> Expr:
        if isinstance(e, Ref):
            if e in self.bindings:
                return Const(self.bindings[e])
            return e
        if isinstance(e, Const):
            return e
        if isinstance(e, Defined):
            if e.ref in self.bindings:
                return Const(self.bindings[e.ref] is not UNDEF)
            return e
        if isinstance(e, Not):
            a = self.fold(e.arg)
            if isinstance(a, Const):
                return Const(not a.value)
            return Not(a)
        if isinstance(e, And):
            return conj(*(self.fold(a) for a in e.args))
        if isinstance(e, Or):
            return disj(*(self.fold(a) for a in e.args))
        if isinstance(e, Cmp):
            left, right = self.fold(e.left), self.fold(e.right)
            if isinstance(left, Const) and isinstance(right, Const):
                if left.value is UNDEF or right.value is UNDEF:
                    return FALSE
                try:
                    return TRUE if _CMP[e.op](left.value, right.value) else FALSE
                except TypeError:
                    if e.op == "==":
                        return FALSE
                    if e.op == "!=":
                        return TRUE
                    raise
            return Cmp(e.op, left, right)
        if isinstance(e, Arith):
            args = [self.fold(a) for a in e.args]
            if all(isinstance(a, Const) and is_numeric(a.value) for a in args):
                return Const(_arith(e.op, [float(a.value) if isinstance(a.value, bool) else a.value for a in args]))
            return Arith(e.op, tuple(args))
        if isinstance(e, Neg):
            a = self.fold(e.arg)
            if isinstance(a, Const) and is_numeric(a.value):
                return Const(-a.value)
            return Neg(a)
        if isinstance(e, Ite):
            c = self.fold(e.cond)
            if isinstance(c, Const):
                return self.fold(e.then_) if c.value else self.fold(e.else_)
            return Ite(c, self.fold(e.then_), self.fold(e.else_))
        if isinstance(e, Call):
            return Call(e.fn, tuple(self.fold(a) for a in e.args))
        raise TypeError(f"not an expression: {e!r}")


class Specializer(_Folder):
    """One action's specialisation, shared by every expression of a model."""

    def __init__(self, action_values: tuple | None, action_domains):
        bindings = {}
        for i, dom in enumerate(action_domains):
            bindings[Ref(Layer.ACTION, i)] = UNDEF if action_values is None else dom[action_values[i]]
        super().__init__(bindings)
