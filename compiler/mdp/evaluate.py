"""Vectorised evaluation of the IR over batches of states.

The IR's Python objects describe; these arrays compute. A :class:`Tables`
holds, for every variable, the numeric value or global symbol id of each
domain index; a :class:`Batch` holds value *indices* (one row per state,
branch or trajectory, the undefined value at index ``len(domain)``).
Expressions compile once into numpy closures; a CPD evaluates to sparse
outcome triplets ``(row, value_index, prob)``, which the flat-model builder
expands into successor branches, the simulator samples and the HYPE backend
reads likelihoods from.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ...errors import ModelError
from ..ir.expr import (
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
    walk,
)
from ..ir.model import CPD, UNDEF, DefaultKind, Model, Reward, RewardMode, Variable, VarType
from ..ir.values import Value, format_value, is_numeric

BOOL, NUM, SYM = "bool", "num", "sym"
# Operands of and/or and branches of if-then-else at least this large are
# evaluated only on the rows that need them (short-circuit over a batch).
LAZY_SIZE = 16


@dataclass(frozen=True)
class VarTable:
    """Lookup arrays of one variable."""

    var: Variable
    kind: str               # BOOL, NUM or SYM
    size: int               # len(domain); the undefined value has index ``size``
    codes: np.ndarray       # index -> float value (NaN undef) or symbol id (-1 undef)
    true_index: int = -1    # BOOL: the index of True
    num_sorted: np.ndarray | None = None  # NUM: sorted domain values
    num_order: np.ndarray | None = None   # NUM: their indices
    sym_to_index: np.ndarray | None = None  # SYM: symbol id -> index (-1 absent)

    def index_of_value(self, value: Value) -> int:
        """Domain index of ``value``, or -1 when it is not in the domain."""
        if value is UNDEF:
            return self.size
        try:
            return self._positions[value]
        except KeyError:
            return -1
        except TypeError:  # (an unhashable value is in no domain)
            return -1

    @functools.cached_property
    def _positions(self) -> dict:
        """value -> its first index in the domain (``domain.index``'s answer: equal values hash alike)."""
        got: dict = {}
        for i, x in enumerate(self.var.domain):
            got.setdefault(x, i)
        return got


class Tables:
    """Per-model lookup tables; build once per model."""

    def __init__(self, model: Model):
        self.model = model
        self.symbols: dict[Value, int] = {}
        for layer_vars in (model.state_vars, model.interm_vars, model.action_vars):
            for v in layer_vars:
                for x in v.domain:
                    if v.type is VarType.ENUM or not is_numeric(x):
                        self.symbol(x)
        for e in _model_exprs(model):  # (walk's order, without its generator: a model has thousands of nodes)
            stack = [e]
            while stack:
                node = stack.pop()
                if isinstance(node, Const):
                    if node.value is not UNDEF and not is_numeric(node.value):
                        self.symbol(node.value)
                else:
                    stack.extend(reversed(node.children()))
        self.state = tuple(self._table(v) for v in model.state_vars)
        self.interm = tuple(self._table(v) for v in model.interm_vars)
        self.action = tuple(self._table(v) for v in model.action_vars)

    def symbol(self, value: Value) -> int:
        sid = self.symbols.get(value)
        if sid is None:
            sid = self.symbols[value] = len(self.symbols)
        return sid

    def _table(self, v: Variable) -> VarTable:
        n = len(v.domain)
        if v.type is VarType.BOOL:
            codes = np.array([float(bool(x)) for x in v.domain] + [np.nan])
            true_index = v.domain.index(True) if True in v.domain else -1
            return VarTable(v, BOOL, n, codes, true_index=true_index)
        if v.type is VarType.INT:
            codes = np.array([float(x) for x in v.domain] + [np.nan])
            order = np.argsort(codes[:n], kind="stable")
            return VarTable(v, NUM, n, codes, num_sorted=codes[:n][order], num_order=order)
        codes = np.array([self.symbols[x] for x in v.domain] + [-1], dtype=np.int64)
        sym_to_index = np.full(len(self.symbols) + 1, -1, dtype=np.int64)
        for i, x in enumerate(v.domain):
            sym_to_index[self.symbols[x]] = i
        return VarTable(v, SYM, n, codes, sym_to_index=sym_to_index)

    def layer(self, layer: Layer) -> tuple[VarTable, ...]:
        if layer in (Layer.CUR, Layer.NEXT):
            return self.state
        if layer is Layer.INTERM:
            return self.interm
        return self.action


def _model_exprs(model: Model):
    for a in model.actions:
        yield a.precondition
    for cpd in model.next_cpds + model.interm_cpds:
        for r in cpd.rules:
            yield r.condition
            for o in r.dist.outcomes:
                yield o.prob
                yield o.value
    for reward in (model.reward, model.terminal_reward):
        for t in reward.terms:
            yield t.condition
            yield t.value
    yield model.terminal


class Batch:
    """Value indices of n rows: current state, intermediates, next state, action.

    ``action`` is either (n, action vars) or a single shared row (1, action vars).
    """

    __slots__ = ("n", "cur", "interm", "nxt", "action")

    def __init__(self, cur: np.ndarray, action: np.ndarray | None = None, interm=None, nxt=None):
        self.n = cur.shape[0]
        self.cur = cur
        self.action = action
        self.interm = interm
        self.nxt = nxt

    def column(self, layer: Layer, index: int) -> np.ndarray:
        if layer is Layer.ACTION:
            if self.action is None:
                raise ModelError("action values are not available here")
            col = self.action[:, index]
            return col if col.shape[0] == self.n else np.broadcast_to(col, (self.n,))
        m = (self.cur, self.interm, self.nxt)[layer]
        if m is None:
            raise ModelError(f"{layer.name.lower()} values are not available here")
        return m[:, index]

    def take(self, rows: np.ndarray) -> "Batch":
        pick = lambda m: None if m is None else m[rows]  # noqa: E731
        action = self.action
        if action is not None and not (action.shape[0] == 1 and self.n != 1):
            action = action[rows]
        return Batch(self.cur[rows], action, pick(self.interm), pick(self.nxt))


# --- expression compilation -----------------------------------------------------


def _as_bool(x, kind):
    if kind == BOOL:
        return x
    if kind == NUM:
        return np.logical_and(x != 0, ~np.isnan(x)) if isinstance(x, np.ndarray) else (x == x and x != 0)
    raise ModelError("a term is used where a truth value is needed")


def _as_num(x, kind):
    if kind == NUM:
        return x
    if kind == BOOL:
        return x.astype(np.float64) if isinstance(x, np.ndarray) else float(x)
    raise ModelError("a term is used where a number is needed")


_NUMPY_CMP = {
    "==": np.equal, "!=": np.not_equal, "<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
}

_UNARY = {
    "exp": np.exp, "ln": np.log, "sqrt": np.sqrt, "abs": np.abs, "sgn": np.sign,
    "floor": np.floor, "ceil": np.ceil, "round": np.round,
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin, "acos": np.arccos, "atan": np.arctan,
    "sinh": np.sinh, "cosh": np.cosh, "tanh": np.tanh,
}


class Compiler:
    """Compiles expressions to closures ``f(batch) -> array or scalar``."""

    def __init__(self, tables: Tables):
        self.tables = tables
        self.cache: dict[Expr, tuple] = {}
        self._sizes: dict[Expr, int] = {}

    def size(self, e: Expr) -> int:
        """Nodes in ``e``, at most LAZY_SIZE (how expensive it is to evaluate)."""
        hit = self._sizes.get(e)
        if hit is None:
            hit = 0
            for _ in walk(e):
                hit += 1
                if hit >= LAZY_SIZE:
                    break
            self._sizes[e] = hit
        return hit

    def compile(self, e: Expr):
        """(function, kind) of ``e``."""
        hit = self.cache.get(e)
        if hit is None:
            hit = self.cache[e] = self._compile(e)
        return hit

    def bool_fn(self, e: Expr):
        fn, kind = self.compile(e)
        if kind == BOOL:
            return fn
        if kind != NUM:  # a type error, whatever the values: found when compiled (the checks locate it)
            _as_bool(None, kind)
        return lambda b: _as_bool(fn(b), kind)

    def num_fn(self, e: Expr):
        fn, kind = self.compile(e)
        if kind == NUM:
            return fn
        return lambda b: _as_num(fn(b), kind)

    def _compile(self, e: Expr):
        if isinstance(e, Const):
            v = e.value
            if v is UNDEF:
                return (lambda b: -1), SYM
            if isinstance(v, bool):
                return (lambda b: v), BOOL
            if is_numeric(v):
                f = float(v)
                return (lambda b: f), NUM
            sid = self.tables.symbol(v)
            return (lambda b: sid), SYM
        if isinstance(e, Ref):
            t = self.tables.layer(e.layer)[e.index]
            layer, index = e.layer, e.index
            if t.kind == BOOL:
                ti = t.true_index
                return (lambda b: b.column(layer, index) == ti), BOOL
            codes = t.codes
            return (lambda b: codes[b.column(layer, index)]), t.kind
        if isinstance(e, Defined):
            t = self.tables.layer(e.ref.layer)[e.ref.index]
            layer, index, size = e.ref.layer, e.ref.index, t.size
            return (lambda b: b.column(layer, index) != size), BOOL
        if isinstance(e, Not):
            f = self.bool_fn(e.arg)
            return (lambda b: np.logical_not(f(b))), BOOL
        if isinstance(e, (And, Or)):
            fs = [self.bool_fn(a) for a in e.args]
            red = np.logical_and if isinstance(e, And) else np.logical_or
            lazy = [self.size(a) >= LAZY_SIZE for a in e.args]
            if not any(lazy[1:]):

                def f(b, fs=fs, red=red):
                    acc = fs[0](b)
                    for g in fs[1:]:
                        acc = red(acc, g(b))
                    return acc

                return f, BOOL
            is_and = isinstance(e, And)

            def f(b, fs=fs, red=red, lazy=lazy, is_and=is_and):
                # short-circuit: an expensive operand is evaluated only on the rows
                # it can still decide (true so far for and, false so far for or)
                n = b.n
                acc = full(fs[0](b), n, bool)
                for g, expensive in zip(fs[1:], lazy[1:]):
                    if not expensive:
                        acc = red(acc, g(b))
                        continue
                    open_ = acc if is_and else ~acc
                    k = int(np.count_nonzero(open_))
                    if k == 0:
                        break
                    if k == n:
                        acc = red(acc, g(b))
                        continue
                    rows = np.flatnonzero(open_)
                    acc = np.array(acc, dtype=bool)
                    acc[rows] = full(g(b.take(rows)), k, bool)
                return acc

            return f, BOOL
        if isinstance(e, Cmp):
            return self._compile_cmp(e)
        if isinstance(e, Arith):
            fs = [self.num_fn(a) for a in e.args]
            op = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}[e.op]

            def f(b, fs=fs, op=op):
                acc = fs[0](b)
                with np.errstate(all="ignore"):
                    for g in fs[1:]:
                        acc = op(acc, g(b))
                return acc

            return f, NUM
        if isinstance(e, Neg):
            g = self.num_fn(e.arg)
            return (lambda b: -g(b)), NUM
        if isinstance(e, Ite):
            c = self.bool_fn(e.cond)
            (ft, kt), (fe, ke) = self.compile(e.then_), self.compile(e.else_)
            if kt != ke:
                if SYM in (kt, ke):
                    raise ModelError("if-then-else mixes a term with a number")
                ft, fe, kt = self.num_fn(e.then_), self.num_fn(e.else_), NUM
            if self.size(e.then_) + self.size(e.else_) < LAZY_SIZE:
                return (lambda b: np.where(c(b), ft(b), fe(b))), kt
            dtype = {BOOL: bool, NUM: np.float64, SYM: np.int64}[kt]

            def f(b, c=c, ft=ft, fe=fe, dtype=dtype):
                # each branch only on the rows that take it
                n = b.n
                cond = full(c(b), n, bool)
                k = int(np.count_nonzero(cond))
                if k == n:
                    return ft(b)
                if k == 0:
                    return fe(b)
                out = np.empty(n, dtype=dtype)
                rows = np.flatnonzero(cond)
                out[rows] = full(ft(b.take(rows)), k)
                rows = np.flatnonzero(~cond)
                out[rows] = full(fe(b.take(rows)), n - k)
                return out

            return f, kt
        if isinstance(e, Call):
            return self._compile_call(e)
        raise TypeError(f"not an expression: {e!r}")

    def _compile_cmp(self, e: Cmp):
        op = e.op
        # Fast path: a variable against a constant compares domain indices.
        if isinstance(e.left, Ref) and isinstance(e.right, Const) and op in ("==", "!="):
            t = self.tables.layer(e.left.layer)[e.left.index]
            k = t.index_of_value(e.right.value) if e.right.value is not UNDEF else -1
            if t.kind == BOOL and not isinstance(e.right.value, bool) and is_numeric(e.right.value):
                k = t.index_of_value(bool(e.right.value)) if e.right.value in (0, 1) else -1
            layer, index, size = e.left.layer, e.left.index, t.size
            if op == "==":
                return (lambda b: b.column(layer, index) == k), BOOL
            return (lambda b: (lambda c: (c != k) & (c != size))(b.column(layer, index))), BOOL
        (fl, kl), (fr, kr) = self.compile(e.left), self.compile(e.right)
        if SYM in (kl, kr):
            if kl != kr:
                # a term never equals a number
                return ((lambda b: False) if op == "==" else (lambda b: np.logical_and(_defined(fl(b), kl), _defined(fr(b), kr)))), BOOL
            if op not in ("==", "!="):
                raise ModelError(f"terms cannot be compared with {op}")
            np_op = _NUMPY_CMP[op]
            return (lambda b: (lambda x, y: np_op(x, y) & (x >= 0) & (y >= 0))(fl(b), fr(b))), BOOL
        if kl == BOOL and kr == BOOL:
            np_op = _NUMPY_CMP[op]
            return (lambda b: np_op(fl(b), fr(b))), BOOL
        gl, gr = self.num_fn(e.left), self.num_fn(e.right)
        np_op = _NUMPY_CMP[op]
        if op == "!=":
            return (lambda b: (lambda x, y: (x != y) & ~np.isnan(x) & ~np.isnan(y))(gl(b), gr(b))), BOOL
        return (lambda b: np_op(gl(b), gr(b))), BOOL

    def _compile_call(self, e: Call):
        fs = [self.num_fn(a) for a in e.args]
        name = e.fn
        if name in _UNARY:
            u = _UNARY[name]
            if len(fs) != 1:
                raise ModelError(f"{name} takes one argument")

            def f(b):
                with np.errstate(all="ignore"):
                    return u(fs[0](b))

            return f, NUM
        if name in ("min", "max"):
            red = np.minimum if name == "min" else np.maximum
            return (lambda b: functools.reduce(red, [g(b) for g in fs])), NUM
        binary = {"pow": np.power, "log": lambda x, base: np.log(x) / np.log(base), "mod": np.mod, "div": np.floor_divide}
        if name in binary and len(fs) == 2:
            op = binary[name]

            def f(b):
                with np.errstate(all="ignore"):
                    return op(fs[0](b), fs[1](b))

            return f, NUM
        raise ModelError(f"unknown function {name}/{len(fs)}")


