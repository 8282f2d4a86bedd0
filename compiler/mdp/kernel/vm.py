"""The generic evaluator: one numba program that runs any model from its tables (:mod:`.tables`).

Compiled once per machine (numba's ``cache=True``, beside the text under
the kernel cache folder, :func:`.load.cache_dir`) and loaded in a fraction
of a second afterwards; a model costs only its translation to tables. The
loops are :mod:`.drivers`' (the same branches in the same order, the same
draws from the same uniforms), the expressions a stack machine over
:mod:`.tables`' bytecode, so its results are codegen's and the
interpreter's. :class:`VmModule` gives a model's tables the functions of a
generated module, so :class:`.entries.Kernel` runs either alike.
"""

from __future__ import annotations

import time

import numpy as np

from . import tables as T
from .codegen import DEFAULT, ERR_DOMAIN, ERR_NORULE, ERR_PROB, ERR_SUM
from .drivers import ERROR, FULL, OK, TOO_MANY
from .load import load

SOURCE = '''
H_NS, H_NI, H_NA, H_EXPRS, H_CPDS, H_PRE, H_TERM, H_REW, H_TREW, H_NVALS = {H_NS}, {H_NI}, {H_NA}, {H_EXPRS}, {H_CPDS}, {H_PRE}, {H_TERM}, {H_REW}, {H_TREW}, {H_NVALS}
DEFAULT = {DEFAULT}


@_jit
def _eval(I, F, e, vals, st, pb):
    """The value of expression e on the row vals (a truth value as 0/1); pb: the rule's probabilities so far.

    The top of the stack is kept in acc, the rest in st[:sp].
    """
    q = I[H_EXPRS] + 2 * e
    p = I[q]
    end = I[q + 1]
    sp = 0
    acc = 0.0
    while p < end:
        op = I[p]
        if op == {OP_BOOLREF}:
            st[sp] = acc
            sp += 1
            acc = 1.0 if vals[I[p + 1]] == I[p + 2] else 0.0
        elif op == {OP_EQK}:
            st[sp] = acc
            sp += 1
            acc = 1.0 if vals[I[p + 1]] == I[p + 2] else 0.0
        elif op == {OP_CONST}:
            st[sp] = acc
            sp += 1
            acc = F[I[p + 1]]
        elif op == {OP_JFV}:
            if vals[I[p + 2]] != I[p + 3]:
                st[sp] = acc
                sp += 1
                acc = 0.0
                p = I[p + 1]
                continue
        elif op == {OP_SUMB}:
            st[sp] = acc
            sp += 1
            t = I[p + 1]
            acc = 1.0 if vals[I[t]] == I[t + 1] else 0.0
            for i in range(1, I[p + 2]):
                if vals[I[t + 2 * i]] == I[t + 2 * i + 1]:
                    acc = acc + 1.0
                else:
                    acc = acc + 0.0
        elif op == {OP_VARN}:
            st[sp] = acc
            sp += 1
            acc = 1.0 if vals[I[p + 1]] != I[p + 2] else 0.0
        elif op == {OP_JFNV}:
            if vals[I[p + 2]] == I[p + 3]:
                st[sp] = acc
                sp += 1
                acc = 0.0
                p = I[p + 1]
                continue
        elif op == {OP_JTV}:
            if vals[I[p + 2]] == I[p + 3]:
                st[sp] = acc
                sp += 1
                acc = 1.0
                p = I[p + 1]
                continue
        elif op == {OP_JTNV}:
            if vals[I[p + 2]] != I[p + 3]:
                st[sp] = acc
                sp += 1
                acc = 1.0
                p = I[p + 1]
                continue
        elif op == {OP_ADDB}:
            if vals[I[p + 1]] == I[p + 2]:
                acc = acc + 1.0
            else:
                acc = acc + 0.0
        elif op == {OP_ADDK}:
            acc = acc + F[I[p + 1]]
        elif op == {OP_MULK}:
            acc = acc * F[I[p + 1]]
        elif op == {OP_CODEREF}:
            st[sp] = acc
            sp += 1
            acc = F[I[p + 2] + vals[I[p + 1]]]
        elif op == {OP_JF_KEEP}:
            if acc == 0.0:
                p = I[p + 1]
                continue
            sp -= 1
            acc = st[sp]
        elif op == {OP_JT_KEEP}:
            if acc != 0.0:
                p = I[p + 1]
                continue
            sp -= 1
            acc = st[sp]
        elif op == {OP_ADD}:
            sp -= 1
            acc = st[sp] + acc
        elif op == {OP_MUL}:
            sp -= 1
            acc = st[sp] * acc
        elif op == {OP_DIVK}:
            acc = acc / F[I[p + 1]]
        elif op == {OP_LOADP}:
            st[sp] = acc
            sp += 1
            acc = pb[I[p + 1]]
        elif op == {OP_NEK}:
            v = vals[I[p + 1]]
            st[sp] = acc
            sp += 1
            acc = 1.0 if (v != I[p + 2] and v != I[p + 3]) else 0.0
        elif op == {OP_NOT}:
            acc = 1.0 if acc == 0.0 else 0.0
        elif op == {OP_SUB}:
            sp -= 1
            acc = st[sp] - acc
        elif op == {OP_SUBK}:
            acc = acc - F[I[p + 1]]
        elif op == {OP_RSUBK}:
            acc = F[I[p + 1]] - acc
        elif op == {OP_LTK}:
            acc = 1.0 if acc < F[I[p + 1]] else 0.0
        elif op == {OP_LEK}:
            acc = 1.0 if acc <= F[I[p + 1]] else 0.0
        elif op == {OP_GTK}:
            acc = 1.0 if acc > F[I[p + 1]] else 0.0
        elif op == {OP_GEK}:
            acc = 1.0 if acc >= F[I[p + 1]] else 0.0
        elif op == {OP_EQF}:
            acc = 1.0 if acc == F[I[p + 1]] else 0.0
        elif op == {OP_NENK}:
            y = F[I[p + 1]]
            acc = 1.0 if (acc != y and acc == acc and y == y) else 0.0
        elif op == {OP_LT}:
            sp -= 1
            acc = 1.0 if st[sp] < acc else 0.0
        elif op == {OP_LE}:
            sp -= 1
            acc = 1.0 if st[sp] <= acc else 0.0
        elif op == {OP_GT}:
            sp -= 1
            acc = 1.0 if st[sp] > acc else 0.0
        elif op == {OP_GE}:
            sp -= 1
            acc = 1.0 if st[sp] >= acc else 0.0
        elif op == {OP_EQ}:
            sp -= 1
            acc = 1.0 if st[sp] == acc else 0.0
        elif op == {OP_NEN}:
            sp -= 1
            x = st[sp]
            acc = 1.0 if (x != acc and x == x and acc == acc) else 0.0
        elif op == {OP_NE}:
            sp -= 1
            acc = 1.0 if st[sp] != acc else 0.0
        elif op == {OP_JF}:
            t = acc
            sp -= 1
            acc = st[sp]
            if t == 0.0:
                p = I[p + 1]
                continue
        elif op == {OP_JMP}:
            p = I[p + 1]
            continue
        elif op == {OP_TRUTH}:
            acc = 1.0 if (acc == acc and acc != 0.0) else 0.0
        elif op == {OP_DEFINED}:
            st[sp] = acc
            sp += 1
            acc = 1.0 if vals[I[p + 1]] != I[p + 2] else 0.0
        elif op == {OP_SYMEQ}:
            sp -= 1
            x = st[sp]
            acc = 1.0 if (x == acc and x >= 0 and acc >= 0) else 0.0
        elif op == {OP_SYMNE}:
            sp -= 1
            x = st[sp]
            acc = 1.0 if (x != acc and x >= 0 and acc >= 0) else 0.0
        elif op == {OP_DEFK}:
            k = I[p + 1]
            if k == 0:
                acc = 1.0
            elif k == 1:
                acc = 1.0 if acc == acc else 0.0
            else:
                acc = 1.0 if acc >= 0 else 0.0
        elif op == {OP_AND2}:
            sp -= 1
            acc = 1.0 if (st[sp] != 0.0 and acc != 0.0) else 0.0
        elif op == {OP_DIV}:
            sp -= 1
            acc = st[sp] / acc
        elif op == {OP_RDIVK}:
            acc = F[I[p + 1]] / acc
        elif op == {OP_NEG}:
            acc = -acc
        elif op == {OP_CALL1}:
            acc = _call1(I[p + 1], acc)
        elif op == {OP_MIN}:
            sp -= 1
            acc = np.minimum(st[sp], acc)
        elif op == {OP_MAX}:
            sp -= 1
            acc = np.maximum(st[sp], acc)
        elif op == {OP_POW}:
            sp -= 1
            acc = np.power(st[sp], acc)
        elif op == {OP_MOD}:
            sp -= 1
            acc = np.mod(st[sp], acc)
        elif op == {OP_FDIV}:
            sp -= 1
            acc = np.floor_divide(st[sp], acc)
        elif op == {OP_LOGB}:
            sp -= 1
            acc = np.log(st[sp]) / np.log(acc)
        p += 4
    return acc


@_jit
def _call1(fn, x):
    if fn == 0:
        return np.exp(x)
    if fn == 1:
        return np.log(x)
    if fn == 2:
        return np.sqrt(x)
    if fn == 3:
        return np.abs(x)
    if fn == 4:
        return np.sign(x)
    if fn == 5:
        return np.floor(x)
    if fn == 6:
        return np.ceil(x)
    if fn == 7:
        return np.rint(x)
    if fn == 8:
        return np.sin(x)
    if fn == 9:
        return np.cos(x)
    if fn == 10:
        return np.tan(x)
    if fn == 11:
        return np.arcsin(x)
    if fn == 12:
        return np.arccos(x)
    if fn == 13:
        return np.arctan(x)
    if fn == 14:
        return np.sinh(x)
    if fn == 15:
        return np.cosh(x)
    return np.tanh(x)


@_inline
def _finish(ok, op, n):
    """Check n computed outcomes (as the interpreter does) and keep those of positive probability."""
    tot = 0.0
    for i in range(n):
        p = op[i]
        if p != 0 and ok[i] < 0:
            return {ERR_DOMAIN}
        if p < -1e-12 or p != p:
            return {ERR_PROB}
        tot += p
    if abs(tot - 1.0) > 1e-9:
        return {ERR_SUM}
    m = 0
    for i in range(n):
        if op[i] > 0:
            ok[m] = ok[i]
            op[m] = op[i]
            m += 1
    return m


@_inline
def _index(I, F, mode, a, b, v):
    """The domain index of a computed value (-1 outside the domain)."""
    if mode == {VAL_SYM}:
        if v >= 0 and v < b:
            return I[a + np.int64(v)]
        return -1
    if mode == {VAL_BOOL}:
        if v != v:
            return -1
        return a if v != 0 else b
    n = I[b]
    for i in range(n):
        if F[a + i] == v:
            return I[b + 1 + i]
    return -1


@_jit
def _dist(I, F, pos, vals, ok, op, st):
    """Outcomes of variable pos (interm first) into ok/op: their count (+DEFAULT), or an error code."""
    c = I[H_CPDS] + {CPD_WIDTH} * pos
    first = I[c]
    for i in range(I[c + 1]):
        q = first + {RULE_WIDTH} * i
        t = I[q + 4]
        if t == {TEST_VAR}:
            hit = vals[I[q + 5]] == I[q + 6]
        elif t == {TEST_NVAR}:
            hit = vals[I[q + 5]] != I[q + 6]
        elif t == {TEST_CONST}:
            hit = I[q + 5] != 0
        else:
            hit = _eval(I, F, I[q], vals, st, st) != 0.0
        if hit:
            n = I[q + 2]
            o = I[q + 3]
            if I[q + 1] == {RULE_CONST}:
                for j in range(n):
                    ok[j] = I[o + 2 * j]
                    op[j] = F[I[o + 2 * j + 1]]
                return n
            for j in range(n):
                w = o + {OUT_WIDTH} * j
                mode = I[w]
                if mode == {VAL_CONST}:
                    ok[j] = I[w + 1]
                else:
                    ok[j] = _index(I, F, mode, I[w + 1], I[w + 2], _eval(I, F, I[w + 3], vals, st, op))
                op[j] = _eval(I, F, I[w + 4], vals, st, op)
            return _finish(ok, op, n)
    kind = I[c + 2]
    if kind == {DEF_PERSIST}:
        ok[0] = vals[I[c + 3]]
    elif kind == {DEF_ERROR}:
        return {ERR_NORULE}
    else:
        ok[0] = I[c + 3]
    op[0] = 1.0
    return DEFAULT + 1


@_jit
def _reward(I, F, off, vals, st):
    first = I[off] == {MODE_FIRST}
    total = 0.0
    for i in range(I[off + 1]):
        q = off + 2 + {TERM_WIDTH} * i
        t = I[q + 2]
        if t == {TEST_VAR}:
            hit = vals[I[q + 3]] == I[q + 4]
        elif t == {TEST_NVAR}:
            hit = vals[I[q + 3]] != I[q + 4]
        elif t == {TEST_CONST}:
            hit = I[q + 3] != 0
        else:
            hit = _eval(I, F, I[q], vals, st, st) != 0.0
        if hit:
            if I[q + 5] == 1:
                v = F[I[q + 6]]
            else:
                v = _eval(I, F, I[q + 1], vals, st, st)
            if first:
                return v
            total += v
    return total


@_inline
def _pick(ok, op, c, u):
    tot = 0.0
    for i in range(c):
        tot += op[i]
    target = u * tot
    acc = 0.0
    for i in range(c):
        acc += op[i]
        if acc > target:
            return ok[i]
    return ok[c - 1]


@_jit
def _step(I, F, vals, u, ok, op, st):
    """Sample the intermediates and the next state of the row vals (cur and action set); (ok, reward)."""
    ns = I[H_NS]
    nv = I[H_NI] + ns
    for j in range(ns, ns + nv):
        vals[j] = 0
    for pos in range(nv):
        c = _dist(I, F, pos, vals, ok, op, st)
        if c >= DEFAULT:
            c -= DEFAULT
        if c <= 0:
            return False, 0.0
        vals[ns + pos] = _pick(ok, op, c, u[pos])
    return True, _reward(I, F, I[H_REW], vals, st)


@_inline
def _set_row(I, vals, cur, act):
    ns = I[H_NS]
    for j in range(ns):
        vals[j] = cur[j]
    base = 2 * ns + I[H_NI]
    for j in range(act.size):
        vals[base + j] = act[j]


@_jit
def step_one(I, F, cur, act, u, W, FW):
    """One state's successor into W[NS+NI:2NS+NI], its reward into FW[-1]; -1 when in error."""
    nvals = I[H_NVALS]
    k = (W.size - nvals)
    vals = W[:nvals]
    ok = W[nvals:]
    op = FW[:k]
    st = FW[k:FW.size - 1]
    _set_row(I, vals, cur, act)
    good, r = _step(I, F, vals, u, ok, op, st)
    if not good:
        return -1
    FW[FW.size - 1] = r
    return 0


@_jit
def step_rows(I, F, K, S, states, actions, assign, u, nxt_out, itm_out, rew_out):
    """Sample every row's successor (u: (NV, n) uniforms); -1, or the first row in error."""
    ns = I[H_NS]
    ni = I[H_NI]
    vals = np.zeros(I[H_NVALS], np.int64)
    ok = np.empty(K, np.int64)
    op = np.empty(K)
    st = np.empty(S)
    ur = np.empty(ns + ni)
    for r in range(states.shape[0]):
        for pos in range(ns + ni):
            ur[pos] = u[pos, r]
        _set_row(I, vals, states[r], assign[actions[r]])
        good, rew = _step(I, F, vals, ur, ok, op, st)
        if not good:
            return r
        for j in range(ni):
            itm_out[r, j] = vals[ns + j]
        for j in range(ns):
            nxt_out[r, j] = vals[ns + ni + j]
        rew_out[r] = rew
    return -1


@_jit
def _applicable(I, F, vals, out, st):
    pre = I[H_PRE]
    for a in range(out.size):
        out[a] = _eval(I, F, I[pre + a], vals, st, st) != 0.0


@_jit
def applicable_one(I, F, S, cur, out):
    vals = np.zeros(I[H_NVALS], np.int64)
    st = np.empty(S)
    for j in range(I[H_NS]):
        vals[j] = cur[j]
    _applicable(I, F, vals, out, st)
    return 0


@_jit
def applicable_rows(I, F, S, states, out):
    vals = np.zeros(I[H_NVALS], np.int64)
    st = np.empty(S)
    for r in range(states.shape[0]):
        for j in range(I[H_NS]):
            vals[j] = states[r, j]
        _applicable(I, F, vals, out[r], st)
    return 0


@_jit
def terminal_rows(I, F, S, states, term, trew):
    vals = np.zeros(I[H_NVALS], np.int64)
    st = np.empty(S)
    for r in range(states.shape[0]):
        for j in range(I[H_NS]):
            vals[j] = states[r, j]
        t = _eval(I, F, I[H_TERM], vals, st, st) != 0.0
        term[r] = t
        if t:
            trew[r] = _reward(I, F, I[H_TREW], vals, st)
    return 0


@_jit
def expand_rows(I, F, K, S, states, act, need_rew, lo, hi, out_rows, out_src, out_p, rsum, hits, maxb):
    """Every successor branch of rows lo..hi under one action, depth first (drivers.expand_rows)."""
    NS = I[H_NS]
    NI = I[H_NI]
    NV = NS + NI
    cap = out_rows.shape[0]
    vals = np.zeros(I[H_NVALS], np.int64)
    st = np.empty(S)
    okb = np.empty((max(NV, 1), K), np.int64)
    opb = np.empty((max(NV, 1), K))
    cnt = np.zeros(max(NV, 1), np.int64)
    idx = np.zeros(max(NV, 1), np.int64)
    probs = np.ones(max(NV, 1) + 1)
    rowhits = np.zeros(max(NV, 1), np.int64)
    base = 2 * NS + NI
    for j in range(act.size):
        vals[base + j] = act[j]
    nb = 0
    for r in range(lo, hi):
        start = nb
        rowhits[:] = 0
        for j in range(NS):
            vals[j] = states[r, j]
        for j in range(NS, NS + NV):
            vals[j] = 0
        rs = 0.0
        status = {OK}
        if NV == 0:
            if nb >= cap:
                return r, start, {FULL}
            out_src[nb] = r
            out_p[nb] = 1.0
            if need_rew:
                rs += _reward(I, F, I[H_REW], vals, st)
            nb += 1
        else:
            depth = 0
            probs[0] = 1.0
            fresh = True
            while depth >= 0:
                if fresh:
                    c = _dist(I, F, depth, vals, okb[depth], opb[depth], st)
                    if c < 0:
                        status = {ERROR}
                        break
                    if c >= DEFAULT:
                        rowhits[depth] += 1
                        c -= DEFAULT
                    cnt[depth] = c
                    idx[depth] = 0
                    fresh = False
                i = idx[depth]
                if i >= cnt[depth]:
                    depth -= 1
                    if depth >= 0:
                        idx[depth] += 1
                    continue
                vals[NS + depth] = okb[depth, i]
                p = probs[depth] * opb[depth, i]
                if depth + 1 == NV:
                    if nb - start >= maxb:
                        status = {TOO_MANY}
                        break
                    if nb >= cap:
                        status = {FULL}
                        break
                    for j in range(NS):
                        out_rows[nb, j] = vals[NS + NI + j]
                    out_src[nb] = r
                    out_p[nb] = p
                    if need_rew:
                        rs += p * _reward(I, F, I[H_REW], vals, st)
                    nb += 1
                    idx[depth] += 1
                else:
                    depth += 1
                    probs[depth] = p
                    fresh = True
        if status != {OK}:
            return r, start, status
        if not need_rew:
            for j in range(NS, NS + NV):
                vals[j] = 0
            rs = _reward(I, F, I[H_REW], vals, st)
        rsum[r - lo] = rs
        for j in range(NV):
            hits[j] += rowhits[j]
    return hi, nb, {OK}
'''


