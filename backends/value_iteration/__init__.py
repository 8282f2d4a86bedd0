"""Exact value iteration (``--backend vi``): finite horizon or discounted."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from .. import Decision, Problem, SolveSettings, resolve_horizon_discount
from .solver import VIResult, discounted, finite_horizon

__all__ = ["ValueIterationBackend", "VIResult", "discounted", "finite_horizon", "solve_flat", "vi_policy"]


def solve_flat(flat, horizon: int | None, discount: float, keep_policy: bool = True) -> VIResult:
    if horizon is None:
        return discounted(flat, discount, keep_policy=keep_policy)
    return finite_horizon(flat, horizon, discount, keep_policy=keep_policy)


class ValueIterationBackend:
    """Needs the enumerable flat model; exact up to floating point."""

    name = "vi"
    needs = frozenset({"enumerable"})
    description = "exact value iteration on the enumerated state space"

    @dataclass(frozen=True)
    class options:  # noqa: N801 - the protocol's attribute name
        """Value iteration has no options of its own (--horizon, --discount, --max-states are common)."""

    def solve(self, problem: Problem, settings: SolveSettings) -> Decision:
        horizon, discount = resolve_horizon_discount(problem.model, settings)
        t0 = time.perf_counter()
        flat = problem.flat
        result = solve_flat(flat, horizon, discount)
        model = problem.model
        q = {
            model.action_label(a): float(result.q_root[a])
            for a in range(flat.n_actions)
            if math.isfinite(result.q_root[a])
        }
        action = None if result.action is None else model.action_label(result.action)
        return Decision(
            action=action,
            q=q,
            value=float(result.root_value),
            backend=self.name,
            horizon=horizon,
            discount=discount,
            time_s=time.perf_counter() - t0,
            states=flat.n_states,
            extra={"iterations": result.iterations, "solve_time_s": result.time_s},
        )


def vi_policy(problem: Problem, horizon: int, discount: float):
    """The finite-horizon VI policy of ``problem``, for the simulator (``symbio simulate --policy vi``)."""
    from ...compiler.mdp.simulator import FlatPolicy

    flat = problem.flat
    result = finite_horizon(flat, horizon, discount, keep_policy=True)
    return FlatPolicy(flat, result.policy, result)
