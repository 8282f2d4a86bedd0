"""A long closed-loop run of the robot: resident memory every 500 steps, no exception allowed.

    python benchmarks/soak.py [--steps 10000] [--backends vi hype] [--episodes 300] [--depth 10]
                              [--every 500] [--warmup 2000] [--seed 0] [--max-rss-mib 4096]

``run_days`` (what ``symbio run domains/robot.toml`` runs) simulates the
seed paper's robot for ``--steps`` decisions (days of 100 steps), every
domain on one backend: VI, or HYPE with ``--episodes`` / ``--depth``. Each
backend runs in a process of its own; the log that ``run_days`` writes one
line per step into is a probe that reads VmRSS every ``--every`` steps. The
script prints the series, the growth from ``--warmup`` to the end (and its
slope, a least-squares line through the points after the warm-up), the
run's time and its summary (latency, missions, compilations, flat
enumerations). An exception in the run is a failure: its traceback is
printed and the script exits 1.

A run whose RSS passes ``--max-rss-mib`` is stopped there (the machine is
shared; the stop is reported as a failure too). HYPE at 300 episodes takes
0.1-0.2 s a step: 10,000 steps are 20-40 minutes; ``--steps`` shortens.

``--without-kernel-cache`` measures the proposed fix of a leak: HYPE's
``flat_kernel`` caches every flat model's kernel in a WeakKeyDictionary
whose values (the kernels) hold their keys (``kernel.flat``), so no flat
model a session enumerated is ever freed (about 25 MiB a mission flat).
With the flag the worker builds the kernel without that cache, as it is
built anyway for every new flat model in a session.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
import traceback

import numpy as np

from memstat import status_kib  # benchmarks/ is on the path of its scripts
from session_latency import REPO, count_flat_builds, robot_with


class RssLimit(Exception):
    """The run's resident set passed the limit; raised from the log probe to stop ``run_days``."""


class Probe:
    """A text file for ``run_days``' log: counts its lines (one a step) and reads VmRSS every ``every``."""

    def __init__(self, every: int, limit_kib: int, t0: float):
        self.every, self.limit_kib, self.t0 = every, limit_kib, t0
        self.lines = 0
        self.series = [(0, status_kib("VmRSS"), 0.0)]  # (step, KiB, seconds since the start)

    def write(self, text: str) -> None:
        self.lines += 1
        if self.lines % self.every == 0:
            rss = status_kib("VmRSS")
            self.series.append((self.lines, rss, time.perf_counter() - self.t0))
            print(f"  step {self.lines:6d}  {rss / 1024:8.1f} MiB  {self.series[-1][2]:7.0f} s", flush=True)
            if rss > self.limit_kib:
                raise RssLimit(f"VmRSS {rss / 1024:.0f} MiB above --max-rss-mib {self.limit_kib // 1024}")

    def flush(self) -> None:
        pass


def worker(args) -> None:
    """One backend's run in this process; progress lines, then its figures as one JSON line."""
    from symbio.runtime.run import run_days

    robot = robot_with(args.worker, args.episodes, args.depth)
    if args.without_kernel_cache:
        import symbio.backends.hype_mc as hype

        hype.flat_kernel = hype.FlatKernel  # HypeBackend._kernel's name for it; a new kernel per flat model
    flats = count_flat_builds()
    days = math.ceil(args.steps / 100)
    t0 = time.perf_counter()
    probe = Probe(args.every, args.max_rss_mib * 1024, t0)
    out = {"backend": args.worker, "status": "ok"}
    try:
        summary = run_days(robot, days, args.seed, steps_per_day=100, log=probe).to_json()
        out["summary"] = summary
    except RssLimit as stop:
        out["status"] = f"stopped at step {probe.lines}: {stop}"
    except Exception:  # noqa: BLE001 - any exception is the finding
        out["status"] = f"exception at step {probe.lines}"
        out["traceback"] = traceback.format_exc()
    out["wall_s"] = time.perf_counter() - t0
    out["steps"] = probe.lines
    out["series"] = probe.series
    out["flat_builds"], out["flat_s"] = flats["n"], flats["s"]
    out["peak_kib"] = status_kib("VmHWM")
    print(json.dumps(out), flush=True)


