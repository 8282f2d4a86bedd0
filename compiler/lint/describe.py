"""IR expressions and distributions as text, and which part of a condition failed.

The IR keeps no source text of a condition (a ground DDC body, an RDDL
formula after lifting); these read it back in the model's own terms:
``located(mbot) = kitchen_table``, ``action = grasp(coke)``,
``have(coke)' = mbot`` (next-state values are primed).
"""

from __future__ import annotations

import numpy as np

from ...errors import ModelError
from ..ir.expr import And, Arith, Call, Cmp, Const, Defined, Expr, Ite, Layer, Neg, Not, Or, Ref, refs
from ..ir.model import Categorical, Model
from ..mdp.evaluate import Batch, Compiler, full
from .findings import name


def ref_text(model: Model, ref: Ref) -> str:
    var = model.variable(ref.layer, ref.index)
    text = name(model, var.name)
    return text + "'" if ref.layer is Layer.NEXT else text


def expr_text(model: Model, e: Expr) -> str:
    if isinstance(e, Const):
        return name(model, e.value)
    if isinstance(e, Ref):
        return ref_text(model, e)
    if isinstance(e, Defined):
        return f"{ref_text(model, e.ref)} is defined"
    if isinstance(e, Not):
        inner = e.arg
        if isinstance(inner, Cmp) and inner.op == "==":
            return f"{expr_text(model, inner.left)} != {expr_text(model, inner.right)}"
        if isinstance(inner, Defined):
            return f"{ref_text(model, inner.ref)} is undefined"
        return f"not ({expr_text(model, inner)})"
    if isinstance(e, And):
        return " and ".join(_paren(model, a) for a in e.args)
    if isinstance(e, Or):
        return " or ".join(_paren(model, a) for a in e.args)
    if isinstance(e, Cmp):
        op = "=" if e.op == "==" else e.op
        return f"{expr_text(model, e.left)} {op} {expr_text(model, e.right)}"
    if isinstance(e, Arith):
        return "(" + f" {e.op} ".join(expr_text(model, a) for a in e.args) + ")"
    if isinstance(e, Neg):
        return f"-{_paren(model, e.arg)}"
    if isinstance(e, Call):
        return f"{e.fn}(" + ", ".join(expr_text(model, a) for a in e.args) + ")"
    if isinstance(e, Ite):
        return f"if {expr_text(model, e.cond)} then {expr_text(model, e.then_)} else {expr_text(model, e.else_)}"
    return repr(e)


def _paren(model: Model, e: Expr) -> str:
    text = expr_text(model, e)
    return f"({text})" if isinstance(e, (And, Or)) else text


def dist_text(model: Model, dist: Categorical) -> str:
    parts = []
    for o in dist.outcomes:
        p = expr_text(model, o.prob)
        v = expr_text(model, o.value)
        parts.append(v if p in ("1", "1.0") and len(dist.outcomes) == 1 else f"{p}:{v}")
    return "[" + ", ".join(parts) + "]"


def failing_part(compiler: Compiler, cond: Expr, batch: Batch, state_only: bool = False) -> Expr | None:
    """The first conjunct of ``cond`` that is false on the single row of ``batch`` (None: it holds).

    With ``state_only``, only conjuncts that read the state and the action
    count (the batch has no values of the step's own variables).
    """
    if state_only and not _state_only(cond):
        parts = cond.args if isinstance(cond, And) else ()
        for part in parts:
            if _state_only(part) and not _holds(compiler, part, batch):
                return part
        return None
    if _holds(compiler, cond, batch):
        return None
    if isinstance(cond, And):
        for part in cond.args:
            if not _holds(compiler, part, batch):
                return failing_part(compiler, part, batch) if isinstance(part, And) else part
    return cond


def _state_only(e: Expr) -> bool:
    return all(r.layer in (Layer.CUR, Layer.ACTION) for r in refs(e))


def _holds(compiler: Compiler, e: Expr, batch: Batch) -> bool:
    try:
        return bool(np.all(full(compiler.bool_fn(e)(batch), batch.n, bool)))
    except ModelError:  # a value not available here (an action test with no action): it does not hold
        return False
