"""Closed-loop league of ``--backend uct`` on IPPC 2011 instance 1, scored against VI's optimum and PROST.

Every step of an episode is a fresh decision of one backend object (one
session: it keeps its world and the tree below the executed action), at
the steps still to go (horizon 40, then 39, ...), under a per-decision
deadline; the world is sampled with ``FactoredSampler.step`` from its own
generator. The return is scored the IPPC way,
``(R - R_random) / (R_vi - R_random)``, with VI's exact optimum V(s0) and
the uniform random policy's mean return as measured for issue 12, and
printed beside PROST's figures from the issue (its IPC 2011 configuration
against rddlsim on the same machine, 30 rounds).

    python benchmarks/uct_league.py --episodes 10 --deadline 0.1
    python benchmarks/uct_league.py --domains SysAdmin,Navigation --episodes 30 --json out.json
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import math
import os
import sys
import time

import numpy as np

from symbio.backends import Problem, get_backend, settings_for
from symbio.compiler import compile_file
from symbio.compiler.ir.model import UNDEF, InitialState
from symbio.compiler.mdp.sampler import FactoredSampler

HORIZON = 40
# IPPC 2011 instance 1, horizon 40 (issue 12): VI's optimum, uniform random's mean return,
# PROST at 0.1 s per decision (mean, standard error, score) and PROST's score at 1 s
REFERENCE = {
    "SysAdmin": (342.68, 193.0, (333.48, 3.19, 0.94), 1.01),
    "GameOfLife": (209.43, 53.0, (191.27, 8.64, 0.88), 1.00),
    "Elevators": (-44.05, -80.1, (-43.98, 2.52, 1.00), 1.11),
    "CrossingTraffic": (-4.43, -35.0, (-4.57, 0.18, 1.00), 1.00),
    "Navigation": (-9.57, -38.9, (-9.07, 1.07, 1.02), 1.02),
    "SkillTeaching": (66.26, 18.8, (67.52, 0.96, 1.03), 1.04),
}


def instance_files(domain: str, number: int) -> tuple[str, str]:
    import importlib.util

    spec = importlib.util.find_spec("rddlrepository")
    if spec is None or spec.origin is None:
        sys.exit("the rddlrepository package is not installed (pip install rddlrepository)")
    base = os.path.join(os.path.dirname(spec.origin), "archive", "competitions", "IPPC2011", domain, "MDP")
    inst = os.path.join(base, f"instance{number}.rddl")
    if not os.path.exists(inst):
        found = glob.glob(os.path.join(base, "instance*.rddl"))
        sys.exit(f"{domain} has no instance {number} (found {len(found)} instances in {base})")
    return os.path.join(base, "domain.rddl"), inst


def rooted(model, row):
    """The model with ``row`` (value indices) as its only initial state."""
    values = tuple(UNDEF if k == len(v.domain) else v.domain[k] for v, k in zip(model.state_vars, row.tolist()))
    return dataclasses.replace(model, initial=(InitialState(1.0, values),))


class Regret:
    """VI's Q at every (state, steps to go) of an enumerable instance: the loss of each decision.

    The expected return of a policy is V*(s0) minus the expected sum of its
    decisions' losses V*_h(s) - Q*_h(s, a) along its trajectory, so the
    episodes' summed losses estimate its score with far less noise than
    their returns do.
    """

    def __init__(self, model):
        problem = Problem(model)
        flat = problem.flat
        self.flat = flat
        A, n = flat.n_actions, flat.n_states
        P = [flat.P(a) for a in range(A)]
        self.levels = [np.zeros(n)]
        for _ in range(HORIZON):
            prev = self.levels[-1]
            q = np.stack([flat.reward[a] + model.discount * (P[a] @ prev) for a in range(A)])
            q = np.where(flat.applicable, q, -np.inf)
            self.levels.append(np.where(flat.terminal, flat.terminal_reward, q.max(axis=0)))
        self.P = P
        self.discount = model.discount

    def loss(self, row, action: int, h: int) -> float:
        s = int(self.flat.lookup(row[None, :])[0])
        q = self.flat.reward[action, s] + self.discount * (self.P[action][s] @ self.levels[h - 1])[0]
        return float(self.levels[h][s] - q)


def episode(model, sampler, backend, labels, options: dict, rng_world, seed: int, regret=None) -> dict:
    """One closed-loop episode: (return, per-decision times, trials, modes, summed loss against VI)."""
    row = sampler.init_rows[rng_world.choice(len(sampler.init_probs), p=sampler.init_probs)].copy()
    total, times, cpu, trials, loss = 0.0, [], [], [], 0.0
    modes = set()
    for t in range(HORIZON):
        if sampler.terminal(row[None, :])[0]:
            total += float(sampler.terminal_reward(row[None, :])[0])
            break
        problem = Problem(rooted(model, row))
        settings = settings_for(backend, horizon=HORIZON - t, seed=seed * 1000 + t, **options)
        c0, t0 = time.thread_time(), time.perf_counter()
        decision = backend.solve(problem, settings)
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        trials.append(decision.extra.get("trials", 0))
        modes.add(decision.extra.get("mode", "?"))
        a = labels[decision.action]
        if regret is not None:
            loss += regret.loss(row, a, HORIZON - t)
        nxt, reward = sampler.step(row[None, :], np.array([a]), rng_world)
        total += float(reward[0])
        row = nxt[0].copy()
    return {"return": total, "times": times, "cpu": cpu, "trials": trials, "modes": sorted(modes), "loss": loss}


def run_domain(domain: str, number: int, episodes: int, options: dict, seed: int, with_regret: bool = False) -> dict:
    dom, inst = instance_files(domain, number)
    model = compile_file(dom, inst).model
    regret = Regret(model) if with_regret else None
    sampler = FactoredSampler(model)
    labels = {model.action_label(a): a for a in range(len(model.actions))}
    backend = get_backend("uct").__class__()  # a session of its own
    returns, times, cpu, trials, modes, losses = [], [], [], [], set(), []
    for ep in range(episodes):
        out = episode(model, sampler, backend, labels, options, np.random.default_rng([seed, ep]), seed + ep, regret)
        returns.append(out["return"])
        losses.append(out["loss"])
        times += out["times"]
        cpu += out["cpu"]
        trials += out["trials"]
        modes.update(out["modes"])
        print(f"  {domain} episode {ep + 1}/{episodes}: return {out['return']:.2f}, loss {out['loss']:.2f}",
              file=sys.stderr, flush=True)
    r = np.array(returns)
    se = float(r.std(ddof=1) / math.sqrt(r.size)) if r.size > 1 else float("nan")
    ts, cs = np.array(times), np.array(cpu)
    loss = np.array(losses)
    out = {}
    if regret is not None:
        out = {"v0": float(regret.levels[HORIZON][int(regret.flat.init_ids[0])]), "loss_mean": float(loss.mean()),
               "loss_se": float(loss.std(ddof=1) / math.sqrt(loss.size)) if loss.size > 1 else float("nan")}
    return out | {
        "domain": domain, "instance": number, "episodes": episodes, "mean": float(r.mean()), "se": se,
        "returns": returns, "decisions": int(ts.size), "time_mean_s": float(ts.mean()),
        "time_p95_s": float(np.percentile(ts, 95)), "time_max_s": float(ts.max()),
        "cpu_mean_s": float(cs.mean()), "cpu_p95_s": float(np.percentile(cs, 95)), "times": times, "cpu": cpu,
        "first_decision_s": float(times[0]), "trials_mean": float(np.mean(trials)), "modes": sorted(modes),
    }


def score(mean: float, best: float, random: float) -> float:
    return (mean - random) / (best - random)


def table(results: list[dict], deadline: float) -> str:
    head = (f"| instance 1 | uct at {deadline:g} s/decision | score | PROST 0.1 s | score | PROST 1 s score | "
            "model | ms/decision mean (p95, max) | CPU ms mean (p95) | first decision s | trials/decision |")
    lines = [head, "|" + "---|" * 11]
    losses = []
    for res in results:
        best, random, (p_mean, p_se, p_score), p1 = REFERENCE[res["domain"]]
        s = score(res["mean"], best, random)
        s_se = res["se"] / (best - random)
        lines.append(
            f"| {res['domain']} | {res['mean']:.2f} ± {res['se']:.2f} | {s:.2f} ± {s_se:.2f} | "
            f"{p_mean:.2f} ± {p_se:.2f} | {p_score:.2f} | {p1:.2f} | {'/'.join(res['modes'])} | "
            f"{1e3 * res['time_mean_s']:.1f} ({1e3 * res['time_p95_s']:.1f}, {1e3 * res['time_max_s']:.0f}) | "
            f"{1e3 * res['cpu_mean_s']:.1f} ({1e3 * res['cpu_p95_s']:.1f}) | "
            f"{res['first_decision_s']:.2f} | {res['trials_mean']:.0f} |")
        if "loss_mean" in res:
            expected = res["v0"] - res["loss_mean"]
            losses.append(f"| {res['domain']} | {res['v0']:.2f} | {res['loss_mean']:.2f} ± {res['loss_se']:.2f} | "
                          f"{score(expected, best, random):.3f} ± {res['loss_se'] / (best - random):.3f} |")
    if losses:
        lines += ["", "| instance 1 | VI V*(s0) | summed loss per episode | expected score (V*(s0) - loss) |",
                  "|---|---|---|---|"] + losses
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--deadline", type=float, default=0.1, help="seconds per decision")
    ap.add_argument("--domains", default=",".join(REFERENCE), help="comma-separated IPPC 2011 domains")
    ap.add_argument("--instance", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                    help="a uct option (e.g. backup=maxuct, uct_model=factored); repeatable")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--regret", action="store_true",
                    help="also sum each decision's loss against VI's Q (enumerates the instance; a less noisy score)")
    args = ap.parse_args(argv)
    options = {"deadline": args.deadline}
    for item in args.option:
        name, _, value = item.partition("=")
        for kind in (int, float):
            try:
                value = kind(value)
                break
            except ValueError:
                pass
        options[name] = {"true": True, "false": False}.get(value, value) if isinstance(value, str) else value
    results = []
    for domain in args.domains.split(","):
        if domain not in REFERENCE:
            sys.exit(f"unknown domain {domain}; known: {', '.join(REFERENCE)}")
        t0 = time.perf_counter()
        res = run_domain(domain, args.instance, args.episodes, options, args.seed, args.regret)
        res["wall_s"] = time.perf_counter() - t0
        results.append(res)
        lines = table([res], args.deadline).splitlines()
        print("\n".join(line for line in lines if line.startswith(f"| {domain} ")), flush=True)
    print()
    print(f"uct, {args.episodes} episodes of {HORIZON} steps per instance, deadline {args.deadline:g} s per decision,"
          f" options {options}, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(table(results, args.deadline))
    if args.instance != 1:
        print("(the VI and PROST references are instance 1's; the scores above do not apply to this instance)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"options": options, "results": results}, fh, indent=1)


if __name__ == "__main__":
    main()
