"""HYPE's episode loop on the flat kernel, compiled with numba when it is installed.

The interpreted loop (:meth:`.planner.HypePlanner.plan` with the estimator,
the store and :class:`.kernels._FlatSums`) pays numpy's per-call overhead on
arrays of a dozen entries at every step of every episode: about 30 us a
step, 100-200 ms for a decision of 300 episodes of depth 10. This module is
the same algorithm, step for step, over the same arrays: the flat kernel's
CSR tables, the store's rings and the per-state sums, which it updates in
place, so the estimator's root estimate, ``_shift`` and every test read
them as before. The uniform numbers come from the same stream in the same
order (the planner draws them ahead in the kernel's blocks), so a seeded
decision is the interpreted one: the same action and greedy counts, values
equal up to the order of a few floating-point sums (within 1e-12).

``pip install 'symbio[fast]'`` installs numba; without it (or with
``--hype-engine python``) the interpreted loop runs. The first use compiles
for a few seconds and numba caches the machine code beside this file.
"""

from __future__ import annotations

import math

import numpy as np

import importlib.util

from ..lazy_jit import LazyJit, numba_cached

RETURN, MAX, BELLMAN = 0, 1, 2
STORING_CODES = {"return": RETURN, "max": MAX, "bellman": BELLMAN}
_GROWTH_LIMIT = 1e200
TIE = 1e-9  # estimates this close to the best are its equals (planner.greedy_pick)
FIRST = 2  # levels below 2 are never weighed (as in _FlatSums)

OK, NO_ACTION, NO_UNIFORMS = 0, 1, 2


def available() -> bool:
    """Whether numba (an optional extra) is installed; found without importing it."""
    return _NUMBA[0]


_NUMBA = [importlib.util.find_spec("numba") is not None]
_jit = LazyJit(globals())  # (numba only when a session asks for the compiled loop: see lazy_jit)
_compile_all = _jit.compile_all


# --- the flat sums (the store's per-state proposal, as _FlatSums keeps it) -------------

@_jit
def _touch(lvl, st, q, G, GV, C, table):
    """Recompute table[lvl, st] from the sums (as _FlatSums._update)."""
    if C[lvl, st] > 0:
        g, gv = G[lvl, st], GV[lvl, st]
        inv = 1.0 / max(q[lvl, st], 1e-300)
        table[lvl, st, 0] = g * inv
        table[lvl, st, 1] = gv * inv
        table[lvl, st, 2] = 1.0
    else:
        G[lvl, st] = 0.0
        GV[lvl, st] = 0.0
        table[lvl, st, 0] = 0.0
        table[lvl, st, 1] = 0.0
        table[lvl, st, 2] = 0.0


@_jit
def _sums_change(n, indptr, cols, data, lvl, s, a, s2, g, v, sign, q, G, GV, C):
    """A sample (s, a, s2) with factor g and value v enters (sign 1) or leaves (sign -1)."""
    r = a * n + s
    for e in range(indptr[r], indptr[r + 1]):
        q[lvl, cols[e]] += data[e] * sign
    G[lvl, s2] += g * sign
    GV[lvl, s2] += (g * sign) * v
    C[lvl, s2] += 1 if sign > 0 else -1


@_jit
def _sums_touch(n, indptr, cols, lvl, s, a, s2, q, G, GV, C, table):
    r = a * n + s
    for e in range(indptr[r], indptr[r + 1]):
        _touch(lvl, cols[e], q, G, GV, C, table)
    _touch(lvl, s2, q, G, GV, C, table)


