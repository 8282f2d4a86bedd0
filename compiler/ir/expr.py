"""The IR's expression language: conditions, probabilities and values.

Both front ends lower their bodies and formulas into these nodes: DDC bodies
become conjunctions of value tests, RDDL formulas keep their arithmetic. An
expression reads variables through :class:`Ref`, which names a *layer*:

* ``CUR``     the state at step t,
* ``INTERM``  a per-step intermediate variable of step t (DDC ``h:t`` effect
  variables, RDDL interm-fluents), evaluated after the action is chosen,
* ``NEXT``    a next-state value decided earlier in the evaluation order,
* ``ACTION``  an action variable (the DDC action term, an RDDL action fluent).

Expressions are deterministic; randomness lives only in
:class:`~symbio.compiler.ir.Categorical` distributions.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Iterator

from .values import Value


class Layer(enum.IntEnum):
    CUR = 0
    INTERM = 1
    NEXT = 2
    ACTION = 3


LAYER_NAMES = {Layer.CUR: "cur", Layer.INTERM: "interm", Layer.NEXT: "next", Layer.ACTION: "action"}
LAYER_BY_NAME = {v: k for k, v in LAYER_NAMES.items()}


class Expr:
    """Base class of expression nodes (frozen, slotted dataclasses)."""

    __slots__ = ()

    def children(self) -> tuple["Expr", ...]:
        return ()


@dataclass(frozen=True, slots=True)
class Const(Expr):
    """A constant value (number, boolean, atom or compound term)."""

    value: Value


@dataclass(frozen=True, slots=True)
class Ref(Expr):
    """The value of variable ``index`` of ``layer``."""

    layer: Layer
    index: int


@dataclass(frozen=True, slots=True)
class Defined(Expr):
    """True when the variable has a value (HYPE: it did not drop out)."""

    ref: Ref

    def children(self):
        return (self.ref,)


@dataclass(frozen=True, slots=True)
class Not(Expr):
    arg: Expr

    def children(self):
        return (self.arg,)


@dataclass(frozen=True, slots=True)
class And(Expr):
    args: tuple[Expr, ...]

    def children(self):
        return self.args


@dataclass(frozen=True, slots=True)
class Or(Expr):
    args: tuple[Expr, ...]

    def children(self):
        return self.args


COMPARISONS = ("==", "!=", "<", "<=", ">", ">=")


@dataclass(frozen=True, slots=True)
class Cmp(Expr):
    """``left op right``; on an undefined variable every test is false."""

    op: str
    left: Expr
    right: Expr

    def children(self):
        return (self.left, self.right)


ARITH_OPS = ("+", "-", "*", "/")


@dataclass(frozen=True, slots=True)
class Arith(Expr):
    """n-ary arithmetic folded left: ``args[0] op args[1] op ...``."""

    op: str
    args: tuple[Expr, ...]

    def children(self):
        return self.args


@dataclass(frozen=True, slots=True)
class Neg(Expr):
    arg: Expr

    def children(self):
        return (self.arg,)


FUNCTIONS = {
    # name: arity (None = at least one argument)
    "exp": 1, "ln": 1, "log": 2, "sqrt": 1, "abs": 1, "sgn": 1,
    "floor": 1, "ceil": 1, "round": 1, "pow": 2,
    "sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1, "atan": 1,
    "sinh": 1, "cosh": 1, "tanh": 1,
    "min": None, "max": None, "mod": 2, "div": 2,
}


@dataclass(frozen=True, slots=True)
class Call(Expr):
    """A numeric function from :data:`FUNCTIONS`."""

    fn: str
    args: tuple[Expr, ...]

    def children(self):
        return self.args


@dataclass(frozen=True, slots=True)
class Ite(Expr):
    """``if cond then then_ else else_``."""

    cond: Expr
    then_: Expr
    else_: Expr

    def children(self):
        return (self.cond, self.then_, self.else_)


TRUE = Const(True)
FALSE = Const(False)


def walk(expr: Expr) -> Iterator[Expr]:
    """Every node of ``expr``, parents before children."""
    stack = [expr]
    while stack:
        node = stack.pop()
        yield node
        stack.extend(reversed(node.children()))


def refs(expr: Expr) -> Iterator[Ref]:
    for node in walk(expr):
        if isinstance(node, Ref):
            yield node


def conj(*args: Expr) -> Expr:
    """A conjunction with constants folded and nested Ands flattened."""
    flat: list[Expr] = []
    for a in args:
        if isinstance(a, And):
            flat.extend(a.args)
        elif isinstance(a, Const):
            if not a.value:
                return FALSE
        else:
            flat.append(a)
    if not flat:
        return TRUE
    return flat[0] if len(flat) == 1 else And(tuple(flat))


def disj(*args: Expr) -> Expr:
    """A disjunction with constants folded and nested Ors flattened."""
    flat: list[Expr] = []
    for a in args:
        if isinstance(a, Or):
            flat.extend(a.args)
        elif isinstance(a, Const):
            if a.value:
                return TRUE
        else:
            flat.append(a)
    if not flat:
        return FALSE
    return flat[0] if len(flat) == 1 else Or(tuple(flat))


def eq(ref: Ref, value: Value) -> Expr:
    return Cmp("==", ref, Const(value))
