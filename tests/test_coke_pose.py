"""The hybrid coke mission (domains/ddc/coke_pose.pl) and its discretised twin.

coke_pose.pl has a continuous robot pose with a Gaussian navigation error;
coke_pose_grid.pl is the same mission on 0.25 m cells. Three checks:

* value iteration on the twin equals an independent dynamic programme of the
  same discretisation written here in numpy (so the twin's DDC means what its
  comments say), and differs from the same programme on 0.01 m cells with the
  exact Gaussian cell probabilities -- the continuous model, up to 0.01 m --
  by at most 0.1 in every Q (the twin's discretisation error; 0.051 measured);
* VI's decisions are the mission's: drive from the bed (Lynda is out of call
  range), ask Lynda from the corridor, grasp by the table (asking costs by
  the metre);
* HYPE on the continuous domain (the lazy path) agrees with VI on the twin
  within its sampling error at three, four and eight steps to go
  (test_hype_on_the_lazy_path_agrees_with_the_twin*), under its default
  ``storing=auto`` (bellman backups swept again at states a continuous draw
  made; see backends/hype_mc/params.py).
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from scipy import stats

from symbio.backends import Problem
from symbio.backends.value_iteration import finite_horizon
from symbio.compiler import DdcOptions, compile_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DDC = os.path.join(ROOT, "domains", "ddc")
SCENARIOS = os.path.join(DDC, "scenarios")
HORIZON, DISCOUNT = 8, 0.9

# scenario -> (the robot's pose, VI's action on the twin)
CASES = {
    "bed": (0.125, "navigate(kitchen)"),
    "corridor": (2.625, "ask_help"),
    "hall": (5.125, "ask_help"),
    "kitchen": (7.625, "grasp"),
}


def scenario(name: str) -> str:
    return os.path.join(SCENARIOS, f"coke_pose_{name}.pl")


@pytest.fixture(scope="module")
def twin_q():
    """VI's root Q of the twin per scenario (each compile grounds the Gaussian kernels: a few seconds)."""
    out = {}
    for name in CASES:
        model = compile_file(os.path.join(DDC, "coke_pose_grid.pl"), None,
                             DdcOptions(observations=scenario(name))).model
        result = finite_horizon(Problem(model).flat, HORIZON, DISCOUNT)
        out[name] = {model.action_label(a): float(q) for a, q in enumerate(result.q_root) if q > float("-inf")}
    return out


# --- an independent model of the mission: dynamic programming over pose cells ---------------------


def reference_q(width: float, lo: float, hi: float, exact: bool) -> dict[str, dict[str, float]]:
    """Root Q per scenario of coke_pose.pl by backward induction on cells of ``width`` over [lo, hi).

    ``exact``: a step's cell probabilities (navigation, or the drift standing still) are the Gaussian's mass
    on each cell (its cdf), else the twin's: the density at the cell centres
    within 4 standard deviations, normalised. The horizon's semantics are
    symbio's: H decisions, a stop state rewarded when reached before the last.
    """
    edges = lo + width * np.arange(round((hi - lo) / width) + 1)
    xs = (edges[:-1] + edges[1:]) / 2
    var, step, drift = 0.5, 4.0, 0.1

    def kernel(mean, var):
        if exact:
            t = np.diff(stats.norm.cdf((edges[None, :] - mean[:, None]) / np.sqrt(var)), axis=1)
        else:
            k = int(np.ceil(4 * np.sqrt(var) / width))
            centre = np.floor((mean - lo) / width).astype(int)
            idx = np.arange(len(xs))
            t = np.exp(-(xs[None, :] - mean[:, None]) ** 2 / (2 * var))
            t[np.abs(idx[None, :] - centre[:, None]) > k] = 0.0
        return t / t.sum(axis=1, keepdims=True)

    def navigation(goal):
        return kernel(np.maximum(np.minimum(xs + step, goal), xs - step), var)

    to_kitchen, to_bed, still = navigation(8.0), navigation(0.0), kernel(xs, drift)
    d_coke, d_bed = np.abs(xs - 8.0), np.abs(xs - 0.0)
    grasp_p = np.maximum(0.0, 0.9 - 0.4 * d_coke)
    keys = [(h, a) for h in ("none", "mbot") for a in (False, True)]
    v = {k: np.zeros(len(xs)) for k in keys}
    for remaining in range(1, HORIZON + 1):
        stop = 100.0 if remaining > 1 else 0.0      # reached after the last decision: not rewarded
        q_all, new = {}, {}
        drifted = {k: still @ val for k, val in v.items()}      # every action but navigation: the pose drifts
        for have, asked in keys:
            cont = v[(have, asked)]
            q = {"navigate(kitchen)": -3 + DISCOUNT * (to_kitchen @ cont),
                 "navigate(bed)": -3 + DISCOUNT * (to_bed @ cont),
                 "wait": -2 + DISCOUNT * drifted[(have, asked)]}
            if have == "none":
                q["grasp"] = np.where(d_coke <= 1, -5 + DISCOUNT * (grasp_p * drifted[("mbot", asked)]
                                                                    + (1 - grasp_p) * drifted[("none", asked)]), -np.inf)
                if not asked:
                    q["ask_help"] = np.where(d_coke <= 6, -(10 + 2 * d_coke) + DISCOUNT
                                             * (0.9 * drifted[("mbot", True)] + 0.1 * drifted[("none", True)]), -np.inf)
            else:
                q["deliver"] = np.where(d_bed <= 1, -2 + DISCOUNT * (0.9 * stop + 0.1 * drifted[("mbot", asked)]),
                                        -np.inf)
            new[(have, asked)] = np.max(np.stack(list(q.values())), axis=0)
            q_all[(have, asked)] = q
        v = new
    out = {}
    for name, (pose, _) in CASES.items():
        i = int(np.searchsorted(edges, pose, side="right")) - 1
        out[name] = {a: float(val[i]) for a, val in q_all[("none", False)].items() if np.isfinite(val[i])}
    return out