def source() -> str:
    names = {k: getattr(T, k) for k in dir(T) if k.isupper() and isinstance(getattr(T, k), int)}
    names.update(DEFAULT=DEFAULT, ERR_DOMAIN=ERR_DOMAIN, ERR_PROB=ERR_PROB, ERR_SUM=ERR_SUM, ERR_NORULE=ERR_NORULE,
                 OK=OK, FULL=FULL, ERROR=ERROR, TOO_MANY=TOO_MANY)
    return SOURCE.format(**names)


_VM = None
LOAD_TIME = 0.0  # seconds the evaluator took to import and load (or compile) in this process


def evaluator():
    """The compiled evaluator's module (numba compiles it on the first call per machine, then loads it)."""
    global _VM, LOAD_TIME
    if _VM is None:
        t0 = time.perf_counter()
        module = load(source(), jit=True)
        _warm(module)
        _VM = module
        LOAD_TIME = time.perf_counter() - t0
    return _VM


def _warm(m) -> None:
    """Every entry compiled (or loaded from numba's cache) on a one-variable model."""
    from ...ir.expr import TRUE, Const
    from ...ir.model import (CPD, Action, Categorical, Default, DefaultKind, InitialState, Model, Outcome, Reward,
                             RewardMode, RewardTerm, Rule, Variable, VarType)

    tiny = Model(name="vm-warm", language="ir", state_vars=(Variable("x", (False, True), VarType.BOOL),),
                 action_vars=(Variable("action", ("a",), VarType.ENUM),), actions=(Action("a", (0,), TRUE),),
                 next_cpds=(CPD((Rule(TRUE, Categorical((Outcome(Const(1.0), Const(True)),))),),
                                Default(DefaultKind.PERSIST)),),
                 reward=Reward(RewardMode.ADDITIVE, (RewardTerm(TRUE, Const(1.0)),)),
                 initial=(InitialState(1.0, (False,)),), discount=0.9, horizon=2)
    VmModule(T.translate(tiny), np.zeros((1, 2), np.int64), m).warm()


