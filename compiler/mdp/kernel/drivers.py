"""The loops around a model's generated functions: sampling steps and enumerating branches.

``SCALAR`` is appended to the generated module of the numba target and
compiled with it: it loops over rows (and, enumerating, over a row's
branches, depth first) calling the model's ``dist``/``reward``. The vector
target's loops are :func:`vector_step` and :func:`vector_expand`, numpy over
whole batches. Both visit branches in the interpreter's order (source row,
then the first variable's outcomes, then the second's, ...), so the flat
model they feed is the interpreter's array for array.
"""

from __future__ import annotations

import numpy as np

from .codegen import DEFAULT

# status codes of the compiled loops
OK, FULL, ERROR, TOO_MANY = 0, 1, 2, 3

SCALAR = '''
from numba import carray as _carray, types as _types
from numba.extending import intrinsic as _intrinsic

NI = {ni}
NN = {nn}
NV = NI + NN
K = {k}
DEFAULT = {default}
# per action, per variable: does its distribution read the branch (else it is evaluated once per row)?
DEP = np.array([{dep}], dtype=np.bool_).reshape(-1, max(NV, 1))


@_jit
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


@_inline
def _draw(pos, cur, itm, nxt, act, ok, op, u):
    c = dist(pos, cur, itm, nxt, act, ok, op)
    if c >= DEFAULT:
        c -= DEFAULT
    if c <= 0:
        return -1
    v = _pick(ok, op, c, u)
    if pos < NI:
        itm[pos] = v
    else:
        nxt[pos - NI] = v
    return 0


@_jit
def step_rows(states, actions, assign, u, nxt_out, itm_out, rew_out):
    """Sample every row's successor (u: (NV, n) uniforms); -1, or the first row in error."""
    ok = np.empty(K, np.int64)
    op = np.empty(K)
    ur = np.empty(NV)
    for r in range(states.shape[0]):
        for pos in range(NV):
            ur[pos] = u[pos, r]
        if step_one(states[r], assign[actions[r]], ur, itm_out[r], nxt_out[r], ok, op, rew_out[r:r + 1]) < 0:
            return r
    return -1


@_jit
def step_one(cur, act, u, itm, nxt, ok, op, rew):
    """One state's successor into nxt, its reward into rew[0]; -1 when in error (ask the interpreter)."""
    for pos in range(NV):
        if _draw(pos, cur, itm, nxt, act, ok, op, u[pos]) < 0:
            return -1
    rew[0] = reward(cur, itm, nxt, act)
    return 0


@_jit
def applicable_rows(states, out):
    for r in range(states.shape[0]):
        applicable(states[r], out[r])
    return 0


@_jit
def terminal_rows(states, term, trew):
    for r in range(states.shape[0]):
        t = terminal(states[r])
        term[r] = t
        if t:
            trew[r] = terminal_reward(states[r])
    return 0


@_intrinsic
def _data(typingctx, arr):
    """The data pointer of a C-contiguous array."""
    sig = _types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, value=args[0]).data
    return sig, codegen


@_inline
def _untracked(a):
    """A view of the C-contiguous array ``a`` that numba does not reference-count (no meminfo).

    Passing a counted array to a function costs atomic increments and
    decrements that numba cannot prune across the branches of a decision
    list (tens of ns per call, most of an enumeration); views of an
    untracked array are free. Only for arrays a caller keeps alive.
    """
    return _carray(_data(a), a.shape)


@_jit
def expand_rows(states, act, need_rew, lo, hi, out_rows, out_src, out_p, rsum, hits, maxb):
    """Every successor branch of rows lo..hi under one action, depth first.

    Returns (next row, branches written, status): FULL stops before a row
    whose branches do not fit, ERROR and TOO_MANY at the row concerned.
    """
    return _expand_into(states, act, need_rew, lo, hi, False, np.zeros(max(NN, 1), np.int64), np.zeros(1, np.int64),
                        out_rows, out_src, out_p, rsum, hits, maxb)


@_jit
def expand_keys(states, act, need_rew, lo, hi, mult, out_keys, out_src, out_p, rsum, hits, maxb):
    """expand_rows, each next state written as its packed key (the sum of its values times ``mult``)."""
    return _expand_into(states, act, need_rew, lo, hi, True, mult, out_keys, np.zeros((1, max(NN, 1)), np.int64),
                        out_src, out_p, rsum, hits, maxb)


@_jit
def _expand_into(states, act, need_rew, lo, hi, keyed, mult, out_keys, out_rows, out_src, out_p, rsum, hits, maxb):
    okb = np.empty((max(NV, 1), K), np.int64)
    opb = np.empty((max(NV, 1), K))
    cnt = np.zeros(max(NV, 1), np.int64)
    idx = np.zeros(max(NV, 1), np.int64)
    probs = np.ones(max(NV, 1) + 1)
    itm = np.zeros(max(NI, 1), np.int64)
    nxt = np.zeros(max(NN, 1), np.int64)
    rowhits = np.zeros(max(NV, 1), np.int64)
    memo = np.full(max(NV, 1), -1, np.int64)  # per variable that does not read the branch: its dist's result
    if not (states.flags.c_contiguous and act.flags.c_contiguous and out_rows.flags.c_contiguous
            and out_keys.flags.c_contiguous and mult.flags.c_contiguous and out_src.flags.c_contiguous
            and out_p.flags.c_contiguous and rsum.flags.c_contiguous and hits.flags.c_contiguous):
        raise ValueError("expand_rows takes C-contiguous arrays")
    # this call keeps every array alive while _expand works on untracked views of them
    return _expand(states, act, need_rew, lo, hi, keyed, mult, out_keys, out_rows, out_src, out_p, rsum, hits, maxb,
                   okb, opb, cnt, idx, probs, itm, nxt, rowhits, memo)


@_jit
def _expand(states_c, act_c, need_rew, lo, hi, keyed, mult_c, out_keys_c, out_rows_c, out_src_c, out_p_c, rsum_c,
            hits_c, maxb, okb_c, opb_c, cnt_c, idx_c, probs_c, itm_c, nxt_c, rowhits_c, memo_c):
    states, act, mult = _untracked(states_c), _untracked(act_c), _untracked(mult_c)
    out_keys, out_rows, out_src = _untracked(out_keys_c), _untracked(out_rows_c), _untracked(out_src_c)
    out_p, rsum, hits = _untracked(out_p_c), _untracked(rsum_c), _untracked(hits_c)
    okb, opb, cnt, idx = _untracked(okb_c), _untracked(opb_c), _untracked(cnt_c), _untracked(idx_c)
    probs, itm, nxt = _untracked(probs_c), _untracked(itm_c), _untracked(nxt_c)
    rowhits, memo = _untracked(rowhits_c), _untracked(memo_c)
    cap = out_keys.shape[0] if keyed else out_rows.shape[0]
    a = act[act.shape[0] - 1]  # the action's index (after its variables' values)
    nb = 0
    for r in range(lo, hi):
        cur = states[r]
        start = nb
        rowhits[:] = 0
        memo[:] = -1
        itm[:] = 0
        nxt[:] = 0
        rs = 0.0
        status = {ok_}
        if NV == 0:
            if nb >= cap:
                return r, start, {full}
            if keyed:
                out_keys[nb] = 0
            out_src[nb] = r
            out_p[nb] = 1.0
            if need_rew:
                rs += reward(cur, itm, nxt, act)
            nb += 1
        else:
            depth = 0
            probs[0] = 1.0
            fresh = True
            while depth >= 0:
                if fresh:  # the variable at this depth, on the branch so far
                    if memo[depth] >= 0:  # the same outcomes as on the row's first branch (okb, opb hold them)
                        c = memo[depth]
                    else:
                        c = dist(depth, cur, itm, nxt, act, okb[depth], opb[depth])
                        if c < 0:
                            status = {error}
                            break
                        if not DEP[a, depth]:
                            memo[depth] = c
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
                v = okb[depth, i]
                if depth < NI:
                    itm[depth] = v
                else:
                    nxt[depth - NI] = v
                p = probs[depth] * opb[depth, i]
                if depth + 1 == NV:
                    if nb - start >= maxb:
                        status = {too_many}
                        break
                    if nb >= cap:
                        status = {full}
                        break
                    if keyed:
                        key = 0
                        for j in range(NN):
                            key += nxt[j] * mult[j]
                        out_keys[nb] = key
                    else:
                        for j in range(NN):
                            out_rows[nb, j] = nxt[j]
                    out_src[nb] = r
                    out_p[nb] = p
                    if need_rew:
                        rs += p * reward(cur, itm, nxt, act)
                    nb += 1
                    idx[depth] += 1
                else:
                    depth += 1
                    probs[depth] = p
                    fresh = True
        if status != {ok_}:
            return r, start, status
        if not need_rew:
            itm[:] = 0
            nxt[:] = 0
            rs = reward(cur, itm, nxt, act)
        rsum[r - lo] = rs
        for j in range(NV):
            hits[j] += rowhits[j]
    return hi, nb, {ok_}
'''


