"""The UCT backend (THTS): exact on small trees, reproducible, anytime, and planning without enumeration.

* Root Q converges to value iteration's: under DP-UCT's partial Bellman
  backups with exact outcomes the root is *solved* (every outcome of every
  action expanded to the horizon), and its Q equals VI's to floating point;
  on the random models below that takes 300-550 trials, on the mission case
  study at horizon 5 16,474 trials (876 nodes), on the flat model and on the
  factored one alike (the factored world enumerates successor distributions
  with at most 64 branches exactly). MaxUCT's best action converges too,
  its Q within a few hundredths after 10,000 trials.
* The same seed gives the same decision (with a trial budget).
* A 0.01 s deadline is kept within 20 % at the 95th percentile of 50
  closed-loop decisions, each returning an applicable action.
* On an instance that does not enumerate (IPPC 2011 Traffic, 2^32 states)
  the backend plans on the factored sampler and returns an applicable action.
"""

from __future__ import annotations

import dataclasses
import os
import time

import numpy as np
import pytest

from symbio.backends import Problem, SolveSettings, get_backend, settings_for
from symbio.backends.uct import UctBackend
from symbio.compiler.ir.model import UNDEF, InitialState
from symbio.compiler.mdp.kernel.load import available
from symbio.compiler.mdp.sampler import FactoredSampler
from symbio.testing import random_model

from ddc_cases import compile_case
from timing import controlled_times

RANDOM_MODELS = [
    dict(n_states=20, n_actions=3, n_succ=3, seed=0),
    dict(n_states=20, n_actions=3, n_succ=3, seed=1),
    dict(n_states=15, n_actions=4, n_succ=2, seed=2, terminal_fraction=0.2),
    dict(n_states=15, n_actions=4, n_succ=3, seed=3, inapplicable_fraction=0.3),
]


def uct(**options):
    return settings_for(UctBackend, **options)


# the worlds: the flat model; the factored one through the numpy sampler (states batched) and through the
# compiled search kernel (one state at a time, an action's outcomes when first chosen)
NEEDS_NUMBA = pytest.mark.skipif(not available(), reason="numba is not installed")
WORLDS = ["flat", "factored", pytest.param("factored-vm", marks=NEEDS_NUMBA)]


@pytest.fixture
def world(monkeypatch):
    """``world(name)``: the --uct-model value of a WORLDS name, with SYMBIO_KERNEL set for it."""

    def choose(name: str) -> str:
        monkeypatch.setenv("SYMBIO_KERNEL", "vm" if name == "factored-vm" else "off")
        if name == "factored-vm":  # compiled (once per machine) and loaded before any timed decision
            from symbio.compiler.mdp.kernel import vm
            vm.evaluator()
        return name.split("-")[0]

    return choose


def rooted(model, row):
    """``model`` with the state ``row`` (value indices) as its only initial state."""
    values = tuple(UNDEF if k == len(v.domain) else v.domain[k] for v, k in zip(model.state_vars, row.tolist()))
    return dataclasses.replace(model, initial=(InitialState(1.0, values),))


def assert_same_q(decision, reference, tol=1e-9):
    assert set(decision.q) == set(reference.q)
    for label, q in reference.q.items():
        assert decision.q[label] == pytest.approx(q, abs=tol), label


@pytest.mark.parametrize("name", WORLDS)
@pytest.mark.parametrize("kwargs", RANDOM_MODELS, ids=[f"seed{k['seed']}" for k in RANDOM_MODELS])
def test_dpuct_solves_random_models_to_vi_q(kwargs, name, world):
    uct_model = world(name)
    model = random_model(horizon=6, discount=0.95, **kwargs)
    problem = Problem(model)
    vi = get_backend("vi").solve(problem, SolveSettings())
    d = UctBackend().solve(problem, uct(seed=1, trials=5000, uct_model=uct_model))
    assert d.extra["solved"] and d.extra["mode"] == uct_model
    assert d.extra["kernel"] == ("vm" if name == "factored-vm" else None)
    assert d.extra["trials"] < 1000  # solved long before the budget
    assert d.action == vi.action
    assert_same_q(d, vi)
    assert d.value == pytest.approx(vi.value, abs=1e-9)


