"""The HYPE backend: its estimator, store and loop against exact value iteration."""

from __future__ import annotations

import json

import numpy as np
import pytest

from symbio.backends import Problem, SolveSettings, get_backend
from symbio.backends.hype_mc import FactoredKernel, FlatKernel, HypeBackend, HypeParams
from symbio.backends.hype_mc.estimator import q_values, root_estimate
from symbio.backends.hype_mc.store import Level
from symbio.backends.value_iteration import finite_horizon
from symbio.cli import cli
from symbio.compiler.ir import json_form as ir_json
from symbio.compiler.mdp.kernel.load import available
from symbio.errors import UsageError
from symbio.testing import random_model

from models import corridor
from test_hype_models import MISSION_STATES, mission_model


def _solve(model, seed=0, **options):
    return HypeBackend().solve(Problem(model), SolveSettings(seed=seed, options=tuple(options.items())))


def _vi(model, horizon=None, discount=None):
    return get_backend("vi").solve(Problem(model), SolveSettings(horizon=horizon, discount=discount))


# --- parameters ------------------------------------------------------------------------


def test_parameters_are_checked_with_usage_errors():
    for bad in (dict(episodes=0), dict(storing="mean"), dict(eps_start=1.5), dict(decay=1.0), dict(exec_action="x")):
        with pytest.raises(UsageError):
            HypeParams(**bad)
    with pytest.raises(UsageError, match="unknown option"):
        HypeParams.from_options({"epsiodes": 3})
    assert HypeParams().decay == 0.015 and HypeParams().previous_episodes == 100 and HypeParams().episodes == 300


# --- the estimator and the store ---------------------------------------------------------


def _filled_level(kernel, flat, depth, values, n, seed, decay):
    """A level of n samples from random (state, action) pairs, valued exactly.

    The samples are drawn on the flat tables, so a flat and a factored kernel
    given the same seed hold the same samples (as ids or as value rows).
    """
    rng = np.random.default_rng(seed)
    table = FlatKernel(flat)
    sample, _ = table.sampler_for(rng)
    lv = Level.standalone(depth, n, kernel, decay)
    e = 0
    while lv.size < n:
        s = int(rng.integers(flat.n_states))
        info = table.info(s)
        if info.terminal:
            continue
        a = int(rng.choice(info.actions))
        s2 = sample(s, a)
        src = s if kernel.kind == "flat" else flat.states[s]
        dst = s2 if kernel.kind == "flat" else flat.states[s2]
        lv.add(src, a, dst, values[s2], e)
        e += 1
    lv.refresh()
    return lv


@pytest.mark.parametrize("decay", [0.0, 0.015])
def test_importance_sampling_is_exact_given_exact_values_and_full_support(decay):
    model = random_model(30, 4, 3, seed=3, terminal_fraction=0.1, inapplicable_fraction=0.2, horizon=6, discount=0.9)
    flat = Problem(model).flat
    exact = finite_horizon(flat, 6, 0.9)
    below = finite_horizon(flat, 5, 0.9).values
    kernel = FlatKernel(flat)
    lv = _filled_level(kernel, flat, 6, below, 1500, seed=1, decay=decay)
    root = int(flat.init_ids[0])
    est = root_estimate(kernel, lv, root, kernel.info(root), 0.9, 1e6)
    assert est.supported.all()
    # every successor of the root is among 1500 samples: the weights are exact up to rounding
    assert np.allclose(est.q, exact.q_root[est.actions], atol=1e-9)
    q_r, _, sup = q_values(kernel, lv, root, kernel.info(root), 0.9, 1e6)
    assert np.allclose(q_r, est.q) and sup.all()