def test_the_twin_means_what_it_says(twin_q):
    ref = reference_q(0.25, -3.0, 11.0, exact=False)
    for name in CASES:
        assert twin_q[name].keys() == ref[name].keys(), name
        for a, q in ref[name].items():
            assert twin_q[name][a] == pytest.approx(q, abs=1e-6), (name, a)


def test_the_twins_discretisation_error_is_small(twin_q):
    # the continuous model, up to 0.01 m cells with exact cell probabilities (and room for the error to spread)
    fine = reference_q(0.01, -6.0, 14.0, exact=True)
    worst = max(abs(twin_q[n][a] - q) for n in CASES for a, q in fine[n].items())
    assert worst < 0.1, worst      # measured: 0.051


@pytest.mark.parametrize("name", list(CASES))
def test_vi_on_the_twin_asks_for_help_by_distance(twin_q, name):
    q = twin_q[name]
    best = max(q, key=q.get)
    assert best == CASES[name][1], q
    # the runner-up is at least 3 behind: a decision HYPE's sampling can resolve
    assert sorted(q.values())[-1] - sorted(q.values())[-2] > 3.0, q
    assert ("ask_help" in q) == (name != "bed")      # Lynda is out of call range from the bed


def test_symbio_check_is_clean_on_the_twin(runner):
    from symbio.cli import cli

    res = runner.invoke(cli, ["check", os.path.join(DDC, "coke_pose_grid.pl"), "--observations", scenario("corridor")])
    assert res.exit_code == 0, res.output + res.stderr
    assert "no findings" in res.output


@pytest.mark.slow
def test_hype_on_the_lazy_path_agrees_with_the_twin():
    """HYPE on coke_pose.pl (never grounded: the pose is continuous) against VI on the twin.

    Carrying the coke at 2.625 m, three steps to go: drive to the bed, then
    hand it over (stop pays 100 at the third step) -- a navigation step's
    Gaussian error decides whether the robot ends within reach. Each of
    HYPE's root estimates lies within four of its standard errors of the
    twin's Q (plus the twin's discretisation error, < 0.1).
    """
    from symbio.backends import SolveSettings, get_backend
    from symbio.compiler import compile_for_sampling

    compiled = compile_file(os.path.join(DDC, "coke_pose_grid.pl"), None, DdcOptions(observations=scenario("back")))
    twin = finite_horizon(Problem(compiled.model).flat, 3, DISCOUNT)
    want = {compiled.model.action_label(a): float(q) for a, q in enumerate(twin.q_root) if q > float("-inf")}
    lazy = compile_for_sampling(os.path.join(DDC, "coke_pose.pl"), None, DdcOptions(observations=scenario("back")),
                                "lazy").model
    decision = get_backend("hype").solve(Problem(lazy), SolveSettings(horizon=3, discount=DISCOUNT, seed=1,
                                                                      options=(("episodes", 200),)))
    assert decision.extra["mode"] == "lazy"
    assert decision.q.keys() == want.keys()
    assert decision.action == max(want, key=want.get) == "navigate(bed)"
    for a, q in want.items():
        se = decision.extra["stderr"][a]
        assert abs(decision.q[a] - q) <= 4 * se + 0.1, (a, decision.q[a], q, se)


