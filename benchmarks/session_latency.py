"""Per-decision latency inside a robot session, beside a fresh ``symbio solve`` per step.

    python benchmarks/session_latency.py [--steps 2000] [--backends vi hype] [--episodes 300] [--depth 10]
                                         [--fresh-runs 5] [--seed 0] [--profile]

The robot of ``domains/robot.toml`` (the seed paper's wandering and mission
domains, DDC) runs in closed loop as ``symbio run`` runs it: decide, act in
the simulated world, hand over, decide again from the new root; days of 100
steps, a mission aborted after 40. Every domain gets the same backend: VI,
or HYPE with ``--episodes`` / ``--depth``. Each backend's session runs in a
process of its own, so its resident memory is its own; that process times
every decision (``RobotSession.decide``: wall clock and CPU time) and reads
VmRSS at the marks (after the first decision, 1,000 and 2,000 steps).

Beside it, measured in the same run (half of the runs before the sessions,
half after): a fresh ``symbio solve MODEL --observations FILE`` subprocess
per step, as a caller without a session would pay it (Python start-up,
compiling, enumerating, one decision), on two case-study files; and the
seed paper's 105-326 s per HYPE step (a constant, quoted).

Goal (issue 10): HYPE's p95 at most 50 ms per decision. The machine is a
shared 2-core box: wall-clock percentiles move with the load, the CPU ones
much less; both are printed.

``--profile`` runs a shorter HYPE session under timers wrapped around the
planner's parts and under cProfile, and prints where a decision's time goes.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import json
import os
import pstats
import statistics
import subprocess
import sys
import time

import numpy as np

from memstat import status_kib  # benchmarks/ is on the path of its scripts

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
ROBOT = os.path.join(REPO, "domains", "robot.toml")
DDC = os.path.join(REPO, "domains", "ddc")
SCENARIOS = os.path.join(DDC, "scenarios")
# (domain, observation file): the start states of the robot file's domains
FRESH = [("wandering", "wandering_1.pl"), ("mission", "mission_kitchen_1.pl")]
PAPER_S = (105, 326)   # the seed paper's seconds per HYPE step (Tables I-III), shortest and longest
GOAL_S = 0.050
MARKS = (1000, 2000)
STEPS_PER_DAY, MAX_MISSION_STEPS = 100, 40


def robot_with(backend: str, episodes: int, depth: int):
    """The robot file with every domain on ``backend`` (HYPE: episodes and depth as given)."""
    from symbio.runtime.robot import read_robot

    robot = read_robot(ROBOT)
    settings = (("depth", depth), ("episodes", episodes)) if backend == "hype" else ()
    return dataclasses.replace(robot, domains=tuple(dataclasses.replace(d, backend=backend, settings=settings)
                                                    for d in robot.domains))


def count_flat_builds() -> dict:
    """Count and time the flat model's enumerations (``Problem.flat_model`` calls ``build_flat``)."""
    import symbio.backends as backends

    stats = {"n": 0, "s": 0.0}
    inner = backends.build_flat

    def build_flat(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            stats["n"] += 1
            stats["s"] += time.perf_counter() - t0

    backends.build_flat = build_flat
    return stats


def closed_loop(robot, steps: int, seed: int, on_step=None) -> dict:
    """``steps`` decisions of the robot in closed loop, as ``run_days`` takes them; per-decision timings."""
    from symbio.runtime.session import RobotSession
    from symbio.runtime.world import World

    flats = count_flat_builds()
    session = RobotSession(robot)
    rng = np.random.default_rng(seed)
    world = World(rng)
    start = robot.start
    out = {"domain": [], "wall": [], "cpu": [], "enumerated": [], "rss_kib": {}, "handovers": 0,
           "missions": 0, "aborted": 0, "handover_max_s": 0.0}
    done = 0
    while done < steps:
        session.reset()
        mission_start = None
        for _ in range(STEPS_PER_DAY):
            if done >= steps:
                break
            n_flat = flats["n"]
            t0, c0 = time.perf_counter(), time.process_time()
            step = session.decide(seed=int(rng.integers(2**31)))
            out["wall"].append(time.perf_counter() - t0)
            out["cpu"].append(time.process_time() - c0)
            out["domain"].append(step.domain)
            out["enumerated"].append(flats["n"] > n_flat)
            done += 1
            if done == 1 or done in MARKS or done == steps:
                out["rss_kib"][done] = status_kib("VmRSS")
            if on_step is not None:
                on_step(done)
            if step.action is None:
                break
            world.act(session.session, step.action)
            t0 = time.perf_counter()
            passed = session.handover()  # a hand-over may compile the new domain for its carried state
            out["handover_max_s"] = max(out["handover_max_s"], time.perf_counter() - t0)
            if passed is not None:
                out["handovers"] += 1
                if passed[1] != start and mission_start is None:
                    mission_start = done
                elif passed[1] == start and mission_start is not None:
                    out["missions"] += 1
                    mission_start = None
            elif mission_start is not None and done - mission_start >= MAX_MISSION_STEPS:
                out["aborted"] += 1
                session.switch(start)
                mission_start = None
    out["flat_builds"], out["flat_s"] = flats["n"], flats["s"]
    out["compilations"] = sum(d.compilations for d in session.domains.values())
    out["peak_kib"] = status_kib("VmHWM")
    return out


def worker(args) -> None:
    """One backend's session in this process; its figures as one JSON line."""
    robot = robot_with(args.worker, args.episodes, args.depth)
    t0 = time.perf_counter()
    out = closed_loop(robot, args.steps, args.seed)
    out["total_s"] = time.perf_counter() - t0
    out["rss_kib"] = {str(k): v for k, v in out["rss_kib"].items()}
    print(json.dumps(out))


def run_worker(backend: str, args) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", backend, "--steps", str(args.steps),
           "--episodes", str(args.episodes), "--depth", str(args.depth), "--seed", str(args.seed)]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
    if done.returncode != 0:
        raise SystemExit(f"the {backend} session failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def fresh_solve(backend: str, domain: str, obs: str, seed: int, args) -> tuple[float, float]:
    """(wall seconds of the whole subprocess, the decision's own time_s) of one ``symbio solve``."""
    exe = os.path.join(os.path.dirname(sys.executable), "symbio")
    cmd = [exe, "solve", os.path.join(DDC, domain + ".pl"), "--observations", os.path.join(SCENARIOS, obs),
           "--backend", backend, "--seed", str(seed), "--json"]
    if backend == "hype":
        cmd += ["--episodes", str(args.episodes), "--depth", str(args.depth)]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{done.stderr}")
    return wall, json.loads(done.stdout)["time_s"]


def fresh_round(runs: range, args, table: dict) -> None:
    for r in runs:  # alternate files and backends within every run
        for backend in args.backends:
            for domain, obs in FRESH:
                table.setdefault((backend, domain), []).append(fresh_solve(backend, domain, obs, r, args))


def pct(xs, q) -> float:
    return float(np.percentile(np.asarray(xs), q))


def main(args) -> None:
    loads = [os.getloadavg()[0]]
    fresh: dict = {}
    first = (args.fresh_runs + 1) // 2
    fresh_round(range(first), args, fresh)
    sessions = {}
    for backend in args.backends:
        loads.append(os.getloadavg()[0])
        sessions[backend] = run_worker(backend, args)
    loads.append(os.getloadavg()[0])
    fresh_round(range(first, args.fresh_runs), args, fresh)
    loads.append(os.getloadavg()[0])

    extra = f", {args.episodes} episodes, depth {args.depth}" if "hype" in args.backends else ""
    print(f"closed loop on {os.path.relpath(ROBOT, REPO)}, {args.steps} decisions per backend, seed {args.seed}"
          f"{extra}; milliseconds per decision")
    header = (f"{'backend':7s} {'domain':10s} {'decisions':>9s} {'wall p50':>8s} {'p95':>7s} {'max':>7s} "
              f"{'cpu p50':>8s} {'p95':>7s} {'max':>7s} {'> 50 ms':>8s}")
    print(header)
    print("-" * len(header))
    summary = {}
    for backend, out in sessions.items():
        doms = np.array(out["domain"])
        wall, cpu = np.array(out["wall"]) * 1e3, np.array(out["cpu"]) * 1e3
        for domain in [*dict.fromkeys(out["domain"]), "all"]:
            sel = np.ones(doms.size, bool) if domain == "all" else doms == domain
            w, c = wall[sel], cpu[sel]
            summary[(backend, domain)] = (np.percentile(w, 50), np.percentile(w, 95), np.percentile(c, 50),
                                          np.percentile(c, 95))
            print(f"{backend:7s} {domain:10s} {sel.sum():9d} {np.percentile(w, 50):8.2f} {np.percentile(w, 95):7.2f} "
                  f"{w.max():7.1f} {np.percentile(c, 50):8.2f} {np.percentile(c, 95):7.2f} {c.max():7.1f} "
                  f"{int((w > GOAL_S * 1e3).sum()):8d}")
        enum = np.array(out["enumerated"])
        steady = wall[~enum]
        print(f"{'':7s} {out['flat_builds']} flat enumerations ({out['flat_s']:.2f} s, in "
              f"{int(enum.sum())} decisions; without them wall p95 {np.percentile(steady, 95):.2f} ms, "
              f"max {steady.max():.1f} ms), {out['compilations']} compilations, {out['handovers']} hand-overs "
              f"(slowest {out['handover_max_s'] * 1e3:.0f} ms), {out['missions']} missions completed, "
              f"{out['aborted']} aborted; session {out['total_s']:.0f} s")

    print()
    print(f"fresh `symbio solve` subprocess per step, median of {args.fresh_runs} runs (seconds), against the "
          "session's median and p95 decision (wall)")
    header = (f"{'backend':7s} {'observations':22s} {'subprocess s':>12s} {'its decision s':>14s} "
              f"{'/ session p50':>13s} {'/ session p95':>13s}")
    print(header)
    print("-" * len(header))
    for (backend, domain), runs in fresh.items():
        wall = statistics.median(r[0] for r in runs)
        own = statistics.median(r[1] for r in runs)
        obs = dict(FRESH)[domain]
        p50, p95 = summary[(backend, domain)][:2] if (backend, domain) in summary else (float("nan"),) * 2
        print(f"{backend:7s} {obs:22s} {wall:12.2f} {own:14.3f} {wall * 1e3 / p50:12.0f}x {wall * 1e3 / p95:12.0f}x")
    if "hype" in sessions:
        p95 = summary[("hype", "all")][1] / 1e3
        print(f"the seed paper: {PAPER_S[0]}-{PAPER_S[1]} s per HYPE step (quoted), "
              f"{PAPER_S[0] / p95:,.0f}-{PAPER_S[1] / p95:,.0f}x the session's p95")
        c95 = summary[("hype", "all")][3] / 1e3
        print(f"goal: HYPE p95 <= {GOAL_S * 1e3:.0f} ms: {'met' if p95 <= GOAL_S else 'NOT met'} "
              f"(wall p95 {p95 * 1e3:.1f} ms, cpu p95 {c95 * 1e3:.1f} ms)")

    print()
    print("resident memory of the session process (VmRSS, MiB)")
    marks = [1, *[m for m in MARKS if m <= args.steps]]
    if args.steps not in marks:
        marks.append(args.steps)
    header = f"{'backend':7s} " + " ".join(f"{'step ' + str(m):>10s}" for m in marks) + \
        f" {'growth ' + str(marks[-2]) + '->' + str(marks[-1]):>18s} {'peak':>7s}"
    print(header)
    print("-" * len(header))
    for backend, out in sessions.items():
        rss = {int(k): v / 1024 for k, v in out["rss_kib"].items() if v is not None}
        cells = " ".join(f"{rss.get(m, float('nan')):10.1f}" for m in marks)
        growth = rss.get(marks[-1], np.nan) - rss.get(marks[-2], np.nan)
        print(f"{backend:7s} {cells} {growth:18.1f} {out['peak_kib'] / 1024:7.1f}")
    print(f"load average {', '.join(f'{x:.1f}' for x in loads)} on {os.cpu_count()} cores "
          "(start, before each session, after them, end)")
    if args.profile:
        profile(args)


def profile(args, steps: int = 200) -> None:
    """Where a HYPE decision's time goes: wrapped timers on the planner's parts, then cProfile."""
    from symbio.backends.hype_mc import planner, store

    robot = robot_with("hype", args.episodes, args.depth)
    parts = {}

    def timed(name, fn):
        parts[name] = [0, 0.0]

        def wrapper(*a, **k):
            t0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                parts[name][0] += 1
                parts[name][1] += time.process_time() - t0
        return wrapper

    saved = (planner.HypePlanner.plan, planner.HypePlanner._shift, planner.estimate, store.EpisodeStore.add_episode)
    planner.HypePlanner.plan = timed("HypePlanner.plan (all of it)", saved[0])
    planner.HypePlanner._shift = timed("HypePlanner._shift (samples one level up, re-backed up)", saved[1])
    planner.estimate = timed("estimator.estimate (IS Q at each episode step)", saved[2])
    store.EpisodeStore.add_episode = timed("EpisodeStore.add_episode (store + _FlatSums update)", saved[3])
    c0 = time.process_time()
    out = closed_loop(robot, steps, args.seed + 1)
    total = time.process_time() - c0
    (planner.HypePlanner.plan, planner.HypePlanner._shift, planner.estimate,
     store.EpisodeStore.add_episode) = saved
    n = len(out["cpu"])
    print()
    print(f"HYPE profile: {n} decisions in closed loop, CPU ms per decision (timers around the parts; "
          f"{total:.1f} s cpu in all)")
    for name, (calls, s) in parts.items():
        print(f"  {name:60s} {calls:7d} calls {s / n * 1e3:7.1f} ms {100 * s / total:5.1f}%")
    print(f"  {'flat enumerations (build_flat)':60s} {out['flat_builds']:7d} calls "
          f"{out['flat_s'] / n * 1e3:7.1f} ms {100 * out['flat_s'] / total:5.1f}%  (wall)")
    prof = cProfile.Profile()
    prof.enable()
    closed_loop(robot, steps // 2, args.seed + 2)
    prof.disable()
    print()
    print(f"cProfile, {steps // 2} decisions, by own time (cProfile inflates call-heavy code):")
    stats = pstats.Stats(prof, stream=sys.stdout)
    stats.sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="decisions per backend's session")
    parser.add_argument("--backends", nargs="+", default=["vi", "hype"], choices=["vi", "hype"])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--depth", type=int, default=10)
    parser.add_argument("--fresh-runs", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", action="store_true", help="also profile a HYPE session")
    parser.add_argument("--worker", choices=["vi", "hype"], help=argparse.SUPPRESS)
    ARGS = parser.parse_args()
    if ARGS.worker:
        worker(ARGS)
    else:
        main(ARGS)