def test_factored_kernel_agrees_with_the_flat_tables():
    model = mission_model()
    flat = Problem(model).flat
    fk, tk = FactoredKernel(model), FlatKernel(flat)
    tk.exact_terminal = False  # compare the raw sums
    rng = np.random.default_rng(4)
    ids = rng.choice(flat.n_states, size=40, replace=False)
    for s in ids:
        a, b = tk.info(int(s)), fk.info(flat.states[s])
        assert a.terminal == b.terminal and np.array_equal(a.actions, b.actions)
        assert np.allclose(a.rewards, b.rewards)
    below = rng.normal(size=flat.n_states) * 10
    lt = _filled_level(tk, flat, 3, below, 60, seed=2, decay=0.015)
    lf = _filled_level(fk, flat, 3, below, 60, seed=2, decay=0.015)
    assert np.allclose(lt.colsum[:60], lf.colsum[:60]) and np.allclose(lt.u, lf.u)
    for s in ids[:10]:
        info = tk.info(int(s))
        if info.terminal:
            continue
        rt = q_values(tk, lt, int(s), info, 0.9, 100.0)
        rf = q_values(fk, lf, flat.states[s], fk.info(flat.states[s]), 0.9, 100.0)
        assert np.allclose(rt[0], rf[0]) and np.allclose(rt[1], rf[1]) and np.array_equal(rt[2], rf[2])


@pytest.mark.parametrize("kind", ["flat", "factored"])
def test_incremental_proposal_equals_a_rebuild_after_evictions(kind):
    """Both bookkeepings (per state for the flat kernel, per sample for the factored one)."""
    model = random_model(40, 3, 3, seed=8, horizon=5)
    flat = Problem(model).flat
    table = FlatKernel(flat)
    kernel = table if kind == "flat" else FactoredKernel(model)
    lv = _filled_level(kernel, flat, 4, np.zeros(flat.n_states), 25, seed=5, decay=0.015)
    rng = np.random.default_rng(9)
    sample, _ = table.sampler_for(rng)
    as_state = (lambda i: i) if kind == "flat" else (lambda i: flat.states[i])
    for e in range(60):  # wrap the ring of 25 more than twice, the last 10 additions evicting
        s = int(rng.integers(flat.n_states))
        if table.info(s).terminal:
            continue
        a = int(rng.choice(table.info(s).actions))
        lv.add(as_state(s), a, as_state(sample(s, a)), float(e), 100 + e)
    colsum, u, M = lv.colsum[:25].copy(), lv.u.copy(), lv.M.copy()
    probe = [int(x) for x in rng.choice(flat.n_states, 12, replace=False) if not table.info(int(x)).terminal]
    before = [q_values(kernel, lv, as_state(s), kernel.info(as_state(s)), 0.9, 50.0) for s in probe]
    lv.rebuild()
    lv = lv.store.level(4)
    assert np.allclose(M, lv.M)  # the mixture's matrix as from scratch
    # weights matter up to a common factor (it cancels in the estimate)
    assert np.allclose(colsum, lv.colsum[:25]) and np.allclose(u / u.sum(), lv.u / lv.u.sum())
    for s, (q_r, q_f, sup) in zip(probe, before):
        r_r, r_f, r_sup = q_values(kernel, lv, as_state(s), kernel.info(as_state(s)), 0.9, 50.0)
        assert np.allclose(q_r, r_r) and np.allclose(q_f, r_f) and np.array_equal(sup, r_sup)
    assert sorted(lv.episode[lv.ordered()].tolist()) == lv.episode[lv.ordered()].tolist()


# --- the loop's semantics ------------------------------------------------------------------


def test_a_fixed_seed_reproduces_a_decision():
    model = mission_model(**MISSION_STATES["kitchen step 2"])
    a, b = _solve(model, seed=7, episodes=120), _solve(model, seed=7, episodes=120)
    assert a.q == b.q and a.action == b.action and a.extra["stderr"] == b.extra["stderr"]
    assert _solve(model, seed=8, episodes=120).q != a.q


@pytest.mark.parametrize("mode", ["flat", "factored"])
def test_a_prepared_session_decides_as_an_unprepared_one(mode):
    """prepare() builds the first decision's kernel ahead (evaluate and the runtime call it): the first
    decision is the one a fresh planner makes with the same seed, from the planner prepared."""
    model = mission_model(**MISSION_STATES["kitchen step 2"])
    settings = SolveSettings(seed=7, options=(("episodes", 120), ("mode", mode)))
    plain = HypeBackend().solve(Problem(model), settings)
    backend = HypeBackend()
    backend.prepare(Problem(model), settings)
    planner = backend._planner
    assert planner is not None and planner.store is None and planner.kernel.kind == mode
    got = backend.solve(Problem(model), settings)
    assert backend._planner is planner
    assert (got.action, got.q, got.extra["stderr"]) == (plain.action, plain.q, plain.extra["stderr"])


