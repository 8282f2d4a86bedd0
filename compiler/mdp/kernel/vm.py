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
from .load import available, is_cached, load

VSOURCE = '''

# --- the column form: one instruction over a chunk of rows (the batched step) -------------


@_hot
def _veval(I, F, e, vals, st, pb, n):
    """Expression e (jump-free code) over rows 0..n-1 of vals (NVALS, R): its values in st[0, :n]."""
    q = I[H_EXPRS] + 2 * e
    p = I[q]
    end = I[q + 1]
    sp = -1
    while p < end:
        op = I[p]
        a = I[p + 1]
        b = I[p + 2]
        if op == {OP_BOOLREF} or op == {OP_EQK}:
            sp += 1
            col = vals[a]
            out = st[sp]
            for r in range(n):
                out[r] = 1.0 if col[r] == b else 0.0
        elif op == {OP_CONST}:
            sp += 1
            v = F[a]
            out = st[sp]
            for r in range(n):
                out[r] = v
        elif op == {OP_ANDV} or op == {OP_ANDNV} or op == {OP_ORV} or op == {OP_ORNV}:
            col = vals[a]
            out = st[sp]
            if op == {OP_ANDV}:
                for r in range(n):
                    out[r] = 1.0 if ((out[r] != 0.0) & (col[r] == b)) else 0.0
            elif op == {OP_ANDNV}:
                for r in range(n):
                    out[r] = 1.0 if ((out[r] != 0.0) & (col[r] != b)) else 0.0
            elif op == {OP_ORV}:
                for r in range(n):
                    out[r] = 1.0 if ((out[r] != 0.0) | (col[r] == b)) else 0.0
            else:
                for r in range(n):
                    out[r] = 1.0 if ((out[r] != 0.0) | (col[r] != b)) else 0.0
        elif op == {OP_ADDB}:
            col = vals[a]
            out = st[sp]
            for r in range(n):
                out[r] = out[r] + (1.0 if col[r] == b else 0.0)
        elif op == {OP_SUMB}:
            sp += 1
            out = st[sp]
            col = vals[I[a]]
            k = I[a + 1]
            for r in range(n):
                out[r] = 1.0 if col[r] == k else 0.0
            for i in range(1, b):
                col = vals[I[a + 2 * i]]
                k = I[a + 2 * i + 1]
                for r in range(n):
                    out[r] = out[r] + (1.0 if col[r] == k else 0.0)
        elif op == {OP_ADDK}:
            v = F[a]
            out = st[sp]
            for r in range(n):
                out[r] = out[r] + v
        elif op == {OP_MULK}:
            v = F[a]
            out = st[sp]
            for r in range(n):
                out[r] = out[r] * v
        elif op == {OP_DIVK}:
            v = F[a]
            out = st[sp]
            for r in range(n):
                out[r] = out[r] / v
        elif op == {OP_SUBK}:
            v = F[a]
            out = st[sp]
            for r in range(n):
                out[r] = out[r] - v
        elif op == {OP_RSUBK}:
            v = F[a]
            out = st[sp]
            for r in range(n):
                out[r] = v - out[r]
        elif op == {OP_RDIVK}:
            v = F[a]
            out = st[sp]
            for r in range(n):
                out[r] = v / out[r]
        elif op == {OP_CODEREF}:
            sp += 1
            col = vals[a]
            out = st[sp]
            for r in range(n):
                out[r] = F[b + col[r]]
        elif op == {OP_LOADP}:
            sp += 1
            src = pb[a]
            out = st[sp]
            for r in range(n):
                out[r] = src[r]
        elif op == {OP_VARN}:
            sp += 1
            col = vals[a]
            out = st[sp]
            for r in range(n):
                out[r] = 1.0 if col[r] != b else 0.0
        elif op == {OP_NEK}:
            sp += 1
            c = I[p + 3]
            col = vals[a]
            out = st[sp]
            for r in range(n):
                v = col[r]
                out[r] = 1.0 if (v != b and v != c) else 0.0
        elif op == {OP_DEFINED}:
            sp += 1
            col = vals[a]
            out = st[sp]
            for r in range(n):
                out[r] = 1.0 if col[r] != b else 0.0
        elif op == {OP_NOT}:
            out = st[sp]
            for r in range(n):
                out[r] = 1.0 if out[r] == 0.0 else 0.0
        elif op == {OP_TRUTH}:
            out = st[sp]
            for r in range(n):
                x = out[r]
                out[r] = 1.0 if (x == x and x != 0.0) else 0.0
        elif op == {OP_NEG}:
            out = st[sp]
            for r in range(n):
                out[r] = -out[r]
        elif op == {OP_CALL1}:
            out = st[sp]
            for r in range(n):
                out[r] = _call1(a, out[r])
        elif op == {OP_DEFK}:
            out = st[sp]
            if a == 0:
                for r in range(n):
                    out[r] = 1.0
            elif a == 1:
                for r in range(n):
                    x = out[r]
                    out[r] = 1.0 if x == x else 0.0
            else:
                for r in range(n):
                    out[r] = 1.0 if out[r] >= 0 else 0.0
        elif op == {OP_LTK} or op == {OP_LEK} or op == {OP_GTK} or op == {OP_GEK} or op == {OP_EQF} or op == {OP_NENK}:
            y = F[a]
            out = st[sp]
            if op == {OP_LTK}:  # a loop each (the test of op inside one loop kept it scalar)
                for r in range(n):
                    out[r] = 1.0 if out[r] < y else 0.0
            elif op == {OP_LEK}:
                for r in range(n):
                    out[r] = 1.0 if out[r] <= y else 0.0
            elif op == {OP_GTK}:
                for r in range(n):
                    out[r] = 1.0 if out[r] > y else 0.0
            elif op == {OP_GEK}:
                for r in range(n):
                    out[r] = 1.0 if out[r] >= y else 0.0
            elif op == {OP_EQF}:
                for r in range(n):
                    out[r] = 1.0 if out[r] == y else 0.0
            else:
                for r in range(n):
                    x = out[r]
                    out[r] = 1.0 if ((x != y) & (x == x) & (y == y)) else 0.0
        elif op == {OP_SELECT}:
            c = st[sp - 2]
            t = st[sp - 1]
            f = st[sp]
            for r in range(n):
                c[r] = t[r] if c[r] != 0.0 else f[r]
            sp -= 2
        else:  # a binary operation: st[sp - 1] op st[sp]
            x = st[sp - 1]
            y = st[sp]
            sp -= 1
            if op == {OP_ADD}:
                for r in range(n):
                    x[r] = x[r] + y[r]
            elif op == {OP_MUL}:
                for r in range(n):
                    x[r] = x[r] * y[r]
            elif op == {OP_SUB}:
                for r in range(n):
                    x[r] = x[r] - y[r]
            elif op == {OP_DIV}:
                for r in range(n):
                    x[r] = x[r] / y[r]
            elif op == {OP_AND2}:
                for r in range(n):
                    x[r] = 1.0 if (x[r] != 0.0 and y[r] != 0.0) else 0.0
            elif op == {OP_OR2}:
                for r in range(n):
                    x[r] = 1.0 if (x[r] != 0.0 or y[r] != 0.0) else 0.0
            elif op == {OP_LT}:  # the comparisons a loop each, as _binary computes them
                for r in range(n):
                    x[r] = 1.0 if x[r] < y[r] else 0.0
            elif op == {OP_LE}:
                for r in range(n):
                    x[r] = 1.0 if x[r] <= y[r] else 0.0
            elif op == {OP_GT}:
                for r in range(n):
                    x[r] = 1.0 if x[r] > y[r] else 0.0
            elif op == {OP_GE}:
                for r in range(n):
                    x[r] = 1.0 if x[r] >= y[r] else 0.0
            elif op == {OP_EQ}:
                for r in range(n):
                    x[r] = 1.0 if x[r] == y[r] else 0.0
            elif op == {OP_NE}:
                for r in range(n):
                    x[r] = 1.0 if x[r] != y[r] else 0.0
            else:
                for r in range(n):
                    x[r] = _binary(op, x[r], y[r])
        p += 4


@_hot
def _binary(op, x, y):
    if op == {OP_LT}:
        return 1.0 if x < y else 0.0
    if op == {OP_LE}:
        return 1.0 if x <= y else 0.0
    if op == {OP_GT}:
        return 1.0 if x > y else 0.0
    if op == {OP_GE}:
        return 1.0 if x >= y else 0.0
    if op == {OP_EQ}:
        return 1.0 if x == y else 0.0
    if op == {OP_NEN}:
        return 1.0 if (x != y and x == x and y == y) else 0.0
    if op == {OP_NE}:
        return 1.0 if x != y else 0.0
    if op == {OP_SYMEQ}:
        return 1.0 if (x == y and x >= 0 and y >= 0) else 0.0
    if op == {OP_SYMNE}:
        return 1.0 if (x != y and x >= 0 and y >= 0) else 0.0
    if op == {OP_MIN}:
        return np.minimum(x, y)
    if op == {OP_MAX}:
        return np.maximum(x, y)
    if op == {OP_POW}:
        return np.power(x, y)
    if op == {OP_MOD}:
        return np.mod(x, y)
    if op == {OP_FDIV}:
        return np.floor_divide(x, y)
    return np.log(x) / np.log(y)


@_hot
def _vtest(I, F, q, e, vals, st, n, todo, hit):
    """Rows (among todo) whose condition holds into hit; whether any does. q: the test's (kind, a, b)."""
    t = I[q]
    a = I[q + 1]
    b = I[q + 2]
    anyhit = False
    nhit = 0
    if t == {TEST_CONST}:
        on = a != 0
        for r in range(n):
            h = todo[r] & on
            hit[r] = h
            nhit += h
        return nhit > 0
    if t == {TEST_VAR} or t == {TEST_NVAR}:
        col = vals[a]
        eq = t == {TEST_VAR}
        for r in range(n):
            h = todo[r] & ((col[r] == b) == eq)
            hit[r] = h
            nhit += h
        return nhit > 0
    _veval(I, F, e, vals, st, st, n)
    res = st[0]
    for r in range(n):
        h = todo[r] & (res[r] != 0.0)
        hit[r] = h
        nhit += h
    return nhit > 0


@_hot
def _vhit(I, F, q, e, vals, st, n, todo, hit):
    """Rows among todo whose condition holds into hit, and out of todo; how many. q: the test's (kind, a, b)."""
    t = I[q]
    a = I[q + 1]
    b = I[q + 2]
    nhit = 0
    if t == {TEST_CONST}:
        if a == 0:
            return 0
        for r in range(n):
            h = todo[r]
            hit[r] = h
            todo[r] = False
            nhit += h
        return nhit
    if t == {TEST_VAR} or t == {TEST_NVAR}:
        col = vals[a]
        eq = t == {TEST_VAR}
        for r in range(n):
            d = todo[r]
            h = d & ((col[r] == b) == eq)
            hit[r] = h
            todo[r] = d & (not h)
            nhit += h
        return nhit
    _veval(I, F, e, vals, st, st, n)
    res = st[0]
    for r in range(n):
        d = todo[r]
        h = d & (res[r] != 0.0)
        hit[r] = h
        todo[r] = d & (not h)
        nhit += h
    return nhit


@_hot
def _vdraw(I, F, pos, vals, st, n, todo, hit, tk, tp, uu, out):
    """Variable pos over rows 0..n-1 drawn into out: per rule one pass of its outcomes and the draw from uu
    (as step_rows' _pick draws from the outcomes of positive probability); -1, or a row in error."""
    c = I[H_CPDS] + {CPD_WIDTH} * pos
    first = I[c]
    for r in range(n):
        todo[r] = True
    left = n
    for i in range(I[c + 1]):
        if left == 0:
            break
        q = first + {RULE_WIDTH} * i
        nh = _vhit(I, F, q + 4, I[q], vals, st, n, todo, hit)
        if nh == 0:
            continue
        left -= nh
        nout = I[q + 2]
        o = I[q + 3]
        if I[q + 1] == {RULE_CONST}:
            if nout == 0:
                for r in range(n):
                    if hit[r]:
                        return r
            if nout == 1:
                k0 = I[o]
                for r in range(n):
                    out[r] = k0 if hit[r] else out[r]
                continue
            if nout == 2:
                k0 = I[o]
                k1 = I[o + 2]
                p0 = F[I[o + 1]]
                s = p0 + F[I[o + 3]]
                for r in range(n):
                    v = k0 if p0 > uu[r] * s else k1
                    out[r] = v if hit[r] else out[r]
                continue
            tot = 0.0
            for j in range(nout):
                tot += F[I[o + 2 * j + 1]]
            for r in range(n):
                if hit[r]:
                    target = uu[r] * tot
                    acc = 0.0
                    v = I[o + 2 * (nout - 1)]
                    for j in range(nout):
                        acc += F[I[o + 2 * j + 1]]
                        if acc > target:
                            v = I[o + 2 * j]
                            break
                    out[r] = v
            continue
        if nout == 1:  # one computed outcome: its probability must be 1 (as _finish checks), selects per row
            mode = I[o]
            kr = tk[0]
            if mode == {VAL_CONST}:
                k = I[o + 1]
                for r in range(n):
                    kr[r] = k
            else:
                _veval(I, F, I[o + 3], vals, st, tp, n)
                res = st[0]
                a = I[o + 1]
                b = I[o + 2]
                if mode == {VAL_BOOL}:
                    for r in range(n):
                        v = res[r]
                        kr[r] = -1 if v != v else (a if v != 0 else b)
                else:
                    for r in range(n):
                        kr[r] = _index(I, F, mode, a, b, res[r]) if hit[r] else 0
            _veval(I, F, I[o + 4], vals, st, tp, n)
            res = st[0]
            nbad = 0
            for r in range(n):
                h = hit[r]
                k = kr[r]
                nbad += h & ((not abs(res[r] - 1.0) <= 1e-9) | (k < 0))
                out[r] = k if h else out[r]
            if nbad:
                for r in range(n):
                    if hit[r] and ((not abs(res[r] - 1.0) <= 1e-9) or kr[r] < 0):
                        return r
            continue
        for j in range(nout):
            w = o + {OUT_WIDTH} * j
            mode = I[w]
            kr = tk[j]
            if mode == {VAL_CONST}:
                k = I[w + 1]
                for r in range(n):
                    kr[r] = k
            else:
                _veval(I, F, I[w + 3], vals, st, tp, n)
                res = st[0]
                a = I[w + 1]
                b = I[w + 2]
                for r in range(n):
                    if hit[r]:
                        kr[r] = _index(I, F, mode, a, b, res[r])
            _veval(I, F, I[w + 4], vals, st, tp, n)
            res = st[0]
            pr = tp[j]
            for r in range(n):
                pr[r] = res[r]
        if nout == 2:  # two computed outcomes (a Bernoulli): checked and drawn with selects, no branch per row
            k0s = tk[0]
            k1s = tk[1]
            p0s = tp[0]
            p1s = tp[1]
            nbad = 0
            for r in range(n):
                h = hit[r]
                k0 = k0s[r]
                k1 = k1s[r]
                p0 = p0s[r]
                p1 = p1s[r]
                bad = ((p0 != 0) & (k0 < 0)) | ((p1 != 0) & (k1 < 0)) | (not p0 >= -1e-12) | (not p1 >= -1e-12)
                bad = bad | (not abs(p0 + p1 - 1.0) <= 1e-9)
                nbad += h & bad
                # of the outcomes of positive probability: the first unless both are and the draw passes it
                v = k0 if ((p0 > 0) & ((not p1 > 0) | (p0 > uu[r] * (p0 + p1)))) else k1
                out[r] = v if h else out[r]
            if nbad:
                for r in range(n):
                    if hit[r]:
                        p0 = p0s[r]
                        p1 = p1s[r]
                        if (p0 != 0 and k0s[r] < 0) or (p1 != 0 and k1s[r] < 0) or not p0 >= -1e-12 or not p1 >= -1e-12:
                            return r
                        if not abs(p0 + p1 - 1.0) <= 1e-9:
                            return r
            continue
        for r in range(n):
            if not hit[r]:
                continue
            tot = 0.0
            for j in range(nout):
                pj = tp[j, r]
                if pj != 0 and tk[j, r] < 0:
                    return r
                if pj < -1e-12 or pj != pj:
                    return r
                tot += pj
            if abs(tot - 1.0) > 1e-9:
                return r
            m = 0
            pos_tot = 0.0  # the positive ones' sum, in order: the draw's scale
            for j in range(nout):
                if tp[j, r] > 0:
                    pos_tot += tp[j, r]
                    m += 1
            if m == 0:
                return r
            target = uu[r] * pos_tot
            acc = 0.0
            v = -1
            for j in range(nout):
                pj = tp[j, r]
                if pj > 0:
                    v = tk[j, r]
                    acc += pj
                    if acc > target:
                        break
            out[r] = v
    if left > 0:
        kind = I[c + 2]
        arg = I[c + 3]
        if kind == {DEF_ERROR}:
            for r in range(n):
                if todo[r]:
                    return r
        if kind == {DEF_PERSIST}:
            col = vals[arg]
            for r in range(n):
                out[r] = col[r] if todo[r] else out[r]
        else:
            for r in range(n):
                out[r] = arg if todo[r] else out[r]
    return -1


@_hot
def _vreward(I, F, off, vals, st, n, todo, hit, total):
    first = I[off] == {MODE_FIRST}
    for r in range(n):
        total[r] = 0.0
        todo[r] = True
    for i in range(I[off + 1]):
        q = off + 2 + {TERM_WIDTH} * i
        if not first and I[q + 5] == 1:  # an additive constant term: one select per row, no masks
            v = F[I[q + 6]]
            t = I[q + 2]
            a = I[q + 3]
            b = I[q + 4]
            if t == {TEST_CONST}:
                if a != 0:
                    for r in range(n):
                        total[r] += v
            elif t == {TEST_VAR} or t == {TEST_NVAR}:
                col = vals[a]
                eq = t == {TEST_VAR}
                for r in range(n):
                    total[r] += v if (col[r] == b) == eq else 0.0
            else:
                _veval(I, F, I[q], vals, st, st, n)
                res = st[0]
                for r in range(n):
                    total[r] += v if res[r] != 0.0 else 0.0
            continue
        if not _vtest(I, F, q + 2, I[q], vals, st, n, todo, hit):
            continue
        if I[q + 5] == 1:
            v = F[I[q + 6]]
            for r in range(n):
                if hit[r]:
                    if first:
                        total[r] = v
                        todo[r] = False
                    else:
                        total[r] += v
        else:
            _veval(I, F, I[q + 1], vals, st, st, n)
            res = st[0]
            for r in range(n):
                if hit[r]:
                    if first:
                        total[r] = res[r]
                        todo[r] = False
                    else:
                        total[r] += res[r]
        if not first:
            for r in range(n):
                todo[r] = True


# rows of a chunk; a column's buffer is PAD longer, so that the columns of a row sit 4160 bytes apart, not 4096:
# at a power-of-two stride the transposes of the states in and out of the chunk's columns hit the same few
# sets of the L1 cache (the batched step took 1.5-2.2x as long)
CHUNK = 512
PAD = 8


@_jit
def vstep_rows(I, F, K, D, states, actions, assign, u, nxt_out, itm_out, rew_out):
    """step_rows on the column form: chunks of rows, each instruction over a whole chunk."""
    R = CHUNK
    N = states.shape[0]
    ns = I[H_NS]
    ni = I[H_NI]
    nv = ns + ni
    base = 2 * ns + ni
    na1 = assign.shape[1]
    vals = np.zeros((I[H_NVALS], R + PAD), np.int64)
    st = np.empty((D, R + PAD))
    tk = np.empty((K, R + PAD), np.int64)
    tp = np.empty((K, R + PAD))
    todo = np.empty(R, np.bool_)
    hit = np.empty(R, np.bool_)
    rew = np.empty(R)
    val = np.zeros(R, np.int64)
    for lo in range(0, N, R):
        n = min(R, N - lo)
        for r in range(n):
            for j in range(ns):
                vals[j, r] = states[lo + r, j]
            a = actions[lo + r]
            for j in range(na1):
                vals[base + j, r] = assign[a, j]
        for j in range(ns, ns + nv):
            for r in range(n):
                vals[j, r] = 0
        for pos in range(nv):
            bad = _vdraw(I, F, pos, vals, st, n, todo, hit, tk, tp, u[pos, lo:lo + n], val)
            if bad >= 0:
                return lo + bad
            out = vals[ns + pos]
            for r in range(n):
                out[r] = val[r]
        _vreward(I, F, I[H_REW], vals, st, n, todo, hit, rew)
        for r in range(n):
            for j in range(ni):
                itm_out[lo + r, j] = vals[ns + j, r]
            for j in range(ns):
                nxt_out[lo + r, j] = vals[ns + ni + j, r]
            rew_out[lo + r] = rew[r]
    return -1

'''