@_jit
def rebuild_level(d, n, indptr, cols, data, src, act, dst, sg, value, count, L, q, G, GV, C, table):
    """Level d's sums from its samples (as _FlatSums.rebuild)."""
    lvl = d - FIRST
    q[lvl, :] = 0.0
    G[lvl, :] = 0.0
    GV[lvl, :] = 0.0
    C[lvl, :] = 0
    table[lvl, :, :] = 0.0
    m = min(count[d], L)
    for k in range(m):
        _sums_change(n, indptr, cols, data, lvl, src[d, k], act[d, k], dst[d, k], sg[d, k], value[d, k], 1.0,
                     q, G, GV, C)
    for k in range(m):
        _sums_touch(n, indptr, cols, lvl, src[d, k], act[d, k], dst[d, k], q, G, GV, C, table)


# --- one state's estimate ----------------------------------------------------------

@_jit
def _pairwise_block(x, lo, n):
    """numpy's pairwise sum of at most 128 entries: 8 running sums, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += x[lo + i]
        return res
    r0, r1, r2, r3 = x[lo], x[lo + 1], x[lo + 2], x[lo + 3]
    r4, r5, r6, r7 = x[lo + 4], x[lo + 5], x[lo + 6], x[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += x[lo + i]
        r1 += x[lo + i + 1]
        r2 += x[lo + i + 2]
        r3 += x[lo + i + 3]
        r4 += x[lo + i + 4]
        r5 += x[lo + i + 5]
        r6 += x[lo + i + 6]
        r7 += x[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += x[lo + i]
        i += 1
    return res


@_jit
def _pairwise(x, lo, n):
    """numpy's pairwise summation of x[lo:lo+n], in its order, so the sums agree to the last bit.

    Above 128 entries numpy halves the range (at a multiple of 8) and adds the
    halves' sums; this walks the same tree with an explicit stack (numba's
    cache cannot hold a recursive function).
    """
    if n <= 128:
        return _pairwise_block(x, lo, n)
    t_lo = np.empty(64, np.int64)
    t_n = np.empty(64, np.int64)
    t_stage = np.empty(64, np.int64)
    vals = np.empty(64)
    top, nv = 0, 0
    t_lo[0], t_n[0], t_stage[0] = lo, n, 0
    while top >= 0:
        a, m = t_lo[top], t_n[top]
        if m <= 128:
            vals[nv] = _pairwise_block(x, a, m)
            nv += 1
            top -= 1
            continue
        half = m // 2
        half -= half % 8
        if t_stage[top] == 0:
            t_stage[top] = 1
            top += 1
            t_lo[top], t_n[top], t_stage[top] = a, half, 0
        elif t_stage[top] == 1:
            t_stage[top] = 2
            top += 1
            t_lo[top], t_n[top], t_stage[top] = a + half, m - half, 0
        else:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
            top -= 1
    return vals[0]


@_jit
def _segment_sum(x, n):
    """The sum of x[:n] as ``np.add.reduceat`` forms it: the first entry plus the rest pairwise."""
    if n == 0:
        return 0.0
    return x[0] + _pairwise(x, 1, n - 1)


@_jit
def _applicable(s, app, acts):
    n_a = 0
    for a in range(app.shape[1]):
        if app[s, a]:
            acts[n_a] = a
            n_a += 1
    return n_a


@_jit
def _estimate(s, lvl, weighed, opt, gamma, acts, n_a, sptr, scol, sact, sp_live, sp_term, sp_term_r, rew, table,
              qr, qf, sup, wk):
    """Q at s over its applicable actions, renormalised and filled (estimator.estimate, flat path)."""
    if not weighed:
        for i in range(n_a):
            x = rew[s, acts[i]] + gamma * opt
            qr[i] = x
            qf[i] = x
            sup[i] = False
        return
    lo, hi = sptr[s], sptr[s + 1]
    e = lo
    for i in range(n_a):
        a = acts[i]
        while e < hi and sact[e] < a:  # rows of the actions before a (none, for an applicable table)
            e += 1
        stop = hi
        if i + 1 < n_a:
            stop = e
            nxt = acts[i + 1]
            while stop < hi and sact[stop] < nxt:
                stop += 1
        w = stop - e
        for k in range(w):
            c = scol[e + k]
            p = sp_live[e + k]
            wk[0, k] = table[lvl, c, 0] * p
            wk[1, k] = table[lvl, c, 1] * p
            wk[2, k] = table[lvl, c, 2] * p
            wk[3, k] = sp_term[e + k]
            wk[4, k] = sp_term_r[e + k]
        den = _segment_sum(wk[0], w)
        num = _segment_sum(wk[1], w)
        cov = _segment_sum(wk[2], w)
        tm = _segment_sum(wk[3], w)
        tv = _segment_sum(wk[4], w)
        e = stop
        live = 1.0 - tm
        inv_live = 1.0 / max(live, 1e-12)
        base = rew[s, a] + gamma * tv
        gl = gamma * live
        has = den > 0
        renorm = num / den if has else opt
        filled = renorm - opt
        filled *= min(cov * inv_live, 1.0)
        filled += opt
        filled *= gl
        filled += base
        qr[i] = base + gl * renorm
        qf[i] = filled
        sup[i] = has or live <= 1e-12


# --- the episodes ------------------------------------------------------------------

@_jit
def _add_episode(nk, od, os_, oa, os2, ov, episode, n, indptr, cols, data, src, dst, act, value, epi, sg, count,
                 L, log_keep, e0, q, G, GV, C, table, D):
    """Store one episode's samples (EpisodeStore.add_samples with the flat sums); returns e0."""
    slot = np.empty(nk, np.int64)
    evict = np.zeros(nk, np.bool_)
    o_s = np.empty(nk, np.int64)
    o_a = np.empty(nk, np.int64)
    o_d = np.empty(nk, np.int64)
    o_g = np.empty(nk)
    o_v = np.empty(nk)
    weighed = False
    for t in range(nk):
        d = od[t]
        slot[t] = count[d] % L
        if d >= 2:
            weighed = True
            if count[d] >= L:
                k = slot[t]
                evict[t] = True
                o_s[t], o_a[t], o_d[t], o_g[t], o_v[t] = src[d, k], act[d, k], dst[d, k], sg[d, k], value[d, k]
    for t in range(nk):
        d, k = od[t], slot[t]
        src[d, k] = os_[t]
        dst[d, k] = os2[t]
        act[d, k] = oa[t]
        value[d, k] = ov[t]
        epi[d, k] = episode
        count[d] += 1
    if not weighed:
        return e0
    if e0 < 0:
        e0 = episode
    g = math.exp(-log_keep * (episode - e0))
    if g > _GROWTH_LIMIT:  # restart the growing factors here (EpisodeStore._regrow)
        e0 = episode
        for d in range(D + 1):
            m = min(count[d], L)
            for k in range(L):
                sg[d, k] = math.exp(-log_keep * (epi[d, k] - e0)) if k < m else 0.0
        for d in range(2, D + 1):
            rebuild_level(d, n, indptr, cols, data, src, act, dst, sg, value, count, L, q, G, GV, C, table)
        return e0
    for t in range(nk):
        if od[t] >= 2:
            sg[od[t], slot[t]] = g
    # entering samples, then the evicted ones leaving, then the touched entries recomputed
    for t in range(nk):
        if od[t] >= 2:
            _sums_change(n, indptr, cols, data, od[t] - FIRST, os_[t], oa[t], os2[t], g, ov[t], 1.0, q, G, GV, C)
    for t in range(nk):
        if evict[t]:
            _sums_change(n, indptr, cols, data, od[t] - FIRST, o_s[t], o_a[t], o_d[t], o_g[t], o_v[t], -1.0,
                         q, G, GV, C)
    for t in range(nk):
        if od[t] >= 2:
            _sums_touch(n, indptr, cols, od[t] - FIRST, os_[t], oa[t], os2[t], q, G, GV, C, table)
    for t in range(nk):
        if evict[t]:
            _sums_touch(n, indptr, cols, od[t] - FIRST, o_s[t], o_a[t], o_d[t], q, G, GV, C, table)
    for t in range(nk):  # a whole ring replaced: recomputed from scratch, no rounding drift
        d = od[t]
        if d >= 2 and count[d] % L == 0:
            rebuild_level(d, n, indptr, cols, data, src, act, dst, sg, value, count, L, q, G, GV, C, table)
    return e0