def test_depth_one_is_the_expected_reward_exactly():
    model = mission_model(**MISSION_STATES["kitchen step 2"], horizon=1)
    d, v = _solve(model, episodes=20), _vi(model)
    assert d.q.keys() == v.q.keys()
    assert all(abs(d.q[k] - v.q[k]) < 1e-12 for k in v.q)
    assert all(s == 0.0 for s in d.extra["stderr"].values())


def test_a_terminal_root_pays_its_reward_and_takes_no_action():
    from dataclasses import replace

    from symbio.compiler.ir.model import InitialState

    at_goal = replace(corridor(horizon=3), initial=(InitialState(1.0, ("goal",)),))
    d, v = _solve(at_goal, episodes=5), _vi(at_goal)
    assert d.action is None and v.action is None
    assert d.value == v.value == 10.0 and d.q == {}


def test_only_applicable_actions_are_estimated_or_taken():
    model = random_model(25, 5, 2, seed=2, inapplicable_fraction=0.5, horizon=4, discount=0.9)
    backend = HypeBackend()
    d = backend.solve(Problem(model), SolveSettings(seed=1, options=(("episodes", 200),)))
    flat = Problem(model).flat
    root = int(flat.init_ids[0])
    assert set(d.q) == {model.action_label(a) for a in np.flatnonzero(flat.applicable[:, root])}
    store = backend._planner.store
    for depth in range(1, 5):
        lv = store.level(depth)
        m = lv.size
        assert flat.applicable[lv.act[:m], lv.src[:m]].all()


def test_the_deadline_stops_early_and_still_answers():
    model = mission_model(**MISSION_STATES["kitchen step 1"])
    d = _solve(model, episodes=100_000, deadline=0.2)
    assert d.extra["deadline_hit"] and 1 <= d.extra["episodes"] < 100_000
    assert d.action in d.q and d.time_s < 5.0


@pytest.mark.skipif(not available(), reason="numba is not installed")
def test_the_factored_path_on_the_compiled_kernel_decides_as_on_the_interpreter(monkeypatch):
    """The mission with wandering persons (intermediate-free, 3^3 moves a step), on the factored path:
    the search kernel's draws, likelihoods and expected rewards are the interpreter's, so the same seed
    gives the same episodes and the same Q (to rounding)."""
    model = mission_model(persons=3, regions=3, wander=0.2, **MISSION_STATES["kitchen step 1"])
    got = {}
    for name in ("off", "vm"):
        monkeypatch.setenv("SYMBIO_KERNEL", name)
        got[name] = _solve(model, seed=5, episodes=150, mode="factored", depth=6)
    assert got["vm"].extra["mode"] == got["off"].extra["mode"] == "factored"
    assert got["vm"].action == got["off"].action
    assert set(got["vm"].q) == set(got["off"].q)
    for label, q in got["off"].q.items():
        assert got["vm"].q[label] == pytest.approx(q, rel=1e-9, abs=1e-9), label


def test_the_factored_fallback_answers_like_the_flat_path():
    model = corridor(horizon=5, discount=0.9)
    flat = _solve(model, seed=3, episodes=200)
    fact = _solve(model, seed=3, episodes=200, flat_limit=2)  # too few states allowed: factored
    assert flat.extra["mode"] == "flat" and fact.extra["mode"] == "factored" and fact.states is None
    assert flat.action == fact.action == _vi(model).action


