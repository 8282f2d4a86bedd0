"""Time per HYPE decision on the seed paper's case studies, beside the paper's times.

    python benchmarks/hype_decision.py [--seeds 5] [--episodes 300] [--depth 10] [--factored-seeds 3]

For every case-study state (one observation file per decision, Tables I-III)
it compiles the domain, builds the flat model once, and times ``solve`` of
the HYPE backend (300 episodes, depth 10, discount 0.9 by default) over
several seeds, each a fresh session; it prints the median beside the time
the seed paper measured for the same step and their ratio. The flat model's
build time is printed apart: it is paid once per model, and a session that
stays on one model reuses it for later roots.

Then the factored path, where the state space is never enumerated: the same
planner on the IR coke mission with 10 persons and 10 regions whose persons
wander (``tests/test_hype_models.py``; about 10^10 reachable states), and
for comparison one case-study state forced onto the factored path.

Goal: at most 0.1 s per decision on the project's 2-core machine. Timings
are medians of several runs on shared cores: noisy, read them as such.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import shutil
import tempfile
import time

from symbio.backends import Problem, SolveSettings
from symbio.backends.hype_mc import HypeBackend
from symbio.compiler import DdcOptions, compile_file

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
DDC = os.path.join(REPO, "domains", "ddc")
SCENARIOS = os.path.join(DDC, "scenarios")

# (observation file, domain, the paper's action, the paper's time in seconds)
PAPER = [
    ("wandering_1.pl", "wandering", "wait", 180),
    ("wandering_2.txt", "wandering", "navigate(bed)", 219),
    ("wandering_3.txt", "wandering", "respond(robert,ready_to_help)", 202),
    ("wandering_4.json", "wandering", "respond(robert,confirm_mission,want(robert,coke))", 147),
    ("mission_bed_1.txt", "mission", "grasp(coke)", 263),
    ("mission_bed_2.txt", "mission", "deliver(coke,robert)", 109),
    ("mission_kitchen_1.pl", "mission", "navigate(kitchen_table)", 326),
    ("mission_kitchen_2.txt", "mission", "ask_help(coke,lynda)", 292),
    ("mission_kitchen_3.txt", "mission", "navigate(bed)", 264),
    ("mission_kitchen_4.json", "mission", "receive(coke,lynda)", 182),
    ("mission_kitchen_5.txt", "mission", "deliver(coke,robert)", 105),
]
GOAL_S = 0.1


def _mission_ir():
    """The scalable IR mission of the tests (loaded by path: tests/ is no package)."""
    path = os.path.join(REPO, "tests", "test_hype_models.py")
    spec = importlib.util.spec_from_file_location("hype_models", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.mission_model


def _time_decisions(problem, seeds, options=()):
    """Median wall-clock and CPU seconds of fresh-session decisions, and the actions.

    The first, untimed decision builds what a session would already have
    (the kernel's tables of this flat model); every timed one starts with an
    empty episode store.
    """
    settings = lambda seed: SolveSettings(horizon=ARGS.depth, discount=0.9, seed=seed,  # noqa: E731
                                          options=(("episodes", ARGS.episodes),) + tuple(options))
    if problem.has_flat():
        HypeBackend().solve(problem, settings(10_000))
    times, cpu, actions = [], [], []
    for seed in range(seeds):
        t0, c0 = time.perf_counter(), time.process_time()
        d = HypeBackend().solve(problem, settings(seed))
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        actions.append(d.action)
    return statistics.median(times), statistics.median(cpu), actions


def case_studies():
    print(f"HYPE decisions, {ARGS.episodes} episodes, depth {ARGS.depth}, discount 0.9, median of {ARGS.seeds} seeds")
    header = (f"{'state':24s} {'states':>6s} {'flat s':>7s} {'decision s':>10s} {'cpu s':>7s} {'paper s':>8s} "
              f"{'ratio':>9s}  paper action chosen")
    print(header)
    print("-" * len(header))
    medians, cpus = [], []
    for obs, domain, action, paper_s in PAPER:
        path = os.path.join(SCENARIOS, obs)
        if not os.path.exists(path):
            print(f"{obs:24s} (no such scenario file)")
            continue
        model = compile_file(os.path.join(DDC, domain + ".pl"), None, DdcOptions(observations=path)).model
        problem = Problem(model)
        t0 = time.perf_counter()
        flat = problem.flat
        build = time.perf_counter() - t0
        med, cpu, actions = _time_decisions(problem, ARGS.seeds)
        medians.append(med)
        cpus.append(cpu)
        hits = sum(a == action for a in actions)
        print(f"{obs:24s} {flat.n_states:6d} {build:7.3f} {med:10.4f} {cpu:7.4f} {paper_s:8d} {paper_s / med:9.0f}x  "
              f"{hits}/{len(actions)}")
    if medians:
        worst = max(medians)
        print(f"slowest decision {worst:.4f} s wall, {max(cpus):.4f} s cpu (goal {GOAL_S} s: "
              f"{'met' if worst <= GOAL_S else 'NOT met'} on the wall clock); median over states "
              f"{statistics.median(medians):.4f} s wall, {statistics.median(cpus):.4f} s cpu")
    if os.getloadavg()[0] > 1.5:
        print(f"note: load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores while timing")


def factored():
    mission_model = _mission_ir()
    print()
    print(f"factored path (no enumeration), median of {ARGS.factored_seeds} seeds")
    big = mission_model(persons=10, regions=10, wander=0.1, robot="bed", coke="kitchen_table")
    states = 10 ** (10 + 2) * 12 * 11  # robot, coke, each person's region; who holds it, who was asked
    problem = Problem(big)
    med, cpu, actions = _time_decisions(problem, ARGS.factored_seeds, (("mode", "factored"),))
    print(f"IR mission 10 persons x 10 regions (state space ~{states:.1e}): {med:.3f} s per decision "
          f"({cpu:.3f} s cpu), actions {sorted(set(actions))}")
    # the DDC mission domain itself, its world scaled to 10 persons and 10 regions
    from ground_scale import world

    with tempfile.TemporaryDirectory(prefix="symbio-hype-") as tmp:
        shutil.copy(os.path.join(DDC, "mission.pl"), tmp)
        facts, observations = world(10, 10, 1)
        with open(os.path.join(tmp, "mission_world.pl"), "w") as fh:
            fh.write(facts)
        with open(os.path.join(tmp, "obs.txt"), "w") as fh:
            fh.write(observations)
        scaled = compile_file(os.path.join(tmp, "mission.pl"), None,
                              DdcOptions(observations=os.path.join(tmp, "obs.txt"))).model
    med, cpu, actions = _time_decisions(Problem(scaled), ARGS.factored_seeds, (("mode", "factored"),))
    print(f"DDC mission.pl, 10 persons x 10 regions ({len(scaled.state_vars)} state variables, "
          f"{len(scaled.actions)} actions): {med:.3f} s per decision ({cpu:.3f} s cpu), "
          f"actions {sorted(set(actions))}")
    obs, domain, action, paper_s = PAPER[4]
    path = os.path.join(SCENARIOS, obs)
    if os.path.exists(path):
        model = compile_file(os.path.join(DDC, domain + ".pl"), None, DdcOptions(observations=path)).model
        med, cpu, actions = _time_decisions(Problem(model), ARGS.factored_seeds, (("mode", "factored"),))
        print(f"{obs} forced factored: {med:.3f} s per decision, {cpu:.3f} s cpu (paper {paper_s} s, "
              f"ratio {paper_s / med:.0f}x), "
              f"chose {action} in {sum(a == action for a in actions)}/{len(actions)}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--depth", type=int, default=10)
    parser.add_argument("--factored-seeds", type=int, default=3)
    parser.add_argument("--skip-factored", action="store_true")
    ARGS = parser.parse_args()
    case_studies()
    if not ARGS.skip_factored:
        factored()
    sys.exit(0)