def _defined(x, kind):
    if kind == SYM:
        return np.asarray(x) >= 0
    if kind == NUM:
        return ~np.isnan(np.asarray(x, dtype=float))
    return np.ones(np.shape(x), dtype=bool) if np.ndim(x) else True


def full(x, n: int, dtype=None) -> np.ndarray:
    """Broadcast a closure's result (scalar or array) to n rows."""
    a = np.asarray(x, dtype=dtype)
    if a.ndim == 0:
        return np.full(n, a, dtype=a.dtype if dtype is None else dtype)
    return a


# --- distributions ----------------------------------------------------------------


class CPDEvaluator:
    """Evaluates one variable's decision list on a batch.

    ``outcomes(batch)`` gives triplets (row, value_index, prob): for every row
    the outcomes of the first matching rule, or the default. Probabilities
    are checked (non-negative, summing to one) where they depend on the state.
    """

    def __init__(self, compiler: Compiler, cpd: CPD, table: VarTable, layer: Layer, index: int, describe):
        self.cpd = cpd
        self.table = table
        self.layer = layer
        self.index = index
        self.describe = describe  # describe(batch, row) -> text naming the state
        self.default_rows = 0  # how often the default (a frame axiom, say) applied
        self.cpt = _CPT.plan(compiler.tables, cpd, layer, index)
        self.rules = []
        for rule in cpd.rules:
            cond = compiler.bool_fn(rule.condition)
            outs = []
            const = True
            for o in rule.dist.outcomes:
                if isinstance(o.prob, Const) and isinstance(o.value, Const):
                    k = table.index_of_value(o.value.value)
                    if k < 0:
                        raise ModelError(
                            f"{format_value(o.value.value)} is not in the domain of {table.var}", rule.source
                        )
                    outs.append((None, None, float(o.prob.value), k))
                else:
                    const = False
                    pf = compiler.num_fn(o.prob)
                    vf, vk = compiler.compile(o.value)
                    outs.append((pf, (vf, vk), None, None))
            self.rules.append((rule, cond, outs, const))

    def _value_indices(self, values, vkind, rule, n, desc):
        t = self.table
        values = full(values, n)
        if t.kind == SYM:
            if vkind != SYM:
                raise ModelError(f"a number is assigned to {t.var}, whose values are terms", rule.source)
            table = t.sym_to_index
            ok = (values >= 0) & (values < table.size)
            idx = np.where(ok, table[np.clip(values, 0, table.size - 1)], -1)
        elif t.kind == BOOL:
            v = _as_num(values, vkind) if vkind != SYM else None
            if v is None:
                raise ModelError(f"a term is assigned to the boolean {t.var}", rule.source)
            idx = np.where(v != 0, t.true_index, t.var.domain.index(False) if False in t.var.domain else -1)
            idx = np.where(np.isnan(v), -1, idx)
        else:
            if vkind == SYM:
                raise ModelError(f"a term is assigned to the integer {t.var}", rule.source)
            v = _as_num(values, vkind)
            pos = np.clip(np.searchsorted(t.num_sorted, v), 0, t.size - 1)
            idx = np.where(t.num_sorted[pos] == v, t.num_order[pos], -1)
        bad = idx < 0
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            shown = values[row]
            raise ModelError(
                f"{t.var} would take a value outside its domain ({shown!r}) in {desc(row)}",
                rule.source,
            )
        return idx

    def outcomes(self, batch: Batch):
        """(row, value_index, prob) triplets for every row of ``batch``."""
        cpt = self.cpt
        if cpt is not None:
            if cpt.lazy:
                rows, idx, p, defaults = cpt.lookup_lazy(batch, self)
                self.default_rows += defaults
                return rows, idx, p
            if cpt.ready or cpt.build(self):
                rows, idx, p, defaults = cpt.lookup(batch)
                self.default_rows += defaults
                return rows, idx, p
            self.cpt = None  # the table could not be built: evaluate directly
        return self._direct(batch)

    def _direct(self, batch: Batch):
        """:meth:`_direct_rules`, an error without a place put at the rule being evaluated.

        Most kind errors show when an expression compiles; one whose operand's
        kind depends on the state (a term where ``Bernoulli`` wants a number)
        shows only here.
        """
        self._at_rule = None
        try:
            return self._direct_rules(batch)
        except ModelError as exc:
            if exc.location is None and self._at_rule is not None:
                raise ModelError(exc.message, self._at_rule.source, exc.notes) from None
            raise

    def _direct_rules(self, batch: Batch):
        n = batch.n
        self.last_default_rows = None
        desc = lambda r: self.describe(batch, r)  # noqa: E731
        matched = np.zeros(n, dtype=bool)
        rows_out, idx_out, p_out = [], [], []
        for rule, cond, outs, const in self.rules:
            self._at_rule = rule
            c = full(cond(batch), n, bool) & ~matched
            if not c.any():
                continue
            rows = np.flatnonzero(c)
            matched |= c
            if const:
                for _, _, p, k in outs:
                    if p > 0:
                        rows_out.append(rows)
                        idx_out.append(np.full(rows.size, k, dtype=np.int64))
                        p_out.append(np.full(rows.size, p))
            else:
                sub = batch.take(rows)
                total = np.zeros(rows.size)
                for pf, vfk, p, k in outs:
                    if pf is None:
                        pr = np.full(rows.size, p)
                        ks = np.full(rows.size, k, dtype=np.int64)
                    else:
                        pr = full(pf(sub), rows.size, float)
                        vf, vk = vfk
                        keep = pr != 0
                        ks = np.zeros(rows.size, dtype=np.int64)
                        if keep.any():
                            kept = np.flatnonzero(keep)
                            ks[keep] = self._value_indices(
                                vf(sub.take(kept)), vk, rule, kept.size,
                                lambda r, rows=rows, kept=kept: desc(int(rows[kept[r]])),
                            )
                    total += pr
                    keep = pr > 0
                    if (pr < -1e-12).any() or np.isnan(pr).any():
                        r = int(np.flatnonzero((pr < -1e-12) | np.isnan(pr))[0])
                        raise ModelError(
                            f"negative or undefined probability {pr[r]!r} for {self.table.var} in {desc(int(rows[r]))}",
                            rule.source,
                        )
                    rows_out.append(rows[keep])
                    idx_out.append(ks[keep])
                    p_out.append(pr[keep])
                off = np.abs(total - 1.0) > 1e-9
                if off.any():
                    r = int(np.flatnonzero(off)[0])
                    raise ModelError(
                        f"the probabilities for {self.table.var} sum to {total[r]!r}, not 1, in {desc(int(rows[r]))}",
                        rule.source,
                    )
            if matched.all():
                break
        rest = np.flatnonzero(~matched)
        if rest.size:
            d = self.cpd.default
            if d.kind is DefaultKind.PERSIST:
                k = batch.cur[rest, self.index]
            elif d.kind is DefaultKind.UNDEF:
                k = np.full(rest.size, self.table.size, dtype=np.int64)
            elif d.kind is DefaultKind.VALUE:
                k = np.full(rest.size, self.table.index_of_value(d.value), dtype=np.int64)
            else:
                raise ModelError(
                    f"no rule defines {self.table.var} in {desc(int(rest[0]))}",
                    d.source or (self.cpd.rules[0].source if self.cpd.rules else None),
                )
            self.default_rows += rest.size
            self.last_default_rows = rest
            rows_out.append(rest)
            idx_out.append(k.astype(np.int64))
            p_out.append(np.ones(rest.size))
        if not rows_out:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
        return np.concatenate(rows_out), np.concatenate(idx_out), np.concatenate(p_out)