def test_stored_episodes_carry_over_to_the_next_root():
    from dataclasses import replace

    from symbio.compiler.ir.model import InitialState

    first = mission_model(**MISSION_STATES["kitchen step 2"])
    # the observed outcome of asking lynda: she is asked (a successor the first call sampled)
    init = list(first.initial[0].values)
    init[2] = "lynda"
    second = replace(first, initial=(InitialState(1.0, tuple(init)),))
    vi = _vi(second)
    best = max(vi.q.values())
    short = SolveSettings(seed=0, options=(("episodes", 50),))
    losses = {True: [], False: []}
    for seed in range(6):
        for reuse in (True, False):
            backend = HypeBackend()
            if reuse:
                d1 = backend.solve(Problem(first), SolveSettings(seed=seed))
                assert d1.extra["reused_samples"] == 0
            d2 = backend.solve(Problem(second), replace(short, seed=100 + seed))
            assert (d2.extra["reused_samples"] > 0) == reuse
            losses[reuse].append(best - vi.q[d2.action])
    # a 50-episode decision on top of the stored episodes is nearly exact; from scratch it is not (it goes
    # to the bed, 0.87 worse, in most seeds; before the root's ties were drawn, to the sofa, 9.9 worse)
    assert np.mean(losses[True]) <= 0.5 < np.mean(losses[False])
    # a model with another structure starts over
    backend = HypeBackend()
    backend.solve(Problem(first), SolveSettings(seed=1, options=(("episodes", 50),)))
    d3 = backend.solve(Problem(corridor(horizon=4)), SolveSettings(seed=2, options=(("episodes", 50),)))
    assert d3.extra["reused_samples"] == 0


# --- agreement with value iteration on states with a clear best action -----------------------


CLEAR = [
    ("corridor", lambda: corridor(horizon=5, discount=0.9)),
    ("coke-on-bed step 2", lambda: mission_model(**MISSION_STATES["coke-on-bed step 2"])),
    ("kitchen step 4", lambda: mission_model(**MISSION_STATES["kitchen step 4"])),
    ("coke-on-bed step 1", lambda: mission_model(**MISSION_STATES["coke-on-bed step 1"])),
]


@pytest.mark.parametrize("name,build", CLEAR, ids=[c[0] for c in CLEAR])
def test_hype_picks_the_exact_best_action_where_the_gap_is_clear(name, build):
    model = build()
    problem = Problem(model)
    vi = get_backend("vi").solve(problem, SolveSettings())
    ranked = sorted(vi.q.values(), reverse=True)
    assert ranked[0] - ranked[1] >= 1.0
    agree = sum(HypeBackend().solve(problem, SolveSettings(seed=s)).action == vi.action for s in range(20))
    assert agree >= 18, f"{name}: HYPE chose VI's action in {agree}/20 seeds"


# --- convergence: many episodes bring every root Q to VI's -----------------------------------


def _ddc_case(observations):
    from ddc_cases import compile_case

    return compile_case("mission", observations)


CONVERGE = [CLEAR[0], ("mission_bed_2 (DDC)", lambda: _ddc_case("mission_bed_2.txt"))]


@pytest.mark.slow
@pytest.mark.parametrize("name,build", CONVERGE, ids=[c[0] for c in CONVERGE])
def test_root_estimates_converge_to_value_iteration(name, build):
    """HYPE's own ``max`` storing is biased upward (a max of noisy estimates) and
    does not converge; ``bellman`` storing over a wide window does."""
    model = build()
    problem = Problem(model)
    vi = get_backend("vi").solve(problem, SolveSettings(horizon=model.horizon or 10, discount=0.9))
    K = 6
    opts = (("episodes", 2000), ("previous_episodes", 600), ("storing", "bellman"))
    runs = [HypeBackend().solve(problem, SolveSettings(horizon=model.horizon or 10, discount=0.9, seed=s,
                                                       options=opts)).q for s in range(K)]
    for a, q_exact in vi.q.items():
        est = np.array([r[a] for r in runs])
        # the tolerance is the measured standard error of the mean over the seeds
        sem = est.std(ddof=1) / np.sqrt(K)
        assert abs(est.mean() - q_exact) <= 4 * sem + 1e-9, (a, est.mean(), q_exact, sem)


# --- the command line ----------------------------------------------------------------------