@pytest.mark.parametrize("name", WORLDS)
def test_a_distribution_of_initial_states_gets_vi_root_q(name, world):
    """Two initial states: each action's outcomes mix theirs, and the root's Q is VI's sum over them."""
    uct_model = world(name)
    model = random_model(20, 3, n_succ=3, seed=0, horizon=6, discount=0.95)
    model = dataclasses.replace(model, initial=(InitialState(0.25, (0,)), InitialState(0.75, (5,))))
    problem = Problem(model)
    vi = get_backend("vi").solve(problem, SolveSettings())
    d = UctBackend().solve(problem, uct(seed=0, trials=5000, uct_model=uct_model))
    assert d.extra["solved"] and d.action == vi.action
    assert_same_q(d, vi)


@pytest.mark.parametrize("init", ["rollout", "none"])
def test_dpuct_is_exact_whatever_the_initialisation(init):
    model = random_model(20, 3, n_succ=3, seed=0, horizon=6, discount=0.95)
    problem = Problem(model)
    vi = get_backend("vi").solve(problem, SolveSettings())
    d = UctBackend().solve(problem, uct(seed=2, trials=5000, init=init))
    assert d.extra["solved"]
    assert_same_q(d, vi)


def test_maxuct_best_action_converges():
    model = random_model(20, 3, n_succ=3, seed=1, horizon=6, discount=0.95)
    problem = Problem(model)
    vi = get_backend("vi").solve(problem, SolveSettings())
    d = UctBackend().solve(problem, uct(seed=1, trials=10_000, backup="maxuct"))
    assert d.action == vi.action
    assert d.q[d.action] == pytest.approx(vi.q[vi.action], abs=0.1)


@pytest.mark.parametrize("name,horizon,trials", [("flat", 5, 16_474), ("factored", 4, 5_690),
                                                  pytest.param("factored-vm", 4, 5_690, marks=NEEDS_NUMBA)])
def test_root_q_converges_to_vi_on_the_mission_case_study(name, horizon, trials, world):
    """The mission domain, robert's coke on the kitchen table (Table III, step 1), horizon shortened.

    Every successor distribution of the mission has at most 64 branches: both factored worlds enumerate
    them (the kernel's depth-first expansion, the interpreter's layers), so they take the same trials.
    """
    uct_model = world(name)
    problem = Problem(compile_case("mission", "mission_kitchen_1.pl"))
    settings = dict(horizon=horizon, discount=0.9)
    vi = get_backend("vi").solve(problem, SolveSettings(**settings))
    d = UctBackend().solve(problem, uct(seed=1, trials=100_000, uct_model=uct_model, **settings))
    assert d.extra["solved"] and d.extra["trials"] == trials
    assert d.action == vi.action
    assert_same_q(d, vi, tol=1e-8)


def test_the_paper_horizon_decision_matches_vi():
    """At the paper's horizon (10) the tree is far from solved, but 2,000 trials choose VI's action (gap 0.48).

    (From 1,000 trials on, five seeds of five choose it; at 100 and 300, four of five.)
    """
    problem = Problem(compile_case("mission", "mission_kitchen_1.pl"))
    vi = get_backend("vi").solve(problem, SolveSettings(horizon=10, discount=0.9))
    d = UctBackend().solve(problem, uct(seed=0, trials=2000, horizon=10, discount=0.9))
    assert d.action == vi.action == "navigate(kitchen_table)"


@pytest.mark.parametrize("name", WORLDS)
def test_the_same_seed_gives_the_same_decision(name, world):
    uct_model = world(name)
    problem = Problem(compile_case("mission", "mission_kitchen_1.pl"))
    settings = uct(seed=7, trials=200, horizon=10, discount=0.9, uct_model=uct_model)
    first, second = (UctBackend().solve(problem, settings) for _ in range(2))
    assert first.action == second.action
    assert first.q == second.q
    assert first.extra["visits"] == second.extra["visits"]


@pytest.mark.parametrize("name", WORLDS)
def test_a_prepared_session_decides_as_an_unprepared_one(name, world):
    """prepare() builds the first decision's world, heuristic and empty tree ahead (evaluate calls it
    before an episode): the decision is the same, built from it (no world or search made again)."""
    uct_model = world(name)
    problem = Problem(compile_case("mission", "mission_kitchen_1.pl"))
    settings = uct(seed=7, trials=200, horizon=10, discount=0.9, uct_model=uct_model)
    plain = UctBackend().solve(problem, settings)
    backend = UctBackend()
    backend.prepare(problem, settings)
    session = backend._session
    assert session is not None and session.search is not None and not session.search.tt
    prepared = backend.solve(Problem(problem.model), settings)   # a new problem object, as evaluate makes
    assert backend._session is session   # the prepared session was used
    assert (prepared.action, prepared.q, prepared.extra["visits"]) == (plain.action, plain.q, plain.extra["visits"])


