"""The IR to Python source: a model's decision lists as straight-line code over arrays.

One emitter, two targets:

* ``scalar`` (compiled with numba): every function reads one state row
  (``cur``, ``itm``, ``nxt``: value indices; ``act``: the action variables'
  value indices) and writes a variable's outcomes into two small buffers; the
  drivers (:mod:`.drivers`) loop over rows in compiled code;
* ``vector`` (numpy, when numba is absent): the same expressions over whole
  columns (``cur[:, i]``), each CPD returning dense ``(n, K)`` outcome tables.

The code follows :mod:`symbio.compiler.mdp.evaluate` expression by
expression (undefined values, a term against a number, the domain checks,
the probability checks), so kernel and interpreter agree to the last bit
where they compute the same sums in the same order. Whatever the emitter
does not know (a type error, a constant outside its domain) raises
:class:`Unsupported`: the caller keeps the interpreter, which reports it.
A CPD returns its outcome count, ``DEFAULT`` added when its default
applied, or a negative error code (the interpreter then names the error).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from ...ir.expr import And, Arith, Call, Cmp, Const, Defined, Expr, Ite, Layer, Neg, Not, Or, Ref, refs
from ...ir.model import UNDEF, CPD, DefaultKind, Model, Reward, RewardMode
from ...ir.values import is_numeric
from ..evaluate import BOOL, NUM, SYM, Tables
from ..simplify import Specializer, specialize
from ..program import specialize_cpd, specialize_reward

DEFAULT = 1 << 20  # added to a CPD's outcome count when its default applied
ERR_DOMAIN, ERR_PROB, ERR_SUM, ERR_NORULE = -2, -3, -4, -5

_UNARY = {
    "exp": "np.exp", "ln": "np.log", "sqrt": "np.sqrt", "abs": "np.abs", "sgn": "np.sign",
    "floor": "np.floor", "ceil": "np.ceil", "round": "np.rint",
    "sin": "np.sin", "cos": "np.cos", "tan": "np.tan", "asin": "np.arcsin", "acos": "np.arccos",
    "atan": "np.arctan", "sinh": "np.sinh", "cosh": "np.cosh", "tanh": "np.tanh",
}
_BINARY = {"pow": "np.power", "mod": "np.mod", "div": "np.floor_divide", "log": "_logb"}


def constant_index(t, v) -> int:
    """The domain index ``var == v`` tests (-1: none; a bool variable reads 0 and 1 as false and true)."""
    k = t.index_of_value(v) if v is not UNDEF else -1
    if t.kind == BOOL and not isinstance(v, bool) and is_numeric(v):
        k = t.index_of_value(bool(v)) if v in (0, 1) else -1
    return k

# helpers shared by both targets: they work on scalars (numba) and arrays (numpy) alike
PRELUDE = '''
@_inline
def _truth(x):
    return (x == x) & (x != 0)


@_inline
def _sym_eq(x, y):
    return (x == y) & (x >= 0) & (y >= 0)


@_inline
def _sym_ne(x, y):
    return (x != y) & (x >= 0) & (y >= 0)


@_inline
def _num_ne(x, y):
    return (x != y) & (x == x) & (y == y)


@_jit
def _logb(x, b):
    return np.log(x) / np.log(b)


@_inline
def _sym_index(tab, v):
    if 0 <= v < tab.size:
        return tab[v]
    return -1


@_inline
def _bool_index(v, ti, fi):
    if v != v:
        return -1
    return ti if v != 0 else fi


@_jit
def _num_index(srt, order, v):
    lo = 0
    hi = srt.size
    while lo < hi:  # the first value not below v (NaN: none is below it, and none equals it)
        mid = (lo + hi) >> 1
        if srt[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    if lo < srt.size and srt[lo] == v:
        return order[lo]
    return -1


@_jit
def _range_index(first, n, order, v):
    # the sorted values are first, first + 1, ..., first + n - 1 (integers): v's position by subtraction
    k = v - first
    if 0 <= k < n:
        i = int(k)
        if i == k:
            return order[i]
    return -1


@_jit
def _finish(ok, op, n):
    """Check n computed outcomes (as the interpreter does) and keep those of positive probability."""
    tot = 0.0
    for i in range(n):
        p = op[i]
        if p != 0 and ok[i] < 0:
            return -2
        if p < -1e-12 or p != p:
            return -3
        tot += p
    if abs(tot - 1.0) > 1e-9:
        return -4
    m = 0
    for i in range(n):
        if op[i] > 0:
            ok[m] = ok[i]
            op[m] = op[i]
            m += 1
    return m
'''


class Unsupported(Exception):
    """The emitter cannot translate this model (the interpreter handles and reports it)."""


def _float(v) -> str:
    f = float(v)
    if math.isnan(f):
        return "np.nan"
    if math.isinf(f):
        return "np.inf" if f > 0 else "(-np.inf)"
    return repr(f)


@dataclass
class Emitter:
    """Expressions to source text; ``consts`` collects the lookup arrays the text names."""

    tables: Tables
    vector: bool

    def __post_init__(self):
        self.consts: dict[str, tuple[str, list]] = {}

    _ARRAYS = {Layer.CUR: "cur", Layer.INTERM: "itm", Layer.NEXT: "nxt", Layer.ACTION: "act"}

    def column(self, layer: Layer, index: int) -> str:
        name = self._ARRAYS[layer]
        return f"{name}[:, {index}]" if self.vector else f"{name}[{index}]"

    def codes(self, layer: Layer, index: int) -> str:
        t = self.tables.layer(layer)[index]
        key = "S" if layer in (Layer.CUR, Layer.NEXT) else ("I" if layer is Layer.INTERM else "A")
        name = f"_C{key}{index}"
        if name not in self.consts:
            if t.kind == SYM:
                self.consts[name] = ("np.int64", [int(x) for x in t.codes])
            else:
                self.consts[name] = ("np.float64", [float(x) for x in t.codes])
        return name

    def const_array(self, name: str, dtype: str, values: list) -> str:
        self.consts[name] = (dtype, values)
        return name

    # --- expressions ---------------------------------------------------------------

    def emit(self, e: Expr) -> tuple[str, str]:
        if isinstance(e, Const):
            v = e.value
            if v is UNDEF:
                return "-1", SYM
            if isinstance(v, bool):
                return ("True" if v else "False"), BOOL
            if is_numeric(v):
                return _float(v), NUM
            return str(self.tables.symbol(v)), SYM
        if isinstance(e, Ref):
            t = self.tables.layer(e.layer)[e.index]
            col = self.column(e.layer, e.index)
            if t.kind == BOOL:
                return f"({col} == {t.true_index})", BOOL
            return f"{self.codes(e.layer, e.index)}[{col}]", t.kind
        if isinstance(e, Defined):
            t = self.tables.layer(e.ref.layer)[e.ref.index]
            return f"({self.column(e.ref.layer, e.ref.index)} != {t.size})", BOOL
        if isinstance(e, Not):
            return f"np.logical_not({self.bool(e.arg)})" if self.vector else f"(not {self.bool(e.arg)})", BOOL
        if isinstance(e, (And, Or)):
            parts = [self.bool(a) for a in e.args]
            if self.vector:
                sep = " & " if isinstance(e, And) else " | "
            else:
                sep = " and " if isinstance(e, And) else " or "
            return "(" + sep.join(parts) + ")", BOOL
        if isinstance(e, Cmp):
            return self._cmp(e), BOOL
        if isinstance(e, Arith):
            parts = [self.num(a) for a in e.args]
            acc = parts[0]
            for p in parts[1:]:
                acc = f"({acc} {e.op} {p})"
            return acc, NUM
        if isinstance(e, Neg):
            return f"(-{self.num(e.arg)})", NUM
        if isinstance(e, Ite):
            c = self.bool(e.cond)
            (t, kt), (f, kf) = self.emit(e.then_), self.emit(e.else_)
            if kt != kf:
                if SYM in (kt, kf):
                    raise Unsupported("if-then-else mixes a term with a number")
                t, f, kt = self.num(e.then_), self.num(e.else_), NUM
            if self.vector:
                return f"np.where({c}, {t}, {f})", kt
            return f"({t} if {c} else {f})", kt
        if isinstance(e, Call):
            args = [self.num(a) for a in e.args]
            if e.fn in _UNARY:
                if len(args) != 1:
                    raise Unsupported(f"{e.fn} takes one argument")
                return f"{_UNARY[e.fn]}({args[0]})", NUM
            if e.fn in ("min", "max"):
                op = "np.minimum" if e.fn == "min" else "np.maximum"
                acc = args[0]
                for a in args[1:]:
                    acc = f"{op}({acc}, {a})"
                return acc, NUM
            if e.fn in _BINARY and len(args) == 2:
                return f"{_BINARY[e.fn]}({args[0]}, {args[1]})", NUM
            raise Unsupported(f"unknown function {e.fn}/{len(args)}")
        raise Unsupported(f"not an expression: {e!r}")

    def bool(self, e: Expr) -> str:
        s, k = self.emit(e)
        if k == BOOL:
            return s
        if k == NUM:
            return f"_truth({s})"
        raise Unsupported("a term is used where a truth value is needed")

    def num(self, e: Expr) -> str:
        s, k = self.emit(e)
        if k == NUM:
            return s
        if k == BOOL:
            return f"(1.0 * {s})"
        raise Unsupported("a term is used where a number is needed")

    def _cmp(self, e: Cmp) -> str:
        op = e.op
        if isinstance(e.left, Ref) and isinstance(e.right, Const) and op in ("==", "!="):
            t = self.tables.layer(e.left.layer)[e.left.index]
            k = constant_index(t, e.right.value)
            col = self.column(e.left.layer, e.left.index)
            if op == "==":
                return f"({col} == {k})"
            if self.vector:
                return f"(({col} != {k}) & ({col} != {t.size}))"
            return f"({col} != {k} and {col} != {t.size})"
        (l, kl), (r, kr) = self.emit(e.left), self.emit(e.right)
        if SYM in (kl, kr):
            if kl != kr:
                if op == "==":
                    return "False"
                return f"({self._defined(l, kl)} & {self._defined(r, kr)})"
            if op not in ("==", "!="):
                raise Unsupported(f"terms cannot be compared with {op}")
            return f"{'_sym_eq' if op == '==' else '_sym_ne'}({l}, {r})"
        if kl == BOOL and kr == BOOL:
            return f"((1.0 * {l}) {op} (1.0 * {r}))"
        l, r = self.num(e.left), self.num(e.right)
        if op == "!=":
            return f"_num_ne({l}, {r})"
        return f"({l} {op} {r})"

    @staticmethod
    def _defined(s: str, kind: str) -> str:
        if kind == SYM:
            return f"({s} >= 0)"
        if kind == NUM:
            return f"({s} == {s})"
        return "True"


# --- the model's functions -----------------------------------------------------------


@dataclass(frozen=True)
class Source:
    """The generated module's text and the facts its drivers need."""

    text: str
    vector: bool
    n_interm: int
    n_next: int
    max_outcomes: int
    branch_reward: tuple[bool, ...]  # per action: does its (specialised) reward read the branches?
    # per action, per variable (interm first): do its rules under that action read the branch (an intermediate or
    # next-state value)? Those that do not have the same outcomes on every branch of a state, which the
    # enumeration evaluates once per state
    branch_dep: tuple[tuple[bool, ...], ...] = ()


