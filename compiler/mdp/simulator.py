"""A compiled simulator: many trajectories of the IR at once.

Every step advances all live episodes together, as numpy rows, through
:class:`~symbio.compiler.mdp.sampler.FactoredSampler`: the policy picks one action
per row, the sampler draws the next states and rewards, finished rows drop
out. It follows the IR's one-step semantics (``docs/design.md``) exactly, so
its mean return estimates the same quantity value iteration computes:

* a terminal state pays its terminal reward (discounted to its step) once and
  ends the episode;
* otherwise the step's reward is ``gamma**t * R(s, a, s')``;
* an episode stops after ``horizon`` steps.

Policies choose from the actions applicable in each row's state:
:class:`RandomPolicy` uniformly, :class:`FlatPolicy` from a finite-horizon
value-iteration policy over the flat model (rows are mapped to flat state ids
with :meth:`~symbio.compiler.mdp.flatten.FlatModel.lookup`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..ir.model import Model
from ...errors import SolverError, UsageError
from . import flatten
from .kernel import flat_default, kernel_for
from .sampler import FactoredSampler

BATCH = 1 << 16  # episodes simulated together: a step's arrays stay small, a longer run goes batch by batch


class Policy(Protocol):
    name: str

    def act(self, states: np.ndarray, steps_to_go: int, rng: np.random.Generator) -> np.ndarray:
        """One applicable action index per row of ``states``."""


class RandomPolicy:
    """Uniform over the actions applicable in each row's state."""

    name = "random"

    def __init__(self, sampler: FactoredSampler):
        self.sampler = sampler

    def act(self, states, steps_to_go, rng):
        u = rng.random(states.shape[0])
        kernel = self.sampler.kernel
        if kernel is not None and kernel.engine == "vm":  # mask, count and pick in one compiled pass
            actions, row = kernel.random_actions(states, u)
            if row >= 0:
                raise SolverError(f"no action is applicable in a simulated state (row {row})")
            return actions
        mask = self.sampler.applicable(states)
        counts = mask.sum(axis=1)
        if (counts == 0).any():
            row = int(np.flatnonzero(counts == 0)[0])
            raise SolverError(f"no action is applicable in a simulated state (row {row})")
        # the k-th applicable action, k uniform in [0, count) (u * count rounds to count only for u within
        # an ulp of 1: the last applicable action then, as the kernel's pass picks it)
        pick = np.minimum((u * counts).astype(np.int64), counts - 1)
        cum = np.cumsum(mask, axis=1)
        return np.argmax(cum > pick[:, None], axis=1)


class FlatPolicy:
    """A finite-horizon value-iteration policy: row ``h - 1`` acts with ``h`` steps to go."""

    name = "vi"

    def __init__(self, flat, table: np.ndarray, result=None):
        self.flat = flat
        self.table = table
        self.result = result  # the VIResult the table came from, when known

    def act(self, states, steps_to_go, rng):
        ids = self.flat.lookup(states)
        if (ids < 0).any():
            raise SolverError("a simulated state is not in the flat model (it was built from other initial states)")
        return self.table[steps_to_go - 1, ids].astype(np.int64)


@dataclass(frozen=True)
class Episodes:
    """Returns of simulated episodes and what it cost to get them."""

    returns: np.ndarray
    steps: int        # simulated state transitions, over all episodes
    time_s: float
    horizon: int
    discount: float
    policy: str

    @property
    def mean(self) -> float:
        return float(self.returns.mean())

    @property
    def stderr(self) -> float:
        n = self.returns.size
        return float(self.returns.std(ddof=1) / math.sqrt(n)) if n > 1 else float("nan")

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.time_s if self.time_s > 0 else float("inf")

    def to_json(self) -> dict:
        stderr = self.stderr
        return {
            "policy": self.policy,
            "episodes": int(self.returns.size),
            "mean_return": self.mean,
            "stderr": None if math.isnan(stderr) else stderr,
            "horizon": self.horizon,
            "discount": self.discount,
            "steps": self.steps,
            "time_s": self.time_s,
            "steps_per_s": self.steps_per_second,
        }


