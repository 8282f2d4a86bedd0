"""Exact successor distributions of (state, action) pairs that have few successor branches.

The factored model's next state is decided variable by variable; splitting
every pair's row at each variable into one branch per outcome (as the flat
builder does for a whole BFS layer) gives the pair's successors with their
probabilities, and the reward on every branch its expectation. A pair
whose branches pass ``cap`` is dropped from the enumeration as soon as they
do (its outcomes are then sampled), so the cost stays near that of one
sampling call whatever the model's branching.
"""

from __future__ import annotations

import numpy as np

from ...compiler.mdp.evaluate import full


def enumerate_pairs(sampler, states: np.ndarray, actions: np.ndarray, cap: int):
    """Per pair: (successor rows, probabilities, rewards), a row per branch, or None past ``cap`` branches.

    Equal successor rows (branches through different intermediate values)
    are not merged here.
    """
    n = states.shape[0]
    batch = sampler.batch(states, actions)
    base = np.arange(n)
    prob = np.ones(n)
    alive = np.ones(n, dtype=bool)
    for layer_is_interm, evs in ((True, sampler.interm), (False, sampler.next)):
        for col, ev in enumerate(evs):
            if batch.n == 0:
                break
            r, k, p = ev.outcomes(batch)
            keep = p > 0
            r, k, p = r[keep], k[keep], p[keep]
            counts = np.bincount(base[r], minlength=n)
            over = counts > cap
            if over.any():
                alive &= ~over
                keep = alive[base[r]]
                r, k, p = r[keep], k[keep], p[keep]
            order = np.argsort(r, kind="stable")
            r, k, p = r[order], k[order], p[order]
            batch = batch.take(r)
            (batch.interm if layer_is_interm else batch.nxt)[:, col] = k
            base, prob = base[r], prob[r] * p
    out: list = [None] * n
    if batch.n == 0:
        return out
    rewards = full(sampler.reward_fn(batch), batch.n, float)
    nxt = batch.nxt
    order = np.argsort(base, kind="stable")
    starts = np.searchsorted(base[order], np.arange(n + 1))
    for i in np.flatnonzero(alive).tolist():
        idx = order[starts[i]:starts[i + 1]]
        out[i] = (nxt[idx], prob[idx], rewards[idx])
    return out