@_jit
def _greedy_pick(ql, n_a, x, eps, draw_ties):
    """planner.greedy_pick at the root (``draw_ties``): the best of ql[:n_a], equals drawn with the
    exploration draw x rescaled; below it the first of equal values."""
    top = ql[0]
    best = 0
    for i in range(1, n_a):
        if ql[i] > top:
            top = ql[i]
            best = i
    if not draw_ties:
        return best
    top -= TIE
    n_top = 0
    for i in range(n_a):
        if ql[i] >= top:
            n_top += 1
    if n_top > 1:
        u = x / eps if x < eps else (x - eps) / (1.0 - eps)
        pick = min(int(u * n_top), n_top - 1)
    else:
        pick = 0
    for i in range(n_a):
        if ql[i] >= top:
            if pick == 0:
                return i
            pick -= 1
    return 0


@_jit
def run_episodes(m0, m1, n_episodes, roots, cum, D, gamma, bounds, eps_start, eps_end, select_filled,
                 backup_filled, storing, single_root, greedy, order,
                 n, indptr, cols, data, cdf, sptr, scol, sact, sp_live, sp_term, sp_term_r, app, rew, term, term_r,
                 width, U, upos,
                 src, dst, act, value, epi, sg, count, L, log_keep, e0, q, G, GV, C, table, episodes):
    """Episodes m0..m1-1 of one decision; returns (status, episodes done, e0, next episode number)."""
    A = app.shape[1]
    acts = np.empty(A, np.int64)
    qr = np.empty(A)
    qf = np.empty(A)
    sup = np.zeros(A, np.bool_)
    wk = np.empty((5, width))  # one call's own workspace: calls on one kernel may run in threads
    od = np.empty(D, np.int64)
    os_ = np.empty(D, np.int64)
    oa = np.empty(D, np.int64)
    os2 = np.empty(D, np.int64)
    ov = np.empty(D)
    st_r = np.empty(D)
    st_qb = np.empty(D)
    st_has = np.zeros(D, np.bool_)
    n_roots = roots.shape[0]
    pos = upos[0]
    nU = U.shape[0]
    done = 0
    for m in range(m0, m1):
        if pos + 1 + 3 * D > nU:
            upos[0] = pos
            return NO_UNIFORMS, done, e0, episodes
        if n_episodes > 1:
            eps = eps_start + (eps_end - eps_start) * (m / (n_episodes - 1))
        else:
            eps = eps_start + (eps_end - eps_start) * 1.0
        r_idx = 0
        if n_roots > 1:
            x = U[pos] * cum[n_roots - 1]
            pos += 1
            r_idx = min(np.searchsorted(cum, x, side="right"), n_roots - 1)
        s = roots[r_idx]
        nsteps = 0
        end_value = 0.0
        d = D
        while d >= 1:
            if term[s]:
                end_value = term_r[s]
                break
            n_a = _applicable(s, app, acts)
            if n_a == 0:
                upos[0] = pos
                return NO_ACTION, done, e0, episodes
            exact = d == 1
            if exact:  # one step to go: Q = R exactly
                for i in range(n_a):
                    qr[i] = rew[s, acts[i]]
                    qf[i] = qr[i]
            else:
                _estimate(s, d - FIRST, count[d] > 0, bounds[d - 1], gamma, acts, n_a, sptr, scol, sact, sp_live,
                          sp_term, sp_term_r, rew, table, qr, qf, sup, wk)
            ql = qf if select_filled else qr
            if select_filled == backup_filled:
                qbl = ql
            else:
                qbl = qf if backup_filled else qr
            unsup = 0
            if not exact:
                for i in range(n_a):
                    if not sup[i]:
                        unsup += 1
            has_qb = True
            qbest = 0.0
            if unsup > 0:  # untried first: the best optimistic value, ties at random
                top_v = -np.inf
                for i in range(n_a):
                    if not sup[i] and ql[i] > top_v:
                        top_v = ql[i]
                top_v -= 1e-9
                n_top = 0
                for i in range(n_a):
                    if not sup[i] and ql[i] >= top_v:
                        n_top += 1
                pick = min(int(U[pos] * n_top), n_top - 1)
                pos += 1
                j = -1
                for i in range(n_a):
                    if not sup[i] and ql[i] >= top_v:
                        if pick == 0:
                            j = i
                            break
                        pick -= 1
                has_qb = unsup < n_a
                if has_qb:
                    qbest = -np.inf
                    for i in range(n_a):
                        if sup[i] and qbl[i] > qbest:
                            qbest = qbl[i]
            else:
                x = U[pos]
                pos += 1
                best = _greedy_pick(ql, n_a, x, eps, d == D)
                if d == D and single_root:
                    ab = acts[best]
                    if greedy[ab] == 0:  # first time greedy: its place in the counts' order
                        for w in range(A):
                            if order[w] < 0:
                                order[w] = ab
                                break
                    greedy[ab] += 1
                if x < eps:
                    j = min(int(U[pos] * n_a), n_a - 1)
                    pos += 1
                else:
                    j = best
                qbest = qbl[0]
                for i in range(1, n_a):
                    if qbl[i] > qbest:
                        qbest = qbl[i]
            a = acts[j]
            r = a * n + s  # a successor, from the row's cumulative probabilities
            lo, hi = indptr[r], indptr[r + 1]
            x = U[pos] * cdf[hi - 1]
            pos += 1
            k = np.searchsorted(cdf[lo:hi], x, side="right")
            if k >= hi - lo:
                k = hi - lo - 1
            s_next = cols[lo + k]
            od[nsteps] = d
            os_[nsteps] = s
            oa[nsteps] = a
            os2[nsteps] = s_next
            st_r[nsteps] = rew[s, a]
            st_qb[nsteps] = qbest
            st_has[nsteps] = has_qb
            nsteps += 1
            s = s_next
            d -= 1
        # back up from the end of the episode; samples in the order the store takes them
        v = end_value
        nk = 0
        bd = np.empty(nsteps, np.int64)
        bs = np.empty(nsteps, np.int64)
        ba = np.empty(nsteps, np.int64)
        bs2 = np.empty(nsteps, np.int64)
        bv = np.empty(nsteps)
        for t in range(nsteps - 1, -1, -1):
            bd[nk], bs[nk], ba[nk], bs2[nk], bv[nk] = od[t], os_[t], oa[t], os2[t], v
            nk += 1
            ret = st_r[t] + gamma * v
            if not st_has[t] or storing == RETURN:
                v = ret
            elif storing == MAX:
                v = st_qb[t] if st_qb[t] >= ret else ret
            else:
                v = st_qb[t]
        if nk:
            e0 = _add_episode(nk, bd, bs, ba, bs2, bv, episodes, n, indptr, cols, data, src, dst, act, value, epi,
                              sg, count, L, log_keep, e0, q, G, GV, C, table, D)
        episodes += 1
        done += 1
    upos[0] = pos
    return OK, done, e0, episodes