PCG_SOURCE = """

# --- numpy's PCG64 doubles (the batched step's uniforms: :mod:`.uniforms`) -------------------------

from llvmlite import ir as _ir
from numba.core import types as _types
from numba.extending import intrinsic as _intrinsic


@_intrinsic
def _pcg_step(typingctx, sh, sl, mh, ml, ih, il):
    \"\"\"(s * m + i) mod 2**128, each as its 64-bit halves (high, low): the result's halves.\"\"\"
    u64 = _types.uint64
    sig = _types.UniTuple(u64, 2)(u64, u64, u64, u64, u64, u64)

    def codegen(context, builder, signature, args):
        i128 = _ir.IntType(128)
        i64 = _ir.IntType(64)
        c64 = _ir.Constant(i128, 64)

        def wide(h, l):
            return builder.or_(builder.shl(builder.zext(h, i128), c64), builder.zext(l, i128))

        r = builder.add(builder.mul(wide(args[0], args[1]), wide(args[2], args[3])), wide(args[4], args[5]))
        return context.make_tuple(builder, signature.return_type,
                                  [builder.trunc(builder.lshr(r, c64), i64), builder.trunc(r, i64)])

    return sig, codegen


@_intrinsic
def _pcg_double(typingctx, sh, sl):
    \"\"\"numpy's PCG64 double of the state (high, low): the XSL-RR output's top 53 bits over 2**53.\"\"\"
    sig = _types.float64(_types.uint64, _types.uint64)

    def codegen(context, builder, signature, args):
        i64 = _ir.IntType(64)
        h, l = args
        x = builder.xor(h, l)
        rot = builder.lshr(h, _ir.Constant(i64, 58))
        left = builder.and_(builder.sub(_ir.Constant(i64, 0), rot), _ir.Constant(i64, 63))
        r = builder.or_(builder.lshr(x, rot), builder.shl(x, left))
        d = builder.sitofp(builder.lshr(r, _ir.Constant(i64, 11)), _ir.DoubleType())  # < 2**53: exact either way
        return builder.fmul(d, _ir.Constant(_ir.DoubleType(), 1.0 / 9007199254740992.0))

    return sig, codegen


@_hot
def pcg64_fill(key, out):
    \"\"\"out (1-D) filled as numpy's PCG64 ``random`` fills it, four interleaved lanes (no chain of multiplies
    from one draw to the next). key (uint64): the state, the increment, the multiplier, the four-step jump's
    multiplier and increment, each as (high, low); the state after, into key[0:2].\"\"\"
    n = out.size
    sh = key[0]
    sl = key[1]
    ih = key[2]
    il = key[3]
    mh = key[4]
    ml = key[5]
    jh = key[6]
    jl = key[7]
    kh = key[8]
    kl = key[9]
    m = n - n % 4
    if m > 0:
        ah, al = _pcg_step(sh, sl, mh, ml, ih, il)
        bh, bl = _pcg_step(ah, al, mh, ml, ih, il)
        ch, cl = _pcg_step(bh, bl, mh, ml, ih, il)
        dh, dl = _pcg_step(ch, cl, mh, ml, ih, il)
        for i in range(0, m, 4):
            out[i] = _pcg_double(ah, al)
            out[i + 1] = _pcg_double(bh, bl)
            out[i + 2] = _pcg_double(ch, cl)
            out[i + 3] = _pcg_double(dh, dl)
            sh = dh
            sl = dl
            ah, al = _pcg_step(ah, al, jh, jl, kh, kl)
            bh, bl = _pcg_step(bh, bl, jh, jl, kh, kl)
            ch, cl = _pcg_step(ch, cl, jh, jl, kh, kl)
            dh, dl = _pcg_step(dh, dl, jh, jl, kh, kl)
    for i in range(m, n):
        sh, sl = _pcg_step(sh, sl, mh, ml, ih, il)
        out[i] = _pcg_double(sh, sl)
    key[0] = sh
    key[1] = sl
    return 0
"""

