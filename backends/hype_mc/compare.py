"""Exact against sampled: value iteration and HYPE over several seeds, per action.

:func:`compare` is what ``symbio compare`` prints: VI's Q of every root
action beside the mean and spread of HYPE's estimate over the seeds, how
often HYPE chose VI's action, and per seed the action and time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .. import Problem, SolveSettings
from ...errors import UsageError


@dataclass(frozen=True)
class Comparison:
    """The result of :func:`compare` (``to_json`` is the ``--json`` contract)."""

    vi_action: str | None
    vi_q: dict[str, float]
    hype_q_mean: dict[str, float]
    hype_q_std: dict[str, float]
    hype_choices: dict[str, int]
    agreement: float
    seeds: tuple[int, ...]
    actions: tuple[str | None, ...]
    times: tuple[float, ...]
    vi_time_s: float
    horizon: int
    discount: float
    gap: float | None  # VI's gap between its best two actions

    def to_json(self) -> dict:
        def clean(d):
            return {k: (None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v) for k, v in d.items()}

        return {
            "vi_action": self.vi_action,
            "vi_q": clean(self.vi_q),
            "vi_gap": self.gap,
            "hype_q_mean": clean(self.hype_q_mean),
            "hype_q_std": clean(self.hype_q_std),
            "hype_choices": self.hype_choices,
            "agreement": self.agreement,
            "seeds": list(self.seeds),
            "hype_actions": list(self.actions),
            "hype_time_s": {"median": float(np.median(self.times)), "all": list(self.times)},
            "vi_time_s": self.vi_time_s,
            "horizon": self.horizon,
            "discount": self.discount,
        }


def compare(problem: Problem, settings: SolveSettings, seeds: int, first_seed: int = 0) -> Comparison:
    """Solve ``problem`` exactly once and with HYPE once per seed (fresh sessions)."""
    from .. import get_backend
    from . import HypeBackend, hype_params

    if seeds < 1:
        raise UsageError(f"--seeds must be at least 1 (got {seeds})")
    params = hype_params(problem.model, settings)
    exact = SolveSettings(horizon=params.depth, discount=params.discount)
    vi = get_backend("vi").solve(problem, exact)
    q_vi = dict(vi.q)
    ranked = sorted(q_vi.values(), reverse=True)
    gap = float(ranked[0] - ranked[1]) if len(ranked) > 1 else None
    per_action: dict[str, list[float]] = {a: [] for a in q_vi}
    actions, times, used = [], [], []
    if seeds > 1:
        HypeBackend().warm_up()  # many decisions: the compiled loop pays for loading it
    for seed in range(first_seed, first_seed + seeds):
        d = HypeBackend().solve(problem, replace(settings, seed=seed))
        for a, q in d.q.items():
            per_action.setdefault(a, []).append(q)
        actions.append(d.action)
        times.append(d.time_s)
        used.append(seed)
    choices: dict[str, int] = {}
    for a in actions:
        if a is not None:
            choices[a] = choices.get(a, 0) + 1
    agree = sum(1 for a in actions if a == vi.action) / len(actions)
    return Comparison(
        vi_action=vi.action,
        vi_q=q_vi,
        hype_q_mean={a: float(np.mean(v)) if v else float("nan") for a, v in per_action.items()},
        hype_q_std={a: float(np.std(v, ddof=1)) if len(v) > 1 else float("nan") for a, v in per_action.items()},
        hype_choices=choices,
        agreement=float(agree),
        seeds=tuple(used),
        actions=tuple(actions),
        times=tuple(times),
        vi_time_s=vi.time_s,
        horizon=params.depth,
        discount=params.discount,
        gap=gap,
    )
