"""Enumerating a factored model's reachable states: the flat builder at 10^5 states x 20 actions.

The model is ``symbio.testing.service_robot`` (integer, enumeration and
boolean state variables, 20 actions with preconditions, arithmetic in the
CPDs); with the default grid every one of its 10^5 states is reachable.
Prints the enumeration time (``build_flat``, median of several runs), the
flat model's size and the builder's peak memory above the resident set
before it (the kernel's peak-RSS counter is reset first, Linux only).

``--kernel vm|numba|numpy|off`` picks the evaluation (default vm, the
builder's own default where the evaluator is compiled on the machine: the
table-driven kernel of ``compiler/mdp/kernel``; numba, the model's own
compiled code; its translation, or compile time, or the time to load it
from numba's cache, is printed apart, and the interpreter's time of one run
beside it; the flat models are checked equal array for array).

``--mission``: instead, the shipped mission case studies (``mission.pl`` with
each of its 7 scenarios): milliseconds of ``build_flat`` per scenario
(median of ``--runs``, wall and CPU), the model compiled apart and the
kernel made for it inside the timed call (the table-driven kernel's
translation counts; its evaluator, or numba's machine code, is loaded
first), the interpreter's beside it.

``--ippc``: instead, states per CPU second on IPPC 2011 SysAdmin, GameOfLife and
Elevators instances 1-5 (rddlrepository, the test extra), the kernel's and
the interpreter's, each instance within a budget of CPU seconds (those that
do not enumerate in it, or pass the flat model's limits, are named).

    python benchmarks/flat_scale.py                  # 25 x 20 grid, battery 10: 10^5 states
    python benchmarks/flat_scale.py --width 50       # 2 x 10^5 states
    python benchmarks/flat_scale.py --ippc --runs 3  # states/s on the IPPC 2011 instances that enumerate
    python benchmarks/flat_scale.py --mission --kernel vm --runs 5   # the mission's 7 scenarios
"""

from __future__ import annotations

import argparse
import gc
import importlib.util
import os
import time

import numpy as np

from memstat import reset_peak, status_kib  # benchmarks/ is on the path of its scripts


def main() -> None:
    from symbio.compiler.mdp.flatten import build_flat
    from symbio.compiler.ir.validate import validate
    from symbio.testing import service_robot

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=25)
    ap.add_argument("--height", type=int, default=20)
    ap.add_argument("--battery", type=int, default=10)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--kernel", choices=("vm", "numba", "numpy", "off"), default="vm")
    ap.add_argument("--ippc", action="store_true", help="states/s on IPPC 2011 instances instead")
    ap.add_argument("--mission", action="store_true", help="the mission case studies' builds instead")
    ap.add_argument("--budget", type=float, default=30.0, help="--ippc: CPU seconds an instance may take")
    args = ap.parse_args()
    from symbio.compiler.mdp.kernel import kernel_for

    if args.ippc:
        return ippc(args)
    if args.mission:
        return mission(args)

    t0 = time.perf_counter()
    model = validate(service_robot(args.width, args.height, args.battery))
    ir_s = time.perf_counter() - t0
    product = args.width * args.height * 5 * 2 * args.battery * 2
    print(f"model {model.name}: {len(model.state_vars)} state variables, {len(model.actions)} actions, "
          f"{product} states in the product of the domains (IR built and validated in {ir_s:.2f} s)")
    use = args.kernel != "off"
    if use:
        t0 = time.perf_counter()
        kernel = kernel_for(model, args.kernel)
        kernel.warm()
        print(f"kernel ({kernel.engine}): generated in {kernel.codegen_time:.2f} s, compiled or loaded in"
              f" {time.perf_counter() - t0 - kernel.codegen_time:.2f} s")
        t0 = time.perf_counter()
        ref = build_flat(model, use_kernel=False)
        print(f"interpreter: {time.perf_counter() - t0:.2f} s (one run)")
    times, cpus, peak = [], [], None
    for i in range(args.runs):
        gc.collect()
        before = status_kib("VmRSS")
        exact = reset_peak()
        t0, c0 = time.perf_counter(), time.process_time()
        flat = build_flat(model, use_kernel=args.kernel if use else False)
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        if i == 0 and exact and before is not None:
            peak = status_kib("VmHWM") - before
        print(f"  run {i + 1}: {times[-1]:.2f} s (CPU {cpus[-1]:.2f} s)")
        if i < args.runs - 1:
            del flat
    if use:
        same = (np.array_equal(flat.states, ref.states) and np.array_equal(flat.reward, ref.reward)
                and np.array_equal(flat.transitions.indptr, ref.transitions.indptr)
                and np.array_equal(flat.transitions.indices, ref.transitions.indices)
                and np.array_equal(flat.transitions.data, ref.transitions.data)
                and np.array_equal(flat.applicable, ref.applicable) and np.array_equal(flat.terminal, ref.terminal))
        print(f"kernel's flat model equal to the interpreter's: {same}")
    print(f"reachable states {flat.n_states}, applicable pairs {int(flat.applicable.sum())}, "
          f"transitions {flat.transitions.nnz}, terminal states {int(flat.terminal.sum())}")
    model_mib = (flat.transitions.data.nbytes + flat.transitions.indices.nbytes + flat.transitions.indptr.nbytes
                 + flat.reward.nbytes + flat.applicable.nbytes + flat.states.nbytes) / 2**20
    print(f"build_flat: median {np.median(times):.2f} s over {args.runs} runs "
          f"(min {min(times):.2f}, max {max(times):.2f}; CPU median {np.median(cpus):.2f} s); flat model arrays {model_mib:.0f} MiB; "
          f"builder's peak above the resident set {'n/a' if peak is None else f'{peak / 1024:.0f} MiB'}")