def scalar_drivers(ni: int, nn: int, k: int, dep: tuple[tuple[bool, ...], ...] = ()) -> str:
    # dep: (actions, variables); without it (or without actions) every variable is taken to read the branch
    flat = [d for per_action in dep for d in per_action] or [True] * max(ni + nn, 1)
    shown = ", ".join("True" if d else "False" for d in flat)
    return SCALAR.format(ni=ni, nn=nn, k=k, dep=shown, default=DEFAULT, ok_=OK, full=FULL, error=ERROR,
                         too_many=TOO_MANY)


# --- the vector target's loops -------------------------------------------------------


def choose(ok: np.ndarray, op: np.ndarray, u: np.ndarray) -> np.ndarray | None:
    """One value index per row from dense outcome tables; None when a row has no outcome."""
    n = ok.shape[0]
    if ok.shape[1] == 1:
        if (op[:, 0] <= 0).any():
            return None
        return ok[:, 0].copy()
    cum = np.cumsum(op, axis=1)
    tot = cum[:, -1]
    if (tot <= 0).any():
        return None
    above = cum > (u * tot)[:, None]
    last = ok.shape[1] - 1 - np.argmax((op > 0)[:, ::-1], axis=1)
    pick = np.where(above.any(axis=1), np.argmax(above, axis=1), last)
    return ok[np.arange(n), pick]