class VmModule:
    """A model's tables behind the functions of a generated scalar module (:mod:`.drivers`)."""

    def __init__(self, program: T.Program, assign: np.ndarray, module=None):
        self.program = program
        self.m = module if module is not None else evaluator()
        self.I, self.F = program.I, program.F
        self.K, self.S = program.max_outcomes, program.stack
        self.assign = assign
        self.W = np.zeros(program.n_vals + self.K, np.int64)
        self.FW = np.zeros(self.K + self.S + 1)
        ns, ni = program.n_next, program.n_interm
        self.nxt_view = self.W[ns + ni: 2 * ns + ni]

    def warm(self) -> None:
        p = self.program
        s = np.zeros((1, p.n_next), np.int64)
        self.applicable_rows(s, np.zeros((1, self.assign.shape[0]), np.bool_))
        self.applicable(s[0], np.zeros(self.assign.shape[0], np.bool_))
        self.terminal_rows(s, np.zeros(1, np.bool_), np.zeros(1))
        nv = p.n_interm + p.n_next
        self.step_rows(s, np.zeros(1, np.int64), self.assign, np.zeros((nv, 1)), np.zeros((1, p.n_next), np.int64),
                       np.zeros((1, p.n_interm), np.int64), np.zeros(1))
        self.m.step_one(self.I, self.F, s[0], self.assign[0], np.zeros(nv), self.W, self.FW)
        self.expand_rows(s, self.assign[0], False, 0, 1, np.zeros((1, p.n_next), np.int64), np.zeros(1, np.int64),
                         np.zeros(1), np.zeros(1), np.zeros(nv, np.int64), 1)
        self.expand_rows(s, self.assign[0], True, 0, 1, np.zeros((1, p.n_next), np.int64), np.zeros(1, np.int64),
                         np.zeros(1), np.zeros(1), np.zeros(nv, np.int64), 1)

    # the generated module's functions (drivers.SCALAR), same arguments

    def applicable_rows(self, states, out):
        return self.m.applicable_rows(self.I, self.F, self.S, states, out)

    def applicable(self, state, out):
        return self.m.applicable_one(self.I, self.F, self.S, np.ascontiguousarray(state, dtype=np.int64), out)

    def terminal_rows(self, states, term, trew):
        return self.m.terminal_rows(self.I, self.F, self.S, states, term, trew)

    def step_rows(self, states, actions, assign, u, nxt_out, itm_out, rew_out):
        return self.m.step_rows(self.I, self.F, self.K, self.S, states, actions, assign, u, nxt_out, itm_out, rew_out)

    def expand_rows(self, states, act, need_rew, lo, hi, out_rows, out_src, out_p, rsum, hits, maxb):
        return self.m.expand_rows(self.I, self.F, self.K, self.S, states, act, bool(need_rew), lo, hi, out_rows,
                                  out_src, out_p, rsum, hits, maxb)

    def step1(self, state, act, u):
        """One state's successor (a view the next call overwrites) and reward; None when in error."""
        if self.m.step_one(self.I, self.F, state, act, u, self.W, self.FW) < 0:
            return None
        return self.nxt_view, float(self.FW[-1])
