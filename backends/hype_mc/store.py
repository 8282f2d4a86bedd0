"""The episode store: HYPE's memory of previous episodes, one level per depth.

Every step of an episode leaves one *sample* at the depth (steps to go) ``d``
it was taken at: the state s_i, the action a_i, the sampled next state s'_i
and the value V_i backed up for s'_i (an estimate of V_{d-1}(s'_i)), with
the number of the episode that made it. A level keeps the last
``previous_episodes`` samples in a ring.

The estimator (:mod:`.estimator`) weighs sample i by
``(1 - decay)^age_i / q(s'_i)`` where ``q(s'_i) = mean_j p(s'_i | s_j, a_j)``
is the proposal that generated it: the mixture of the transition
distributions of the stored state-action pairs. Age factors are kept as
(1-decay)^-(e_i - e0), growing with the episode number; the common factor
cancels in the self-normalised estimate (as does the mixture's 1/m).

The mixture is kept in one of two ways, chosen by the kernel's weights
object (``kernel.new_weights``):

* *per state* (the flat kernel, ``incremental``): q depends on s'_i only,
  so the weights keep, per level and state id, the mixture
  ``Q[s'] = sum_j p(s' | s_j, a_j)`` and the sums of the age factors (and
  of factor times value) of the samples that end in s'; a new or evicted
  sample changes them at its pair's successors and its next state only,
  O(successors) per sample, never O(ring);
* *per sample* (the factored kernel, whose states have no ids): the matrix
  ``M[j, i] = p(s'_i | s_j, a_j)`` over the ring and its column sums,
  updated in O(ring) likelihoods per new sample (one new row, one new
  column).

All levels live in shared arrays indexed by depth, so an episode's samples
(one per level it reached) are stored in one vectorised pass. :class:`Level`
is a view of one depth.
"""

from __future__ import annotations

import numpy as np

_GROWTH_LIMIT = 1e200


