"""Exact value iteration (``--backend vi``): finite horizon or discounted."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .. import Decision, Problem, SolveSettings, resolve_horizon_discount
from ..recent import Recent
from .solver import VIResult, discounted, finite_horizon, root_q

__all__ = ["ValueIterationBackend", "VIResult", "discounted", "finite_horizon", "initial_rows", "model_structure",
           "solve_flat", "vi_policy"]


def solve_flat(flat, horizon: int | None, discount: float, keep_policy: bool = True) -> VIResult:
    if horizon is None:
        return discounted(flat, discount, keep_policy=keep_policy)
    return finite_horizon(flat, horizon, discount, keep_policy=keep_policy)


class ValueIterationBackend:
    """Needs the enumerable flat model; exact up to floating point.

    The backend object keeps what it solved: a later decision on a model
    that differs only in its initial state (a session's next root), at the
    same horizon and discount, is answered from the stored values by one
    backup at the new root when the root is among the enumerated states, as
    solving afresh would (the values of the states it reaches are the same).
    """

    name = "vi"
    needs = frozenset({"enumerable"})
    description = "exact value iteration on the enumerated state space"

    @dataclass(frozen=True)
    class options:  # noqa: N801 - the protocol's attribute name
        """Value iteration has no options of its own (--horizon, --discount, --max-states are common)."""

    def __init__(self):
        # structure -> (horizon, discount, flat, result), for the few most recent models
        self._solved = Recent()

    def reset(self) -> None:
        self._solved.clear()

    def solve(self, problem: Problem, settings: SolveSettings) -> Decision:
        horizon, discount = resolve_horizon_discount(problem.model, settings)
        t0 = time.perf_counter()
        model = problem.model
        structure = model_structure(model)
        reused = self._reuse(problem, structure, horizon, discount)
        if reused is not None:
            flat, result, q_root, action, value = reused
        else:
            flat = problem.flat
            result = solve_flat(flat, horizon, discount)
            q_root, action, value = result.q_root, result.action, result.root_value
            self._solved.put(structure, (horizon, discount, flat, result))
        q = {model.action_label(a): float(q_root[a]) for a in range(flat.n_actions) if math.isfinite(q_root[a])}
        return Decision(
            action=None if action is None else model.action_label(action),
            q=q,
            value=float(value),
            backend=self.name,
            horizon=horizon,
            discount=discount,
            time_s=time.perf_counter() - t0,
            states=flat.n_states,
            extra={"iterations": result.iterations, "solve_time_s": result.time_s, "reused": reused is not None},
        )

    def _reuse(self, problem: Problem, structure, horizon, discount):
        """A recent model's solution answering this root: one backup from its stored values."""
        if problem.has_flat():
            return None
        rows = initial_rows(problem.model)

        def answers(entry) -> bool:
            h, d, flat, _ = entry
            return (h, d) == (horizon, discount) and flat.n_states <= problem.max_states \
                and bool((flat.lookup(rows) >= 0).all())

        entry = self._solved.find(structure, answers)
        if entry is None:
            # the same model at another horizon (a closed-loop episode's steps to go): its flat model is
            # still good, only the backups are done again (no second enumeration)
            def contains(entry) -> bool:
                h, d, flat, _ = entry
                return d == discount and (h is None) == (horizon is None) and flat.n_states <= problem.max_states \
                    and bool((flat.lookup(rows) >= 0).all())

            other = self._solved.find(structure, contains)
            if other is None:
                return None
            flat = other[2]
            result = solve_flat(flat, horizon, discount)
            self._solved.put(structure, (horizon, discount, flat, result))
        else:
            _, _, flat, result = entry
        ids = flat.lookup(rows)
        probs = np.array([i.prob for i in problem.model.initial])
        q_root, action, value = root_q(flat, ids, probs, result.next_values, discount, result.values)
        return flat, result, q_root, action, value


def model_structure(model) -> tuple:
    """Everything of a model but its initial state: what a session's new root leaves unchanged."""
    return (model.state_vars, model.action_vars, model.actions, model.next_cpds, model.interm_vars,
            model.interm_cpds, model.reward, model.terminal, model.terminal_reward, model.horizon, model.discount)


def initial_rows(model) -> np.ndarray:
    """The initial states as rows of value indices (the flat model's encoding)."""
    from ...compiler.ir.model import UNDEF

    return np.array(
        [[len(v.domain) if x is UNDEF else v.domain.index(x) for v, x in zip(model.state_vars, init.values)]
         for init in model.initial],
        dtype=np.int64,
    ).reshape(len(model.initial), len(model.state_vars))


def vi_policy(problem: Problem, horizon: int, discount: float):
    """The finite-horizon VI policy of ``problem``, for the simulator (``symbio simulate --policy vi``)."""
    from ...compiler.mdp.simulator import FlatPolicy

    flat = problem.flat
    result = finite_horizon(flat, horizon, discount, keep_policy=True)
    return FlatPolicy(flat, result.policy, result)