@_jit
def rebackup_values(d, D, gamma, opt, optimistic_mode, values, dst, size_d, count, L,
                    app, rew, term, term_r, sptr, scol, sact, sp_live, sp_term, sp_term_r, table, width):
    """_shift's new values of level d's samples from the level below (d - 1)."""
    A = app.shape[1]
    acts = np.empty(A, np.int64)
    qr = np.empty(A)
    qf = np.empty(A)
    sup = np.zeros(A, np.bool_)
    wk = np.empty((5, width))
    below = d - 1
    for i in range(size_d):
        s = dst[d, i]
        if term[s]:
            values[i] = term_r[s]
            continue
        n_a = _applicable(s, app, acts)
        if n_a == 0:
            continue
        if below < 2:  # exact rewards one step before the end
            best = rew[s, acts[0]]
            for k in range(1, n_a):
                if rew[s, acts[k]] > best:
                    best = rew[s, acts[k]]
            values[i] = best
            continue
        _estimate(s, below - FIRST, min(count[below], L) > 0, opt, gamma, acts, n_a, sptr, scol, sact, sp_live,
                  sp_term, sp_term_r, rew, table, qr, qf, sup, wk)
        qq = qf if optimistic_mode else qr
        found = False
        best = 0.0
        for k in range(n_a):
            if sup[k] and (not found or qq[k] > best):
                best = qq[k]
                found = True
        if found:
            values[i] = best


