"""What the planner asks of a model, in two implementations of one interface.

A *kernel* answers, for states of one model: is it terminal (and what does it
pay), which actions apply and their expected rewards R(s,a), a sample
s' ~ p(.|s,a), and likelihoods p(s'|s,a) vectorised over many triples.

* :class:`FlatKernel` works on the enumerated flat model: states are ids,
  likelihoods are lookups in its CSR transition table (one ``searchsorted``
  over the table's sorted (row, column) keys for any batch of triples), the
  store keeps its proposal per state id (:class:`_FlatSums`), and the
  weighted sums the estimator needs at a state are one slice of a
  state-major copy of that table against per-depth dense weight vectors.
* :class:`FactoredKernel` never enumerates: states are rows of value indices,
  likelihoods come from :meth:`FactoredSampler.likelihood` (the product over
  next-state variables of their distribution entries), rewards are evaluated
  on the factored model (their expectation over the intermediate and next
  variables they read is enumerated exactly, restricted to those variables).

Both cache what they learn about a state (terminal, applicable actions,
rewards), since episodes revisit few states many times.
"""

from __future__ import annotations

import bisect
import weakref

import numpy as np

from ...compiler.ir.bounds import bounds, ref_bounds_for, truth
from ...compiler.mdp.evaluate import full, runs
from ...compiler.ir.expr import Layer, refs
from ...compiler.mdp.flatten import FlatModel
from ...compiler.mdp.kernel import KernelFallback, search_kernel
from ...compiler.ir.model import Model, RewardMode
from ...compiler.mdp.sampler import FactoredSampler

RANDOM_BLOCK = 4096


class StateInfo:
    """What a kernel knows about one state; arrays are over applicable actions."""

    __slots__ = ("terminal", "terminal_reward", "actions", "rewards", "action_list", "reward_list", "cache")

    def __init__(self, terminal: bool, terminal_reward: float, actions: np.ndarray, rewards: np.ndarray):
        self.terminal = terminal
        self.terminal_reward = terminal_reward
        self.actions = actions  # applicable action indices, ascending
        self.rewards = rewards  # R(s, a) for those actions
        self.action_list = [int(a) for a in actions]  # the same as Python lists, for the loop
        self.reward_list = [float(r) for r in rewards]
        self.cache = None  # the estimator's per-state terms (see estimator._discounted)


