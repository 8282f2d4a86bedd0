"""How far ``symbio compile``'s enumeration gets in how long, on every IPPC MDP domain of rddlrepository.

For each domain's instances (``--instances``, default 1 and the largest
that compiles), in a child process of its own bounded by ``--timeout``:
compile, then enumerate the reachable states up to ``--limit`` states,
and record the compile time, the states found (or that the limit
stopped it, and after how long) and the rate. This is the evidence for
compile's default enumeration budget (``compiler.mdp.flatten.COMPILE_BUDGET_STATES``).

    python benchmarks/enumeration_budget.py --limit 100000 --timeout 60 --json budget.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests"))


def _child(dom, inst, limit, queue):
    from symbio.compiler import compile_file
    from symbio.compiler.mdp.flatten import build_flat
    from symbio.errors import LimitError, SymbioError

    t0 = time.perf_counter()
    try:
        model = compile_file(dom, inst).model
    except SymbioError as err:
        queue.put({"compile_error": err.message[:200], "compile_s": time.perf_counter() - t0})
        return
    t1 = time.perf_counter()
    out = {"compile_s": t1 - t0, "state_vars": len(model.state_vars), "actions": len(model.actions)}
    queue.put(dict(out, stage="enumerating"))
    try:
        flat = build_flat(model, limit)
        out.update(states=flat.n_states, enumerate_s=time.perf_counter() - t1)
    except LimitError as err:
        out.update(states=None, stopped=err.message[:160], enumerate_s=time.perf_counter() - t1)
    queue.put(out)


def measure(dom, inst, limit, timeout):
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(dom, inst, limit, queue))
    t0 = time.perf_counter()
    proc.start()
    last = {}
    while proc.is_alive() and time.perf_counter() - t0 < timeout:
        proc.join(0.2)
        while not queue.empty():
            last = queue.get()
    while not queue.empty():
        last = queue.get()
    if proc.is_alive():
        proc.kill()
        proc.join()
        last = dict(last, timeout=timeout, wall_s=time.perf_counter() - t0)
    return last


def main(argv=None):
    from test_rddl_corpus import CASES, instances

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--limit", type=int, default=100_000)
    ap.add_argument("--timeout", type=float, default=60)
    ap.add_argument("--instances", default="1", help="comma-separated instance numbers")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    rows = []
    for case in CASES:
        for number in [int(x) for x in args.instances.split(",")]:
            found = [(d, i) for d, i, n in instances(case) if n == number]
            if not found:
                continue
            res = measure(*found[0], args.limit, args.timeout) | {"case": case, "instance": number,
                                                                  "load": os.getloadavg()[0]}
            rows.append(res)
            rate = ""
            if res.get("enumerate_s"):
                n = res["states"] if res.get("states") is not None else args.limit
                rate = f" {n / res['enumerate_s']:,.0f} states/s"
            print(f"{case} {number}: compile {res.get('compile_s', float('nan')):.1f} s, states "
                  f"{res.get('states', '-')}{' (stopped: ' + res['stopped'][:60] + ')' if res.get('stopped') else ''}"
                  f"{' TIMEOUT at ' + res.get('stage', 'compile') if res.get('timeout') else ''}"
                  f" enumerate {res.get('enumerate_s', float('nan')):.1f} s{rate}, load {res['load']:.1f}",
                  flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"limit": args.limit, "timeout": args.timeout, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