def runs(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Runs ``starts[i] .. starts[i] + counts[i] - 1`` laid end to end: (run of each position, position)."""
    counts = np.asarray(counts, dtype=np.int64)
    rows = np.repeat(np.arange(counts.size, dtype=np.int64), counts)
    offsets = np.arange(rows.size, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    return rows, np.repeat(np.asarray(starts, dtype=np.int64), counts) + offsets


class _CPT:
    """A CPD tabulated over the joint values of its parents (when they are few).

    Rows then look their outcomes up by one mixed-radix key instead of running
    the decision list: the arrays compute, the rules only describe.
    """

    LIMIT = 8192  # parent assignments tabulated up front at most; beyond, entries are filled as rows meet them

    def __init__(self, parents, sizes, lazy: bool = False):
        self.parents = parents  # ((layer, index), ...)
        self.sizes = sizes      # domain size + 1 (the undefined value) per parent
        mult = np.ones(len(sizes), dtype=np.int64)
        for i in range(len(sizes) - 2, -1, -1):
            mult[i] = mult[i + 1] * sizes[i + 1]
        self.mult = mult
        self.terms = [(lay, i, int(m)) for (lay, i), m in zip(parents, mult)]  # for _keys
        self.layers = sorted({lay for lay, _ in parents})
        self.ready = False
        self.lazy = lazy
        if lazy:  # the entries met so far: sorted keys -> slot; per slot its outcome run
            self.keys = np.zeros(0, dtype=np.int64)
            self.slot_of = np.zeros(0, dtype=np.int64)
            self.starts = np.zeros(0, dtype=np.int64)
            self.counts = np.zeros(0, dtype=np.int64)
            self.idx = np.zeros(0, dtype=np.int64)
            self.p = np.zeros(0)
            self.default_key = np.zeros(0, dtype=bool)

    @classmethod
    def plan(cls, tables: "Tables", cpd: CPD, layer: Layer, index: int) -> "_CPT | None":
        parents = set()
        for rule in cpd.rules:
            for e in [rule.condition] + [x for o in rule.dist.outcomes for x in (o.prob, o.value)]:
                for node in walk(e):
                    ref = node.ref if isinstance(node, Defined) else node
                    if isinstance(ref, Ref):
                        parents.add((ref.layer, ref.index))
        if cpd.default.kind is DefaultKind.PERSIST and layer is Layer.NEXT:
            parents.add((Layer.CUR, index))
        parents = tuple(sorted(parents))
        sizes = [tables.layer(lay)[i].size + 1 for lay, i in parents]
        total = 1
        for sz in sizes:
            total *= sz
        if total <= cls.LIMIT:
            return cls(parents, sizes)
        if total < (1 << 62) and len(cpd.rules) > 2:
            return cls(parents, sizes, lazy=True)
        return None

    def build(self, ev: "CPDEvaluator") -> bool:
        """Tabulate ``ev``'s CPD; False when some parent combination is an error."""
        total = int(np.prod(self.sizes)) if self.sizes else 1
        keys = np.arange(total, dtype=np.int64)
        widths = {}
        for lay, i in self.parents:
            widths[lay] = max(widths.get(lay, 0), i + 1)
        mats = {lay: np.zeros((total, w), dtype=np.int64) for lay, w in widths.items()}
        for (lay, i), m in zip(self.parents, self.mult):
            mats[lay][:, i] = (keys // m) % self.sizes[self.parents.index((lay, i))]
        cur = mats.get(Layer.CUR, np.zeros((total, 0), np.int64))
        if ev.cpd.default.kind is DefaultKind.PERSIST and Layer.CUR in mats:
            pass
        batch = Batch(cur, mats.get(Layer.ACTION), mats.get(Layer.INTERM), mats.get(Layer.NEXT))
        before = ev.default_rows
        try:
            r, k, p = ev._direct(batch)
        except (ModelError, IndexError):
            ev.default_rows = before
            return False
        ev.default_rows = before
        order = np.argsort(r, kind="stable")
        r, k, p = r[order], k[order], p[order]
        self.idx, self.p = k, p
        self.starts = np.searchsorted(r, keys, side="left")
        self.counts = np.searchsorted(r, keys, side="right") - self.starts
        self.deterministic = bool(np.all(self.counts == 1))
        # which keys fell to the default (for --explain's counts)
        d = ev.cpd.default
        if d.kind is DefaultKind.PERSIST or d.kind is DefaultKind.UNDEF or d.kind is DefaultKind.VALUE:
            matched = np.zeros(total, dtype=bool)
            for _rule, cond, _outs, _c in ev.rules:
                matched |= full(cond(batch), total, bool)
            self.default_key = ~matched
        else:
            self.default_key = np.zeros(total, dtype=bool)
        self.ready = True
        return True

    def _keys(self, batch: Batch) -> np.ndarray:
        key = np.zeros(batch.n, dtype=np.int64)
        mats = [batch.cur, batch.interm, batch.nxt, batch.action]  # indexed by Layer
        for lay in self.layers:
            m = mats[lay]
            if m is None:
                raise ModelError(f"{lay.name.lower()} values are not available here")
            if m.dtype != np.int64:
                mats[lay] = m.astype(np.int64)
        for lay, i, m in self.terms:  # a shared action row (1, k) broadcasts
            key += mats[lay][:, i] * m
        return key

    def lookup_lazy(self, batch: Batch, ev: "CPDEvaluator"):
        """Outcomes by key; keys never met before are evaluated once, then kept."""
        n = batch.n
        key = self._keys(batch)
        pos = np.searchsorted(self.keys, key)
        if self.keys.size:
            known = self.keys[np.minimum(pos, self.keys.size - 1)] == key
        else:
            known = np.zeros(n, dtype=bool)
        if not known.all():  # evaluate each new key once, on the first row that has it
            missing = np.flatnonzero(~known)
            uniq, first = np.unique(key[missing], return_index=True)
            self._add(uniq, batch.take(missing[first]), ev)
            pos = np.searchsorted(self.keys, key)
        slot = self.slot_of[pos]
        defaults = int(self.default_key[slot].sum())
        counts = self.counts[slot]
        if counts.size and counts.max() == 1 and counts.min() == 1:
            pos = self.starts[slot]
            return np.arange(n, dtype=np.int64), self.idx[pos], self.p[pos], defaults
        rows, pos = runs(self.starts[slot], counts)
        return rows, self.idx[pos], self.p[pos], defaults

    def _add(self, new_keys: np.ndarray, sub: Batch, ev: "CPDEvaluator") -> None:
        before = ev.default_rows
        r, k, p = ev._direct(sub)  # an error here is a real row's error
        fell = ev.last_default_rows
        ev.default_rows = before
        order = np.argsort(r, kind="stable")
        r, k, p = r[order], k[order], p[order]
        m = new_keys.size
        starts = np.searchsorted(r, np.arange(m), side="left")
        counts = np.searchsorted(r, np.arange(m), side="right") - starts
        base = self.idx.size
        first_slot = self.starts.size
        self.idx = np.concatenate([self.idx, k])
        self.p = np.concatenate([self.p, p])
        self.starts = np.concatenate([self.starts, starts + base])
        self.counts = np.concatenate([self.counts, counts])
        flags = np.zeros(m, dtype=bool)
        if fell is not None:
            flags[fell] = True
        self.default_key = np.concatenate([self.default_key, flags])
        keys = np.concatenate([self.keys, new_keys])
        slots = np.concatenate([self.slot_of, np.arange(first_slot, first_slot + m, dtype=np.int64)])
        order = np.argsort(keys, kind="stable")
        self.keys, self.slot_of = keys[order], slots[order]

    def lookup(self, batch: Batch):
        n = batch.n
        key = self._keys(batch)
        defaults = int(self.default_key[key].sum())
        if self.deterministic:
            pos = self.starts[key]
            return np.arange(n, dtype=np.int64), self.idx[pos], self.p[pos], defaults
        counts = self.counts[key]
        rows, pos = runs(self.starts[key], counts)
        return rows, self.idx[pos], self.p[pos], defaults


class RewardEvaluator:
    """Evaluates a :class:`Reward` on a batch (first-match or additive)."""

    def __init__(self, compiler: Compiler, reward: Reward):
        self.mode = reward.mode
        self.terms = [(compiler.bool_fn(t.condition), compiler.num_fn(t.value), t) for t in reward.terms]

    def __call__(self, batch: Batch) -> np.ndarray:
        n = batch.n
        total = np.zeros(n)
        if self.mode is RewardMode.ADDITIVE:
            for cond, val, _ in self.terms:
                c = full(cond(batch), n, bool)
                if c.any():
                    total += np.where(c, full(val(batch), n, float), 0.0)
            return total
        matched = np.zeros(n, dtype=bool)
        for cond, val, _ in self.terms:
            c = full(cond(batch), n, bool) & ~matched
            if c.any():
                total = np.where(c, full(val(batch), n, float), total)
                matched |= c
                if matched.all():
                    break
        return total