def hype_on_the_pose(name: str, horizon: int, seed: int):
    """HYPE's decision on coke_pose.pl (the lazy path, its defaults but 200 episodes) at ``name``."""
    from symbio.backends import SolveSettings, get_backend
    from symbio.compiler import compile_for_sampling

    lazy = compile_for_sampling(os.path.join(DDC, "coke_pose.pl"), None, DdcOptions(observations=scenario(name)),
                                "lazy").model
    decision = get_backend("hype").solve(Problem(lazy), SolveSettings(horizon=horizon, discount=DISCOUNT, seed=seed,
                                                                      options=(("episodes", 200),)))
    assert decision.extra["mode"] == "lazy"
    assert decision.extra["parameters"]["storing"] == "auto"
    return decision


def twin_root_q(name: str, horizon: int) -> dict[str, float]:
    compiled = compile_file(os.path.join(DDC, "coke_pose_grid.pl"), None, DdcOptions(observations=scenario(name)))
    twin = finite_horizon(Problem(compiled.model).flat, horizon, DISCOUNT)
    return {compiled.model.action_label(a): float(q) for a, q in enumerate(twin.q_root) if q > float("-inf")}


SEEDS = range(1, 7)


@pytest.mark.slow
@pytest.mark.parametrize("name,horizon,best", [("back", 4, "navigate(bed)"), ("corridor", 8, "ask_help")])
def test_hype_on_the_lazy_path_agrees_with_the_twin_deeper(name, horizon, best):
    """Four steps from `back` (carrying the coke at 2.625 m: drive to the bed, or wait a step first) and
    eight from `corridor` (ask Lynda 5.4 m away, or drive to the table: Q 39.7 against 33.3).

    Per decision of six seeds: every root estimate lies within four of its
    standard errors of the twin's Q plus the twin's discretisation error
    (0.1) -- the standard error includes the stored values' own (see
    backends/hype_mc/estimator.py); HYPE takes the twin's action in all but
    at most one seed (a sampled decision: measured on 12 seeds, 12/12 at
    `back`, 11/12 at `corridor`, 45/48 over the four scenarios at 8 steps).
    Over the seeds, each Q's mean lies within four standard errors of that
    mean (plus 0.1) of the twin's, so a bias the per-decision spread would
    hide shows (measured on 12 seeds: within 1.5). 2-7 s a decision.
    """
    want = twin_root_q(name, horizon)
    assert max(want, key=want.get) == best
    runs = [hype_on_the_pose(name, horizon, seed) for seed in SEEDS]
    assert sum(d.action == best for d in runs) >= len(runs) - 1, [(d.action, d.q) for d in runs]
    for d in runs:
        assert d.q.keys() == want.keys()
        for a, q in want.items():
            se = d.extra["stderr"][a]
            assert abs(d.q[a] - q) <= 4 * se + 0.1, (d.extra["seed"], a, d.q[a], q, se)
    for a, q in want.items():
        est = np.array([d.q[a] for d in runs])
        sem = est.std(ddof=1) / np.sqrt(len(est))
        assert abs(est.mean() - q) <= 4 * sem + 0.1, (a, est.mean(), q, sem)


def test_a_continuous_step_is_one_row_whose_likelihood_is_the_evaluated_one():
    """The lazy model keeps a coke_pose step (Gaussian pose, finite coke) as finite branches times a
    density: its p(s'|s,a) equals the step evaluated again with s' given (the general path), and its
    samples are drawn from it; no such pair enumerates as finite successors."""
    from symbio.compiler import compile_for_sampling

    def lazy():
        return compile_for_sampling(os.path.join(DDC, "coke_pose.pl"), None,
                                    DdcOptions(observations=scenario("corridor")), "lazy").model

    model, general = lazy(), lazy()
    rng = np.random.default_rng(0)
    (root, _p), = model.roots()
    pairs, s = [], root
    while len(pairs) < 25:
        terminal, _r, acts, _rewards = model.info(s)
        if terminal:
            s = root
            continue
        a = acts[int(rng.integers(len(acts)))]
        s2 = model.sample(s, a, rng)
        assert model.row_probs(s, a) is None and model.successors(s, a) is None
        pairs.append((s, a, s2))
        s = s2
    for name in ("_states", "_keys", "_actions", "_action_ids"):   # the same ids in both
        setattr(general, name, getattr(model, name))
    positive = 0
    for s, a, _ in pairs:
        for _s, _a, s2 in pairs:
            general._rows[(s, a)] = None      # evaluate the step with s2 given
            want = general.likelihood(s, a, s2)
            assert model.likelihood(s, a, s2) == pytest.approx(want, rel=1e-12, abs=0.0)
            positive += want > 0
    assert positive > len(pairs)    # not all zero: the pairs share successors' finite parts
