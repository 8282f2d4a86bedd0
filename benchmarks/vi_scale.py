"""Finite-horizon value iteration at scale: symbio's VI against Storm on the same models.

For each size, a random sparse MDP (``symbio.testing.random_flat``: 10
actions, 5 successors per pair) is solved for ``Rmax=? [C<=H]`` by Storm
(stormpy's sparse engine) and by ``finite_horizon`` (discount 1), and the
values are compared. Every measurement runs in a fresh subprocess that
builds the model, then times only the solve (Storm's model checking call;
our ``finite_horizon``), never model building. Memory is the process's
resident set as the kernel counts it, so C++ allocations count too: the
model's resident size, and the solve's peak above it (the kernel's peak-RSS
counter is reset just before the solve via /proc/self/clear_refs).

Runs alternate between the two sides and the figures are medians, since the
machine is shared. Usage::

    python benchmarks/vi_scale.py                      # 10^4, 10^5, 10^6 states
    python benchmarks/vi_scale.py --sizes 10000 100000 --runs 5
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from memstat import reset_peak, status_kib  # benchmarks/ is on the path of its scripts

SIDES = ("storm", "ours", "ours+policy")


# --- worker: one side, one size, in a fresh process ---------------------------------


def worker(side: str, n: int, actions: int, succ: int, horizon: int, solves: int, seed: int, out: str) -> None:
    from symbio import peers
    from symbio.backends.value_iteration import finite_horizon
    from symbio.testing import random_flat

    if side == "storm":
        import stormpy  # noqa: F401  (its libraries are not the model's memory)
    base_kib = status_kib("VmRSS")
    flat = random_flat(n, actions, succ, seed=seed)
    build = {}
    if side == "storm":
        storm = peers.to_storm(flat)
        build["storm_build_s"] = storm.build_time_s
        n_flat = flat.n_states
        del flat  # Storm's side keeps only Storm's model
        gc.collect()
        model_kib = status_kib("VmRSS") - base_kib

        def solve():
            result = peers.storm_cumulative_reward(storm, horizon)
            return result.values, result.time_s
    else:
        n_flat = flat.n_states
        gc.collect()
        model_kib = status_kib("VmRSS") - base_kib
        keep = side == "ours+policy"

        def solve():
            t0 = time.perf_counter()
            r = finite_horizon(flat, horizon, 1.0, keep_policy=keep)
            return r.values, time.perf_counter() - t0

    times, cpu, peak_kib, kept = [], [], None, None
    for i in range(solves):
        gc.collect()
        before = status_kib("VmRSS")
        exact_peak = reset_peak()
        c0 = time.process_time()
        values, t = solve()
        cpu.append(time.process_time() - c0)
        if i == 0:  # the first solve's memory, and its values for the comparison
            peak_kib = status_kib("VmHWM") - before if exact_peak else None
            kept = values
        times.append(t)
        del values
    values = kept
    np.save(out + ".npy", values[:n_flat])
    with open(out + ".json", "w") as f:
        json.dump({"times": times, "cpu": cpu, "model_kib": model_kib, "solve_peak_kib": peak_kib, **build}, f)


# --- driver -------------------------------------------------------------------------


def run_side(side: str, n: int, args, tmp: str) -> dict:
    out = os.path.join(tmp, f"{side}-{n}")
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", side, "--sizes", str(n), "--actions", str(args.actions),
           "--successors", str(args.successors), "--horizon", str(args.horizon), "--solves", str(args.solves),
           "--seed", str(args.seed), "--out", out]
    subprocess.run(cmd, check=True)
    with open(out + ".json") as f:
        info = json.load(f)
    info["values"] = np.load(out + ".npy")
    return info


def mib(kib) -> str:
    return "n/a" if kib is None else f"{kib / 1024:.0f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--actions", type=int, default=10)
    ap.add_argument("--successors", type=int, default=5)
    ap.add_argument("--horizon", type=int, default=20)
    ap.add_argument("--runs", type=int, default=3, help="fresh processes per side and size")
    ap.add_argument("--solves", type=int, default=3, help="timed solves per process")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--worker", choices=SIDES, help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.worker, args.sizes[0], args.actions, args.successors, args.horizon, args.solves, args.seed, args.out)
        return

    print(f"Rmax=? [C<={args.horizon}] on random_flat(n, {args.actions} actions, {args.successors} successors); "
          f"{os.cpu_count()} cores; medians of {args.runs} processes x {args.solves} solves per side.")
    print("Times are the solve only (Storm: model checking; ours: finite_horizon), not model building. "
          "Memory (MiB): the model's resident size, and the solve's peak RSS above the resident set before it.")
    print("cpu s: the solving process's CPU time over the solve (all threads); on a loaded machine it shows "
          "the work done, wall time shows what a user waits.")
    header = (f"{'states':>9} {'side':>12} {'solve s':>9} {'ratio':>6} {'cpu s':>7} {'model MiB':>10}"
              f" {'solve MiB':>10} {'max |dV|':>9}")
    print(header)
    with tempfile.TemporaryDirectory(prefix="symbio-vi-scale-") as tmp:
        for n in args.sizes:
            runs = {side: [] for side in SIDES}
            for _ in range(args.runs):
                for side in SIDES:  # alternate, so the machine's noise hits both sides alike
                    runs[side].append(run_side(side, n, args, tmp))
            med = {side: float(np.median([t for r in runs[side] for t in r["times"]])) for side in SIDES}
            ref = runs["storm"][0]["values"]
            for side in SIDES:
                rs = runs[side]
                dv = max(float(np.max(np.abs(r["values"] - ref))) for r in rs)
                peaks = [r["solve_peak_kib"] for r in rs if r["solve_peak_kib"] is not None]
                cpu = float(np.median([c for r in rs for c in r["cpu"]]))
                print(f"{n:>9} {side:>12} {med[side]:>9.3f} {med[side] / med['storm']:>6.2f} {cpu:>7.3f}"
                      f" {mib(float(np.median([r['model_kib'] for r in rs]))):>10}"
                      f" {mib(float(np.median(peaks)) if peaks else None):>10} {dv:>9.1e}")
            build = np.median([r["storm_build_s"] for r in runs["storm"]])
            ok = all(np.max(np.abs(r["values"] - ref)) <= 1e-9 for side in SIDES for r in runs[side])
            print(f"{'':>9} values equal to 1e-9: {'yes' if ok else 'NO'}; "
                  f"ours/Storm = {med['ours'] / med['storm']:.2f} (goal at 10^6: <= 0.70); "
                  f"Storm model build (embed + UMB + import, untimed above): {build:.1f} s")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
