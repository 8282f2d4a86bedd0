"""HYPE on the hybrid coke mission (domains/ddc/coke_pose.pl, the lazy path) against VI on its twin.

coke_pose_grid.pl is coke_pose.pl on 0.25 m cells (its Q within 0.1 of the
continuous model's: tests/test_coke_pose.py). Per scenario and horizon, over
``--seeds`` fresh sessions: how often HYPE took the twin's action, per action
the twin's Q, the mean of HYPE's estimates, their spread over the seeds and
the z of the mean (mean - twin) / sem, the mean standard error HYPE reported
and the share of decisions whose estimate lay within 4 of its standard errors
(+ 0.1) of the twin's; and the seconds per decision.

    python benchmarks/pose_twin.py --cases corridor:8 back:4 --seeds 12
    python benchmarks/pose_twin.py --cases back:4 --seeds 6 --hype storing=max
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from symbio.backends import Problem, SolveSettings, get_backend
from symbio.backends.value_iteration import finite_horizon
from symbio.compiler import DdcOptions, compile_file, compile_for_sampling

DDC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "domains", "ddc")


def scenario(name: str) -> str:
    return os.path.join(DDC, "scenarios", f"coke_pose_{name}.pl")


def twin_q(name: str, horizon: int, discount: float) -> dict[str, float]:
    model = compile_file(os.path.join(DDC, "coke_pose_grid.pl"), None, DdcOptions(observations=scenario(name))).model
    result = finite_horizon(Problem(model).flat, horizon, discount)
    return {model.action_label(a): float(q) for a, q in enumerate(result.q_root) if q > float("-inf")}


def hype(name: str, horizon: int, discount: float, seed: int, options: tuple):
    lazy = compile_for_sampling(os.path.join(DDC, "coke_pose.pl"), None, DdcOptions(observations=scenario(name)),
                                "lazy").model
    t0 = time.perf_counter()
    decision = get_backend("hype").solve(Problem(lazy), SolveSettings(horizon=horizon, discount=discount, seed=seed,
                                                                      options=options))
    return decision, time.perf_counter() - t0


def option_pair(text: str):
    key, _, value = text.partition("=")
    for kind in (int, float):
        try:
            return key, kind(value)
        except ValueError:
            pass
    return key, value


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["back:3", "back:4", "corridor:8"], metavar="SCENARIO:H")
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--discount", type=float, default=0.9)
    ap.add_argument("--hype", action="append", default=[], type=option_pair, metavar="OPTION=VALUE")
    args = ap.parse_args()
    options = (("episodes", args.episodes),) + tuple(args.hype)
    for case in args.cases:
        name, _, h = case.partition(":")
        horizon = int(h)
        want = twin_q(name, horizon, args.discount)
        best = max(want, key=want.get)
        runs = [hype(name, horizon, args.discount, seed, options) for seed in range(1, args.seeds + 1)]
        times = [t for _d, t in runs]
        agree = sum(d.action == best for d, _t in runs)
        print(f"\n{name}, {horizon} steps, {dict(options)}: the twin's action {best} in {agree}/{len(runs)};"
              f" {np.median(times):.1f} s a decision (median; max {max(times):.1f})")
        print("| action | twin Q | HYPE mean | sd | z of the mean | mean se | within 4 se + 0.1 |")
        print("|---|---|---|---|---|---|---|")
        for a, q in want.items():
            est = np.array([d.q[a] for d, _t in runs])
            se = np.array([d.extra["stderr"][a] or 0.0 for d, _t in runs])
            sem = est.std(ddof=1) / np.sqrt(len(est)) if len(est) > 1 else float("nan")
            within = float(np.mean(np.abs(est - q) <= 4 * se + 0.1))
            print(f"| {a} | {q:.2f} | {est.mean():.2f} | {est.std(ddof=1) if len(est) > 1 else 0:.2f} |"
                  f" {(est.mean() - q) / sem:+.1f} | {se.mean():.2f} | {within:.2f} |")


if __name__ == "__main__":
    main()