def test_solve_and_compare_on_the_command_line(runner, tmp_path):
    get_backend("hype").reset()
    path = tmp_path / "mission.json"
    path.write_text(ir_json.dumps(mission_model(**MISSION_STATES["coke-on-bed step 2"])))
    args = ["solve", str(path), "--backend", "hype", "--episodes", "80", "--depth", "6", "--discount", "0.9",
            "--seed", "3", "--json"]
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    for key in ("action", "q", "value", "backend", "horizon", "discount", "time_s", "states"):
        assert key in out
    assert out["backend"] == "hype" and out["horizon"] == 6 and out["episodes"] == 80
    assert set(out["stderr"]) == set(out["q"]) == set(out["samples"])
    get_backend("hype").reset()  # as a new process would: the in-process session would reuse the store
    again = json.loads(runner.invoke(cli, args).stdout)
    assert out == {**again, "time_s": out["time_s"], "plan_time_s": out["plan_time_s"]}
    res = runner.invoke(cli, ["solve", str(path), "--backend", "hype", "--episodes", "0"])
    assert res.exit_code == 2 and "episodes" in res.stderr
    res = runner.invoke(cli, ["solve", str(path), "--storing", "max"])
    assert res.exit_code == 2 and "--backend hype" in res.stderr
    res = runner.invoke(cli, ["compare", str(path), "--seeds", "3", "--episodes", "60", "--depth", "5", "--json"])
    assert res.exit_code == 0, res.output
    cmp = json.loads(res.stdout)
    assert cmp["vi_action"] == "deliver(coke,robert)" and len(cmp["hype_actions"]) == 3
    assert set(cmp["hype_q_mean"]) == set(cmp["vi_q"]) and 0.0 <= cmp["agreement"] <= 1.0
    assert runner.invoke(cli, ["compare", str(path), "--seeds", "2", "--episodes", "30"]).exit_code == 0


def counter(top: int = 4):
    """x in 0..top, ``inc`` adds one (while x < top), ``stay`` keeps it; each step pays 2x - 1: a reward value
    that reads the state, so no constant bounds it."""
    from symbio.compiler.ir.expr import TRUE, Arith, Cmp, Const, Layer, Ref, eq
    from symbio.compiler.ir.model import (CPD, Action, Categorical, Default, DefaultKind, InitialState, Model,
                                          Outcome, Reward, RewardMode, RewardTerm, Rule, Variable, VarType)

    x, act = Ref(Layer.CUR, 0), Ref(Layer.ACTION, 0)
    inc = Rule(eq(act, "inc"), Categorical((Outcome(Const(0.9), Arith("+", (x, Const(1)))), Outcome(Const(0.1), x))))
    return Model(
        name="counter", language="ir", state_vars=(Variable("x", tuple(range(top + 1)), VarType.INT),),
        action_vars=(Variable("action", ("inc", "stay"), VarType.ENUM),),
        actions=(Action("inc", (0,), Cmp("<", x, Const(top))), Action("stay", (1,), TRUE)),
        next_cpds=(CPD((inc,), Default(DefaultKind.PERSIST, generated=True)),),
        reward=Reward(RewardMode.ADDITIVE, (RewardTerm(TRUE, Arith("-", (Arith("*", (Const(2), x)), Const(1)))),)),
        initial=(InitialState(1.0, (0,)),), discount=1.0, horizon=4)


def test_a_reward_that_reads_the_state_is_bounded_over_its_domains():
    """The factored path bounds 2x - 1 over x's domain (at most 7 a step; IPPC 2018's ChromaticDice pays the
    dice's values so), where it stopped with "cannot bound the value"; the bound holds, and HYPE decides as VI."""
    model = counter()
    r_max, t_max = FactoredKernel(model).reward_bounds()
    assert r_max == 7.0 and t_max == 0.0
    flat_max, _ = FlatKernel(Problem(model).flat).reward_bounds()
    assert r_max >= flat_max
    fact = _solve(model, seed=1, episodes=300, flat_limit=2)
    assert fact.extra["mode"] == "factored" and fact.action == _vi(model).action == "inc"