def test_the_tree_below_the_chosen_action_is_kept():
    model = random_model(30, 3, n_succ=2, seed=4, horizon=8, discount=1.0)
    backend = UctBackend()
    d = backend.solve(Problem(model), uct(seed=0, trials=300))
    sampler = FactoredSampler(model)
    labels = [model.action_label(a) for a in range(len(model.actions))]
    row = sampler.init_rows[0]
    nxt, _ = sampler.step(row[None, :], np.array([labels.index(d.action)]), np.random.default_rng(0))
    follow = backend.solve(Problem(rooted(model, nxt[0])), uct(seed=1, trials=10, horizon=7))
    assert follow.extra["reused_tree"] and follow.extra["reused_visits"] > 0


def deadline_run(decisions: int = 50, deadline: float = 0.01):
    """Closed-loop decisions on the mission case study in one session: (wall seconds, CPU seconds) each.

    Episodes of 10 steps at the steps to go, restarted at a terminal state.
    The flat model is enumerated before, as a session's compile would have
    it; the session's world and heuristic are built inside the first decision.
    """
    model = compile_case("mission", "mission_kitchen_1.pl")
    problem = Problem(model)
    problem.flat  # noqa: B018
    sampler = FactoredSampler(model)
    labels = {model.action_label(a): a for a in range(len(model.actions))}
    backend = UctBackend()
    rng = np.random.default_rng(0)
    wall, cpu = [], []
    row, t = sampler.init_rows[0].copy(), 0
    while len(wall) < decisions:
        if t == 10 or sampler.terminal(row[None, :])[0]:
            row, t = sampler.init_rows[0].copy(), 0
        p = problem if not wall else Problem(rooted(model, row))
        settings = uct(deadline=deadline, horizon=10 - t, discount=0.9, seed=len(wall))  # (the caller's, untimed)
        c0, w0 = time.thread_time(), time.perf_counter()
        d = backend.solve(p, settings)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.thread_time() - c0)
        a = labels[d.action]
        assert sampler.applicable(row[None, :])[0, a], d.action
        row, t = sampler.step(row[None, :], np.array([a]), rng)[0][0].copy(), t + 1
    return np.array(wall), np.array(cpu)


def test_a_deadline_of_10_ms_is_kept_and_every_action_is_applicable():
    """The p95 of 50 decisions' times is within 20 % of the deadline.

    On a machine with more runnable processes than cores, a process waits
    for the CPU whole scheduler slices at a time (20-50 ms where this was
    written, seen by a bare loop reading the clock), which no deadline check
    inside the process can see; there the time the process ran (its CPU
    time) is what the planner controls, and is what is checked.
    """
    wall, cpu = deadline_run()
    measured = controlled_times(wall, cpu)
    slowest = (np.round(np.sort(wall)[-5:], 4), np.round(np.sort(cpu)[-5:], 4))
    assert np.percentile(measured, 95) <= 0.012, slowest


def test_a_deadline_shorter_than_the_root_still_returns_an_applicable_action():
    from test_rddl_corpus import instance
    from symbio.compiler import compile_file

    model = compile_file(*instance("IPPC2011/Traffic", 1)).model
    d = UctBackend().solve(Problem(model), uct(deadline=1e-6, seed=0))
    sampler = FactoredSampler(model)
    labels = [model.action_label(a) for a in range(len(model.actions))]
    assert sampler.applicable(sampler.init_rows)[0, labels.index(d.action)]


@pytest.mark.parametrize("name", WORLDS[1:])
@pytest.mark.parametrize("case,number", [("IPPC2011/Traffic", 1), ("IPPC2011/SysAdmin", 3)])
def test_planning_without_enumeration_returns_an_applicable_action(case, number, name, world):
    """Traffic (2^32 states) and a larger SysAdmin (2^20 states, 2^20 successors a step) plan on the sampler."""
    from test_rddl_corpus import instance
    from symbio.compiler import compile_file

    world(name)
    model = compile_file(*instance(case, number)).model
    backend = UctBackend()
    d = backend.solve(Problem(model), uct(deadline=0.3, seed=0))
    assert d.extra["mode"] == "factored" and d.states is None
    assert d.extra["trials"] > 0 and d.q
    sampler = FactoredSampler(model)
    labels = [model.action_label(a) for a in range(len(model.actions))]
    assert sampler.applicable(sampler.init_rows)[0, labels.index(d.action)]
    assert d.time_s < 1.0