IPPC_2011 = {"SysAdmin": range(1, 6), "GameOfLife": range(1, 6), "Elevators": range(1, 6)}


def ippc(args) -> None:
    from symbio.compiler import compile_file
    from symbio.compiler.mdp.flatten import build_flat
    from symbio.compiler.mdp.kernel import kernel_for
    from symbio.errors import LimitError

    spec = importlib.util.find_spec("rddlrepository")
    if spec is None:
        raise SystemExit("needs the rddlrepository package (pip install 'symbio[test]')")
    root = os.path.join(os.path.dirname(spec.origin), "archive", "competitions", "IPPC2011")
    engines = [args.kernel, "off"] if args.kernel != "off" else ["off"]
    print(f"flat builds on IPPC 2011, median of {args.runs} runs, engines {', '.join(engines)}"
          f" (a budget of {args.budget:g} CPU s per build)")
    print(f"{'instance':14s} {'engine':6s} {'states':>8s} {'transitions':>12s} {'CPU s':>8s} {'states/CPU s':>12s}")
    for domain, numbers in IPPC_2011.items():
        for number in numbers:
            base = os.path.join(root, domain, "MDP")
            model = compile_file(os.path.join(base, "domain.rddl"), os.path.join(base, f"instance{number}.rddl")).model
            for engine in engines:
                use = False if engine == "off" else engine
                if use:
                    kernel_for(model, use).warm()
                times = []
                try:
                    for _ in range(args.runs):
                        gc.collect()
                        t0 = time.process_time()
                        flat = build_flat(model, use_kernel=use, budget_s=args.budget)
                        times.append(time.process_time() - t0)
                except LimitError as err:  # the budget, or the flat model's limits
                    print(f"{domain + ' ' + str(number):14s} {engine:6s} not enumerated: {str(err)[:90]}")
                    break
                t = float(np.median(times))
                print(f"{domain + ' ' + str(number):14s} {engine:6s} {flat.n_states:8d} {flat.transitions.nnz:12d}"
                      f" {t:8.3f} {flat.n_states / t:12.0f}")
                del flat


def mission(args) -> None:
    import glob

    import symbio
    from symbio.compiler import DdcOptions, compile_file
    from symbio.compiler.mdp.flatten import build_flat
    from symbio.compiler.mdp.kernel import kernel_for

    repo = os.path.dirname(symbio.__file__)
    domain = os.path.join(repo, "domains", "ddc", "mission.pl")
    scenarios = sorted(glob.glob(os.path.join(repo, "domains", "ddc", "scenarios", "mission_*")))
    engines = [args.kernel, "off"] if args.kernel != "off" else ["off"]
    if args.kernel == "vm":
        from symbio.compiler.mdp.kernel import vm
        vm.evaluator()
    print(f"build_flat on mission.pl's scenarios, ms, median of {args.runs} runs (each on a freshly compiled model)")
    print(f"{'scenario':24s} {'engine':6s} {'states':>7s} {'transitions':>12s} {'wall ms':>8s} {'cpu ms':>8s}")
    medians = {e: [] for e in engines}
    for obs in scenarios:
        for engine in engines:
            use = False if engine == "off" else engine
            walls, cpus = [], []
            for i in range(args.runs + (1 if use else 0)):  # (numba: the first run loads the model's code)
                model = compile_file(domain, None, DdcOptions(observations=obs)).model
                gc.collect()
                t0, c0 = time.perf_counter(), time.process_time()
                if use:
                    kernel_for(model, use)
                flat = build_flat(model, use_kernel=use)
                if use and i == 0:
                    continue
                walls.append(time.perf_counter() - t0)
                cpus.append(time.process_time() - c0)
            medians[engine].append(float(np.median(walls)))
            print(f"{os.path.basename(obs):24s} {engine:6s} {flat.n_states:7d} {flat.transitions.nnz:12d}"
                  f" {1000 * np.median(walls):8.1f} {1000 * np.median(cpus):8.1f}")
    for engine, ms in medians.items():
        print(f"{engine}: median over the {len(ms)} scenarios {1000 * np.median(ms):.1f} ms"
              f" (range {1000 * min(ms):.1f}-{1000 * max(ms):.1f})")


if __name__ == "__main__":
    main()