class Uniforms:
    """Uniform numbers drawn from a generator in blocks (same stream, fewer calls)."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.block = rng.random(RANDOM_BLOCK)
        self.pos = 0

    def next(self) -> float:
        if self.pos == RANDOM_BLOCK:
            self.block = self.rng.random(RANDOM_BLOCK)
            self.pos = 0
        u = self.block[self.pos]
        self.pos += 1
        return float(u)


# Kernels in use, by their flat model's id, held weakly: a kernel holds its flat
# model, so a cache keyed by the flat model itself would keep both alive forever
# (a session that meets new flat models grew ~1 MiB a step). The last kernel is
# held strongly, so fresh planners on one problem (compare's seeds) share it.
_FLAT_KERNELS: "weakref.WeakValueDictionary" = weakref.WeakValueDictionary()
_LAST_KERNEL: list = [None]


def flat_kernel(flat: FlatModel) -> "FlatKernel":
    """The kernel of a flat model, built once while it is in use (it only reads the model)."""
    k = _FLAT_KERNELS.get(id(flat))
    if k is None or k.flat is not flat:
        k = FlatKernel(flat)
        _FLAT_KERNELS[id(flat)] = k
    _LAST_KERNEL[0] = k
    return k


class FlatKernel:
    """Likelihoods and samples read from the flat model's transition table."""

    kind = "flat"

    def __init__(self, flat: FlatModel):
        self.flat = flat
        n, A = flat.n_states, flat.n_actions
        self.n_states, self.n_actions = n, A
        self.state_shape: tuple[int, ...] = ()
        self.state_dtype = np.int64
        P = flat.transitions.tocsr()
        P.sum_duplicates()
        P.sort_indices()
        indptr = P.indptr.astype(np.int64)
        cols = P.indices.astype(np.int64)
        data = P.data.astype(np.float64)
        self._indptr, self._cols, self._data = indptr, cols, data
        # per-row cumulative probabilities, for sampling a successor
        csum = np.cumsum(data)
        before = np.concatenate(([0.0], csum))[indptr[:-1]]
        self._cdf = csum - np.repeat(before, np.diff(indptr))
        # sorted (row, column) keys: any p(s'|s,a) is one searchsorted away
        rows = np.repeat(np.arange(A * n, dtype=np.int64), np.diff(indptr))
        self._keys = rows * n + cols
        # state-major copy (rows s*A + a), so all actions of a state are one slice
        perm = (np.arange(A, dtype=np.int64)[None, :] * n + np.arange(n, dtype=np.int64)[:, None]).ravel()
        S = P[perm] if A and n else P
        sptr = S.indptr.astype(np.int64)
        self._sptr = sptr[::A] if A else np.zeros(n + 1, np.int64)
        self._scol = S.indices.astype(np.int64)
        self._sp = S.data.astype(np.float64)
        self._sact = np.repeat(np.tile(np.arange(A, dtype=np.int64), n), np.diff(sptr))
        # terminal successors pay a known reward: their part of E[V(s')] is exact
        term = flat.terminal[self._scol] if self._scol.size else np.zeros(0, bool)
        self._sp_live = np.where(term, 0.0, self._sp)
        self._sp_term = np.where(term, self._sp, 0.0)
        self._sp_term_r = self._sp_term * (flat.terminal_reward[self._scol] if self._scol.size else 0.0)
        self.exact_terminal = True
        self._info: dict[int, StateInfo] = {}
        self._seg: dict[int, tuple] = {}
        self._rows: dict[int, tuple] = {}
        self._terminal = flat.terminal
        self._terminal_reward = flat.terminal_reward
        self._applicable_T = np.ascontiguousarray(flat.applicable.T)
        self._reward_T = np.ascontiguousarray(flat.reward.T)

    # --- states -----------------------------------------------------------------

    def key(self, state) -> int:
        return int(state)

    def roots(self) -> tuple[list, np.ndarray]:
        return [int(s) for s in self.flat.init_ids], np.asarray(self.flat.init_probs, dtype=float)

    def info(self, s: int) -> StateInfo:
        got = self._info.get(s)
        if got is None:
            acts = np.flatnonzero(self._applicable_T[s])
            got = StateInfo(bool(self._terminal[s]), float(self._terminal_reward[s]), acts, self._reward_T[s, acts])
            self._info[s] = got
        return got

    def reward_bounds(self) -> tuple[float, float]:
        """(largest R(s,a) over applicable pairs, largest terminal reward)."""
        app = self.flat.applicable
        r = float(self.flat.reward[app].max()) if app.any() else -np.inf
        t = float(self._terminal_reward[self._terminal].max()) if self._terminal.any() else -np.inf
        return r, t

    def sampler_for(self, rng: np.random.Generator):
        """A function (s, a) -> s' drawing from ``rng``."""
        uni = Uniforms(rng)
        indptr, cols, cdf, n = self._indptr, self._cols, self._cdf, self.n_states
        rows = self._rows  # row -> (successors, cumulative probabilities) as Python lists
        nxt = uni.next

        def sample(s: int, a: int) -> int:
            r = a * n + s
            got = rows.get(r)
            if got is None:
                lo, hi = indptr[r], indptr[r + 1]
                got = (cols[lo:hi].tolist(), cdf[lo:hi].tolist())
                rows[r] = got
            succ, c = got
            k = bisect.bisect_right(c, nxt() * c[-1])
            return succ[k if k < len(succ) else -1]

        return sample, uni

    def likelihood(self, src, act, dst) -> np.ndarray:
        """p(dst_i | src_i, act_i) for aligned arrays."""
        n = self.n_states
        q = (np.asarray(act, np.int64) * n + np.asarray(src, np.int64)) * n + np.asarray(dst, np.int64)
        keys = self._keys
        if keys.size == 0:
            return np.zeros(q.shape)
        pos = np.minimum(np.searchsorted(keys, q), keys.size - 1)
        return np.where(keys[pos] == q, self._data[pos], 0.0)

    def successors(self, lines):
        """The CSR entries of rows ``lines`` (a * n + s), concatenated: (which line, state, probability)."""
        lo = self._indptr[lines]
        rep, pos = runs(lo, self._indptr[lines + 1] - lo)
        return rep, self._cols[pos], self._data[pos]

    def likelihood_matrix(self, s, dst, actions=None) -> np.ndarray:
        """(A, K): p(dst_k | s, a) for every action a (or only ``actions``)."""
        acts_given = np.arange(self.n_actions, dtype=np.int64) if actions is None else np.asarray(actions, np.int64)
        A, K = acts_given.size, len(dst)
        acts = np.repeat(acts_given, K)
        return self.likelihood(np.full(A * K, s, np.int64), acts, np.tile(np.asarray(dst, np.int64), A)).reshape(A, K)

    def compiled_tables(self) -> tuple:
        """The tables :func:`.compiled.run_episodes` reads, in its argument order, and its workspace width (built once)."""
        got = getattr(self, "_compiled_tables", None)
        if got is None:
            c = np.ascontiguousarray  # one layout (C) for every table: numba compiles once per layout
            got = (np.int64(self.n_states), c(self._indptr), c(self._cols), c(self._data), c(self._cdf),
                   c(self._sptr), c(self._scol), c(self._sact), c(self._sp_live), c(self._sp_term),
                   c(self._sp_term_r), c(self._applicable_T), c(self._reward_T),
                   np.ascontiguousarray(self._terminal, dtype=np.bool_),
                   np.ascontiguousarray(self._terminal_reward, dtype=np.float64),
                   # the widest state's slice: the workspace one estimate's products and masses need
                   max(int(np.diff(self._sptr).max(initial=0)), 1))
            self._compiled_tables = got
        return got

    # --- the estimator's sums ---------------------------------------------------

    def new_weights(self, levels: int, capacity: int):
        """Per depth and state id: the store's mixture and sums, and the estimator's weights."""
        return _FlatSums(self, levels)

    def _segments(self, s: int, info: StateInfo):
        """The state-major slice of s cut at its applicable actions' rows (cached)."""
        got = self._seg.get(s)
        if got is None:
            lo, hi = int(self._sptr[s]), int(self._sptr[s + 1])
            a = self._sact[lo:hi]
            # every applicable action has a non-empty row, so reduceat sees no empty segment
            starts = np.searchsorted(a, info.actions).astype(np.int64)
            cols = self._scol[lo:hi]
            if self.exact_terminal:
                p = self._sp_live[lo:hi]
                tm = np.add.reduceat(self._sp_term[lo:hi], starts) if hi > lo else np.zeros(0)
                tv = np.add.reduceat(self._sp_term_r[lo:hi], starts) if hi > lo else np.zeros(0)
                live = 1.0 - tm
                # (estimated mass, its inverse, nothing left to estimate, terminal value)
                pre = (live, 1.0 / np.maximum(live, 1e-12), live <= 1e-12, tv)
            else:
                p, pre = self._sp[lo:hi], None
            got = (cols, p[:, None], starts, pre)
            self._seg[s] = got
        return got

    def weighted_sums(self, s: int, info: StateInfo, weights: "_DenseView"):
        """Sums over the applicable actions of ``s`` for the estimate there.

        (den, num, cov, terminal): sum_i u_i p(s'_i|s,a), sum_i u_i V_i
        p(s'_i|s,a), the mass of p(.|s,a) on the stored next states, and, when
        ``exact_terminal``, (live, 1/live, live == 0, terminal value) per action,
        live being the mass of the non-terminal successors: the terminal ones
        then stay out of the first three sums.
        """
        cols, p, starts, pre = self._segments(s, info)
        sums = np.add.reduceat(weights.table[cols] * p, starts, axis=0)
        return sums[:, 0], sums[:, 1], sums[:, 2], pre

    def terminal_split(self, s: int):
        """(mass, expected reward) of the terminal successors of s, per action."""
        lo, hi = self._sptr[s], self._sptr[s + 1]
        a = self._sact[lo:hi]
        A = self.n_actions
        return (np.bincount(a, self._sp_term[lo:hi], minlength=A),
                np.bincount(a, self._sp_term_r[lo:hi], minlength=A))

    def is_terminal(self, states) -> np.ndarray:
        return self._terminal[np.asarray(states, np.int64)]