def test_solve_says_how_many_trials_the_deadline_allowed(runner):
    from test_rddl_corpus import instance
    from symbio.cli import cli

    res = runner.invoke(cli, ["solve", *instance("IPPC2011/SysAdmin", 1), "--backend", "uct", "--deadline", "0.05"])
    assert res.exit_code == 0, res.output
    line = [ln for ln in res.output.splitlines() if ln.startswith("the deadline stopped it")]
    assert len(line) == 1 and line[0].endswith("trial(s)") and "None" not in line[0], res.output


@NEEDS_NUMBA
def test_the_kernel_world_draws_the_samplers_successors_and_values_them_alike():
    """SysAdmin 1 (2^10 successor branches a step, so sampled): on the search kernel an action's outcomes are
    the draws the numpy sampler makes from the same generator, and the determinisation's Q are the same."""
    from test_rddl_corpus import instance
    from symbio.backends.uct.heuristic import FactoredHeuristic
    from symbio.backends.uct.world import FactoredWorld
    from symbio.compiler import compile_file
    from symbio.compiler.mdp.kernel import kernel_for

    model = compile_file(*instance("IPPC2011/SysAdmin", 1)).model
    fast = FactoredWorld(model, samples=16, kernel=kernel_for(model, "vm"))
    slow = FactoredWorld(model, samples=16)
    sampler = FactoredSampler(model)
    row = sampler.init_rows[0]
    info = fast.info(fast.key_of_row(row))
    assert info.actions == np.flatnonzero(sampler.applicable(row[None, :])[0]).tolist()
    for i, a in enumerate(info.actions):
        fast.rng = np.random.default_rng(i)
        out = info.outcome(i)
        assert not out.exact and out.total == 16
        nxt, rew = sampler.step(np.repeat(row[None, :], 16, axis=0), np.full(16, a), np.random.default_rng(i))
        keys = [r.tobytes() for r in nxt]
        assert sorted(out.succ) == sorted(set(keys))
        for o, k in enumerate(out.succ):
            assert out.probs[o] == pytest.approx(keys.count(k) / 16)
            assert out.rewards[o] == pytest.approx(float(np.mean([r for kk, r in zip(keys, rew) if kk == k])))
    slow_info = slow.info(slow.key_of_row(row))
    q_fast = FactoredHeuristic(fast, 1.0, 40, 2000).q(info, 40)
    q_slow = FactoredHeuristic(slow, 1.0, 40, 2000).q(slow_info, 40)
    assert q_fast == pytest.approx(q_slow, abs=1e-9)


@NEEDS_NUMBA
def test_the_search_kernel_is_used_where_compiled_and_a_short_decision_never_waits_for_its_load(monkeypatch):
    """Unset SYMBIO_KERNEL: the VM where it is compiled on the machine; off/numpy/numba: the numpy sampler; a
    process that has not loaded it yet loads it only when allowed (a decision under a short deadline is not)."""
    import subprocess
    import sys

    from symbio.compiler.mdp.kernel import search_kernel, vm

    vm.evaluator()  # compiled on this machine (once), and loaded in this process
    model = random_model(10, 2, n_succ=2, seed=0, horizon=3)
    for name in ("off", "numpy", "numba"):
        monkeypatch.setenv("SYMBIO_KERNEL", name)
        assert search_kernel(model) is None
    monkeypatch.delenv("SYMBIO_KERNEL")
    assert search_kernel(model).engine == "vm"
    code = ("from symbio.testing import random_model\n"
            "from symbio.compiler.mdp.kernel import search_kernel, vm\n"
            "m = random_model(10, 2, n_succ=2, seed=0, horizon=3)\n"
            "print(search_kernel(m, load=False) is None, vm.loaded(), search_kernel(m, load=True).engine, vm.loaded())")
    env = {k: v for k, v in os.environ.items() if k != "SYMBIO_KERNEL"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "False", "vm", "True"]


