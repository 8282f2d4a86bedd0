"""Sampling with likelihoods on the factored model (no state enumeration).

The Monte Carlo backend and the simulator need two things of a model, as
pomdp-py separates them: ``step`` samples successors (and the reward) for
many rows at once, each row with its own action; ``likelihood`` gives
p(s' | s, a), the product over next-state variables of their distribution
entries, marginalised over the intermediates. Both run vectorised over rows.
"""

from __future__ import annotations

import numpy as np

from .evaluate import Batch, Compiler, CPDEvaluator, RewardEvaluator, Tables, full
from ..ir.expr import Layer
from .flatten import describe_values
from .program import specialize_reward
from ..ir.model import UNDEF, Model
from .simplify import specialize
from ...errors import ModelError
from .kernel import KernelFallback
from .pauses import collector_paused
from .kernel.uniforms import draw as draw_uniforms


class _Replay:
    """Uniforms drawn already, handed out row block by row block as ``rng.random(n)`` would."""

    def __init__(self, u: np.ndarray):
        self.u = u
        self.i = 0

    def random(self, n: int) -> np.ndarray:
        out = self.u[self.i]
        self.i += 1
        return out


class FactoredSampler:
    """Vectorised sampling and likelihoods for a :class:`~symbio.compiler.ir.Model`.

    States are rows of value indices (the undefined value at ``len(domain)``),
    actions are indices into ``model.actions``.
    """

    def __init__(self, model: Model):
        with collector_paused():  # (its evaluators are a compile's worth of objects that live on)
            self._build(model)

    def _build(self, model: Model) -> None:
        self.model = model
        self.tables = Tables(model)
        compiler = Compiler(self.tables)
        self.n_actions = len(model.actions)
        self.assignments = np.array([a.assignment for a in model.actions], dtype=np.int64).reshape(
            self.n_actions, len(model.action_vars)
        )

        def describe(batch: Batch, row: int) -> str:
            text = "state " + describe_values(model, batch.cur[row])
            if batch.action is not None:
                arow = batch.action[row if batch.action.shape[0] > 1 else 0]
                labels = [i for i, a in enumerate(model.actions) if tuple(a.assignment) == tuple(arow)]
                if labels:
                    text += f" with action {model.action_label(labels[0])}"
            return text

        self.interm = [
            CPDEvaluator(compiler, cpd, self.tables.interm[k], Layer.INTERM, k, describe)
            for k, cpd in enumerate(model.interm_cpds)
        ]
        self.next = [
            CPDEvaluator(compiler, cpd, self.tables.state[j], Layer.NEXT, j, describe)
            for j, cpd in enumerate(model.next_cpds)
        ]
        self.reward_fn = RewardEvaluator(compiler, model.reward)
        self.terminal_fn = compiler.bool_fn(model.terminal)
        doms = [v.domain for v in model.action_vars]
        self.terminal_reward_fn = RewardEvaluator(
            compiler, specialize_reward(model.terminal_reward, None, doms)
        )
        self.preconditions = [
            compiler.bool_fn(specialize(a.precondition, a.assignment, doms)) for a in model.actions
        ]
        self.init_rows = np.array(
            [
                [len(v.domain) if x is UNDEF else v.domain.index(x) for v, x in zip(model.state_vars, init.values)]
                for init in model.initial
            ],
            dtype=np.int64,
        ).reshape(len(model.initial), len(model.state_vars))
        self.init_probs = np.array([init.prob for init in model.initial])
        self.kernel = None  # a compiled kernel (symbio.compiler.mdp.kernel), when attached

    def attach_kernel(self, kernel) -> None:
        """Evaluate steps, preconditions and the terminal test with ``kernel`` (the same draws, faster)."""
        self.kernel = kernel

    # --- the state ----------------------------------------------------------------

    def initial(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n initial states drawn from the initial distribution."""
        pick = rng.choice(len(self.init_probs), size=n, p=self.init_probs)
        return self.init_rows[pick].copy()

    def terminal(self, states: np.ndarray) -> np.ndarray:
        if self.kernel is not None:
            return self.kernel.terminal(states)[0]
        return full(self.terminal_fn(Batch(states)), states.shape[0], bool)

    def terminal_reward(self, states: np.ndarray) -> np.ndarray:
        if self.kernel is not None and states.shape[0]:
            term, trew = self.kernel.terminal(states)
            if term.all():
                return trew
        return full(self.terminal_reward_fn(Batch(states)), states.shape[0], float)

    def applicable(self, states: np.ndarray) -> np.ndarray:
        """(n, A) mask of the actions whose precondition holds."""
        if self.kernel is not None:
            return self.kernel.applicable(states)
        batch = Batch(states)
        n = states.shape[0]
        out = np.empty((n, self.n_actions), dtype=bool)
        for a, pre in enumerate(self.preconditions):
            out[:, a] = full(pre(batch), n, bool)
        return out

    # --- one step -------------------------------------------------------------------

    def batch(self, states: np.ndarray, actions) -> Batch:
        """The evaluation batch of state rows with their actions (indices into ``model.actions``)."""
        n = states.shape[0]
        action = self.assignments[np.asarray(actions, dtype=np.int64)]
        return Batch(
            states,
            action,
            np.zeros((n, len(self.interm)), np.int64),
            np.zeros((n, len(self.next)), np.int64),
        )

    @staticmethod
    def _choose(r, k, p, n: int, u: np.ndarray) -> np.ndarray:
        """For each row 0..n-1 one value index drawn from its outcome triplets."""
        if r.size == n and np.bincount(r, minlength=n).max(initial=0) == 1:
            out = np.empty(n, dtype=np.int64)
            out[r] = k
            return out
        order = np.argsort(r, kind="stable")
        r, k, p = r[order], k[order], p[order]
        csum = np.cumsum(p)
        rows = np.arange(n)
        starts = np.searchsorted(r, rows, side="left")
        ends = np.searchsorted(r, rows, side="right")
        if np.any(ends == starts):
            raise ModelError("a variable has no outcome for some row")
        before = np.where(starts > 0, csum[np.maximum(starts - 1, 0)], 0.0)
        target = before + u * (csum[ends - 1] - before)
        pick = np.searchsorted(csum, target, side="right")
        return k[np.clip(pick, starts, ends - 1)]

    def step(self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator):
        """Sample (next_states, rewards) for every row; each row has its own action.

        One pass per variable over all rows, whatever their actions: a CPD's
        table is keyed by its parents, the action among them, so rows with
        different actions share it.
        """
        if self.kernel is not None:
            # the interpreter's draws, in its order (where the kernel reads them: :mod:`.kernel.uniforms`)
            shape = (len(self.interm) + len(self.next), states.shape[0])
            u, saved = draw_uniforms(rng, shape, self.kernel.draw_runs, self.kernel.uniform_fill)
            try:
                return self.kernel.step(states, actions, u)
            except KernelFallback:  # a row in error: the interpreter, on the same draws, names it
                if saved is not None:  # it reads every variable's: the skipped ones drawn again
                    rng.bit_generator.state = saved
                    u = rng.random(shape)
                rng = _Replay(u)
        return self._step(states, self.batch(states, actions), self.interm, self.next, self.reward_fn, rng)

    def step_one(self, state: np.ndarray, action: int, rng: np.random.Generator) -> np.ndarray:
        """:meth:`step` of one state (a new row): the same draws (``rng.random((variables, 1))`` is
        ``rng.random(variables)``), stepped by the kernel's single-state entry where it has one (HYPE samples
        one successor at a time: the batched call's draws and dispatch cost several times the step)."""
        kernel = self.kernel
        if kernel is None or not isinstance(rng, np.random.Generator):
            nxt, _ = self.step(state[None, :], np.array([action], dtype=np.int64), rng)
            return nxt[0].copy()
        u = rng.random(len(self.interm) + len(self.next))
        state = np.ascontiguousarray(state, dtype=np.int64)
        try:
            nxt, _ = kernel.step1(state, action, u)
            return nxt.copy()
        except KernelFallback:  # in error: the interpreter, on the same draws, names it
            rows = state[None, :]
            nxt, _ = self._step(rows, self.batch(rows, np.array([action], dtype=np.int64)), self.interm, self.next,
                                self.reward_fn, _Replay(u[:, None]))
            return nxt[0].copy()

    def _step(self, states, batch, interm, nxt_evs, reward_fn, rng):
        n = states.shape[0]
        for k, ev in enumerate(interm):
            r, idx, p = ev.outcomes(batch)
            batch.interm[:, k] = self._choose(r, idx, p, n, rng.random(n))
        for j, ev in enumerate(nxt_evs):
            r, idx, p = ev.outcomes(batch)
            batch.nxt[:, j] = self._choose(r, idx, p, n, rng.random(n))
        return batch.nxt, full(reward_fn(batch), n, float)

    def likelihood(self, states: np.ndarray, actions: np.ndarray, next_states: np.ndarray) -> np.ndarray:
        """p(next_state | state, action) per row, summed over the intermediates."""
        if self.kernel is not None and states.shape[0]:
            try:
                return self.kernel.likelihood(states, actions, next_states)
            except KernelFallback:  # not this kernel's, or a row in error: the interpreter decides (and names it)
                pass
        return self._likelihood(self.batch(states, actions), next_states, self.interm, self.next)

    def _likelihood(self, batch: Batch, next_states: np.ndarray, interm, nxt_evs) -> np.ndarray:
        n = batch.n
        batch.nxt[:] = next_states
        base = np.arange(n)
        weight = np.ones(n)
        for k, ev in enumerate(interm):  # split rows by intermediate outcomes
            r, idx, p = ev.outcomes(batch)
            order = np.argsort(r, kind="stable")
            r, idx, p = r[order], idx[order], p[order]
            batch = batch.take(r)
            batch.interm[:, k] = idx
            base, weight = base[r], weight[r] * p
        m = batch.n
        for j, ev in enumerate(nxt_evs):
            r, idx, p = ev.outcomes(batch)
            hit = idx == batch.nxt[r, j]
            weight = weight * np.bincount(r, weights=np.where(hit, p, 0.0), minlength=m)
        return np.bincount(base, weights=weight, minlength=n)