class _FlatSums:
    """The flat kernel's per-state bookkeeping of a store (see :mod:`.store`).

    Per level d and state id s': the mixture ``Q[s'] = sum_j p(s' | s_j,
    a_j)`` over the ring's pairs, the sums ``G[s']`` of the age factors g_i
    and ``GV[s']`` of g_i V_i over the samples whose next state is s', and
    their number. The estimator reads ``table[d]`` (n, 3): ``G/Q``, ``GV/Q``
    and 1.0 where a sample is -- a state's three entries side by side, so a
    state's successors are one gather. A sample entering or leaving changes
    Q at its pair's successors and the sums at its next state, and only
    those entries of the table are recomputed.
    """

    incremental = True
    FIRST = 2  # levels 0 and 1 are never weighed (Q_1 = R exactly): no arrays for them

    def __init__(self, kernel: FlatKernel, levels: int):
        n = kernel.n_states
        m = max(levels - self.FIRST, 0)
        self.kernel, self.n = kernel, n
        self.table = np.zeros((m, n, 3))
        self._rows = self.table.reshape(m * n, 3)
        self._views = [_DenseView(self.table[k]) for k in range(m)]
        self._q = np.zeros((m, n))
        self._g = np.zeros((m, n))
        self._gv = np.zeros((m, n))
        self._c = np.zeros((m, n), dtype=np.int32)  # at most the ring's capacity

    def view(self, d: int) -> "_DenseView":
        return self._views[d - self.FIRST]

    def sums(self) -> tuple:
        """(Q, G, GV, count, table) per weighed level and state, for :mod:`.compiled` to update in place."""
        return self._q, self._g, self._gv, self._c, self.table

    def mixture(self, d: int, states) -> np.ndarray:
        return self._q[d - self.FIRST, states]

    def add(self, ds, src, act, dst, g, value, old=None) -> None:
        """Samples (ds[t], src[t], act[t], dst[t]) with factors g and values enter; ``old`` ones leave.

        ``old`` is None or (levels, src, act, dst, g, value) of the evicted samples.
        """
        n, first = self.n, self.FIRST
        lines, at = act * n + src, (ds - first) * n
        sign = np.ones(ds.size)
        here, gs, gvs, cs = at + dst, g, g * value, np.ones(ds.size, np.int32)
        if old is not None:
            de, s_o, a_o, d_o, g_o, v_o = old
            lines = np.concatenate((lines, a_o * n + s_o))
            at_o = (de - first) * n
            at = np.concatenate((at, at_o))
            sign = np.concatenate((sign, -np.ones(de.size)))
            here = np.concatenate((here, at_o + d_o))
            gs = np.concatenate((gs, -g_o))
            gvs = np.concatenate((gvs, -g_o * v_o))
            cs = np.concatenate((cs, -np.ones(de.size, np.int32)))
        rep, cols, probs = self.kernel.successors(lines)
        mixed = at[rep] + cols
        np.add.at(self._q.reshape(-1), mixed, probs * sign[rep])
        np.add.at(self._g.reshape(-1), here, gs)
        np.add.at(self._gv.reshape(-1), here, gvs)
        np.add.at(self._c.reshape(-1), here, cs)
        self._update(np.concatenate((mixed, here)))

    def _update(self, idx) -> None:
        """Recompute the table's entries ``idx`` ((level - FIRST) * n + state)."""
        c = self._c.reshape(-1)[idx] > 0
        g, gv = self._g.reshape(-1), self._gv.reshape(-1)
        # exact zeros where no sample is left (adding and subtracting leaves rounding residue)
        G = np.where(c, g[idx], 0.0)
        GV = np.where(c, gv[idx], 0.0)
        g[idx], gv[idx] = G, GV
        # where a sample is, Q includes its own pair's p(s'_i | s_i, a_i) > 0; the floor keeps
        # a cancelling sum (a tiny probability beside large ones) from dividing by zero
        inv = 1.0 / np.where(c, np.maximum(self._q.reshape(-1)[idx], 1e-300), 1.0)
        out = np.empty((idx.size, 3))
        np.multiply(G, inv, out=out[:, 0])
        np.multiply(GV, inv, out=out[:, 1])
        out[:, 2] = c
        self._rows[idx] = out

    def rebuild(self, ds, src, act, dst, g, value, valid) -> None:
        """Levels ``ds`` from their samples (rows of the store's arrays, masked by ``valid``)."""
        for a in (self._q, self._g, self._gv, self._c, self.table):
            a[ds - self.FIRST] = 0
        levels = np.repeat(ds, valid.sum(axis=1))
        self.add(levels, src[valid], act[valid], dst[valid], g[valid], value[valid])