def test_a_decision_leaves_the_cyclic_collector_as_it_found_it():
    """A decision runs with the collector off (its pauses outlast short deadlines) and restores it."""
    import gc

    problem = Problem(random_model(10, 2, n_succ=2, seed=0, horizon=3))
    assert gc.isenabled()
    UctBackend().solve(problem, uct(seed=0, trials=20))
    assert gc.isenabled()
    gc.disable()
    try:
        UctBackend().solve(problem, uct(seed=0, trials=20))
        assert not gc.isenabled()
    finally:
        gc.enable()


@pytest.mark.parametrize("backend", ["uct", "hype"])
def test_a_model_without_state_variables_is_planned_on(runner, backend):
    """The mission with no observation grounds no state variable (one state): the sampling backends plan on
    it as VI does (its flat model's lookup took rows of zero columns for a reshape error)."""
    import json

    from symbio.cli import cli

    mission = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "domains", "ddc",
                           "mission.pl")
    vi = runner.invoke(cli, ["solve", mission, "--json"])
    res = runner.invoke(cli, ["solve", mission, "--backend", backend, "--json"])
    assert vi.exit_code == 0 and res.exit_code == 0, res.output + res.stderr
    want, got = json.loads(vi.stdout), json.loads(res.stdout)
    assert got["action"] == want["action"] == "wait"
    assert got["value"] == pytest.approx(want["value"], abs=1e-6)


def mostly_still(n: int = 24):
    """n boolean switches of which ``flip`` toggles only the first: 2^n states in the product of the domains,
    2 reachable (as IPPC 2014 TriangleTireworld 3: 2,740 reachable among 2^31)."""
    from symbio.compiler.ir.expr import TRUE, Const, Layer, Not, Ref, eq
    from symbio.compiler.ir.model import (CPD, Action, Categorical, Default, DefaultKind, Model, Outcome, Reward,
                                          RewardMode, RewardTerm, Rule, Variable, VarType)

    first, act = Ref(Layer.CUR, 0), Ref(Layer.ACTION, 0)
    toggle = CPD((Rule(eq(act, "flip"), Categorical((Outcome(Const(1.0), Not(first)),))),),
                 Default(DefaultKind.PERSIST, generated=True))
    still = CPD((), Default(DefaultKind.PERSIST, generated=True))
    return Model(
        name="mostly-still", language="ir",
        state_vars=tuple(Variable(f"s{i}", (False, True), VarType.BOOL) for i in range(n)),
        action_vars=(Variable("action", ("flip", "stay"), VarType.ENUM),),
        actions=(Action("flip", (0,), TRUE), Action("stay", (1,), TRUE)),
        next_cpds=(toggle,) + (still,) * (n - 1),
        reward=Reward(RewardMode.ADDITIVE, (RewardTerm(first, Const(1.0)),)),
        initial=(InitialState(1.0, (False,) * n),), discount=1.0, horizon=4)


def test_a_model_whose_domains_overstate_its_states_plans_on_the_flat_model():
    """The estimate of the enumeration's work (the product of the domains, capped at flat_limit, times the
    actions) is past a 0.1 s deadline's budget; the probe enumerates the 2 reachable states in a quarter of
    it, and the decision plans on the exact flat model."""
    model = mostly_still()
    d = UctBackend().solve(Problem(model), uct(deadline=0.1, seed=0))
    assert d.extra["mode"] == "flat" and d.states == 2
    exact = get_backend("vi").solve(Problem(model), SolveSettings())
    assert d.action == exact.action == "flip" and d.value == pytest.approx(exact.value) == 3.0


def test_equal_actions_are_drawn_uniformly_from_the_decisions_seed():
    """The root's best action among equals (same Q, same backups) is drawn from the decision's seed, not the
    first in index order: where the search cannot tell the actions apart (no trial within the deadline, the
    immediate rewards all equal, as in Traffic at 0.01 s), the first would be played at every step."""
    from symbio.backends.uct import _best

    tied = [(0, 0.0, 0), (1, 0.0, 0), (2, 1e-12, 0), (3, -1.0, 0)]
    picks = [_best(tied, seed)[0] for seed in range(60)]
    assert set(picks) == {0, 1, 2}  # Q within the tie tolerance: the three alike, never the worse one
    assert [_best(tied, seed)[0] for seed in range(60)] == picks  # the same seed, the same action
    assert _best([(0, 1.0, 3), (1, 1.0, 5), (2, 0.5, 9)], 0)[0] == 1  # equal Q: the most backups
    assert _best([(0, 0.0, 0), (1, 0.5, 0)], 3)[0] == 1  # a better Q whatever the seed