SOURCE = '''
# the inner functions allocate nothing: compiled without numba's reference counting (no atomic
# increments and decrements of the arrays they are handed, at every call)
_hot = numba.njit(cache=True, nogil=True, error_model="numpy", _nrt=False)
_hot_inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always", _nrt=False)

H_NS, H_NI, H_NA, H_EXPRS, H_CPDS, H_PRE, H_TERM, H_REW, H_TREW, H_NVALS = {H_NS}, {H_NI}, {H_NA}, {H_EXPRS}, {H_CPDS}, {H_PRE}, {H_TERM}, {H_REW}, {H_TREW}, {H_NVALS}
H_ASSIGN, H_SPEC = {H_ASSIGN}, {H_SPEC}
DEFAULT = {DEFAULT}


@_hot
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


@_hot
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


@_hot_inline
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


@_hot_inline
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


@_hot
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
                elif mode == {VAL_NUMMAP}:
                    b = I[w + 2]
                    at = b + 1 + I[b]
                    ok[j] = I[at + 1 + vals[I[at]]]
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


@_hot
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


@_hot_inline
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


@_hot
def _decide(I, F, vals, u, ok, op, st, likely):
    """The intermediates and the next state of the row vals on the model's decision lists: drawn by u, or
    (likely) each variable's most likely value; (ok, reward)."""
    return _decide_lists(I, F, vals, u, ok, op, st, 0, I[H_REW], likely)


@_hot
def _decide_at(I, F, vals, u, ok, op, st, a, likely):
    """_decide under action a (its values set in vals): on that action's own decision lists and reward where
    the tables hold them (``translate(per_action=True)``: the rules its action tests rule out dropped, the
    others' tests of it left out, each list indexed by a variable), else on the model's; (ok, reward)."""
    spec = I[H_SPEC]
    return _decide_lists(I, F, vals, u, ok, op, st, _lists_of(I, a), I[spec + a] if spec != 0 else I[H_REW], likely)


@_hot
def _decide_lists(I, F, vals, u, ok, op, st, hdr, roff, likely):
    """_decide on the decision lists of header rows hdr + pos (:func:`_lists_of`) and the reward at roff."""
    ns = I[H_NS]
    nv = I[H_NI] + ns
    for j in range(ns, ns + nv):
        vals[j] = 0
    for pos in range(nv):
        c = _xdist(I, F, hdr + pos, vals, ok, op, st)
        if c >= DEFAULT:
            c -= DEFAULT
        if c <= 0:
            return False, 0.0
        vals[ns + pos] = _pick_likely(ok, op, c) if likely else _pick(ok, op, c, u[pos])
    return True, _reward(I, F, roff, vals, st)


@_hot_inline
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
    good, r = _decide(I, F, vals, u, ok, op, st, False)
    if not good:
        return -1
    FW[FW.size - 1] = r
    return 0


@_hot_inline
def _pick_likely(ok, op, c):
    """The value of largest total probability among c outcomes (ties: the smallest value index)."""
    best = -1.0
    bv = -1
    for i in range(c):
        v = ok[i]
        again = False
        for j in range(i):
            if ok[j] == v:
                again = True
                break
        if again:
            continue
        m = 0.0
        for j in range(i, c):
            if ok[j] == v:
                m += op[j]
        if m > best or (m == best and v < bv):
            best = m
            bv = v
    return bv


@_jit
def likely_rows(I, F, K, S, states, actions, assign, nxt_out, rew_out):
    """Every row's most likely successor and its reward; -1, or the first row in error."""
    ns = I[H_NS]
    ni = I[H_NI]
    vals = np.zeros(I[H_NVALS], np.int64)
    ok = np.empty(K, np.int64)
    op = np.empty(K)
    st = np.empty(S)
    for r in range(states.shape[0]):
        _set_row(I, vals, states[r], assign[actions[r]])
        good, rew = _decide_at(I, F, vals, op, ok, op, st, actions[r], True)  # (no draws: op stands in for u)
        if not good:
            return r
        for j in range(ns):
            nxt_out[r, j] = vals[ns + ni + j]
        rew_out[r] = rew
    return -1


@_hot
def _lists_of(I, a):
    """The first header row of action a's own decision lists where the tables hold them (rows (a + 1) * nv +
    pos, :func:`_decide_at`), else 0: the model's (the same outcomes, fewer rules scanned)."""
    if I[H_SPEC] == 0:
        return 0
    return (a + 1) * (I[H_NI] + I[H_NS])


@_hot
def _next_mass(I, F, vals, ok, op, st, hdr):
    """The probability of the next-state values set in vals, given the state, action and intermediates there
    (the decision lists from header row hdr on: :func:`_lists_of`)."""
    ns = I[H_NS]
    ni = I[H_NI]
    w = 1.0
    for j in range(ns):
        c = _xdist(I, F, hdr + ni + j, vals, ok, op, st)
        if c >= DEFAULT:
            c -= DEFAULT
        if c <= 0:
            return -1.0
        v = vals[ns + ni + j]
        m = 0.0
        for i in range(c):
            if ok[i] == v:
                m += op[i]
        w *= m
        if w == 0.0:
            return 0.0
    return w


@_hot
def _branch(I, F, pos, nlev, vals, okb, opb, cnt, idx, probs, st, walk):
    """The next leaf of a depth-first walk over the outcomes of the variables at positions pos[:nlev]: its
    probability, with the leaf's values set in vals; -1.0 when the walk is done, -2.0 on an error.

    walk[0] is the depth (start: 0), walk[1] 1 when the level's outcomes are still to compute (start: 1);
    probs[0] must be 1.0. A level left is reset to 0, as the interpreter's rows are before a variable is set.
    """
    ns = I[H_NS]
    depth = walk[0]
    fresh = walk[1]
    while depth >= 0:
        if fresh:
            c = _dist(I, F, pos[depth], vals, okb[depth], opb[depth], st)
            if c >= DEFAULT:
                c -= DEFAULT
            if c <= 0:
                return -2.0
            cnt[depth] = c
            idx[depth] = 0
            fresh = 0
        i = idx[depth]
        if i >= cnt[depth]:
            vals[ns + pos[depth]] = 0
            depth -= 1
            if depth >= 0:
                idx[depth] += 1
            continue
        vals[ns + pos[depth]] = okb[depth, i]
        p = probs[depth] * opb[depth, i]
        if depth + 1 == nlev:
            idx[depth] += 1
            walk[0] = depth
            walk[1] = 0
            return p
        depth += 1
        probs[depth] = p
        fresh = 1
    walk[0] = -1
    return -1.0


@_jit
def likelihood_rows(I, F, K, S, states, actions, assign, nxt, out):
    """p(nxt[r] | states[r], actions[r]) per row, summed over the intermediates' branches; -1, or the first row in error."""
    ns = I[H_NS]
    ni = I[H_NI]
    vals = np.zeros(I[H_NVALS], np.int64)
    st = np.empty(S)
    ok = np.empty(K, np.int64)
    op = np.empty(K)
    L = max(ni, 1)
    okb, opb = np.empty((L, K), np.int64), np.empty((L, K))
    cnt, idx, probs = np.zeros(L, np.int64), np.zeros(L, np.int64), np.ones(L + 1)
    pos = np.arange(L)
    walk = np.zeros(2, np.int64)
    for r in range(states.shape[0]):
        _set_row(I, vals, states[r], assign[actions[r]])
        for j in range(ni):
            vals[ns + j] = 0
        for j in range(ns):
            vals[ns + ni + j] = nxt[r, j]
        hdr = _lists_of(I, actions[r])
        if ni == 0:
            w = _next_mass(I, F, vals, ok, op, st, hdr)
            if w < 0:
                return r
            out[r] = w
            continue
        total = 0.0
        walk[0], walk[1], probs[0] = 0, 1, 1.0
        while True:
            p = _branch(I, F, pos, ni, vals, okb, opb, cnt, idx, probs, st, walk)
            if p == -1.0:
                break
            w = -1.0 if p < 0 else _next_mass(I, F, vals, ok, op, st, hdr)
            if w < 0:
                return r
            total += p * w
        out[r] = total
    return -1


@_jit
def expected_reward_rows(I, F, K, S, states, actions, assign, needed, out):
    """E[reward | states[r], actions[r]] per row, branching only on the positions in ``needed`` (ascending,
    interm first: the variables the reward reads and what they read); -1, or the first row in error."""
    ns = I[H_NS]
    nv = I[H_NI] + ns
    nn = needed.size
    vals = np.zeros(I[H_NVALS], np.int64)
    st = np.empty(S)
    L = max(nn, 1)
    okb, opb = np.empty((L, K), np.int64), np.empty((L, K))
    cnt, idx, probs = np.zeros(L, np.int64), np.zeros(L, np.int64), np.ones(L + 1)
    walk = np.zeros(2, np.int64)
    for r in range(states.shape[0]):
        _set_row(I, vals, states[r], assign[actions[r]])
        for j in range(ns, ns + nv):
            vals[j] = 0
        if nn == 0:
            out[r] = _reward(I, F, I[H_REW], vals, st)
            continue
        total = 0.0
        walk[0], walk[1], probs[0] = 0, 1, 1.0
        while True:
            p = _branch(I, F, needed, nn, vals, okb, opb, cnt, idx, probs, st, walk)
            if p == -1.0:
                break
            if p < 0:
                return r
            total += p * _reward(I, F, I[H_REW], vals, st)
        out[r] = total
    return -1


@_jit
def likelihood_matrix(I, F, K, S, cur, actions, assign, dst, per_k, out):
    """out[i, k] = p(dst[k] | cur, actions[i]) for a model without intermediates: first the variables that read
    no other's next value (each distribution computed once per action), then, per successor still possible
    (its values set), those that do (per_k[j]); -1, or the first action in error. (The product's order
    differs from the interpreter's: equal to rounding.)"""
    ns = I[H_NS]
    ni = I[H_NI]
    vals = np.zeros(I[H_NVALS], np.int64)
    st = np.empty(S)
    ok = np.empty(K, np.int64)
    op = np.empty(K)
    nk = dst.shape[0]
    for i in range(actions.size):
        _set_row(I, vals, cur, assign[actions[i]])
        hdr = _lists_of(I, actions[i])
        for k in range(nk):
            out[i, k] = 1.0
        for j in range(ns):
            if per_k[j] != 0:
                continue
            c = _xdist(I, F, hdr + j, vals, ok, op, st)
            if c >= DEFAULT:
                c -= DEFAULT
            if c <= 0:
                return i
            for k in range(nk):
                w = out[i, k]
                if w == 0.0:
                    continue
                v = dst[k, j]
                m = 0.0
                for q in range(c):
                    if ok[q] == v:
                        m += op[q]
                out[i, k] = w * m
        for k in range(nk):
            w = out[i, k]
            if w == 0.0:
                continue
            for jj in range(ns):
                vals[ns + ni + jj] = dst[k, jj]
            for j in range(ns):
                if per_k[j] == 0:
                    continue
                c = _xdist(I, F, hdr + j, vals, ok, op, st)
                if c >= DEFAULT:
                    c -= DEFAULT
                if c <= 0:
                    return i
                v = dst[k, j]
                m = 0.0
                for q in range(c):
                    if ok[q] == v:
                        m += op[q]
                w *= m
                if w == 0.0:
                    break
            out[i, k] = w
    return -1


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
        good, rew = _decide_at(I, F, vals, ur, ok, op, st, actions[r], False)
        if not good:
            return r
        for j in range(ni):
            itm_out[r, j] = vals[ns + j]
        for j in range(ns):
            nxt_out[r, j] = vals[ns + ni + j]
        rew_out[r] = rew
    return -1


@_hot
def _applicable(I, F, vals, out, st):
    for a in range(out.size):
        q = I[H_PRE] + {PRE_WIDTH} * a
        t = I[q + 1]
        if t == {TEST_CONST}:
            out[a] = I[q + 2] != 0
        elif t == {TEST_VAR}:
            out[a] = vals[I[q + 2]] == I[q + 3]
        elif t == {TEST_NVAR}:
            out[a] = vals[I[q + 2]] != I[q + 3]
        else:
            out[a] = _eval(I, F, I[q], vals, st, st) != 0.0


@_jit
def step_action(I, F, cur, a, u, W, FW):
    """step_one with action a's values read from I (rows appended at I[H_ASSIGN]), on its own decision lists
    where the tables hold them (_decide_at)."""
    w = I[H_NA] + 1
    off = I[H_ASSIGN] + a * w
    nvals = I[H_NVALS]
    k = (W.size - nvals)
    vals = W[:nvals]
    _set_row(I, vals, cur, I[off:off + w])
    good, r = _decide_at(I, F, vals, u, W[nvals:], FW[:k], FW[k:FW.size - 1], a, False)
    if not good:
        return -1
    FW[FW.size - 1] = r
    return 0


@_jit
def applicable_w(I, F, cur, out, W, FW):
    """applicable_one on the single-state entry's buffers (nothing allocated)."""
    vals = W[:I[H_NVALS]]
    for j in range(I[H_NS]):
        vals[j] = cur[j]
    _applicable(I, F, vals, out, FW)
    return 0


@_jit
def step_random(I, F, cur, ua, u, out, W, FW):
    """One step under a uniformly random applicable action (the ``int(ua * count)``-th): the action, -2 when
    none is applicable, -1 when the step is in error (successor and reward as step_one leaves them)."""
    vals = W[:I[H_NVALS]]
    for j in range(I[H_NS]):
        vals[j] = cur[j]
    _applicable(I, F, vals, out, FW)
    n = 0
    for a in range(out.size):
        if out[a]:
            n += 1
    if n == 0:
        return -2
    pick = int(ua * n)
    if pick >= n:
        pick = n - 1
    for a in range(out.size):
        if out[a]:
            if pick == 0:
                if step_action(I, F, cur, a, u, W, FW) < 0:
                    return -1
                return a
            pick -= 1
    return -2


@_jit
def walk_random(I, F, cur, key, u, out, W, FW):
    """step_random with its uniforms drawn in the call from numpy's PCG64 stream (key: pcg64_fill's), as
    ``rng.random()`` then ``rng.random(u.size - 1)`` draw them: u[0] the action's, u[1:] the step's."""
    pcg64_fill(key, u)
    return step_random(I, F, cur, u[0], u[1:], out, W, FW)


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


@_hot
def random_rows(I, F, states, u, out, vals, st, m):
    """A uniformly random applicable action per row (the ``int(u[r] * count)``-th in index order) into out;
    -1, or the first row where no action is applicable. ``vals``, ``st``, ``m`` (a mask): one row's buffers,
    handed in (nothing allocated, no reference counts per row)."""
    na = m.size
    ns = I[H_NS]
    fixed = True  # every precondition a constant: one mask for all rows
    for a in range(na):
        fixed = fixed and I[I[H_PRE] + {PRE_WIDTH} * a + 1] == {TEST_CONST}
    n = 0
    if fixed:
        _applicable(I, F, vals, m, st)
        for a in range(na):
            n += m[a]
    for r in range(states.shape[0]):
        if not fixed:
            for j in range(ns):
                vals[j] = states[r, j]
            _applicable(I, F, vals, m, st)
            n = 0
            for a in range(na):
                n += m[a]
        if n == 0:
            return r
        pick = min(int(u[r] * n), n - 1)
        if n == na:
            out[r] = pick
            continue
        for a in range(na):
            if m[a]:
                if pick == 0:
                    out[r] = a
                    break
                pick -= 1
    return -1


@_jit
def dense_ids(table, keys, count, ids, fresh):
    """The flat builder's dense state index in one pass: ids[i] the state id of keys[i] (table holds id + 1, 0
    for a key not met), a key met first here getting the next id (count, count + 1, ...) and joining fresh, in
    order of first appearance. Returns the number of fresh keys."""
    nf = 0
    for i in range(keys.shape[0]):
        k = keys[i]
        t = table[k]
        if t == 0:
            count += 1
            table[k] = count
            fresh[nf] = k
            nf += 1
            t = count
        ids[i] = t - 1
    return nf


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
def expand_rows(I, F, K, S, states, act, need_rew, lo, hi, keyed, mult, cbase, dep, roff, out_keys, out_rows, out_src,
                out_p, rsum, hits, maxb):
    """Every successor branch of rows lo..hi under one action, depth first (drivers.expand_rows).

    The decision list of the variable at depth d is header row cbase + d (the tables of
    ``translate(per_action=True)``: the action's own lists), the reward's at roff; dep: the action's
    table of what reads what (``Program.branch_dep``): a variable's outcomes are computed again only
    when a value it reads has changed since (or when it reads its own or a later position). ``keyed``: each next state
    is written as its packed key (the sum of its values times ``mult``) into out_keys, else its row
    into out_rows. Returns (next row, branches written, status)."""
    NV = I[H_NS] + I[H_NI]
    W = max(NV, 1)
    vals = np.zeros(I[H_NVALS], np.int64)
    st = np.empty(S)
    okb = np.empty((W, K), np.int64)
    opb = np.empty((W, K))
    work = np.zeros((8, W + 1), np.int64)  # cnt, idx, per-row default hits, memo, key prefix sums, levels
    probs = np.ones(W + 1)
    # the buffers live in this frame: the loop below runs without numba's reference counting
    return _expand(I, F, states, act, need_rew, lo, hi, keyed, mult, cbase, dep, roff, out_keys, out_rows, out_src,
                   out_p, rsum, hits, maxb, vals, st, okb, opb, work, probs)


@_jit
def expand_level(I, F, K, S, states, pair_rows, aptr, assign, need_rew, mult, deps, dptr, roffs, a0, p0, nb0,
                 out_keys, out_src, out_p, rsum, counts, hits, maxb):
    """Every successor branch of a BFS level's (state, action) pairs in one call, keyed (the flat builder's
    small levels: one call per action and batch cost more than their rows).

    Pairs are grouped by action: action a's are pair_rows[aptr[a]:aptr[a + 1]] (rows of ``states``, in
    order), expanded as :func:`expand_rows` does on the action's own tables (header rows (a + 1) * NV +
    pos, deps[dptr[a]:dptr[a + 1]] its branch_dep, roffs[a] its reward, need_rew[a] whether the reward
    reads a branch), from pair p0 of action a0 on, its branches written from nb0 on. Per pair: its
    expected reward (rsum) and branch count (counts); per action its default hits (hits[a], positions
    interm first). Returns (action, pair, branches written, status): FULL stops before the pair whose
    branches do not fit (the caller grows the buffers and resumes there), ERROR and TOO_MANY at the pair
    concerned, OK past the last."""
    NV = I[H_NS] + I[H_NI]
    NS = I[H_NS]
    W = max(NV, 1)
    vals = np.zeros(I[H_NVALS], np.int64)
    st = np.empty(S)
    okb = np.empty((W, K), np.int64)
    opb = np.empty((W, K))
    work = np.zeros((8, W + 1), np.int64)
    probs = np.ones(W + 1)
    sub = np.empty((max(pair_rows.size, 1), max(NS, 1)), np.int64)
    no_rows = np.zeros((1, max(NS, 1)), np.int64)
    nb = nb0
    A = aptr.size - 1
    for a in range(a0, A):
        lo = p0 if a == a0 else aptr[a]
        hi = aptr[a + 1]
        if lo >= hi:
            continue
        m = hi - lo
        for i in range(m):
            r = pair_rows[lo + i]
            for j in range(NS):
                sub[i, j] = states[r, j]
        r, n, status = _expand(I, F, sub[:m], assign[a], need_rew[a], 0, m, True, mult, (a + 1) * NV,
                               deps[dptr[a]:dptr[a + 1]], roffs[a], out_keys[nb:], no_rows, out_src[nb:],
                               out_p[nb:], rsum[lo:hi], hits[a], maxb, vals, st, okb, opb, work, probs)
        for b in range(nb, nb + n):
            counts[lo + out_src[b]] += 1
        nb += n
        if status != {OK}:
            return a, lo + r, nb, status
    return A, 0, nb, {OK}


@_hot
def _expand(I, F, states, act, need_rew, lo, hi, keyed, mult, cbase, dep, roff, out_keys, out_rows, out_src, out_p,
            rsum, hits, maxb, vals, st, okb, opb, work, probs):
    NS = I[H_NS]
    NI = I[H_NI]
    NV = NS + NI
    cnt = work[0]
    idx = work[1]
    rowhits = work[2]
    memo = work[3]
    kacc = work[4]
    apos = work[5]  # the positions whose lists have rules (or fail without one), in order: the branch tree's levels
    nvis = work[6]  # per level, its visits in this row
    after = work[7]  # per position, the first level past it (NA: none): a frame variable's visits are that level's
    cap = out_keys.shape[0] if keyed else out_rows.shape[0]
    base = 2 * NS + NI
    for j in range(act.size):
        vals[base + j] = act[j]
    # a variable whose list under this action has no rule takes its default (persists, or a constant): one
    # outcome, the same on every branch of a row, so it is set once per row and is no level of the tree
    NA = 0
    for j in range(NV):
        c = I[H_CPDS] + {CPD_WIDTH} * (cbase + j)
        if I[c + 1] != 0 or I[c + 2] == {DEF_ERROR}:
            apos[NA] = j
            NA += 1
    k = 0
    for j in range(NV):
        while k < NA and apos[k] <= j:
            k += 1
        after[j] = k
    nb = 0
    for r in range(lo, hi):
        start = nb
        for j in range(NV):
            rowhits[j] = 0
            memo[j] = -1
        for j in range(NS):
            vals[j] = states[r, j]
        for j in range(NS, NS + NV):
            vals[j] = 0
        key0 = 0
        k = 0
        for j in range(NV):  # the frame variables' values (they read the current state only)
            if k < NA and apos[k] == j:
                k += 1
                continue
            c = I[H_CPDS] + {CPD_WIDTH} * (cbase + j)
            v = vals[I[c + 3]] if I[c + 2] == {DEF_PERSIST} else I[c + 3]
            vals[NS + j] = v
            if j >= NI:
                key0 += v * mult[j - NI]
        for k in range(NA):
            nvis[k] = 0
        rs = 0.0
        status = {OK}
        if NA == 0:
            if nb >= cap:
                return r, start, {FULL}
            if keyed:
                out_keys[nb] = key0
            else:
                for j in range(NS):
                    out_rows[nb, j] = vals[NS + NI + j]
            out_src[nb] = r
            out_p[nb] = 1.0
            if need_rew:
                rs += _reward(I, F, roff, vals, st)
            nb += 1
        else:
            depth = 0
            probs[0] = 1.0
            kacc[0] = key0
            fresh = True
            last = NA - 1
            while depth >= 0:
                pos = apos[depth]
                if fresh:  # the variable at this level, on the branch so far
                    nvis[depth] += 1
                    if memo[pos] >= 0:  # what it read is unchanged since its last outcomes (okb, opb hold them)
                        c = memo[pos]
                    else:
                        c = _xdist(I, F, cbase + pos, vals, okb[depth], opb[depth], st)
                        if c < 0:
                            status = {ERROR}
                            break
                        if dep[pos] == 0:
                            memo[pos] = c
                    if c >= DEFAULT:
                        rowhits[pos] += 1
                        c -= DEFAULT
                    cnt[depth] = c
                    idx[depth] = 0
                    fresh = False
                i = idx[depth]
                if depth == last:  # the leaves under this prefix: every outcome of the last variable
                    c = cnt[depth]
                    if nb - start + c > maxb:
                        status = {TOO_MANY}
                        break
                    if nb + c > cap:
                        status = {FULL}
                        break
                    pp = probs[depth]
                    for i in range(c):
                        v = okb[depth, i]
                        vals[NS + pos] = v  # (no later variable reads it: nothing to mark stale)
                        p = pp * opb[depth, i]
                        if keyed:
                            if pos >= NI:
                                out_keys[nb] = kacc[depth] + v * mult[pos - NI]
                            else:
                                out_keys[nb] = kacc[depth]
                        else:
                            for j in range(NS):
                                out_rows[nb, j] = vals[NS + NI + j]
                        out_src[nb] = r
                        out_p[nb] = p
                        if need_rew:
                            rs += p * _reward(I, F, roff, vals, st)
                        nb += 1
                    # back to the deepest variable with an outcome left
                    depth -= 1
                    while depth >= 0 and idx[depth] + 1 >= cnt[depth]:
                        depth -= 1
                    if depth >= 0:
                        idx[depth] += 1
                    continue
                if i >= cnt[depth]:  # (a variable without outcomes: none under this prefix)
                    depth -= 1
                    while depth >= 0 and idx[depth] + 1 >= cnt[depth]:
                        depth -= 1
                    if depth >= 0:
                        idx[depth] += 1
                    continue
                v = okb[depth, i]
                if v != vals[NS + pos]:  # the variables that read this one are stale
                    for q in range(dep[NV + pos], dep[NV + pos + 1]):
                        memo[dep[2 * NV + 1 + q]] = -1
                    vals[NS + pos] = v
                p = probs[depth] * opb[depth, i]
                if pos >= NI:
                    kacc[depth + 1] = kacc[depth] + v * mult[pos - NI]
                else:
                    kacc[depth + 1] = kacc[depth]
                depth += 1
                probs[depth] = p
                fresh = True
        if status != {OK}:
            return r, start, status
        # a frame variable is visited (and takes its default) once per prefix reaching it: as often as the
        # first level past it, or once per branch of the row where none is
        k = 0
        for j in range(NV):
            if k < NA and apos[k] == j:
                k += 1
                continue
            rowhits[j] += nvis[after[j]] if after[j] < NA else nb - start
        if not need_rew:
            for j in range(NS, NS + NV):
                vals[j] = 0
            rs = _reward(I, F, roff, vals, st)
        rsum[r - lo] = rs
        for j in range(NV):
            hits[j] += rowhits[j]
    return hi, nb, {OK}


# the enumeration's decision lists: _dist's semantics, with its common cases inline (no rule: the default;
# an expression of one constant, one variable's value code, or that plus a constant) and a computed
# number's domain index by binary search in the sorted values (the first equal one, as _index's scan finds)

@_hot_inline
def _xdist(I, F, pos, vals, ok, op, st):
    c = I[H_CPDS] + {CPD_WIDTH} * pos
    if I[c + 1] == 0:
        kind = I[c + 2]
        if kind == {DEF_PERSIST}:
            ok[0] = vals[I[c + 3]]
        elif kind == {DEF_ERROR}:
            return {ERR_NORULE}
        else:
            ok[0] = I[c + 3]
        op[0] = 1.0
        return DEFAULT + 1
    return _xrules(I, F, c, vals, ok, op, st)


@_hot_inline
def _xrules(I, F, c, vals, ok, op, st):
    first = I[c]
    n = I[c + 1]
    ix = I[c + 4]  # the list's index by a state variable (tables._rule_index), or 0
    lo = 0
    if ix != 0:  # only the rules a row with that variable's value can fire, in their order
        at = ix + 2 + vals[I[ix]]
        lo = ix + I[at]
        n = I[at + 1] - I[at]
    for i in range(n):
        q = first + {RULE_WIDTH} * (I[lo + i] if ix != 0 else i)
        t = I[q + 4]
        if t == {TEST_VAR}:
            hit = vals[I[q + 5]] == I[q + 6]
        elif t == {TEST_NVAR}:
            hit = vals[I[q + 5]] != I[q + 6]
        elif t == {TEST_CONJ}:  # every test of its table holds: (addr << 32) | (index << 1) | negated
            b = I[q + 5]
            hit = True
            for k in range(I[q + 6]):
                x = I[np.uint64(b + k)]  # (unsigned subscripts: no negative-index wraparound in the loop)
                if (vals[np.uint64(x >> 32)] == ((x >> 1) & 0x7FFFFFFF)) == ((x & 1) != 0):
                    hit = False
                    break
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
                elif mode == {VAL_NUMMAP}:  # the variable's index to the target's (tables._value_map)
                    b = I[w + 2]
                    at = b + 1 + I[b]
                    ok[j] = I[at + 1 + vals[I[at]]]
                elif mode == {VAL_NUM}:
                    ok[j] = _xnum(I, F, I[w + 1], I[w + 2], _xeval(I, F, I[w + 3], vals, st, op))
                else:
                    ok[j] = _index(I, F, mode, I[w + 1], I[w + 2], _xeval(I, F, I[w + 3], vals, st, op))
                op[j] = _xeval(I, F, I[w + 4], vals, st, op)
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


@_hot_inline
def _xeval(I, F, e, vals, st, pb):
    q = I[H_EXPRS] + 2 * e
    p = I[q]
    n = I[q + 1] - p
    if n == 4:
        if I[p] == {OP_CONST}:
            return F[I[p + 1]]
        if I[p] == {OP_CODEREF}:
            return F[I[p + 2] + vals[I[p + 1]]]
    elif n == 8 and I[p] == {OP_CODEREF} and I[p + 4] == {OP_ADDK}:
        return F[I[p + 2] + vals[I[p + 1]]] + F[I[p + 5]]
    return _eval(I, F, e, vals, st, pb)


@_hot_inline
def _xnum(I, F, a, b, v):
    """_index's VAL_NUM case: F[a:a + n] the sorted values, I[b + 1 + i] the index of the i-th."""
    lo = 0
    hi = I[b]
    while lo < hi:
        mid = (lo + hi) >> 1
        if F[a + mid] < v:
            lo = mid + 1
        else:
            hi = mid
    if lo < I[b] and F[a + lo] == v:
        return I[b + 1 + lo]
    return -1
''' + VSOURCE + PCG_SOURCE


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