class _DenseView:
    __slots__ = ("table",)

    def __init__(self, table):
        self.table = table  # (n, 3): sum of u, sum of u*V, 1.0 where a sample is


class _StackedWeights:
    """The factored kernel's view of each depth: the stored next states and weights."""

    def __init__(self, levels: int):
        self.levels = [_StackedView() for _ in range(levels)]

    def view(self, d: int) -> "_StackedView":
        return self.levels[d]

    def refresh(self, ds, dst, u, uv, valid, g=None):
        for t, d in enumerate(ds):
            m = int(valid[t].sum())
            self.levels[d].set(dst[t, :m], u[t, :m], uv[t, :m], None if g is None else g[t, :m])


class _StackedView:
    __slots__ = ("dst", "u", "uv", "first", "g_mean")

    def __init__(self):
        self.dst = self.u = self.uv = self.first = None
        self.g_mean = 1.0

    def set(self, dst: np.ndarray, u: np.ndarray, uv: np.ndarray, g: np.ndarray | None = None):
        self.dst, self.u, self.uv = dst.copy(), u.copy(), uv.copy()
        self.first = np.zeros(dst.shape[0])  # 1.0 at the first sample of each distinct next state
        self.first[first_of_each(dst)] = 1.0
        self.g_mean = float(g.mean()) if g is not None and g.size else 1.0