class Simulator:
    """Runs episodes of a model with a policy, all rows at once."""

    def __init__(self, model: Model, sampler: FactoredSampler | None = None, kernel: bool = True):
        """``kernel``: step with the model's compiled kernel (:mod:`.kernel`) where it has one: what
        ``SYMBIO_KERNEL`` asks for; unset, the flat builder's default (:func:`.kernel.flat_default`): the
        table-driven kernel where its evaluator is loaded in the process, or, where it is only compiled on
        the machine, once the episodes have run for :data:`.flatten.VM_LOAD_AFTER_S` CPU seconds on the
        interpreter (its load's cost; the same episodes either way, the kernel drawing the interpreter's
        uniforms); never a compile."""
        self.model = model
        self.sampler = sampler or FactoredSampler(model)
        self._switch = ""  # "later": load the table-driven kernel once the interpreter has run a while
        self._started: float | None = None
        if kernel and self.sampler.kernel is None:
            compiled = kernel_for(model, tables=self.sampler.tables)
            if compiled is None:
                self._switch = flat_default()
                if self._switch == "now":
                    compiled = kernel_for(model, "vm", tables=self.sampler.tables)
                    self._switch = ""
            if compiled is not None:
                self.sampler.attach_kernel(compiled)

    def _maybe_switch(self) -> None:
        if time.process_time() - self._started > flatten.VM_LOAD_AFTER_S:  # (the builder's rule, read at the call)
            self._switch = ""
            compiled = kernel_for(self.model, "vm", tables=self.sampler.tables)
            if compiled is not None:
                self.sampler.attach_kernel(compiled)

    def run(self, policy: Policy, episodes: int, horizon: int, discount: float, rng: np.random.Generator,
            initial: np.ndarray | None = None, batch: int = BATCH) -> Episodes:
        """``episodes`` episodes (or one per row of ``initial``), ``batch`` rows at a time.

        Batches bound the memory a step takes and give Ctrl-C a moment
        between numpy calls; a run of at most ``batch`` episodes draws the
        same random numbers as one batch of them all.
        """
        if episodes < 1:
            raise UsageError(f"the number of episodes must be at least 1 (got {episodes})")
        if horizon < 1:
            raise UsageError(f"the horizon must be at least 1 (got {horizon})")
        t0 = time.perf_counter()
        if self._started is None:
            self._started = time.process_time()
        if initial is not None:
            initial = np.array(initial, dtype=np.int64)
        total = episodes if initial is None else initial.shape[0]
        returns = np.zeros(total)
        steps = 0
        for lo in range(0, total, batch):
            hi = min(total, lo + batch)
            states = self.sampler.initial(hi - lo, rng) if initial is None else initial[lo:hi]
            steps += self._batch(policy, states, returns[lo:hi], horizon, discount, rng)
        return Episodes(returns, steps, time.perf_counter() - t0, horizon, discount, policy.name)

    def _batch(self, policy: Policy, states: np.ndarray, returns: np.ndarray, horizon: int, discount: float,
               rng: np.random.Generator) -> int:
        """Run the episodes starting at the rows of ``states``, adding their returns into ``returns``."""
        sampler = self.sampler
        live = np.arange(states.shape[0])
        has_terminal = not _is_false(self.model.terminal)
        scale = 1.0
        steps = 0
        for t in range(horizon):
            if self._switch:
                self._maybe_switch()
            if has_terminal:
                term = sampler.terminal(states)
                if term.any():
                    returns[live[term]] += scale * sampler.terminal_reward(states[term])
                    keep = ~term
                    states, live = states[keep], live[keep]
                    if live.size == 0:
                        break
            actions = policy.act(states, horizon - t, rng)
            states, rewards = sampler.step(states, actions, rng)
            returns[live] += scale * rewards
            steps += live.size
            scale *= discount
        return steps


def _is_false(e) -> bool:
    from ..ir.expr import Const

    return isinstance(e, Const) and not e.value
