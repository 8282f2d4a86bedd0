"""HYPE's importance-sampling estimate of Q(s, a) from the stored samples.

At depth d (steps to go), with the samples of level d (:mod:`.store`)::

    Q_d(s, a) = R(s, a) + gamma * sum_i w_i V_i / sum_i w_i
    w_i       = (1 - decay)^age_i * p(s'_i | s, a) / q(s'_i)

a self-normalised importance-sampling estimate of E[V_{d-1}(s') | s, a] whose
proposal q is the mixture of the stored pairs' transition distributions. An
action with no weighted support (every w_i zero) gets the optimistic value
``R(s, a) + gamma * maxV``. With one step to go Q_1(s, a) = R(s, a) exactly
(V_0 = 0), the same convention as value iteration.

Two refinements over HYPE, both documented in :mod:`.params`: on the flat
path the terminal successors of (s, a) are left out of the sums and their
share of E[V(s')] added exactly (their value is their known terminal
reward; HYPE estimates it from samples, and a goal no stored sample reached
is simply missing from its estimate); and a second, *filled* estimate values
the successor mass that falls on no stored next state at the bound instead
of renormalising it away, which the planner may use to choose actions.

The standard error reported for a root estimate is the usual delta-method
one for a self-normalised estimate, ``gamma * sqrt(sum_i wn_i^2 (V_i - mu)^2)``
with ``wn`` the normalised weights; its effective sample size is
``1 / sum_i wn_i^2``. Where the stored values are estimates themselves
(``storing=auto`` on the lazy path: the planner's sweeps give each one the
standard error of the estimate it is), their errors add
``(sum_i wn_i err_i)^2`` to the variance: taken as fully correlated, since
the values of nearby states rest on the same samples below (on coke_pose.pl
the samples of a rarely taken root action share one estimate, and the
delta-method term alone was ~0 there while the estimate was 5-11 off).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import StateInfo, first_of_each
from .store import Level


def q_values(kernel, level: Level | None, s, info: StateInfo, gamma: float, optimistic: float):
    """Q over the applicable actions at ``s``: (renormalised, filled, supported).

    ``renormalised`` is HYPE's estimate: the mass of p(.|s,a) that falls on no
    stored next state is renormalised away. ``filled`` values that unseen mass
    at the optimistic bound instead (see ``unseen`` in :mod:`.params`).
    ``supported`` is None at depth 1, where both are exact.
    """
    if level is None:  # one step to go
        return info.rewards, info.rewards, None
    return estimate(kernel, level.weights if level.size else None, s, info, gamma, optimistic)


class _Falses(dict):
    """n -> a read-only all-False mask of length n, made once per length."""

    def __missing__(self, n):
        self[n] = out = np.zeros(n, dtype=bool)
        out.flags.writeable = False
        return out


_NONE_SUPPORTED = _Falses()


def estimate(kernel, weights, s, info: StateInfo, gamma: float, optimistic: float):
    """:func:`q_values` on a weighed level, given the kernel's view of its weights (None: no samples yet)."""
    if weights is None:  # every action at the bound
        q = info.rewards + gamma * optimistic
        return q, q, _NONE_SUPPORTED[q.size]
    den, num, cov, pre = kernel.weighted_sums(s, info, weights)
    has = den > 0
    # the mean where supported, the bound where not
    renorm = np.where(has, num / np.where(has, den, 1.0), optimistic)
    r = info.rewards
    if pre is None:  # every successor estimated from the samples (HYPE)
        c = np.minimum(cov, 1.0)
        filled = optimistic + c * (renorm - optimistic)
        return r + gamma * renorm, r + gamma * filled, has
    # terminal successors exact (their value tv), the rest (mass live) estimated
    base, gl, inv_live, done = _discounted(info, pre, gamma)
    filled = renorm - optimistic
    filled *= np.minimum(cov * inv_live, 1.0)
    filled += optimistic
    filled *= gl
    filled += base
    return base + gl * renorm, filled, has | done


def _discounted(info: StateInfo, pre, gamma: float):
    """(R + gamma * terminal value, gamma * live mass, 1 / live, nothing live) of a state, cached for gamma."""
    got = info.cache
    if got is None or got[0] != gamma:
        live, inv_live, done, tv = pre
        got = (gamma, info.rewards + gamma * tv, gamma * live, inv_live, done)
        info.cache = got
    return got[1:]


@dataclass(frozen=True)
class RootEstimate:
    """Per applicable root action: Q, its standard error, samples and ESS behind it."""

    actions: np.ndarray
    q: np.ndarray
    stderr: np.ndarray
    samples: np.ndarray   # stored samples with a positive weight for that action
    ess: np.ndarray       # effective sample size of those weights
    supported: np.ndarray


def root_estimate(kernel, level: Level | None, s, info: StateInfo, gamma: float, optimistic: float,
                  unseen_optimistic: bool = False) -> RootEstimate:
    """Q of every applicable action at ``s`` with the spread of its estimate."""
    n_act = info.actions.size
    if level is None:  # depth 1: exact
        zeros = np.zeros(n_act)
        return RootEstimate(info.actions, info.rewards.copy(), zeros, np.zeros(n_act, np.int64), zeros,
                            np.ones(n_act, bool))
    m = level.size
    if m == 0:
        q = info.rewards + gamma * optimistic
        return RootEstimate(info.actions, q, np.full(n_act, np.nan), np.zeros(n_act, np.int64),
                            np.zeros(n_act), np.zeros(n_act, bool))
    lik = kernel.likelihood_matrix(s, level.dst[:m], info.actions)  # (A', m)
    if kernel.exact_terminal:  # as in q_values: terminal successors exact, out of the IS sums
        lik = lik * ~kernel.is_terminal(level.dst[:m])[None, :]
        tm, tv = kernel.terminal_split(s)
        live, known = 1.0 - tm[info.actions], tv[info.actions]
    else:
        live, known = np.ones(n_act), np.zeros(n_act)
    needs = live > 1e-12
    w = lik * level.u[None, :]
    den = w.sum(axis=1)
    has = den > 0
    supported = has | ~needs
    wn = w / np.where(has, den, 1.0)[:, None]
    V = level.value[:m]
    mu = wn @ V
    var = np.einsum("ij,ij->i", wn * wn, (V[None, :] - mu[:, None]) ** 2)
    if level.store.propagated:  # the stored values' own errors, taken as fully correlated (their weighted mean)
        var = var + (wn @ level.err[:m]) ** 2
    sumsq = np.einsum("ij,ij->i", wn, wn)
    with np.errstate(divide="ignore"):
        ess = np.where(has, 1.0 / np.where(has, sumsq, 1.0), 0.0)
    if unseen_optimistic:  # as in q_values: unseen mass at the bound (no spread of its own)
        first = first_of_each(level.dst[:m])
        c = np.clip(lik[:, first].sum(axis=1) / np.where(needs, live, 1.0), 0.0, 1.0)
    else:
        c = np.ones(n_act)
    part = np.where(has, c * mu + (1.0 - c) * optimistic, optimistic)
    q = info.rewards + gamma * (known + np.where(needs, live * part, 0.0))
    stderr = np.where(supported, gamma * np.where(needs, live * c, 0.0) * np.sqrt(var), np.nan)
    samples = (lik > 0).sum(axis=1)
    return RootEstimate(info.actions, q, stderr, samples, ess, supported)