def run_worker(backend: str, args) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", backend]
    for name in ("steps", "episodes", "depth", "every", "seed", "max_rss_mib"):
        cmd += [f"--{name.replace('_', '-')}", str(getattr(args, name))]
    if args.without_kernel_cache:
        cmd.append("--without-kernel-cache")
    print(f"{backend}: {args.steps} steps", flush=True)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=REPO)
    result = None
    for line in proc.stdout:
        if line.startswith("{"):
            result = json.loads(line)
        else:
            print(line, end="", flush=True)
    if proc.wait() != 0 or result is None:
        return {"backend": backend, "status": f"the worker exited with status {proc.returncode}", "series": [],
                "steps": 0, "wall_s": float("nan"), "flat_builds": 0, "flat_s": 0.0, "peak_kib": 0}
    return result


def growth(series, warmup: int) -> tuple[float, float]:
    """(MiB from the first point at or after ``warmup`` to the last, least-squares MiB per 1,000 steps there)."""
    pts = [(s, kib / 1024) for s, kib, _ in series if s >= warmup]
    if len(pts) < 2:
        return float("nan"), float("nan")
    x, y = np.array(pts).T
    return float(y[-1] - y[0]), float(np.polyfit(x, y, 1)[0] * 1000)


def main(args) -> int:
    load0 = os.getloadavg()[0]
    results = [run_worker(b, args) for b in args.backends]
    print()
    extra = f", HYPE {args.episodes} episodes depth {args.depth}" if "hype" in args.backends else ""
    if args.without_kernel_cache:
        extra += " (without flat_kernel's cache)"
    print(f"soak: run_days on domains/robot.toml, seed {args.seed}, {args.steps} steps per backend{extra}")
    failed = False
    for r in results:
        ok = r["status"] == "ok"
        failed |= not ok
        per_step = r["wall_s"] / max(r["steps"], 1)
        print(f"{r['backend']}: {r['status']}; {r['steps']} steps in {r['wall_s']:.0f} s "
              f"({per_step * 1e3:.1f} ms a step), {r['flat_builds']} flat enumerations ({r['flat_s']:.1f} s), "
              f"peak RSS {r['peak_kib'] / 1024:.0f} MiB")
        if "summary" in r:
            s = r["summary"]
            lat = s["latency_s"]
            print(f"  latency p50 {lat['p50'] * 1e3:.1f} ms, p95 {lat['p95'] * 1e3:.1f} ms, "
                  f"max {lat['max'] * 1e3:.0f} ms; {s['missions_completed']} missions completed, "
                  f"{s['missions_failed']} failed, {s['handovers']} hand-overs, {s['compilations']} compilations")
        if "traceback" in r:
            print(r["traceback"])
    steps = sorted({s for r in results for s, _, _ in r["series"]})
    print()
    print(f"{'step':>6s} " + " ".join(f"{r['backend'] + ' MiB':>10s} {'s':>6s}" for r in results))
    by = [{s: (kib, t) for s, kib, t in r["series"]} for r in results]
    for step in steps:
        cells = []
        for b in by:
            kib, t = b.get(step, (None, None))
            cells.append(f"{kib / 1024:10.1f} {t:6.0f}" if kib is not None else f"{'':10s} {'':6s}")
        print(f"{step:6d} " + " ".join(cells))
    for r in results:
        total, slope = growth(r["series"], args.warmup)
        end = r["series"][-1][0] if r["series"] else 0
        print(f"{r['backend']}: growth from step {args.warmup} to {end}: {total:+.1f} MiB "
              f"({slope:+.2f} MiB per 1,000 steps)")
    print(f"load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end, on {os.cpu_count()} cores")
    return 1 if failed else 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--backends", nargs="+", default=["vi", "hype"], choices=["vi", "hype"])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--depth", type=int, default=10)
    parser.add_argument("--every", type=int, default=500, help="steps between RSS readings")
    parser.add_argument("--warmup", type=int, default=2000, help="growth is counted from this step on")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-rss-mib", type=int, default=4096, help="stop a run whose RSS passes this")
    parser.add_argument("--without-kernel-cache", action="store_true",
                        help="HYPE's flat kernels built without flat_kernel's cache (the proposed leak fix)")
    parser.add_argument("--worker", choices=["vi", "hype"], help=argparse.SUPPRESS)
    ARGS = parser.parse_args()
    if ARGS.worker:
        worker(ARGS)
        sys.exit(0)
    sys.exit(main(ARGS))
