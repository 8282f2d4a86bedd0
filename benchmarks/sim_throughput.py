"""Simulation throughput: symbio's compiled simulator against pyRDDLGym-jax and pyRDDLGym, same run, same machine.

For IPPC 2011 SysAdmin, GameOfLife, Elevators, CrossingTraffic and Navigation,
instances 5 and 10 (``--domains`` picks), under a uniformly random policy:

* batched steps per second at steady state: symbio simulates ``--batch``
  episodes at once on the model's compiled kernel (``compiler/mdp/kernel``;
  ``--kernel`` picks the engine: by default the table-driven VM, the
  simulator's own default; ``numba`` each model's generated code, whose
  first compile takes minutes an instance; ``off`` the interpreter), a step of one
  episode counting as one step; the peer is pyRDDLGym-jax's jitted batched
  rollouts (``JaxRDDLCompiler.compile_rollouts``, the same batch, horizon
  ``--horizon``, CPU) whose policy switches on one ground action fluent
  drawn uniformly, or none (preconditions unchecked, as jax does not check
  them unasked). Skipped with a note when pyRDDLGym-jax is not installed
  (``pip install pyRDDLGym-jax``: an optional dependency of this benchmark);
* compile time: symbio's ``compile_file`` plus the kernel (numba's machine
  code loaded from its cache when warm; the first compile of a model is
  printed apart, once) against jax's environment creation, compilation and
  first jitted call;
* single-state stepping: symbio's one-state entry (``Kernel.random_walk``: a
  uniformly random applicable action chosen and stepped in one call, its
  uniforms drawn in the call from numpy's PCG64 stream, the numbers
  ``step1_random(state, rng.random(), rng.random(n))`` would be handed)
  beside pyRDDLGym's ``RDDLEnv.step`` with its ``RandomAgent`` (which draws
  its own as well); ``--draws loop`` draws them in the loop instead (two
  numpy calls a step).

Each figure is the median of ``--runs`` runs (2 shared cores: noisy; symbio's
and jax's batched runs alternate, so a change of load falls on both; the
single-state runs go round-robin over the instances at the end, so one
instance's runs are far apart in time). The
goals (issue 15): batched >= 1x jax at steady state, compile <= 0.3 s,
single-state >= 100k steps/s.

    python benchmarks/sim_throughput.py [--runs 3] [--batch 2000] [--domains SysAdmin,GameOfLife,Elevators]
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


def corpus_files(domain: str, number: int) -> tuple[str, str]:
    spec = importlib.util.find_spec("rddlrepository")
    if spec is None:
        raise SystemExit("needs the rddlrepository package (pip install 'symbio[test]')")
    base = os.path.join(os.path.dirname(spec.origin), "archive", "competitions", "IPPC2011", domain, "MDP")
    return os.path.join(base, "domain.rddl"), os.path.join(base, f"instance{number}.rddl")


def ours(dom: str, inst: str, runs: int, batch: int, horizon: int, seed: int, engine: str, single_steps: int,
         draws: str = "kernel"):
    """(first compile s, compile s, one batched run: r -> steps/s, one single-state run: () -> steps/s (None
    without a kernel), the batch's means, model)."""
    from symbio.compiler import compile_file
    from symbio.compiler.mdp.kernel import kernel_for
    from symbio.compiler.mdp.simulator import RandomPolicy, Simulator

    model = compile_file(dom, inst).model
    first = None
    if engine != "off":  # the first compile of this model on this machine (cached by numba afterwards)
        t0 = time.perf_counter()
        kernel_for(model, engine).warm()
        first = time.perf_counter() - t0
    compile_times = []
    simulator = None
    for _ in range(runs):  # a fresh process would do this: compile, then load the kernel (warm cache)
        from symbio.compiler.mdp.kernel import load

        load._LOADED.clear()
        t0 = time.perf_counter()
        model = compile_file(dom, inst).model
        simulator = Simulator(model, kernel=False)
        if engine != "off":
            kernel = kernel_for(model, engine, tables=simulator.sampler.tables)
            kernel.warm()
            simulator.sampler.attach_kernel(kernel)
        compile_times.append(time.perf_counter() - t0)
    policy = RandomPolicy(simulator.sampler)
    simulator.run(policy, 64, 2, model.discount, np.random.default_rng(seed))  # warm the lazy tables
    means = []

    def one_run(r: int) -> float:
        result = simulator.run(policy, batch, horizon, model.discount, np.random.default_rng(seed + r))
        means.append(result.mean)
        return result.steps_per_second

    single = None
    kernel = simulator.sampler.kernel
    if kernel is not None and single_steps:
        rng = np.random.default_rng(seed)
        init = simulator.sampler.initial(1, rng)[0]
        nv = kernel.n_vars

        def single() -> float:
            state = init.copy()
            t0 = time.perf_counter()
            if draws == "loop":
                for t in range(single_steps):
                    if t % horizon == 0:
                        state = init.copy()
                    nxt, _, _a = kernel.step1_random(state, rng.random(), rng.random(nv))
                    state = nxt.copy()
            else:
                with kernel.random_walk(rng) as walk:
                    for t in range(single_steps):
                        if t % horizon == 0:
                            state = init.copy()
                        nxt, _, _a = walk.step(state)
                        state = nxt.copy()
            return single_steps / (time.perf_counter() - t0)
    return first, statistics.median(compile_times), one_run, single, means, model


def jax_rollouts(dom: str, inst: str, batch: int, horizon: int, seed: int):
    """(compile s, one run: r -> steady-state steps/s, the last run's mean return) of pyRDDLGym-jax's batched
    rollouts; None without it."""
    if importlib.util.find_spec("pyRDDLGym_jax") is None:
        return None
    import jax
    import jax.numpy as jnp
    from jax import random
    import pyRDDLGym
    from pyRDDLGym_jax.core.compiler import JaxRDDLCompiler

    t0 = time.perf_counter()
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        env = pyRDDLGym.make(dom, inst)
        compiled = JaxRDDLCompiler(env.model)
        compiled.compile()
    fls, nfls = compiled.split_fluent_nonfluent(compiled.init_values)
    names = list(compiled.rddl.action_fluents)
    shapes = [np.shape(compiled.init_values[a]) for a in names]
    dtypes = [np.asarray(compiled.init_values[a]).dtype for a in names]
    sizes = [int(np.prod(s)) for s in shapes]
    total = sum(sizes)

    def policy(key, params, hyper, step, fluents, hist):
        pick = random.randint(key, (), 0, total + 1)  # one ground action fluent on, or none
        out, off = {}, 0
        for a, shape, dtype, size in zip(names, shapes, dtypes, sizes):
            out[a] = jnp.reshape(jnp.arange(size) + off == pick, shape).astype(dtype)
            off += size
        return out

    rollouts = jax.jit(compiled.compile_rollouts(policy, n_steps=horizon, n_batch=batch))
    batched = {k: np.repeat(np.asarray(v)[None], batch, axis=0) for k, v in fls.items()}
    params = compiled.model_aux["params"]
    log, _ = rollouts(random.PRNGKey(seed), None, None, batched, nfls, params)
    jax.block_until_ready(log["reward"])
    compile_s = time.perf_counter() - t0
    gamma = env.model.discount
    means = []

    def one_run(r: int) -> float:
        t1 = time.perf_counter()
        out, _ = rollouts(random.PRNGKey(seed + 1 + r), None, None, batched, nfls, params)
        jax.block_until_ready(out["reward"])
        rate = batch * horizon / (time.perf_counter() - t1)
        rewards = np.asarray(out["reward"], dtype=float)
        means.append(float(np.mean(rewards @ (gamma ** np.arange(rewards.shape[1])))))
        return rate

    return compile_s, one_run, means


def pyrddlgym(dom: str, inst: str, runs: int, steps: int, seed: int):
    from pyRDDLGym.core.env import RDDLEnv
    from pyRDDLGym.core.policy import RandomAgent

    with contextlib.redirect_stderr(io.StringIO()):  # ply's table-generation chatter
        env = RDDLEnv(dom, inst)
    agent = RandomAgent(action_space=env.action_space, num_actions=env.max_allowed_actions, seed=seed)
    rates = []
    for _ in range(runs):
        env.reset(seed=seed)
        done = 0
        t0 = time.perf_counter()
        while done < steps:
            _, _, terminated, truncated, _ = env.step(agent.sample_action(env.state))
            done += 1
            if terminated or truncated:
                env.reset()
        rates.append(done / (time.perf_counter() - t0))
    return statistics.median(rates)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--batch", type=int, default=2000, help="episodes simulated at once (both)")
    parser.add_argument("--horizon", type=int, default=40)
    parser.add_argument("--single-steps", type=int, default=20000, help="symbio's single-state steps per run")
    parser.add_argument("--draws", choices=("kernel", "loop"), default="kernel",
                        help="single-state steps' uniforms: drawn in the kernel's call, or by the loop (numpy)")
    parser.add_argument("--gym-steps", type=int, default=2000, help="pyRDDLGym: steps per run")
    parser.add_argument("--kernel", choices=("numba", "numpy", "vm", "off"), default="vm",
                        help="vm (default): the table-driven kernel, the simulator's own default where it is compiled"
                             " (benchmarks/kernel_vm.py compares it with the others); numba: each model's generated"
                             " code (a first compile of minutes per instance)")
    parser.add_argument("--domains", default=",".join(DOMAINS))
    parser.add_argument("--instances", default=",".join(map(str, INSTANCES)))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if importlib.util.find_spec("pyRDDLGym_jax") is None:
        print("note: pyRDDLGym-jax is not installed (pip install pyRDDLGym-jax): its batched rollouts are skipped")

    header = (f"{'instance':<16} {'vars':>4} {'acts':>4} | {'symbio/s':>10} {'jax/s':>10} {'ratio':>6} |"
              f" {'compile':>7} {'jax':>6} {'1st jit':>7} | {'1-state/s':>9} {'RDDLEnv/s':>9} {'ratio':>6} |"
              f" {'return':>8} {'jax':>8}")
    print(header)
    print("-" * len(header))
    ratios, singles, rows = [], [], []
    for domain in args.domains.split(","):
        for number in map(int, args.instances.split(",")):
            dom, inst = corpus_files(domain, number)
            first, c_ours, run_ours, single, means, model = ours(
                dom, inst, args.runs, args.batch, args.horizon, args.seed, args.kernel, args.single_steps,
                args.draws)
            peer = jax_rollouts(dom, inst, args.batch, args.horizon, args.seed)
            # the two sides' runs alternate, so a change of the machine's load falls on both
            rates_ours, rates_jax = [], []
            for r in range(args.runs):
                rates_ours.append(run_ours(r))
                if peer is not None:
                    rates_jax.append(peer[1](r))
            r_ours = statistics.median(rates_ours)
            mean = means[-1]
            gym = pyrddlgym(dom, inst, args.runs, args.gym_steps, args.seed)
            c_jax, r_jax, m_jax = ((peer[0], statistics.median(rates_jax), peer[2][-1]) if peer is not None
                                   else (float("nan"),) * 3)
            ratio = r_ours / r_jax if peer is not None else float("nan")
            if peer is not None:
                ratios.append(ratio)
            head = (f"{domain[:12] + ' ' + str(number):<16} {len(model.state_vars):>4} {len(model.actions):>4} |"
                    f" {r_ours:>10,.0f} {r_jax:>10,.0f} {ratio:>5.2f}x |"
                    f" {c_ours:>6.2f}s {c_jax:>5.1f}s {first or 0:>6.1f}s |")
            rows.append((head, single, [], gym, f" {mean:>8.2f} {m_jax:>8.2f}"))
    # single-state runs round-robin over the instances: each one's runs far apart in time, so that a spell of
    # a slower machine (the shared cores' speed varies 2x over seconds here) does not fall on all of them
    for _ in range(args.runs):
        for _head, single, got, _gym, _tail in rows:
            if single is not None:
                got.append(single())
    for head, single, got, gym, tail in rows:
        one = statistics.median(got) if got else 0.0
        if got:
            singles.append(one)
        print(f"{head} {one:>9,.0f} {gym:>9,.0f} {one / gym:>5.1f}x |{tail}")
    print("-" * len(header))
    if ratios:
        print(f"batched steps/s against jax: median {statistics.median(ratios):.2f}x, min {min(ratios):.2f}x (goal 1x);"
              f" batch {args.batch}, horizon {args.horizon}, medians of {args.runs} runs")
    if singles:
        print(f"single-state steps/s: median {statistics.median(singles):,.0f}, min {min(singles):,.0f} (goal 100,000);"
              f" medians of {args.runs} runs of {args.single_steps:,} steps, round-robin over the instances")
    print("compile: compile_file + the kernel from numba's cache ('1st jit': the model's first numba compile, once);"
          " jax: environment, compilation and the first jitted call")


if __name__ == "__main__":
    main()