def alike(n_actions: int = 3):
    """pos in {a, goal}: every action (``go0``, ``go1``, ...) reaches the terminal goal with p 0.5 and costs 1:
    the actions cannot be told apart, so every estimate of them is equal."""
    from symbio.compiler.ir.expr import TRUE, Const, Layer, Ref, eq
    from symbio.compiler.ir.model import (CPD, Action, Categorical, Default, DefaultKind, InitialState, Model,
                                          Outcome, Reward, RewardMode, RewardTerm, Rule, Variable, VarType)

    pos = Ref(Layer.CUR, 0)
    go = Rule(eq(pos, "a"), Categorical((Outcome(Const(0.5), Const("goal")), Outcome(Const(0.5), Const("a")))))
    names = tuple(f"go{i}" for i in range(n_actions))
    return Model(
        name="alike", language="ir", state_vars=(Variable("pos", ("a", "goal"), VarType.ENUM),),
        action_vars=(Variable("action", names, VarType.ENUM),),
        actions=tuple(Action(n, (i,), TRUE) for i, n in enumerate(names)),
        next_cpds=(CPD((go,), Default(DefaultKind.PERSIST, generated=True)),),
        reward=Reward(RewardMode.ADDITIVE, (RewardTerm(TRUE, Const(-1.0)),)),
        initial=(InitialState(1.0, ("a",)),), discount=1.0, horizon=5, terminal=eq(pos, "goal"))


@pytest.mark.parametrize("mode", ["flat", "factored"])
def test_equal_root_actions_are_drawn_from_the_seed(mode):
    """Where the root's estimates tie (actions alike), the greedy root action of each episode, and so the
    decision under ``exec_action=most``, is drawn among the equals from the seed, not the first in index
    order: with the first, a domain rewarding every step alike (IPPC Navigation beyond the samples' reach)
    played one action into a wall at every step (expected score 0.79 on Navigation 2 at 1 s; 0.95 drawn)."""
    model = alike()
    q = _vi(model).q
    assert len(set(q.values())) == 1
    picks = [_solve(model, seed=s, mode=mode, episodes=40).action for s in range(30)]
    assert set(picks) == {"go0", "go1", "go2"}
    assert [_solve(model, seed=s, mode=mode, episodes=40).action for s in range(30)] == picks  # the same seeds


def test_the_greedy_pick_draws_among_equals_only():
    from symbio.backends.hype_mc.planner import greedy_pick

    q = [0.0, 1.0, 1.0 - 1e-12, 0.5]
    assert {greedy_pick(q, x, 0.2) for x in np.linspace(0, 0.999, 50)} == {1, 2}  # both sides of eps alike
    assert greedy_pick(q, 0.05, 0.2) == 1 and greedy_pick(q, 0.15, 0.2) == 2  # (x / eps: 0.25, 0.75)
    assert greedy_pick(q, 0.3, 0.2) == 1 and greedy_pick(q, 0.7, 0.2) == 2  # ((x - eps) / (1 - eps))
    assert greedy_pick([0.0, 2.0, 1.0], 0.99, 0.2) == 1  # one best: whatever the draw


@pytest.mark.skipif(not available(), reason="numba is not installed")
def test_the_compiled_loops_greedy_pick_is_the_interpreted_one():
    """The compiled episodes pick what the interpreted ones pick (the same actions, the same draws): over
    draws on both sides of eps and at it, eps at 0 and 1, ties, one action and a NaN estimate."""
    from symbio.backends.hype_mc import compiled
    from symbio.backends.hype_mc.planner import greedy_pick

    cases = [[0.0, 1.0, 1.0 - 1e-12, 0.5], [2.0, 2.0, 2.0], [1.0, 3.0, -1.0], [5.0], [float("nan"), 1.0, 1.0],
             [1.0, float("nan"), 1.0], [float("-inf"), float("-inf")]]
    for q in cases:
        arr = np.array(q + [9.0])  # (a slot past n_a: never read)
        for eps in (0.0, 0.2, 1.0):
            for x in list(np.linspace(0.0, 0.999, 37)) + [eps if eps < 1 else 0.5]:
                assert compiled._greedy_pick(arr, len(q), float(x), eps, True) == greedy_pick(q, float(x), eps), (q, eps, x)

