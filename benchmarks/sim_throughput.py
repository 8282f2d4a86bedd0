"""Simulation throughput: symbio's compiled simulator against pyRDDLGym, same run, same machine.

For IPPC 2011 SysAdmin, GameOfLife, Elevators, CrossingTraffic and Navigation,
instances 5 and 10, under a uniformly random policy:

* steps per second: symbio simulates ``--episodes`` episodes at once (numpy
  rows; a step of one episode counts as one step), pyRDDLGym steps its gym
  environment one step at a time with its ``RandomAgent``;
* compile time: ``compile_file`` (plus building the simulator) against
  pyRDDLGym's environment creation (parse, ground, compile its simulator).

Each figure is the median of ``--runs`` runs (2 shared cores: noisy). The
goal is at least 20x pyRDDLGym's steps per second.

    python benchmarks/sim_throughput.py [--runs 3] [--episodes 2000] [--gym-steps 2000]
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import os
import statistics
import time

import numpy as np

DOMAINS = ("SysAdmin", "GameOfLife", "Elevators", "CrossingTraffic", "Navigation")
INSTANCES = (5, 10)
GOAL = 20.0


def corpus_files(domain: str, number: int) -> tuple[str, str]:
    spec = importlib.util.find_spec("rddlrepository")
    if spec is None:
        raise SystemExit("needs the rddlrepository package (pip install 'symbio[test]')")
    base = os.path.join(os.path.dirname(spec.origin), "archive", "competitions", "IPPC2011", domain, "MDP")
    return os.path.join(base, "domain.rddl"), os.path.join(base, f"instance{number}.rddl")


def ours(dom: str, inst: str, runs: int, episodes: int, seed: int):
    from symbio.compiler.mdp.simulator import RandomPolicy, Simulator
    from symbio.compiler import compile_file

    compile_times, rates = [], []
    model = simulator = None
    for _ in range(runs):
        t0 = time.perf_counter()
        model = compile_file(dom, inst).model
        simulator = Simulator(model)
        compile_times.append(time.perf_counter() - t0)
    policy = RandomPolicy(simulator.sampler)
    simulator.run(policy, 64, 2, model.discount, np.random.default_rng(seed))  # warm the lazy tables
    for r in range(runs):
        result = simulator.run(policy, episodes, model.horizon, model.discount, np.random.default_rng(seed + r))
        rates.append(result.steps_per_second)
    return statistics.median(compile_times), statistics.median(rates), model


def pyrddlgym(dom: str, inst: str, runs: int, steps: int, seed: int):
    from pyRDDLGym.core.env import RDDLEnv
    from pyRDDLGym.core.policy import RandomAgent

    create_times, rates = [], []
    env = None
    for _ in range(runs):
        t0 = time.perf_counter()
        with contextlib.redirect_stderr(io.StringIO()):  # ply's table-generation chatter
            env = RDDLEnv(dom, inst)
        create_times.append(time.perf_counter() - t0)
    agent = RandomAgent(action_space=env.action_space, num_actions=env.max_allowed_actions, seed=seed)
    for _ in range(runs):
        env.reset(seed=seed)
        done = 0
        t0 = time.perf_counter()
        while done < steps:
            state = env.state
            _, _, terminated, truncated, _ = env.step(agent.sample_action(state))
            done += 1
            if terminated or truncated:
                env.reset()
        rates.append(done / (time.perf_counter() - t0))
    return statistics.median(create_times), statistics.median(rates)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=2000, help="symbio: episodes simulated at once")
    parser.add_argument("--gym-steps", type=int, default=2000, help="pyRDDLGym: steps per run")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    header = (f"{'instance':<20} {'vars':>5} {'acts':>5} {'symbio steps/s':>15} {'pyRDDLGym':>11} {'ratio':>7}"
              f" {'symbio compile':>15} {'pyRDDLGym env':>14} {'ratio':>7}")
    print(header)
    print("-" * len(header))
    ratios = []
    for domain in DOMAINS:
        for number in INSTANCES:
            dom, inst = corpus_files(domain, number)
            c_ours, r_ours, model = ours(dom, inst, args.runs, args.episodes, args.seed)
            c_gym, r_gym = pyrddlgym(dom, inst, args.runs, args.gym_steps, args.seed)
            ratio = r_ours / r_gym
            ratios.append(ratio)
            print(f"{domain + ' ' + str(number):<20} {len(model.state_vars):>5} {len(model.actions):>5}"
                  f" {r_ours:>15,.0f} {r_gym:>11,.0f} {ratio:>6.1f}x"
                  f" {c_ours:>14.3f}s {c_gym:>13.3f}s {c_gym / c_ours:>6.1f}x", flush=True)
    print("-" * len(header))
    print(f"steps/s ratio: median {statistics.median(ratios):.1f}x, min {min(ratios):.1f}x (goal: {GOAL:.0f}x);"
          f" {args.episodes} symbio episodes at once, medians of {args.runs} runs")


if __name__ == "__main__":
    main()