def vector_step(mod, states, act, u):
    """(next states, rewards), or None when a row is in error (the interpreter reports it)."""
    n = states.shape[0]
    itm = np.zeros((n, mod_ni(mod)), np.int64)
    nxt = np.zeros((n, states.shape[1]), np.int64)
    ni = mod_ni(mod)
    with np.errstate(all="ignore"):
        for pos, dist in enumerate(mod.DISTS):
            ok, op, _todo, err = dist(states, itm, nxt, act)
            if err:
                return None
            v = choose(ok, op, u[pos])
            if v is None:
                return None
            if pos < ni:
                itm[:, pos] = v
            else:
                nxt[:, pos - ni] = v
        rew = np.asarray(mod.reward(states, itm, nxt, act), dtype=float) + np.zeros(n)
    return nxt, rew


def mod_ni(mod) -> int:
    return mod.NI


def vector_expand(mod, states, act_row, need_rew: bool, max_branches: int):
    """(next rows, source rows, probs, reward sums, default hits by position, status) of one action."""
    m = states.shape[0]
    ni, nv = mod.NI, len(mod.DISTS)
    base = np.arange(m)
    prob = np.ones(m)
    cur = states
    itm = np.zeros((m, ni), np.int64)
    nxt = np.zeros((m, states.shape[1]), np.int64)
    hits = np.zeros(nv, np.int64)
    with np.errstate(all="ignore"):
        for pos, dist in enumerate(mod.DISTS):
            n = cur.shape[0]
            act = np.broadcast_to(act_row, (n, act_row.size))
            ok, op, todo, err = dist(cur, itm, nxt, act)
            if err:
                return None, ERROR
            hits[pos] += int(np.count_nonzero(todo))
            keep = op > 0
            r, col = np.nonzero(keep)
            if r.size > max_branches:
                return None, TOO_MANY
            if r.size == n and col.max(initial=0) == 0:
                target = itm if pos < ni else nxt
                target[:, pos if pos < ni else pos - ni] = ok[:, 0]  # deterministic: as branch_on, no product
                continue
            cur, itm, nxt = cur[r], itm[r], nxt[r]
            base, prob = base[r], prob[r] * op[r, col]
            target = itm if pos < ni else nxt
            target[:, pos if pos < ni else pos - ni] = ok[r, col]
        if need_rew:
            act = np.broadcast_to(act_row, (cur.shape[0], act_row.size))
            rew = np.asarray(mod.reward(cur, itm, nxt, act), dtype=float) + np.zeros(cur.shape[0])
            rsum = np.bincount(base, weights=prob * rew, minlength=m)
        else:
            act = np.broadcast_to(act_row, (m, act_row.size))
            rsum = np.asarray(mod.reward(states, np.zeros((m, ni), np.int64), np.zeros_like(states), act),
                              dtype=float) + np.zeros(m)
    return (nxt, base, prob, rsum, hits), OK
