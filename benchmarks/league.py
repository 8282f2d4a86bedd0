"""The planner league: vi, uct, hype and random in closed loop, scored the IPPC way (issue 12).

Every instance is played with :func:`symbio.backends.evaluate.evaluate`
(the engine of ``symbio evaluate``): episodes of the instance's horizon in
which every step is a fresh decision of one backend object per episode
(a session: UCT keeps its tree, HYPE its episodes) at the steps still to
go, under a per-decision deadline, the world sampled from the model. The
worlds are common to the backends (episode ``e`` draws from
``default_rng([seed, e])``).

* ``vi`` is scored by its exact expectation, V(s0) (value iteration on the
  flat model, where it enumerates within ``--max-states``): that is its
  closed-loop mean return, without sampling noise;
* ``random`` by the vectorised simulator's 10,000 episodes of the uniform
  policy;
* ``uct`` and ``hype`` by ``--rounds`` closed-loop episodes per deadline
  (``hype`` after ``warm_up()``: its compiled flat loop), and where the
  instance enumerates, by the summed losses of their decisions against
  VI's Q too (:class:`Regret`: an unbiased estimate of V(s0) minus the
  expected return). HYPE stops at its
  300 episodes when they take less than the deadline; ``--hype-episodes
  100000`` makes it use the whole deadline (rows ``hype-100000``);
  ``--hype OPTION=VALUE`` sets any HYPE option (rows ``hype-OPTION=VALUE``,
  as ``--uct`` does for uct: ``benchmarks/hype_defaults.py`` sweeps them).

Score per instance: ``(R - R_random) / (R_best - R_random)`` clipped to
[0, 1], ``R_best`` = VI's optimum where it exists, else the best mean any
backend reached on that instance. Instances: IPPC 2011 instances 1 and 2 of
SysAdmin, GameOfLife, Elevators, CrossingTraffic, Navigation and
SkillTeaching (``rddlrepository``), and the case-study states (the seed
paper's decisions, ``domains/ddc/scenarios``), each as a start;
``--suite corpus``: instances ``--instances`` of every IPPC 2011, 2014 and
2018 MDP domain (VI within ``--vi-budget`` CPU seconds, 5 by default there:
where it does not enumerate, the best backend's mean is the reference).

    python benchmarks/league.py --deadlines 0.1 --rounds 10 --out league.jsonl
    python benchmarks/league.py --deadlines 1 --suite cases --backends hype --rounds 5 --out league.jsonl
    python benchmarks/league.py --suite corpus --instances 1,2,3 --backends vi,random,uct --rounds 3 --out c.jsonl
    python benchmarks/league.py --report league.jsonl        # the table from every row measured so far

Rows are appended to ``--out`` as they are measured (one JSON object per
backend, instance and deadline), so a long run that is stopped keeps what
it measured; ``--report`` merges them.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import sys
import time
from collections import defaultdict

import numpy as np

from symbio.backends import settings_for
from symbio.backends.evaluate import evaluate, evaluation_backend, random_baseline
from symbio.backends.value_iteration import finite_horizon
from symbio.compiler import DdcOptions, compile_file
from symbio.compiler.mdp.flatten import COMPILE_BUDGET_S, build_flat
from symbio.errors import LimitError, SymbioError
from symbio.testing import IPPC_CASES, ippc_instances

DOMAINS = ("SysAdmin", "GameOfLife", "Elevators", "CrossingTraffic", "Navigation", "SkillTeaching")
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENARIOS = os.path.join(REPO, "domains", "ddc", "scenarios")
CASES = ("wandering_1.pl", "wandering_2.txt", "wandering_3.txt", "wandering_4.json", "mission_bed_1.txt",
         "mission_bed_2.txt", "mission_kitchen_1.pl", "mission_kitchen_2.txt", "mission_kitchen_3.txt",
         "mission_kitchen_4.json", "mission_kitchen_5.txt")

# PROST (its IPC 2011 configuration against rddlsim on this machine, horizon 40, 30 rounds unless noted),
# from issue 12: instance -> (mean, standard error) at 0.1 s and at 1 s per decision
PROST = {
    ("SysAdmin", 1): ((333.48, 3.19), (343.90, 7.15)),
    ("GameOfLife", 1): ((191.27, 8.64), (209.13, 2.76)),
    ("Elevators", 1): ((-43.98, 2.52), (-40.10, 4.44)),
    ("CrossingTraffic", 1): ((-4.57, 0.18), (-4.57, 0.18)),
    ("Navigation", 1): ((-9.07, 1.07), (-9.07, 1.07)),
    ("SkillTeaching", 1): ((67.52, 0.96), (68.08, 0.97)),
    ("SysAdmin", 2): ((263.39, 8.65), None),
    ("GameOfLife", 2): ((111.73, 7.51), None),
    ("Elevators", 2): ((-20.07, 1.55), None),
    ("CrossingTraffic", 2): ((-5.33, 0.24), None),
    ("Navigation", 2): ((-13.33, 1.95), None),
    ("SkillTeaching", 2): ((79.89, 1.43), None),
}


def ippc_files(domain: str, number: int) -> tuple[str, str]:
    import importlib.util

    spec = importlib.util.find_spec("rddlrepository")
    if spec is None or spec.origin is None:
        sys.exit("the rddlrepository package is not installed (pip install rddlrepository)")
    base = os.path.join(os.path.dirname(spec.origin), "archive", "competitions", "IPPC2011", domain, "MDP")
    inst = os.path.join(base, f"instance{number}.rddl")
    if not os.path.exists(inst):
        sys.exit(f"{domain} has no instance {number} ({len(glob.glob(os.path.join(base, 'instance*.rddl')))}"
                 f" instances in {base})")
    return os.path.join(base, "domain.rddl"), inst


def instances(suite: str, domains, numbers):
    """(name, thunk compiling the model) for each instance of the suite."""
    out = []
    if suite == "corpus":  # every IPPC 2011, 2014 and 2018 MDP domain (``--domains`` of IPPC_CASES' names)
        for case in domains:
            found = {n: (dom, inst) for dom, inst, n in ippc_instances(case)}
            for n in numbers:
                if n in found:
                    out.append((f"{case} {n}", lambda f=found[n]: compile_file(*f).model))
        return out
    if suite in ("ippc", "all"):
        for d in domains:
            for n in numbers:
                out.append((f"{d} {n}", lambda d=d, n=n: compile_file(*ippc_files(d, n)).model))
    if suite in ("cases", "all"):
        for case in CASES:
            domain = os.path.join(REPO, "domains", "ddc", case.split("_")[0] + ".pl")
            out.append((case.rsplit(".", 1)[0], lambda domain=domain, case=case: compile_file(
                domain, None, DdcOptions(observations=os.path.join(SCENARIOS, case))).model))
    return out


class Regret:
    """VI's values at every (state, steps to go) of an enumerated instance: the loss of each decision.

    A policy's expected return is V*(s0) minus the expected discounted sum
    of its decisions' losses V*_h(s) - Q*_h(s, a) along its trajectory, so
    the episodes' summed losses estimate its score with far less noise than
    their returns do (the world's luck cancels out).
    """

    def __init__(self, flat, horizon: int, discount: float):
        self.flat, self.discount = flat, discount
        self.P = [flat.P(a) for a in range(flat.n_actions)]
        self.levels = [np.zeros(flat.n_states)]
        for _ in range(horizon):
            prev = self.levels[-1]
            q = np.stack([flat.reward[a] + discount * (self.P[a] @ prev) for a in range(flat.n_actions)])
            q = np.where(flat.applicable, q, -np.inf)
            with np.errstate(invalid="ignore"):
                best = q.max(axis=0)
            self.levels.append(np.where(flat.terminal, flat.terminal_reward, best))

    def loss(self, row, action: int, h: int) -> float:
        s = int(self.flat.lookup(row[None, :])[0])
        q = self.flat.reward[action, s] + self.discount * float((self.P[action][s] @ self.levels[h - 1])[0])
        return float(self.levels[h][s] - q)


def emit(out_path: str | None, row: dict) -> None:
    line = json.dumps(row, allow_nan=False)
    print(line if out_path is None else _brief(row), flush=True)
    if out_path:
        with open(out_path, "a") as fh:
            fh.write(line + "\n")


def _brief(row: dict) -> str:
    se = "" if row.get("se") is None else f" ± {row['se']:.2f}"
    t = row.get("time_s", {})
    lat = f", p50 {1e3 * t['p50']:.1f} ms p95 {1e3 * t['p95']:.1f} ms max {1e3 * t['max']:.0f} ms" if t else ""
    return (f"{row['instance']:>22} {row['backend']:>6} @ {row.get('deadline') or '-'!s:>5}: "
            f"{row['mean']:.2f}{se} ({row.get('rounds', '-')} rounds{lat})")


def measure(args) -> None:
    backends = args.backends.split(",")
    deadlines = [float(x) for x in args.deadlines.split(",")]
    numbers = [int(x) for x in args.instances.split(",")]
    for name, build in instances(args.suite, args.domains.split(","), numbers):
        t0 = time.perf_counter()
        try:
            model = build()
        except SymbioError as err:  # (the corpus suite: an instance past a guard is named and skipped)
            print(f"{name}: does not compile ({err})", file=sys.stderr, flush=True)
            continue
        horizon, discount = model.horizon, model.discount
        base = {"instance": name, "horizon": horizon, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
        regret = None
        if "vi" in backends or args.regret:
            try:
                flat = build_flat(model, args.max_states, budget_s=args.vi_budget)
                regret = None
                if args.regret:
                    regret = Regret(flat, horizon, discount)
                res = finite_horizon(flat, horizon, discount, keep_policy=False)
                if "vi" in backends:
                    emit(args.out, base | {"backend": "vi", "mean": float(res.root_value), "se": None, "exact": True,
                                           "states": flat.n_states, "wall_s": time.perf_counter() - t0,
                                           "load": os.getloadavg()[0]})
            except LimitError as err:
                regret = None
                print(f"{name}: no VI ({err.message})", file=sys.stderr, flush=True)
        if "random" in backends:
            t1 = time.perf_counter()
            mean, se = random_baseline(model, horizon, discount, args.seed)
            emit(args.out, base | {"backend": "random", "mean": mean, "se": se, "rounds": 10_000,
                                   "wall_s": time.perf_counter() - t1, "load": os.getloadavg()[0]})
        for deadline in deadlines:
            for b in ("uct", "hype"):
                if b not in backends:
                    continue
                t1 = time.perf_counter()
                load0 = os.getloadavg()[0]
                extra = {"episodes": args.hype_episodes} if b == "hype" and args.hype_episodes else {}
                if b == "hype" and args.hype:
                    extra = dict(args.hype) | extra
                if b == "uct":
                    extra = dict(args.uct)
                settings = settings_for(evaluation_backend(b), seed=args.seed, deadline=deadline, **extra)
                losses = [0.0] * args.rounds

                def on_step(ep, t, row, a):
                    losses[ep] += discount ** t * regret.loss(row, a, horizon - t)

                try:
                    ev = evaluate(model, b, args.rounds, settings, args.max_states, with_optimum=False,
                                  on_step=None if regret is None else on_step)
                except SymbioError as err:  # (a backend that cannot plan the instance is named, the run goes on)
                    print(f"{name}: {b} @ {deadline:g} s: {err.message}", file=sys.stderr, flush=True)
                    continue
                data = ev.to_json()
                label = b if not extra else (f"hype-{args.hype_episodes}" if b == "hype" and not args.hype else
                                             f"{b}-" + ",".join(f"{k}={v}" for k, v in extra.items()))
                emit(args.out, base | {"backend": label, "deadline": deadline, "mean": ev.mean, "se": ev.stderr,
                                       "rounds": args.rounds, "seed": args.seed, "returns": list(ev.returns),
                                       **({"losses": losses} if regret is not None else {}),
                                       "time_s": data["decision_time_s"], "cpu_s": data["decision_cpu_s"],
                                       "decisions": data["decisions"], "wall_s": time.perf_counter() - t1,
                                       "load": (load0 + os.getloadavg()[0]) / 2})


def _clip(x: float) -> float:
    return min(1.0, max(0.0, x))


def report(paths) -> str:
    rows = []
    for p in paths:
        with open(p) as fh:
            rows += [json.loads(line) for line in fh if line.strip()]
    by = defaultdict(dict)  # instance -> (backend, deadline) -> the latest row, or the pooled episodes
    for r in rows:
        key = (r["backend"], r.get("deadline"))
        old = by[r["instance"]].get(key)
        if old is not None and "returns" in old and "returns" in r and r.get("seed") != old.get("seed"):
            returns = old["returns"] + r["returns"]  # another seed's episodes of the same backend: pooled
            x = np.array(returns)
            r = dict(r, returns=returns, rounds=x.size, mean=float(x.mean()),
                     se=float(x.std(ddof=1) / math.sqrt(x.size)), seed=f"{old.get('seed')},{r.get('seed')}")
            losses = old.get("losses", []) + r.get("losses", [])  # the episodes that have them
            if losses:
                r["losses"] = losses
        by[r["instance"]][key] = r
    cols = sorted({(b, d) for inst in by.values() for (b, d) in inst if d is not None}, key=lambda k: (k[0], k[1]))
    head = ["instance", "VI V(s0)", "random"] + [f"{b} {d:g} s" for b, d in cols] + ["PROST 0.1 s", "PROST 1 s"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    scores = defaultdict(list)  # (domain, column) -> scores
    for name, got in by.items():
        vi = got.get(("vi", None))
        rnd = got.get(("random", None))
        means = [r["mean"] for k, r in got.items() if k[0] != "random"]
        best = vi["mean"] if vi else (max(means) if means else None)
        r_rand = rnd["mean"] if rnd else None

        def cell(mean, se=None, rounds=None):
            text = f"{mean:.2f}" + ("" if se is None else f" ± {se:.2f}")
            if best is not None and r_rand is not None and abs(best - r_rand) > 1e-9:
                s = _clip((mean - r_rand) / (best - r_rand))
                text += f" ({s:.2f})"
            return text + ("" if rounds is None else f" [{rounds}]")

        row = [name, cell(vi["mean"]) + f" {vi['states']:,} states" if vi else "does not enumerate",
               f"{r_rand:.2f}" if rnd else "-"]
        domain = name.split(" ")[0] if " " in name else "case studies"
        for b, d in cols:
            r = got.get((b, d))
            if r is None:
                row.append("-")
                continue
            row.append(cell(r["mean"], r.get("se"), r.get("rounds")))
            if best is not None and r_rand is not None and abs(best - r_rand) > 1e-9:
                scores[(domain, (b, d))].append(_clip((r["mean"] - r_rand) / (best - r_rand)))
        key = tuple(name.rsplit(" ", 1)) if " " in name else None
        prost = PROST.get((key[0], int(key[1]))) if key else None
        for p in (prost or (None, None)):
            row.append("-" if p is None else cell(p[0], p[1]))
        lines.append("| " + " | ".join(row) + " |")
    lossy = [(name, k, r) for name, got in by.items() for k, r in got.items() if r.get("losses")]
    if lossy:
        lines += ["", "expected score from the decisions' summed losses against VI's Q (V(s0) - mean loss, scored;"
                  " ± its standard error):", "", "| instance | backend | deadline | episodes | mean loss |"
                  " expected return | expected score |", "|---|---|---|---|---|---|---|"]
        for name, (b, d), r in lossy:
            vi, rnd = by[name].get(("vi", None)), by[name].get(("random", None))
            if not vi or not rnd:
                continue
            x = np.array(r["losses"])
            se = float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else float("nan")
            span = vi["mean"] - rnd["mean"]
            expected = vi["mean"] - float(x.mean())
            lines.append(f"| {name} | {b} | {d:g} s | {x.size} | {x.mean():.2f} ± {se:.2f} | {expected:.2f} |"
                         f" {(expected - rnd['mean']) / span:.3f} ± {se / abs(span):.3f} |")
    lines += ["", "per-domain mean score (clipped):", "",
              "| domain | " + " | ".join(f"{b} {d:g} s" for b, d in cols) + " |", "|" + "---|" * (len(cols) + 1)]
    for domain in dict.fromkeys(k[0] for k in scores):
        vals = [np.mean(scores[(domain, c)]) if scores.get((domain, c)) else None for c in cols]
        lines.append(f"| {domain} | " + " | ".join("-" if v is None else f"{v:.2f}" for v in vals) + " |")
    dates = sorted({r["date"] for r in rows})
    loads = [r["load"] for r in rows if "load" in r]
    lines += ["", f"measured {dates[0]} to {dates[-1]}, load average {min(loads):.1f}-{max(loads):.1f} on"
              f" {os.cpu_count()} CPUs; (score) clipped to [0, 1]; [rounds]" if rows else ""]
    return "\n".join(lines)


def option_pair(text: str) -> tuple[str, object]:
    """``OPTION=VALUE`` of a ``--uct``/``--hype`` flag: the value an int, else a float, else the text."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected OPTION=VALUE, got {text!r}")
    for cast in (int, float):
        try:
            return key, cast(value)
        except ValueError:
            pass
    return key, value


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", choices=("ippc", "cases", "all", "corpus"), default="all",
                    help="ippc: IPPC 2011's six domains; cases: the case-study states; all: both; corpus: every"
                         " IPPC 2011, 2014 and 2018 MDP domain (--domains of names like IPPC2014/Tamarisk)")
    ap.add_argument("--domains", default=None, help="comma-separated IPPC 2011 domains (--suite corpus: IPPC"
                    "2014/Tamarisk and the like; default every one)")
    ap.add_argument("--vi-budget", type=float, default=None, metavar="SEC",
                    help="CPU seconds VI's enumeration may take (then no VI row: the best backend is the"
                         " reference); default none, --suite corpus 5 (symbio compile's budget)")
    ap.add_argument("--instances", default="1,2", help="comma-separated instance numbers")
    ap.add_argument("--backends", default="vi,random,uct,hype")
    ap.add_argument("--deadlines", default="0.1", help="comma-separated seconds per decision")
    ap.add_argument("--rounds", type=int, default=10, help="closed-loop episodes per backend, instance, deadline")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--hype-episodes", type=int, default=None,
                    help="HYPE's episodes per decision (default 300, which it often finishes before the deadline);"
                         " its rows are labelled hype-N")
    ap.add_argument("--uct", action="append", default=[], type=option_pair, metavar="OPTION=VALUE",
                    help="a UCT option for every uct row (repeatable; e.g. heuristic_states=500); its rows are"
                         " labelled uct-OPTION=VALUE")
    ap.add_argument("--hype", action="append", default=[], type=option_pair, metavar="OPTION=VALUE",
                    help="a HYPE option for every hype row (repeatable; e.g. storing=bellman); its rows are"
                         " labelled hype-OPTION=VALUE (with --hype-episodes N, episodes=N among them)")
    ap.add_argument("--max-states", type=int, default=1_000_000, help="VI's enumeration limit")
    ap.add_argument("--out", help="append the rows (JSON lines) here")
    ap.add_argument("--no-regret", dest="regret", action="store_false",
                    help="do not sum each decision's loss against VI's Q (done where the instance enumerates)")
    ap.add_argument("--report", nargs="+", metavar="JSONL", help="print the table of these rows and stop")
    args = ap.parse_args(argv)
    if args.report:
        print(report(args.report))
        return
    known = IPPC_CASES if args.suite == "corpus" else DOMAINS
    if args.domains is None:
        args.domains = ",".join(known)
    if args.suite == "corpus" and args.vi_budget is None:
        args.vi_budget = COMPILE_BUDGET_S
    unknown = set(args.domains.split(",")) - set(known)
    if unknown:
        sys.exit(f"unknown domains {', '.join(sorted(unknown))}; known: {', '.join(known)}")
    measure(args)
    if args.out:
        print()
        print(report([args.out]))


if __name__ == "__main__":
    main()