def first_of_each(rows: np.ndarray) -> np.ndarray:
    """The indices of the first occurrence of each distinct row, ascending.

    (``np.unique(axis=0)`` does the same through structured dtypes, at
    0.2-0.3 ms a call on a few hundred rows, paid once per stored level.)
    """
    n = rows.shape[0]
    if n == 0:
        return np.zeros(0, np.int64)
    flat = np.ascontiguousarray(rows.reshape(n, -1))
    keys = flat.view(np.dtype((np.void, flat.dtype.itemsize * flat.shape[1]))).ravel()
    _, first = np.unique(keys, return_index=True)
    return np.sort(first)


class FactoredKernel:
    """Likelihoods and samples from the factored model; no state enumeration."""

    kind = "factored"
    exact_terminal = False  # its successors are never enumerated

    def __init__(self, model: Model, sampler: FactoredSampler | None = None, compiled: bool = True):
        self.model = model
        self.sampler = sampler or FactoredSampler(model)
        if compiled and self.sampler.kernel is None:
            # the compiled search kernel where it is loaded or compiled on this machine: the same draws and
            # likelihoods (to 1e-12), without numpy's cost per call on the small batches an episode makes
            kernel = search_kernel(model)
            if kernel is not None:
                self.sampler.attach_kernel(kernel)
        self.n_actions = len(model.actions)
        self.n_states = None
        self.state_shape = (len(model.state_vars),)
        self.state_dtype = np.int64
        self._info: dict[bytes, StateInfo] = {}
        self._needed = _reward_closure(model)
        interm_needed, next_needed = self._needed
        # the same, as the search kernel's variable positions (intermediates first)
        positions = sorted(interm_needed) + [len(model.interm_vars) + j for j in sorted(next_needed)]
        self._reward_positions = np.array(positions, dtype=np.int64)

    def key(self, state) -> bytes:
        return np.asarray(state, dtype=np.int64).tobytes()

    def info(self, s: np.ndarray) -> StateInfo:
        k = s.tobytes()
        got = self._info.get(k)
        if got is None:
            row = s[None, :]
            sm = self.sampler
            if bool(sm.terminal(row)[0]):
                got = StateInfo(True, float(sm.terminal_reward(row)[0]), np.zeros(0, np.int64), np.zeros(0))
            else:
                acts = np.flatnonzero(sm.applicable(row)[0])
                got = StateInfo(False, 0.0, acts, self.expected_rewards(np.repeat(row, acts.size, axis=0), acts))
            self._info[k] = got
        return got

    def reward_bounds(self) -> tuple[float | None, float | None]:
        """Bounds of the reward and the terminal reward over the variables' domains (None: unbounded)."""
        return _bound(self.model.reward, self.model), _bound(self.model.terminal_reward, self.model)

    def expected_rewards(self, rows: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """E[reward | s, a] per row, enumerating the variables the reward reads."""
        sm = self.sampler
        n = rows.shape[0]
        interm_needed, next_needed = self._needed
        if sm.kernel is not None and n:
            try:
                return sm.kernel.expected_rewards(rows, actions, self._reward_positions)
            except KernelFallback:  # a row in error: the interpreter names it
                pass
        batch = sm.batch(rows, actions)
        if not interm_needed and not next_needed:
            return full(sm.reward_fn(batch), n, float)
        base = np.arange(n)
        weight = np.ones(n)
        for layer, needed, evs in ((Layer.INTERM, interm_needed, sm.interm), (Layer.NEXT, next_needed, sm.next)):
            for k in sorted(needed):
                r, idx, p = evs[k].outcomes(batch)
                order = np.argsort(r, kind="stable")
                r, idx, p = r[order], idx[order], p[order]
                batch = batch.take(r)
                (batch.interm if layer is Layer.INTERM else batch.nxt)[:, k] = idx
                base, weight = base[r], weight[r] * p
        values = full(sm.reward_fn(batch), batch.n, float)
        return np.bincount(base, weights=weight * values, minlength=n)

    def sampler_for(self, rng: np.random.Generator):
        step_one = self.sampler.step_one

        def sample(s: np.ndarray, a: int) -> np.ndarray:
            return step_one(s, a, rng)

        return sample, None

    def likelihood(self, src, act, dst) -> np.ndarray:
        src = np.asarray(src, np.int64)
        if src.shape[0] == 0:
            return np.zeros(0)
        return self.sampler.likelihood(src, np.asarray(act, np.int64), np.asarray(dst, np.int64))

    def rows(self, src, act, ring_dst, valid):
        rep, slot = np.nonzero(valid)
        out = np.zeros(valid.shape)
        out[rep, slot] = self.likelihood(src[rep], act[rep], ring_dst[rep, slot])
        return out

    def columns(self, dst, ring_src, ring_act, valid):
        rep, slot = np.nonzero(valid)
        out = np.zeros(valid.shape)
        out[rep, slot] = self.likelihood(ring_src[rep, slot], ring_act[rep, slot], dst[rep])
        return out

    def likelihood_matrix(self, s, dst, actions=None) -> np.ndarray:
        """(A, K): p(dst_k | s, a) for every action a (or only ``actions``)."""
        acts_given = np.arange(self.n_actions, dtype=np.int64) if actions is None else np.asarray(actions, np.int64)
        A, K = acts_given.size, len(dst)
        dst = np.asarray(dst, np.int64).reshape(K, -1)
        compiled = self.sampler.kernel
        if compiled is not None and A and K:
            try:  # one distribution per variable and action, not one per successor
                return compiled.likelihood_matrix(np.asarray(s, np.int64), acts_given, dst)
            except KernelFallback:
                pass
        src = np.repeat(np.asarray(s, np.int64)[None, :], A * K, axis=0)
        acts = np.repeat(acts_given, K)
        return self.likelihood(src, acts, np.tile(dst, (A, 1))).reshape(A, K)

    def new_weights(self, levels: int, capacity: int):
        return _StackedWeights(levels)

    def weighted_sums(self, s, info: StateInfo, weights: "_StackedView"):
        L = self.likelihood_matrix(s, weights.dst, info.actions)
        return L @ weights.u, L @ weights.uv, L @ weights.first, None


def _reward_closure(model: Model) -> tuple[set[int], set[int]]:
    """Intermediate and next-state variables the reward reads, with what they read."""
    interm, nxt = set(), set()
    todo = []

    def visit(expr):
        for ref in refs(expr):
            if ref.layer is Layer.INTERM and ref.index not in interm:
                interm.add(ref.index)
                todo.append(model.interm_cpds[ref.index])
            elif ref.layer is Layer.NEXT and ref.index not in nxt:
                nxt.add(ref.index)
                todo.append(model.next_cpds[ref.index])

    for t in model.reward.terms:
        visit(t.condition)
        visit(t.value)
    while todo:
        cpd = todo.pop()
        for rule in cpd.rules:
            visit(rule.condition)
            for o in rule.dist.outcomes:
                visit(o.prob)
                visit(o.value)
    return interm, nxt


def _bound(reward, model) -> float | None:
    """The largest value ``reward`` can pay, over every value its terms can read (a sound interval bound of
    each term's condition and value over the variables' domains, :mod:`symbio.compiler.ir.bounds`): a
    constant term pays its value; ``reward = count of the dice showing six`` at most the number of dice.
    None where a term's value has no finite upper bound."""
    rb = _domain_bounds(model)
    cache: dict = {}
    terms = []  # (whether its condition may hold, must hold; its value's upper bound)
    for t in reward.terms:
        lo, hi = truth(bounds(t.condition, rb, cache))
        if not hi:
            continue  # a condition that holds nowhere pays nothing
        value = bounds(t.value, rb, cache)
        if isinstance(value, frozenset) or not np.isfinite(value[1]):
            return None
        terms.append((bool(lo), float(value[1])))
    if reward.mode is RewardMode.ADDITIVE:  # at most every term that may hold and pays more than nothing
        return float(sum(v if must else max(v, 0.0) for must, v in terms))
    if not terms:
        return 0.0
    top = max(v for _, v in terms)
    return max(top, 0.0) if _may_match_none(reward) else top


def _domain_bounds(model):
    """A variable reference's bounds over its domain (:func:`symbio.compiler.ir.bounds.ref_bounds_for`)."""
    layers = {Layer.CUR: model.state_vars, Layer.NEXT: model.state_vars, Layer.INTERM: model.interm_vars,
              Layer.ACTION: model.action_vars}
    return ref_bounds_for(lambda ref: layers[ref.layer][ref.index].domain)


def _may_match_none(reward) -> bool:
    """First-match rewards pay 0 when no term holds; a final ``true`` term rules that out."""
    from ...compiler.ir.expr import TRUE

    return not reward.terms or reward.terms[-1].condition != TRUE


class LazyKernel:
    """Likelihoods and samples from a lazy model (:mod:`symbio.compiler.mdp.lazy`): nothing grounded.

    States are the model's ids (numbered as they are met), so the store keeps
    them like the flat kernel's; the mixture is kept per sample as for the
    factored kernel (a state's successors are not known ahead). The model
    memoises each (state, action) pair it evaluated, so repeated likelihoods
    are dictionary lookups.
    """

    kind = "lazy"
    exact_terminal = False
    n_states = None
    state_shape: tuple[int, ...] = ()
    state_dtype = np.int64

    def __init__(self, model):
        self.model = model
        self._info: dict[int, StateInfo] = {}

    @property
    def n_actions(self) -> int:
        return self.model.n_actions

    def key(self, state) -> int:
        return int(state)

    def roots(self, view=None) -> tuple[list, np.ndarray]:
        """The model's initial states and probabilities (``view``'s: a rooted view of the same model)."""
        roots = (self.model if view is None else view).roots()
        return [s for s, _p in roots], np.array([p for _s, p in roots], dtype=float)

    def info(self, s) -> StateInfo:
        s = int(s)
        got = self._info.get(s)
        if got is None:
            terminal, terminal_reward, actions, rewards = self.model.info(s)
            got = StateInfo(terminal, terminal_reward, np.asarray(actions, np.int64), np.asarray(rewards, float))
            self._info[s] = got
        return got

    def reward_bounds(self) -> tuple[float | None, float | None]:
        return self.model.reward_bounds()

    def sampler_for(self, rng: np.random.Generator):
        model = self.model

        def sample(s, a):
            return model.sample(int(s), int(a), rng)

        return sample, None

    def drawn(self, s, a) -> bool:
        """Whether (s, a)'s successor was drawn where the model could not enumerate it (a continuous
        value, or more branches than it enumerates): a state no other sample is likely to meet again."""
        return self.model.row_probs(int(s), int(a)) is None

    def _lookup(self, s: int, a: int):
        """p(. | s, a) as a function of a successor id: a dictionary's ``get`` where the model
        enumerated the pair's successors, else the model's own likelihood."""
        probs = self.model.row_probs(s, a)
        if probs is not None:
            return lambda d: probs.get(d, 0.0)
        lik = self.model.likelihood
        return lambda d: lik(s, a, d)

    def likelihood(self, src, act, dst) -> np.ndarray:
        rows: dict = {}
        out = []
        for s, a, d in zip(np.ravel(src).tolist(), np.ravel(act).tolist(), np.ravel(dst).tolist()):
            f = rows.get((s, a))
            if f is None:
                f = rows[(s, a)] = self._lookup(s, a)
            out.append(f(d))
        return np.array(out, dtype=float)

    # the store's likelihood tables, from likelihood() alone: the factored kernel's, unchanged
    rows = FactoredKernel.rows
    columns = FactoredKernel.columns

    def likelihood_matrix(self, s, dst, actions=None) -> np.ndarray:
        """(A, K): p(dst_k | s, a) for the given actions (default: every action met so far)."""
        acts = np.arange(self.n_actions, dtype=np.int64) if actions is None else np.asarray(actions, np.int64)
        dst = np.asarray(dst, np.int64).ravel().tolist()
        s = int(s)
        out = np.zeros((acts.size, len(dst)))
        for i, a in enumerate(acts.tolist()):
            f = self._lookup(s, a)
            out[i] = [f(d) for d in dst]
        return out

    def new_weights(self, levels: int, capacity: int):
        return _StackedWeights(levels)

    def weighted_sums(self, s, info: StateInfo, weights: "_StackedView"):
        """As the factored kernel's, but the coverage of a pair whose successor is drawn (a density, not
        a mass on the stored states) is the importance-sampling estimate of the successor mass near the
        stored samples, ``sum_i p(s'_i|s,a) g_i / sum_j p(s'_i|s_j,a_j)`` over the mean age factor (1 where
        the samples cover p(.|s,a), less where none is near): the density summed over the stored states
        is no probability."""
        L = self.likelihood_matrix(s, weights.dst, info.actions)
        den = L @ weights.u
        cov = L @ weights.first
        drawn = [self.drawn(s, a) for a in info.action_list]
        if any(drawn):
            cov = np.where(drawn, den / weights.g_mean, cov)
        return den, L @ weights.uv, cov, None

    def is_terminal(self, states) -> np.ndarray:
        return np.array([self.info(int(s)).terminal for s in np.ravel(states)], dtype=bool)