def loaded() -> bool:
    """Whether this process has the evaluator loaded."""
    return _VM is not None


def cached() -> bool:
    """Whether the evaluator is loaded in this process or compiled on this machine before (a load, not a compile)."""
    return _VM is not None or (available() and is_cached(source()))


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
    VmModule(T.translate(tiny), np.zeros((1, 2), np.int64), m, T.translate(tiny, columns=True)).warm()
    for dtype in (np.int32, np.int64):  # the flat builder's dense state index (its table's two types)
        m.dense_ids(np.zeros(2, dtype), np.zeros(1, np.int64), 0, np.zeros(1, dtype), np.zeros(1, np.int64))


COLUMN_ROWS = 32  # batches from this many rows run on the column form


class VmModule:
    """A model's tables behind the functions of a generated scalar module (:mod:`.drivers`)."""

    def __init__(self, program: T.Program, assign: np.ndarray, module=None, columns=None):
        """``columns``: the model's jump-free tables, for the batched step (else it runs row by row), or a
        function that makes them, called at the first batched step (the flat builder never needs them)."""
        self.program = program
        self._columns = columns
        self.m = module if module is not None else evaluator()
        self.I, self.F = program.I, program.F
        self.K, self.S = program.max_outcomes, program.stack
        self.assign = assign
        self.W = np.zeros(program.n_vals + self.K, np.int64)
        self.FW = np.zeros(self.K + self.S + 1)
        ns, ni = program.n_next, program.n_interm
        self.nxt_view = self.W[ns + ni: 2 * ns + ni]
        # the single-state entry's tables: the actions' value rows appended
        self.I1 = np.concatenate([self.I, np.ascontiguousarray(assign, dtype=np.int64).ravel()])
        self.I1[T.H_ASSIGN] = self.I.size

    @property
    def columns(self) -> T.Program | None:
        if callable(self._columns):
            self._columns = self._columns()
        return self._columns

    def warm(self) -> None:
        p = self.program
        s = np.zeros((1, p.n_next), np.int64)
        self.applicable_rows(s, np.zeros((1, self.assign.shape[0]), np.bool_))
        self.applicable(s[0], np.zeros(self.assign.shape[0], np.bool_))
        self.terminal_rows(s, np.zeros(1, np.bool_), np.zeros(1))
        self.random_rows(s, np.zeros(1), np.zeros(1, np.int64))
        nv = p.n_interm + p.n_next
        for n in (1, COLUMN_ROWS):
            s = np.zeros((n, p.n_next), np.int64)
            self.step_rows(s, np.zeros(n, np.int64), self.assign, np.zeros((nv, n)), np.zeros((n, p.n_next), np.int64),
                           np.zeros((n, p.n_interm), np.int64), np.zeros(n))
        s = s[:1]
        self.likely_rows(s, np.zeros(1, np.int64), np.zeros((1, p.n_next), np.int64), np.zeros(1))
        self.likelihood_matrix(s[0], np.zeros(1, np.int64), np.zeros((1, p.n_next), np.int64),
                               np.zeros(p.n_next, np.int64), np.zeros((1, 1)))
        self.expected_reward_rows(s, np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(1))
        self.likelihood_rows(s, np.zeros(1, np.int64), np.zeros((1, p.n_next), np.int64), np.zeros(1))
        self.m.step_one(self.I, self.F, s[0], self.assign[0], np.zeros(nv), self.W, self.FW)
        if self.assign.shape[0]:
            self.m.step_action(self.I1, self.F, s[0], 0, np.zeros(nv), self.W, self.FW)
        self.m.applicable_w(self.I1, self.F, s[0], np.zeros(self.assign.shape[0], np.bool_), self.W, self.FW)
        self.step_random(s[0], 0.5, np.zeros(nv), np.zeros(self.assign.shape[0], np.bool_))
        self.m.walk_random(self.I1, self.F, s[0], np.zeros(10, np.uint64), np.zeros(nv + 1),
                           np.zeros(self.assign.shape[0], np.bool_), self.W, self.FW)
        for need in (False, True):
            for keyed in (False, True):
                self.expand_rows(s, self.assign[0], need, 0, 1, keyed, np.ones(p.n_next, np.int64), 0,
                                 np.concatenate([np.ones(nv, np.int64), np.zeros(nv + 1, np.int64)]),
                                 int(self.I[T.H_REW]), np.zeros(1, np.int64),
                                 np.zeros((1, p.n_next), np.int64), np.zeros(1, np.int64), np.zeros(1), np.zeros(1),
                                 np.zeros(nv, np.int64), 1)
        A = self.assign.shape[0]
        self.expand_level(s, np.zeros(0, np.int64), np.zeros(A + 1, np.int64), np.zeros(A, np.bool_),
                          np.ones(p.n_next, np.int64), np.zeros(0, np.int64), np.zeros(A + 1, np.int64),
                          np.zeros(A, np.int64), 0, 0, 0, np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros(1),
                          np.zeros(1), np.zeros(1, np.int64), np.zeros((A, nv), np.int64), 1)

    # the generated module's functions (drivers.SCALAR), same arguments

    def applicable_rows(self, states, out):
        return self.m.applicable_rows(self.I, self.F, self.S, states, out)

    def applicable(self, state, out):
        return self.m.applicable_w(self.I1, self.F, np.ascontiguousarray(state, dtype=np.int64), out, self.W, self.FW)

    def terminal_rows(self, states, term, trew):
        return self.m.terminal_rows(self.I, self.F, self.S, states, term, trew)

    def random_rows(self, states, u, out):
        return self.m.random_rows(self.I, self.F, states, u, out, np.zeros(self.program.n_vals, np.int64),
                                  np.empty(self.S), np.zeros(self.assign.shape[0], np.bool_))

    def step_rows(self, states, actions, assign, u, nxt_out, itm_out, rew_out):
        c = self.columns
        if c is not None and states.shape[0] >= COLUMN_ROWS:
            return self.m.vstep_rows(c.I, c.F, c.max_outcomes, c.stack, states, actions, assign, u, nxt_out, itm_out,
                                     rew_out)
        return self.m.step_rows(self.I, self.F, self.K, self.S, states, actions, assign, u, nxt_out, itm_out, rew_out)

    def likelihood_rows(self, states, actions, nxt, out):
        return self.m.likelihood_rows(self.I, self.F, self.K, self.S, states, actions, self.assign, nxt, out)

    def expected_reward_rows(self, states, actions, needed, out):
        return self.m.expected_reward_rows(self.I, self.F, self.K, self.S, states, actions, self.assign, needed, out)

    def likelihood_matrix(self, cur, actions, dst, per_k, out):
        return self.m.likelihood_matrix(self.I, self.F, self.K, self.S, cur, actions, self.assign, dst, per_k, out)

    def likely_rows(self, states, actions, nxt_out, rew_out):
        return self.m.likely_rows(self.I, self.F, self.K, self.S, states, actions, self.assign, nxt_out, rew_out)

    def expand_rows(self, states, act, need_rew, lo, hi, keyed, mult, cbase, dep, roff, out_keys, out_rows, out_src,
                    out_p, rsum, hits, maxb, program: T.Program | None = None):
        """The enumeration's loop on ``program`` (default the model's tables; the flat builder passes those of
        ``translate(per_action=True)``)."""
        p = program or self.program
        return self.m.expand_rows(p.I, p.F, p.max_outcomes, p.stack, states, act, bool(need_rew), lo, hi, bool(keyed),
                                  mult, cbase, dep, roff, out_keys, out_rows, out_src, out_p, rsum, hits, maxb)

    def expand_level(self, states, pair_rows, aptr, need_rew, mult, deps, dptr, roffs, a0, p0, nb0, out_keys, out_src,
                     out_p, rsum, counts, hits, maxb):
        """:func:`expand_level` on the enumeration's tables (``translate(per_action=True)``)."""
        p = self.program
        return self.m.expand_level(p.I, p.F, p.max_outcomes, p.stack, states, pair_rows, aptr, self.assign, need_rew,
                                   mult, deps, dptr, roffs, a0, p0, nb0, out_keys, out_src, out_p, rsum, counts, hits,
                                   maxb)

    def step_random(self, state, ua: float, u, mask):
        return self.m.step_random(self.I1, self.F, state, ua, u, mask, self.W, self.FW)

    def step1(self, state, a: int, u):
        """One state's successor under action a (a view the next call overwrites) and reward; None when in error."""
        if self.m.step_action(self.I1, self.F, state, a, u, self.W, self.FW) < 0:
            return None
        return self.nxt_view, float(self.FW[-1])