# --- warming up --------------------------------------------------------------------

_WARM = [False]


def is_warm() -> bool:
    return _WARM[0]


def warm() -> bool:
    """Load (or, on a first run, compile) the machine code now, before a session's first decision.

    Importing numba and loading the cached code takes about a second, more
    than a one-off decision of the case studies costs interpreted, so
    ``engine="auto"`` runs compiled only once something expects many
    decisions (a robot session, ``compare``) and has called this. Returns
    whether the compiled loop is in use.
    """
    return _jit.warm(_WARM, available(), _exercise)


def cached() -> bool:
    """Whether numba's cache seems to hold the loop already (else the first use compiles for 20-90 s).

    A heuristic over numba's cache files (``compiled.run_episodes-LINE.pyXY.nbi``
    beside this module, in the user's cache, or under ``NUMBA_CACHE_DIR``): it only decides
    whether to tell the user about the wait.
    """
    return numba_cached(__file__, "compiled.run_episodes-*.nbi")


def _exercise() -> None:
    """One call of each entry point on a one-state model, with the argument types of real calls."""
    i64, f64 = np.int64, np.float64
    n, A, D, L = 1, 1, 2, 1
    tables = (i64(n), np.array([0, 1], i64), np.zeros(1, i64), np.ones(1), np.ones(1), np.array([0, 1], i64),
              np.zeros(1, i64), np.zeros(1, i64), np.zeros(1), np.ones(1), np.ones(1),
              np.ones((n, A), np.bool_), np.zeros((n, A)), np.ones(n, np.bool_), np.zeros(n), 1)
    store = (np.zeros((D + 1, L), i64), np.zeros((D + 1, L), i64), np.zeros((D + 1, L), i64),
             np.zeros((D + 1, L)), np.zeros((D + 1, L), i64), np.zeros((D + 1, L)), np.zeros(D + 1, i64))
    sums = (np.zeros((D - 1, n)), np.zeros((D - 1, n)), np.zeros((D - 1, n)), np.zeros((D - 1, n), np.int32),
            np.zeros((D - 1, n, 3)))
    run_episodes(0, 1, 1, np.zeros(1, i64), np.ones(1), D, 0.9, np.zeros(D + 1), 0.25, 0.05, True, False, MAX,
                 True, np.zeros(A, i64), np.full(A, -1, i64), *tables, np.zeros(4096), np.zeros(1, i64),
                 *store, L, f64(-0.015), -1, *sums, 0)
    rebuild_level(2, *tables[:4], store[0], store[2], store[1], store[5], store[3], store[6], L, *sums)
    rebackup_values(2, D, 0.9, f64(0.0), False, np.zeros(0), store[1], 0, store[6], L, *tables[11:15],
                    *tables[5:11], sums[4], tables[15])