def _indent(lines, n=1):
    pad = "    " * n
    return [pad + x if x else x for x in lines]


MAX_GROUPED_ACTIONS = 64  # beyond, decision lists are not split by action (the code would grow too much)


class ModelSource:
    """Writes the module of one model (``vector``: the numpy target)."""

    def __init__(self, model: Model, tables: Tables, vector: bool):
        self.model = model
        self.tables = tables
        self.vector = vector
        self.em = Emitter(tables, vector)
        doms = [v.domain for v in model.action_vars]
        self.nav = len(model.action_vars)
        self.specs = None
        if not vector and 1 < len(model.actions) <= MAX_GROUPED_ACTIONS:
            self.specs = [Specializer(a.assignment, doms) for a in model.actions]

    def groups(self, items, specialise):
        """Per action, ``items`` specialised to it; grouped by equal results: (group of each action, groups).

        None when splitting does not pay: one group only, or the groups would
        hold more than three times the items (each action's code written apart).
        """
        if self.specs is None:
            return None
        per_action = [specialise(items, spec) for spec in self.specs]
        index: dict = {}
        of_action = []
        for x in per_action:
            of_action.append(index.setdefault(x, len(index)))
        if len(index) == 1:
            return None
        if sum(len(g) for g in index) > 3 * max(len(items), 1) + 8:
            return None
        return of_action, list(index)

    # value index of a computed value, for the variable's table
    def _index_code(self, t, v: str, vk: str, out: str, tag: str) -> list[str]:
        """Lines setting ``out`` to the domain index of value ``v`` (-1 outside the domain)."""
        if t.kind == SYM:
            if vk != SYM:
                raise Unsupported(f"a number is assigned to {t.var}, whose values are terms")
            tab = self.em.const_array(f"_X{tag}", "np.int64", [int(x) for x in t.sym_to_index])
            if self.vector:
                return [f"{out} = np.where(({v} >= 0) & ({v} < {tab}.size), {tab}[np.clip({v}, 0, {tab}.size - 1)], -1)"]
            return [f"{out} = _sym_index({tab}, {v})"]
        if vk == SYM:
            raise Unsupported(f"a term is assigned to {t.var}")
        num = f"(1.0 * {v})" if vk == BOOL else v
        if t.kind == BOOL:
            fi = t.var.domain.index(False) if False in t.var.domain else -1
            if self.vector:
                return [f"_v = {num}", f"{out} = np.where(_v != _v, -1, np.where(_v != 0, {t.true_index}, {fi}))"]
            return [f"{out} = _bool_index({num}, {t.true_index}, {fi})"]
        srt = self.em.const_array(f"_Q{tag}", "np.float64", [float(x) for x in t.num_sorted])
        order = self.em.const_array(f"_O{tag}", "np.int64", [int(x) for x in t.num_order])
        if self.vector:
            return [f"_v = {num} + np.zeros(n)", f"_pos = np.clip(np.searchsorted({srt}, _v), 0, {t.size - 1})",
                    f"{out} = np.where({srt}[_pos] == _v, {order}[_pos], -1)"]
        values = [float(x) for x in t.num_sorted]
        if (values and abs(values[0]) + len(values) < 2.0**52 and values[0] == int(values[0])
                and all(x == values[0] + i for i, x in enumerate(values))):
            return [f"{out} = _range_index({_float(values[0])}, {len(values)}, {order}, {num})"]
        return [f"{out} = _num_index({srt}, {order}, {num})"]

    def _cpd_scalar(self, cpd: CPD, t, layer: Layer, index: int, tag: str) -> list[str]:
        """Lines writing the outcomes of one CPD into ok/op and returning their count."""
        lines: list[str] = []
        for ri, rule in enumerate(cpd.rules):
            cond = self.em.bool(rule.condition)
            body: list[str] = []
            const = all(isinstance(o.prob, Const) and isinstance(o.value, Const) for o in rule.dist.outcomes)
            if const:
                n = 0
                for o in rule.dist.outcomes:
                    k = t.index_of_value(o.value.value)
                    if k < 0:
                        raise Unsupported(f"a value outside the domain of {t.var}")
                    p = float(o.prob.value)
                    if p > 0:
                        body += [f"ok[{n}] = {k}", f"op[{n}] = {_float(p)}"]
                        n += 1
                body.append(f"return {n}")
            else:  # every outcome into the buffers, then one check-and-compact call
                for oi, o in enumerate(rule.dist.outcomes):
                    if isinstance(o.value, Const):
                        k = t.index_of_value(o.value.value)
                        if k < 0:
                            raise Unsupported(f"a value outside the domain of {t.var}")
                        body.append(f"ok[{oi}] = {k}")
                    else:
                        v, vk = self.em.emit(o.value)
                        body += self._index_code(t, v, vk, f"ok[{oi}]", tag)
                    body.append(f"op[{oi}] = {self.em.num(o.prob)}")
                body.append(f"return _finish(ok, op, {len(rule.dist.outcomes)})")
            lines.append(f"if {cond}:")
            lines += _indent(body)
        d = cpd.default
        if d.kind is DefaultKind.PERSIST:
            lines += [f"ok[0] = cur[{index}]", "op[0] = 1.0"]
        elif d.kind is DefaultKind.UNDEF:
            lines += [f"ok[0] = {t.size}", "op[0] = 1.0"]
        elif d.kind is DefaultKind.VALUE:
            lines += [f"ok[0] = {t.index_of_value(d.value)}", "op[0] = 1.0"]
        else:
            lines += [f"return {ERR_NORULE}"]
            return lines
        lines.append(f"return {DEFAULT + 1}")
        return lines

    def _cpd_vector(self, cpd: CPD, t, layer: Layer, index: int, tag: str, K: int) -> list[str]:
        """Lines of a function returning (ok (n, K), op (n, K), default rows, error code)."""
        lines = ["n = cur.shape[0]", f"ok = np.zeros((n, {K}), np.int64)", f"op = np.zeros((n, {K}))",
                 "todo = np.ones(n, np.bool_)"]
        for ri, rule in enumerate(cpd.rules):
            cond = self.em.bool(rule.condition)
            lines += [f"c = ({cond}) & todo", "if c.any():"]
            body = []
            outs = rule.dist.outcomes
            const = all(isinstance(o.prob, Const) and isinstance(o.value, Const) for o in outs)
            if const:
                col = 0
                for o in outs:
                    k = t.index_of_value(o.value.value)
                    if k < 0:
                        raise Unsupported(f"a value outside the domain of {t.var}")
                    p = float(o.prob.value)
                    if p > 0:
                        body += [f"ok[c, {col}] = {k}", f"op[c, {col}] = {_float(p)}"]
                        col += 1
            else:
                body += ["tot = np.zeros(n)", "col = np.zeros(n, np.int64)"]
                for oi, o in enumerate(outs):
                    if isinstance(o.prob, Const) and isinstance(o.value, Const):
                        k = t.index_of_value(o.value.value)
                        if k < 0:
                            raise Unsupported(f"a value outside the domain of {t.var}")
                        body += [f"p = np.full(n, {_float(float(o.prob.value))})", f"k = np.full(n, {k}, np.int64)"]
                    else:
                        body += [f"p = {self.em.num(o.prob)} + np.zeros(n)"]
                        v, vk = self.em.emit(o.value)
                        body += self._index_code(t, f"({v})", vk, "k", tag)
                        body += ["k = k + np.zeros(n, np.int64)",
                                 f"if (c & (p != 0) & (k < 0)).any():", f"    return ok, op, todo, {ERR_DOMAIN}"]
                    body += ["tot = tot + p",
                             f"if (c & ((p < -1e-12) | (p != p))).any():", f"    return ok, op, todo, {ERR_PROB}",
                             "put = np.flatnonzero(c & (p > 0))",
                             "ok[put, col[put]] = k[put]", "op[put, col[put]] = p[put]", "col[put] += 1"]
                body += [f"if (c & (np.abs(tot - 1.0) > 1e-9)).any():", f"    return ok, op, todo, {ERR_SUM}"]
            body.append("todo = todo & ~c")
            lines += _indent(body)
        d = cpd.default
        if d.kind is DefaultKind.PERSIST:
            lines += [f"ok[todo, 0] = cur[todo, {index}]"]
        elif d.kind is DefaultKind.UNDEF:
            lines += [f"ok[todo, 0] = {t.size}"]
        elif d.kind is DefaultKind.VALUE:
            lines += [f"ok[todo, 0] = {t.index_of_value(d.value)}"]
        else:
            lines += ["if todo.any():", f"    return ok, op, todo, {ERR_NORULE}"]
            return lines + ["return ok, op, todo, 0"]
        lines += ["op[todo, 0] = 1.0", "return ok, op, todo, 0"]
        return lines

    def _reward(self, reward: Reward, name: str, args: str) -> list[str]:
        em = self.em
        lines = [f"def {name}({args}):"]
        if self.vector:
            body = ["n = cur.shape[0]", "total = np.zeros(n)"]
            if reward.mode is RewardMode.ADDITIVE:
                for t in reward.terms:
                    body += [f"total = total + np.where({em.bool(t.condition)}, {em.num(t.value)}, 0.0)"]
            else:
                body += ["todo = np.ones(n, np.bool_)"]
                for t in reward.terms:
                    body += [f"c = ({em.bool(t.condition)}) & todo",
                             f"total = np.where(c, {em.num(t.value)}, total)", "todo = todo & ~c"]
            body.append("return total")
        else:
            def terms_code(terms):
                body = ["total = 0.0"]
                for t in terms:
                    if reward.mode is RewardMode.ADDITIVE:
                        body += [f"if {em.bool(t.condition)}:", f"    total += {em.num(t.value)}"]
                    else:
                        body += [f"if {em.bool(t.condition)}:", f"    return {em.num(t.value)}"]
                return body + ["return total"]

            grouped = self.groups(reward.terms, lambda terms, spec: specialize_reward(
                Reward(reward.mode, terms), None, None, spec).terms) if "act" in args else None
            if grouped is None:
                body = terms_code(reward.terms)
            else:
                of_action, groups = grouped
                table = em.const_array(f"_GR", "np.int64", of_action)
                body = [f"g = {table}[act[{self.nav}]]"]
                for gi, terms in enumerate(groups):
                    body += [f"{'if' if gi == 0 else 'elif'} g == {gi}:"] + _indent(terms_code(terms))
                body.append("return 0.0")
            body = _locals(body)
        return lines + _indent(body)

    def build(self) -> Source:
        model, tables, em = self.model, self.tables, self.em
        doms = [v.domain for v in model.action_vars]
        cpds = [(Layer.INTERM, k, c, tables.interm[k]) for k, c in enumerate(model.interm_cpds)]
        cpds += [(Layer.NEXT, j, c, tables.state[j]) for j, c in enumerate(model.next_cpds)]
        K = 1
        for _, _, c, _ in cpds:
            for r in c.rules:
                K = max(K, len(r.dist.outcomes))
        out: list[str] = []
        # the terminal test and reward (no action), the preconditions (one line per action)
        if self.vector:
            out += ["def terminal(cur):", f"    return {em.bool(model.terminal)} & np.ones(cur.shape[0], np.bool_)", ""]
        else:
            out += ["def terminal(cur):", f"    return {em.bool(model.terminal)}", ""]
        out += self._reward(specialize_reward(model.terminal_reward, None, doms), "terminal_reward", "cur") + [""]
        if self.vector:
            out += ["def applicable(cur, out):"]
            for a, action in enumerate(model.actions):
                out += [f"    out[:, {a}] = {em.bool(specialize(action.precondition, action.assignment, doms))}"]
        else:
            out += ["def applicable(cur, out):"]
            for a, action in enumerate(model.actions):
                out += [f"    out[{a}] = {em.bool(specialize(action.precondition, action.assignment, doms))}"]
        out += ["    return 0", ""]
        out += self._reward(model.reward, "reward", "cur, itm, nxt, act") + [""]
        if self.vector:
            names = []
            for pos, (layer, index, cpd, t) in enumerate(cpds):
                name = f"dist_{pos}"
                names.append(name)
                tag = ("I" if layer is Layer.INTERM else "S") + str(index)
                out += [f"def {name}(cur, itm, nxt, act):"] + _indent(self._cpd_vector(cpd, t, layer, index, tag, K)) + [""]
            out += ["DISTS = (" + "".join(f"{n}, " for n in names) + ")", ""]
        else:
            for pos, (layer, index, cpd, t) in enumerate(cpds):
                tag = ("I" if layer is Layer.INTERM else "S") + str(index)
                out += [f"def dist_{pos}(cur, itm, nxt, act, ok, op):"]
                grouped = self.groups(cpd.rules, lambda rules, spec: specialize_cpd(
                    CPD(rules, cpd.default), None, None, spec).rules)
                if grouped is None:
                    body = self._cpd_scalar(cpd, t, layer, index, tag)
                else:  # the decision list of each group of actions alone: no test of another action's rules
                    of_action, groups = grouped
                    table = em.const_array(f"_G{tag}", "np.int64", of_action)
                    body = [f"g = {table}[act[{self.nav}]]"]
                    for gi, rules in enumerate(groups):
                        body += [f"{'if' if gi == 0 else 'elif'} g == {gi}:"]
                        body += _indent(self._cpd_scalar(CPD(rules, cpd.default), t, layer, index, tag))
                    body.append("return -1")
                out += _indent(_locals(body)) + [""]
            out += ["def dist(pos, cur, itm, nxt, act, ok, op):"]
            for pos in range(len(cpds)):
                out += [f"    {'if' if pos == 0 else 'elif'} pos == {pos}:",
                        f"        return dist_{pos}(cur, itm, nxt, act, ok, op)"]
            out += ["    return -1", ""]
        reads = tuple(reads_branch(cpd) for _, _, cpd, _ in cpds)
        if self.specs is None:  # (as many actions as the decision lists are split for, at most)
            branch_dep = tuple(reads for _ in model.actions)
        else:
            branch_dep = tuple(tuple(r and reads_branch(specialize_cpd(cpd, None, None, spec))
                                     for r, (_, _, cpd, _) in zip(reads, cpds)) for spec in self.specs)
        branch_reward = []
        for a, action in enumerate(model.actions):
            r = specialize_reward(model.reward, action.assignment, doms)
            reads = False
            for term in r.terms:
                for e in (term.condition, term.value):
                    if any(ref.layer in (Layer.INTERM, Layer.NEXT) for ref in refs(e)):
                        reads = True
            branch_reward.append(reads)
        head = [PRELUDE, f"NI = {len(model.interm_vars)}"]
        for name, (dtype, values) in sorted(em.consts.items()):
            shown = ", ".join(_float(x) if dtype == "np.float64" else str(int(x)) for x in values)
            head.append(f"{name} = np.array([{shown}], dtype={dtype})")
        out = [(("@_inline\n" if x.startswith("def dist") else "@_jit\n") + x) if x.startswith("def ") else x for x in out]
        text = "\n".join(head) + "\n\n" + "\n".join(out) + "\n"
        return Source(text, self.vector, len(model.interm_vars), len(model.state_vars), K, tuple(branch_reward),
                      branch_dep)


def reads_branch(cpd: CPD) -> bool:
    """Whether a CPD's rules (conditions, probabilities, values) read an intermediate or next-state variable."""
    for rule in cpd.rules:
        exprs = [rule.condition] + [x for o in rule.dist.outcomes for x in (o.prob, o.value)]
        for e in exprs:
            if any(ref.layer in (Layer.INTERM, Layer.NEXT) for ref in refs(e)):
                return True
    return False


_GLOBAL = re.compile(r"\b(_[CQOXGA-Z]+\d*)\b(?!\()")


def _locals(lines: list[str]) -> list[str]:
    """Bind each lookup array once at the top of a function (numba lowers a global array at every use)."""
    names = sorted({m for x in lines for m in _GLOBAL.findall(x)})
    if not names:
        return lines
    body = [_GLOBAL.sub(lambda m: "l" + m.group(1), x) for x in lines]
    return [f"l{n} = {n}" for n in names] + body


def generate(model: Model, tables: Tables, vector: bool) -> Source:
    """The module text of ``model`` (raises :class:`Unsupported`)."""
    return ModelSource(model, tables, vector).build()
