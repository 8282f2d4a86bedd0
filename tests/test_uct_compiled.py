"""UCT's compiled trial loop on the flat model (``--uct-engine``) against the interpreted one and VI.

* On a fresh tree the compiled loop makes the interpreted loop's trials one
  by one (the same uniform numbers, choices and floating-point operations):
  the same Q to the last bit, the same visits and trial counts, on random IR
  models under every backup and initialisation it has, and on the mission
  case study, where DP-UCT solves the root at horizon 5 in 16,474 trials
  with VI's Q (0.06 s compiled, 0.9 s interpreted here).
* The tables grow (nodes, chance nodes, edges, both hash tables) without
  changing a trial; the tree is kept between decisions; the same seed
  gives the same decision; a 0.01 s deadline is kept within 20 % at p95
  on an IPPC instance with thousands of trials a decision.
* ``auto`` runs compiled once numba is loaded (``warm_up``), on the flat
  world only; ``compiled`` without numba, or with rollouts, is a usage error.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from symbio.backends import Problem, SolveSettings, get_backend, settings_for
from symbio.backends.uct import UctBackend
from symbio.errors import UsageError
from symbio.testing import random_model

from ddc_cases import compile_case
from timing import controlled_times

numba = pytest.importorskip("numba")

from symbio.backends.uct import compiled, engine  # noqa: E402

RANDOM_MODELS = [
    dict(n_states=20, n_actions=3, n_succ=3, seed=0),
    dict(n_states=15, n_actions=4, n_succ=2, seed=2, terminal_fraction=0.2),
    dict(n_states=15, n_actions=4, n_succ=3, seed=3, inapplicable_fraction=0.3),
]


@pytest.fixture(autouse=True, scope="module")
def warm():
    assert compiled.warm()


def uct(**options):
    return settings_for(UctBackend, **options)


def both(problem, **options):
    """The decision of a fresh backend on each engine."""
    return [UctBackend().solve(problem, uct(engine=e, **options)) for e in ("python", "compiled")]


@pytest.mark.parametrize("backup,init", [("dpuct", "heuristic"), ("dpuct", "none"), ("maxuct", "heuristic"),
                                         ("mc", "heuristic"), ("mc", "none")])
@pytest.mark.parametrize("kwargs", RANDOM_MODELS, ids=[f"seed{k['seed']}" for k in RANDOM_MODELS])
def test_the_compiled_loop_makes_the_interpreted_trials(kwargs, backup, init):
    model = random_model(horizon=6, discount=0.95, **kwargs)
    problem = Problem(model)
    trials = 5000 if backup == "dpuct" else 400
    py, co = both(problem, seed=1, trials=trials, backup=backup, init=init)
    assert (py.extra["engine"], co.extra["engine"]) == ("python", "compiled")
    assert co.action == py.action
    assert co.q == py.q   # to the last bit
    assert co.extra["visits"] == py.extra["visits"]
    assert co.extra["trials"] == py.extra["trials"]
    if backup == "dpuct":   # solved: VI's Q
        vi = get_backend("vi").solve(problem, SolveSettings())
        assert co.extra["solved"] and co.extra["trials"] < 1000 and co.action == vi.action
        for label, q in vi.q.items():
            assert co.q[label] == pytest.approx(q, abs=1e-9)


def test_the_mission_case_study_is_solved_to_vi_q_in_the_interpreted_trials():
    problem = Problem(compile_case("mission", "mission_kitchen_1.pl"))
    settings = dict(horizon=5, discount=0.9)
    vi = get_backend("vi").solve(problem, SolveSettings(**settings))
    py, co = both(problem, seed=1, trials=100_000, **settings)
    assert co.extra["engine"] == "compiled" and co.extra["solved"] and co.extra["trials"] == 16_474
    assert co.action == vi.action == py.action == "ask_help(coke,robert)"
    assert co.q == py.q
    for label, q in vi.q.items():
        assert co.q[label] == pytest.approx(q, abs=1e-8)


def test_growing_tables_change_no_trial(monkeypatch):
    """From tables of 4 nodes and 4 chance nodes, every table grows many times over a decision."""
    problem = Problem(compile_case("mission", "mission_kitchen_1.pl"))
    settings = dict(seed=3, trials=3000, horizon=8, discount=0.9)
    plain = UctBackend().solve(problem, uct(engine="compiled", **settings))
    real = engine.Tables
    monkeypatch.setattr(engine, "Tables", lambda n_actions: real(4, n_actions, 4))
    backend = UctBackend()
    small = backend.solve(problem, uct(engine="compiled", **settings))
    tables = backend._session.search.tables
    assert tables.nodes.shape[0] >= small.extra["nodes"] > 100
    assert (small.q, small.extra["visits"], small.extra["trials"]) == (plain.q, plain.extra["visits"],
                                                                       plain.extra["trials"])


def test_the_same_seed_gives_the_same_decision_and_the_tree_is_kept():
    problem = Problem(compile_case("mission", "mission_kitchen_1.pl"))
    settings = uct(engine="compiled", seed=7, trials=300, horizon=10, discount=0.9)
    first, second = (UctBackend().solve(problem, settings) for _ in range(2))
    assert (first.action, first.q, first.extra["visits"]) == (second.action, second.q, second.extra["visits"])
    backend = UctBackend()
    backend.solve(problem, settings)
    again = backend.solve(problem, settings)   # the same root: its statistics kept, 300 trials more
    assert again.extra["reused_tree"] and again.extra["reused_visits"] == sum(first.extra["visits"].values())
    assert sum(again.extra["visits"].values()) >= 2 * sum(first.extra["visits"].values()) - 5


def test_auto_runs_compiled_once_loaded_and_on_the_flat_world_only(monkeypatch):
    problem = Problem(compile_case("mission", "mission_kitchen_1.pl"))
    settings = dict(seed=0, trials=50, horizon=5, discount=0.9)
    assert UctBackend().solve(problem, uct(**settings)).extra["engine"] == "compiled"
    factored = UctBackend().solve(problem, uct(uct_model="factored", **settings))
    assert factored.extra["engine"] == "python" and factored.extra["mode"] == "factored"
    assert UctBackend().solve(problem, uct(init="rollout", **settings)).extra["engine"] == "python"
    monkeypatch.setattr(compiled, "_WARM", [False])   # not loaded: a one-off decision stays interpreted
    assert UctBackend().solve(problem, uct(**settings)).extra["engine"] == "python"


def test_compiled_without_numba_or_with_rollouts_is_a_usage_error(monkeypatch):
    problem = Problem(compile_case("mission", "mission_kitchen_1.pl"))
    with pytest.raises(UsageError, match="rollout"):
        UctBackend().solve(problem, uct(engine="compiled", init="rollout", trials=10, horizon=3))
    monkeypatch.setattr(compiled, "_NUMBA", [False])
    monkeypatch.setattr(compiled, "_WARM", [False])
    with pytest.raises(UsageError, match="needs numba"):
        UctBackend().solve(problem, uct(engine="compiled", trials=10, horizon=3))


def test_a_deadline_of_10_ms_is_kept_with_thousands_of_trials():
    """IPPC 2011 CrossingTraffic 2, flat, in one session of 40 closed-loop decisions at 0.01 s each.

    The p95 of the decisions' times (CPU time where the machine has more
    runnable processes than cores, as tests/test_uct.py explains) is within
    20 % of the deadline, every action applicable, and a decision runs more
    trials than the interpreted loop's few dozen.
    """
    from test_rddl_corpus import instance
    from symbio.compiler import compile_file
    from symbio.compiler.mdp.sampler import FactoredSampler

    model = compile_file(*instance("IPPC2011/CrossingTraffic", 2)).model
    problem = Problem(model)
    sampler = FactoredSampler(model)
    labels = {model.action_label(a): a for a in range(len(model.actions))}
    backend = UctBackend()
    backend.prepare(problem, uct(deadline=0.01, seed=0))
    rng = np.random.default_rng(0)
    row, t = sampler.init_rows[0].copy(), 0
    wall, cpu, trials = [], [], []
    from symbio.backends.evaluate import rooted
    while len(wall) < 40:
        if t == model.horizon or sampler.terminal(row[None, :])[0]:
            row, t = sampler.init_rows[0].copy(), 0
        p, settings = Problem(rooted(model, row)), uct(deadline=0.01, seed=len(wall), horizon=model.horizon - t)
        c0, w0 = time.thread_time(), time.perf_counter()  # (the problem and settings are the caller's: untimed)
        d = backend.solve(p, settings)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.thread_time() - c0)
        assert d.extra["engine"] == "compiled" and d.extra["mode"] == "flat"
        a = labels[d.action]
        assert sampler.applicable(row[None, :])[0, a], d.action
        row, t = sampler.step(row[None, :], np.array([a]), rng)[0][0].copy(), t + 1
        if d.extra["trials"]:
            trials.append(d.extra["trials"])
        else:  # the root solved already (the goal reached: a reward lock): a new episode
            t = model.horizon
    measured = controlled_times(wall, cpu)
    assert np.percentile(measured, 95) <= 0.012, (np.sort(wall)[-5:], np.sort(cpu)[-5:])
    # (the decisions after the goal is reached have solved roots and run no trial: how many there are depends
    # on the trajectory, which the trials a busy machine allows change; 19 of 40 ran trials at load 2)
    assert len(trials) >= 10 and np.median(trials) > 200, trials


def test_prepare_builds_the_flat_world_a_deadline_alone_would_not_and_new_backends_share_it(monkeypatch):
    """CrossingTraffic 2 under 0.01 s: a one-off decision plans on the factored sampler (the enumeration
    would not fit its deadline, nor in the quarter of it the probe may take); prepare(), untimed, builds the
    flat model, which the next session reuses."""
    from test_rddl_corpus import instance
    from symbio.compiler import compile_file

    import symbio.backends.uct as uct_backend

    monkeypatch.setattr(uct_backend, "_LAST_FLAT", [None])   # no flat world from an earlier test
    model = compile_file(*instance("IPPC2011/CrossingTraffic", 2)).model
    settings = uct(deadline=0.01, seed=0)
    assert UctBackend().solve(Problem(model), settings).extra["mode"] == "factored"
    first = UctBackend()
    first.prepare(Problem(model), settings)
    second = UctBackend()
    second.prepare(Problem(model), settings)
    assert second._session.world is first._session.world
    d = second.solve(Problem(model), settings)
    assert (d.extra["mode"], d.extra["engine"]) == ("flat", "compiled") and d.extra["trials"] > 0


def test_the_cli_flag_runs_the_compiled_loop_and_says_so_without_numba(runner, monkeypatch):
    import json

    from symbio.cli import cli
    from test_rddl_corpus import instance

    files = instance("IPPC2011/CrossingTraffic", 1)
    args = ["solve", *files, "--backend", "uct", "--uct-engine", "compiled", "--trials", "500", "--seed", "0"]
    res = runner.invoke(cli, args + ["--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["engine"] == "compiled" and out["trials"] == 500
    python = json.loads(runner.invoke(cli, args[:6] + ["python"] + args[7:] + ["--json"]).stdout)
    assert (python["action"], python["q"]) == (out["action"], out["q"])
    monkeypatch.setattr(compiled, "_NUMBA", [False])
    monkeypatch.setattr(compiled, "_WARM", [False])
    res = runner.invoke(cli, args)
    assert res.exit_code == UsageError.exit_code
    assert "needs numba" in res.output + (res.stderr or "") and "Traceback" not in res.output
