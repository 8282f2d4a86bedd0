"""Rule conditions compiled for the lint: evaluated many rules at a time.

:class:`Plan` evaluates the conditions of one variable's rules under one
action on a batch, most of them as lookup tables (:func:`lookup_tests`);
:func:`action_tests` reads the action tests at the top of a condition, so a
rule about another action is skipped without folding; :func:`is_frame_rule`
recognises a written frame rule; :func:`value_indices` maps computed values
to domain indices.
"""

from __future__ import annotations

import numpy as np

from ..ir.expr import Layer
from ..ir.model import Model
from ..ir.values import is_numeric
from ..mdp.evaluate import BOOL, NUM, SYM, Batch, Tables, full


class Plan:
    """The conditions of one variable's rules under one action, evaluated together.

    Most ground DDC conditions are conjunctions of tests of one variable
    against constants (``x == v``, ``\\+ x == v``, ``x`` one of several
    values, defined or not): each such test is a lookup table over the
    variable's value indices, and all the tests of all the rules are looked
    up at once, then and-ed per rule. Other conditions run their compiled
    closures.
    """

    def __init__(self, rules, model: Model, tables: Tables):
        refs, tcol, luts, offsets, simple, complex_ = {}, [], [], [], [], []
        for pos, (_ri, cond, _outs, tests) in enumerate(rules):
            if not tests:
                complex_.append((pos, cond))
                continue
            offsets.append(len(tcol))
            for ref, lut in tests:
                tcol.append(refs.setdefault((ref.layer, ref.index), len(refs)))
                luts.append(lut)
            simple.append(pos)
        self.n_rules = len(rules)
        self.ris = np.array([r[0] for r in rules], dtype=np.int64)
        self.refs = list(refs)
        self.tcol = np.array(tcol, dtype=np.int64)
        width = max((lut.size for lut in luts), default=1)
        self.luts = np.zeros((len(luts), width), dtype=bool)
        for i, lut in enumerate(luts):
            self.luts[i, :lut.size] = lut
        self.rows = np.arange(len(luts))
        self.offsets = np.array(offsets, dtype=np.int64)
        self.simple = np.array(simple, dtype=np.int64)
        self.complex = complex_

    def evaluate(self, batch: Batch) -> np.ndarray:
        n = batch.n
        out = np.zeros((n, self.n_rules), dtype=bool)
        if self.simple.size and n:
            cols = np.empty((n, len(self.refs)), dtype=np.int64)
            for j, (layer, index) in enumerate(self.refs):
                cols[:, j] = batch.column(layer, index)
            tests = self.luts[self.rows, cols[:, self.tcol]]
            out[:, self.simple] = np.logical_and.reduceat(tests, self.offsets, axis=1)
        for pos, cond in self.complex:
            out[:, pos] = full(cond(batch), n, bool)
        return out


def lookup_tests(expr, tables: Tables):
    """``expr`` as (ref, lookup table over its value indices + undefined) conjuncts, or None."""
    from ..ir.expr import And, Cmp, Const, Defined, Not, Or, Ref

    def one(e):
        negate = False
        if isinstance(e, Not):
            negate, e = True, e.arg
        if isinstance(e, Defined):
            ref = e.ref
            t = tables.layer(ref.layer)[ref.index]
            lut = np.ones(t.size + 1, dtype=bool)
            lut[t.size] = False
        else:
            tests = e.args if isinstance(e, Or) else (e,)
            if not tests or not all(isinstance(x, Cmp) and x.op in ("==", "!=") and isinstance(x.left, Ref)
                                    and isinstance(x.right, Const) for x in tests):
                return None
            ref = tests[0].left
            if any(x.left != ref for x in tests) or (len(tests) > 1 and any(x.op != "==" for x in tests)):
                return None
            t = tables.layer(ref.layer)[ref.index]
            lut = np.zeros(t.size + 1, dtype=bool)
            for x in tests:
                v = x.right.value
                if t.kind == BOOL and not isinstance(v, bool):
                    return None
                if t.kind == SYM and is_numeric(v) and not isinstance(v, bool):
                    return None
                k = t.index_of_value(v)
                if x.op == "==":
                    if k >= 0:
                        lut[k] = True
                else:
                    lut[:t.size] = True
                    if k >= 0:
                        lut[k] = False
        if ref.layer not in (Layer.CUR, Layer.INTERM, Layer.NEXT, Layer.ACTION):
            return None
        return ref, (~lut if negate else lut)

    parts = expr.args if isinstance(expr, And) else (expr,)
    out = []
    for p in parts:
        got = one(p)
        if got is None:
            return None
        out.append(got)
    return out


def action_tests(cond) -> tuple:
    """The top-level conjuncts of ``cond`` that test an action variable: ((index, allowed values), ...)."""
    from ..ir.expr import And, Cmp, Const, Or, Ref

    out = []
    for part in (cond.args if isinstance(cond, And) else (cond,)):
        tests = part.args if isinstance(part, Or) else (part,)
        if tests and all(isinstance(t, Cmp) and t.op == "==" and isinstance(t.left, Ref)
                         and t.left.layer is Layer.ACTION and isinstance(t.right, Const) for t in tests):
            idx = {t.left.index for t in tests}
            if len(idx) == 1:
                out.append((idx.pop(), frozenset(t.right.value for t in tests)))
    return tuple(out)


def admits(tests, values) -> bool:
    return all(values[i] in allowed for i, allowed in tests)


def is_frame_rule(rule, j: int) -> bool:
    """A written frame rule of state variable ``j``: ``x:t+1 ~ val(V) := ..., x:t ~= V`` (ground)."""
    from ..ir.expr import And, Cmp, Const, Ref

    outs = rule.dist.outcomes
    if len(outs) != 1 or not isinstance(outs[0].value, Const):
        return False
    v = outs[0].value.value
    parts = rule.condition.args if isinstance(rule.condition, And) else (rule.condition,)
    return any(isinstance(p, Cmp) and p.op == "==" and p.left == Ref(Layer.CUR, j) and isinstance(p.right, Const)
               and p.right.value == v for p in parts)


def value_indices(values, vkind: str, table, n: int) -> np.ndarray:
    """Domain indices of computed values (-1 where a value is not in the domain)."""
    values = full(values, n)
    if table.kind == SYM:
        if vkind != SYM:
            return np.full(n, -1, np.int64)
        lookup = table.sym_to_index
        ok = (values >= 0) & (values < lookup.size)
        return np.where(ok, lookup[np.clip(values, 0, lookup.size - 1)], -1)
    if vkind == SYM:
        return np.full(n, -1, np.int64)
    v = values.astype(np.float64) if vkind in (BOOL, NUM) else values
    if table.kind == BOOL:
        t, f = table.true_index, (table.var.domain.index(False) if False in table.var.domain else -1)
        return np.where(np.isnan(v), -1, np.where(v != 0, t, f))
    pos = np.clip(np.searchsorted(table.num_sorted, v), 0, table.size - 1)
    return np.where(table.num_sorted[pos] == v, table.num_order[pos], -1)