class EpisodeStore:
    """Levels for depths 1..D (level d holds samples taken with d steps to go)."""

    def __init__(self, depth: int, capacity: int, kernel, decay: float):
        self.depth = depth
        self.capacity = capacity
        self.kernel = kernel
        self.decay = decay
        self.log_keep = float(np.log1p(-decay)) if decay > 0 else 0.0
        D1, L = depth + 1, capacity
        shape = (D1, L) + tuple(kernel.state_shape)
        self.src = np.zeros(shape, dtype=np.int64)
        self.dst = np.zeros(shape, dtype=np.int64)
        self.act = np.zeros((D1, L), dtype=np.int64)
        self.value = np.zeros((D1, L))
        self.episode = np.zeros((D1, L), dtype=np.int64)
        self.g = np.zeros((D1, L))
        self.err = np.zeros((D1, L))  # a standard error of V_i where a backup estimated it (planner._sweep), else 0
        self.propagated = False       # whether any err is set (the estimator adds it to the root's spread)
        self.count = np.zeros(D1, dtype=np.int64)  # samples ever added per level
        self.e0 = None
        self.weights = kernel.new_weights(D1, L)
        self.incremental = bool(getattr(self.weights, "incremental", False))
        if not self.incremental:
            self.M = np.zeros((D1, L, L))
            self.colsum = np.zeros((D1, L))
            self.u = np.zeros((D1, L))
        self.episodes = 0  # episodes stored so far (numbers the next one)
        self._slots = np.arange(L)

    # --- views ------------------------------------------------------------------

    def level(self, d: int) -> "Level":
        return Level(self, d)

    def samples(self, d: int) -> int:
        return int(min(self.count[d], self.capacity))

    def sizes(self, ds) -> np.ndarray:
        return np.minimum(self.count[ds], self.capacity)

    def valid(self, ds) -> np.ndarray:
        """(len(ds), L): which slots of levels ``ds`` hold a sample."""
        return self._slots[None, :] < self.sizes(ds)[:, None]

    # --- adding -----------------------------------------------------------------

    def add_episode(self, steps) -> None:
        """Store the samples of one finished episode: (d, s, a, s', V(s')) tuples."""
        if steps:
            self.add_samples(steps, self.episodes)
        self.episodes += 1

    def add_samples(self, steps, episode: int) -> None:
        """Store samples at distinct depths, all made by episode ``episode``."""
        L = self.capacity
        d_list, s_list, a_list, s2_list, v_list = zip(*steps)
        ds = np.array(d_list, dtype=np.int64)
        ks = self.count[ds] % L
        evict = self.count[ds] >= L
        w_idx = np.flatnonzero(ds >= 2)  # with one step to go Q = R exactly: level 1 is kept, never weighed
        dw, kw = ds[w_idx], ks[w_idx]
        S = np.array(s_list, dtype=np.int64)
        S2 = np.array(s2_list, dtype=np.int64)
        A = np.array(a_list, dtype=np.int64)
        V = np.array(v_list, dtype=np.float64)
        old = None
        if w_idx.size and evict.any():  # the evicted samples leave the mixture and the sums
            ev = evict[w_idx]
            de, ke = dw[ev], kw[ev]
            if self.incremental:
                old = (de, self.src[de, ke], self.act[de, ke], self.dst[de, ke], self.g[de, ke],
                       self.value[de, ke])
            else:
                self.colsum[de] -= self.M[de, ke]
        self.src[ds, ks] = S
        self.dst[ds, ks] = S2
        self.act[ds, ks] = A
        self.value[ds, ks] = V
        self.err[ds, ks] = 0.0
        self.episode[ds, ks] = episode
        self.count[ds] += 1
        if not w_idx.size:
            return
        if self.e0 is None:
            self.e0 = episode
        g = np.exp(-self.log_keep * (episode - self.e0))
        if g > _GROWTH_LIMIT:  # keep the growing factors finite: restart them here
            self.e0 = episode
            self._regrow()  # (per state: rebuilt from the ring, the new samples included)
            if self.incremental:
                return
            g = 1.0
        self.g[dw, kw] = g
        if self.incremental:
            self.weights.add(dw, S[w_idx], A[w_idx], S2[w_idx], np.full(dw.size, g), V[w_idx], old)
            wrapped = dw[self.count[dw] % L == 0]
            if wrapped.size:  # a whole ring replaced: recompute from scratch, no rounding drift
                self._rebuild_weights(wrapped)
        else:
            self._add_to_matrix(dw, kw, S[w_idx], A[w_idx], S2[w_idx])

    def _add_to_matrix(self, dw, kw, S_w, a_new, S2_w) -> None:
        """The per-sample mixture: the new pairs' rows and next states' columns of M."""
        valid = self.valid(dw)
        # the new pair against its ring's next states (rows) ...
        rows = self.kernel.rows(S_w, a_new, self.dst[dw], valid)
        self.M[dw, kw, :] = rows
        self.colsum[dw] += rows
        # ... and every ring pair against the new next state (columns): when that
        # state is already in the ring its column is there to copy
        same = self.dst[dw] == (S2_w[:, None] if S2_w.ndim == 1 else S2_w[:, None, :])
        if same.ndim == 3:
            same = same.all(axis=2)
        same &= valid
        same[np.arange(dw.size), kw] = False
        donor = same.any(axis=1)
        if donor.any():
            t = np.flatnonzero(donor)
            src_slot = same[t].argmax(axis=1)
            self.M[dw[t], :, kw[t]] = self.M[dw[t], :, src_slot]
        fresh = np.flatnonzero(~donor)
        if fresh.size:
            df = dw[fresh]
            self.M[df, :, kw[fresh]] = self.kernel.columns(S2_w[fresh], self.src[df], self.act[df], valid[fresh])
        self.colsum[dw, kw] = self.M[dw, :, kw].sum(axis=1)
        self._reweigh(dw)

    def _regrow(self) -> None:
        """Age factors from the new e0 on every level (they cancel per level: only their ratios matter)."""
        live = self.valid(np.arange(self.depth + 1))
        self.g = np.where(live, np.exp(-self.log_keep * (self.episode - self.e0)), 0.0)
        ds = np.arange(2, self.depth + 1)
        if self.incremental:
            self._rebuild_weights(ds)
        else:
            self._reweigh(ds)

    def _reweigh(self, ds: np.ndarray) -> None:
        """Per-sample mixture: u = g / q on levels ``ds`` and the kernel's view of them."""
        if ds.size == 0:
            return
        valid = self.valid(ds)
        # q_i >= p(s'_i | s_i, a_i) / m > 0; the floor keeps rounding from dividing by zero
        u = np.where(valid, self.g[ds] / np.maximum(self.colsum[ds], 1e-300), 0.0)
        self.u[ds] = u
        self.weights.refresh(ds, self.dst[ds], u, u * self.value[ds], valid, self.g[ds])

    def _rebuild_weights(self, ds: np.ndarray) -> None:
        """Per-state mixture: levels ``ds`` recomputed from their samples."""
        self.weights.rebuild(ds, self.src[ds], self.act[ds], self.dst[ds], self.g[ds], self.value[ds],
                             self.valid(ds))

    def weights_of(self, d: int) -> np.ndarray:
        """u_i = g_i / q(s'_i) of level d's samples (up to a common factor)."""
        m = self.samples(d)
        if d < 2:
            return np.zeros(0)
        if self.incremental:
            return self.g[d, :m] / np.maximum(self.weights.mixture(d, self.dst[d, :m]), 1e-300)
        return self.u[d, :m]

    def mixture_of(self, d: int) -> np.ndarray:
        """sum_j p(s'_i | s_j, a_j) over level d's ring, per sample i (0 beyond the samples)."""
        if self.incremental:
            m = self.samples(d)
            out = np.zeros(self.capacity)
            if d >= 2:  # levels below are never weighed
                out[:m] = self.weights.mixture(d, self.dst[d, :m])
            return out
        return self.colsum[d]

    def matrix_of(self, d: int) -> np.ndarray:
        """M[j, i] = p(s'_i | s_j, a_j) over level d's ring (computed when kept per state)."""
        if not self.incremental:
            return self.M[d]
        L, m = self.capacity, self.samples(d)
        out = np.zeros((L, L))
        if m:
            i = np.repeat(np.arange(m), m)
            j = np.tile(np.arange(m), m)
            out[:m, :m] = self.kernel.likelihood(self.src[d, i], self.act[d, i], self.dst[d, j]).reshape(m, m)
        return out

    # --- moving samples (reuse between decisions) ------------------------------------

    def rebuild(self, d: int, weights: bool = True) -> None:
        """Recompute level d's mixture and decay factors from its samples.

        ``weights=False`` (per-state mixture only): the decay factors alone,
        for a caller that rebuilds the per-state sums itself (the compiled loop).
        """
        m = self.samples(d)
        self.g[d] = 0.0
        if m and d >= 2:
            if self.e0 is None:
                self.e0 = int(self.episode[d, :m].max())
            self.g[d, :m] = np.exp(-self.log_keep * (self.episode[d, :m] - self.e0))
            if self.g[d, :m].max() > _GROWTH_LIMIT:
                self.e0 = int(self.episode[d, :m].max())
                self._regrow()
        if self.incremental:
            if d >= 2 and weights:
                self._rebuild_weights(np.array([d]))
            return
        self.M[d] = 0.0
        self.colsum[d] = 0.0
        if m and d >= 2:
            i = np.repeat(np.arange(m), m)
            j = np.tile(np.arange(m), m)
            lik = self.kernel.likelihood(self.src[d, i], self.act[d, i], self.dst[d, j]).reshape(m, m)
            self.M[d, :m, :m] = lik
            self.colsum[d, :m] = lik.sum(axis=0)
        self.refresh(d)

    def refresh(self, d: int) -> None:
        """Bring the estimator's view of level d up to date with its values."""
        if d < 2:
            return
        if self.incremental:
            self._rebuild_weights(np.array([d]))
        else:
            self._reweigh(np.array([d]))


class Level:
    """A view of the samples stored at one depth."""

    __slots__ = ("store", "depth")

    def __init__(self, store: EpisodeStore, depth: int):
        self.store = store
        self.depth = depth

    @classmethod
    def standalone(cls, depth: int, capacity: int, kernel, decay: float) -> "Level":
        """A level in a store of its own (for tests and tools)."""
        return EpisodeStore(depth, capacity, kernel, decay).level(depth)

    @property
    def size(self) -> int:
        return self.store.samples(self.depth)

    @property
    def capacity(self) -> int:
        return self.store.capacity

    src = property(lambda self: self.store.src[self.depth])
    dst = property(lambda self: self.store.dst[self.depth])
    act = property(lambda self: self.store.act[self.depth])
    value = property(lambda self: self.store.value[self.depth])
    err = property(lambda self: self.store.err[self.depth])
    episode = property(lambda self: self.store.episode[self.depth])
    colsum = property(lambda self: self.store.mixture_of(self.depth))
    M = property(lambda self: self.store.matrix_of(self.depth))

    @property
    def u(self) -> np.ndarray:
        """Importance weights (1-decay)^age_i / q_i of the stored samples, up to a common factor."""
        return self.store.weights_of(self.depth)

    @property
    def weights(self):
        return self.store.weights.view(self.depth)

    def add(self, src, act: int, dst, value: float, episode: int) -> None:
        self.store.add_samples([(self.depth, src, act, dst, value)], episode)

    def set_values(self, values: np.ndarray) -> None:
        self.store.value[self.depth, : self.size] = values

    def refresh(self) -> None:
        self.store.refresh(self.depth)

    def rebuild(self) -> None:
        self.store.rebuild(self.depth)

    def set_count(self, k: int) -> None:
        self.store.count[self.depth] = k

    def ordered(self) -> np.ndarray:
        """Slots from oldest to newest."""
        m = self.size
        count = int(self.store.count[self.depth])
        if count <= self.capacity:
            return np.arange(m)
        k = count % self.capacity
        return np.concatenate((np.arange(k, m), np.arange(k)))
