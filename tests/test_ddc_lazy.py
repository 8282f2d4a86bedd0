"""The lazy path for DDC (issue 13, item 3): the clauses evaluated on concrete states, never grounded.

On the shipped finite domains the lazy model must be the grounded model:
the same root, and at sampled reachable states the same terminal test, the
same admissible actions with the same expected rewards, and the same
successor distribution for every action. On a program the grounder refuses
(a position that grows by ``X1 is X+1``, walls its only bound) HYPE plans on
the lazy path and agrees with the exact value of its grounded twin.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from symbio.backends import Problem, SolveSettings, get_backend, solve
from symbio.backends.hype_mc import HypeBackend
from symbio.cli import cli
from symbio.compiler import DdcOptions, compile_file, compile_for_sampling
from symbio.compiler.ddc.lazy import LazyDdcModel
from symbio.compiler.ir.model import UNDEF
from symbio.compiler.mdp.flatten import build_flat
from symbio.errors import GroundingLimitError, LimitError, SymbioError, UsageError

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
DDC = os.path.join(REPO, "domains", "ddc")
SCEN = os.path.join(DDC, "scenarios")
LAZY = os.path.join(HERE, "data", "ddc", "lazy")
CORRIDOR = os.path.join(LAZY, "corridor.pl")
TWIN = os.path.join(LAZY, "corridor_twin.pl")
CORRIDOR_OBS = os.path.join(LAZY, "corridor_obs.txt")

SHIPPED = [
    ("mission.pl", "mission_kitchen_1.pl"), ("mission.pl", "mission_kitchen_4.json"),
    ("mission_hype.pl", "mission_bed_1.txt"), ("mission_clumsy.pl", "mission_kitchen_2.txt"),
    ("wandering.pl", "wandering_1.pl"), ("wandering_hype.pl", "wandering_3.txt"),
    ("help_coke.pl", "help_coke_unknown.txt"), ("help_mission.pl", "help_mission_asked.txt"),
    ("help_tidy.pl", "help_tidy_three.txt"),
]


def _lazy(domain: str, obs: str) -> LazyDdcModel:
    model = compile_for_sampling(domain, None, DdcOptions(observations=obs), "lazy").model
    assert isinstance(model, LazyDdcModel)
    return model


def _key(assignment: dict) -> frozenset:
    return frozenset((repr(k), repr(v), type(v).__name__) for k, v in assignment.items())


def assert_same_model(domain: str, obs: str, n_states: int, seed: int = 0) -> int:
    """The lazy model equals the grounded one at the root and at ``n_states`` sampled states."""
    grounded = compile_file(domain, None, DdcOptions(observations=obs)).model
    flat = build_flat(grounded, 10**6, {})
    lazy = _lazy(domain, obs)

    def assign(s: int) -> dict:
        return {v.name: x for v, x in zip(grounded.state_vars, flat.state_values(s)) if x is not UNDEF}

    flat_roots = {_key(assign(int(s))): p for s, p in zip(flat.init_ids, flat.init_probs)}
    lazy_roots = {_key(lazy.state(s)): p for s, p in lazy.roots()}
    assert flat_roots.keys() == lazy_roots.keys()
    assert all(abs(flat_roots[k] - lazy_roots[k]) < 1e-12 for k in flat_roots)
    labels = [grounded.action_label(a) for a in range(len(grounded.actions))]
    rng = np.random.default_rng(seed)
    states = sorted(set(rng.integers(0, flat.n_states, size=n_states).tolist()) | set(flat.init_ids.tolist()))
    pairs = 0
    for s in states:
        ls = lazy.state_id(assign(s))
        terminal, terminal_reward, actions, rewards = lazy.info(ls)
        where = flat.describe_state(s)
        assert terminal == bool(flat.terminal[s]), where
        if terminal:
            assert terminal_reward == pytest.approx(flat.terminal_reward[s], abs=1e-9), where
            continue
        lazy_r = {lazy.action_label(a): r for a, r in zip(actions, rewards)}
        flat_r = {labels[a]: flat.reward[a, s] for a in range(len(labels)) if flat.applicable[a, s]}
        assert lazy_r.keys() == flat_r.keys(), where
        for a, label in enumerate(labels):
            if not flat.applicable[a, s]:
                continue
            assert lazy_r[label] == pytest.approx(flat_r[label], abs=1e-9), (where, label)
            row = flat.P(a)[s]
            want: dict = {}
            for j, p in zip(row.indices, row.data):
                k = _key(assign(int(j)))
                want[k] = want.get(k, 0.0) + p
            got: dict = {}
            la = lazy.action_id(grounded.actions[a].label)
            for j, p in lazy.successors(ls, la):
                k = _key(lazy.state(j))
                got[k] = got.get(k, 0.0) + p
            assert got.keys() == want.keys(), (where, label)
            for k in want:
                assert got[k] == pytest.approx(want[k], abs=1e-9), (where, label)
                # the likelihood the planner asks for is the same number
            for j, p in lazy.successors(ls, la):
                assert lazy.likelihood(ls, la, j) == p
            pairs += 1
    return pairs


@pytest.mark.parametrize("domain,obs", SHIPPED, ids=[f"{d}-{o}" for d, o in SHIPPED])
def test_lazy_model_is_the_grounded_model_on_the_shipped_domains(domain, obs):
    n = 4 if domain.startswith("mission") else 8   # the mission's states have 6-10 actions each
    assert assert_same_model(os.path.join(DDC, domain), os.path.join(SCEN, obs), n_states=n) > 0


HYPE_DATA = os.path.join(HERE, "data", "ddc", "hype")
CONSTRUCTS = ["caller_bound", "interm_reward", "malformed", "next_fact", "recursion"]


@pytest.mark.parametrize("name", CONSTRUCTS)
def test_lazy_model_is_the_grounded_model_on_hypes_constructs(name):
    """Heads bound by callers, if-then-else, per-step rewards, h:t+1 := Body facts, recursion."""
    path = os.path.join(HYPE_DATA, name + ".pl")
    assert assert_same_model(path, os.path.join(HYPE_DATA, name + "_obs.txt"), n_states=20) > 0


def test_lazy_model_of_the_corridor_is_its_grounded_twin():
    """The refused program and its finite twin are one MDP: equal wherever the twin reaches."""
    twin = compile_file(TWIN, None, DdcOptions(observations=CORRIDOR_OBS)).model
    flat = build_flat(twin, 10**4, {})
    lazy = _lazy(CORRIDOR, CORRIDOR_OBS)
    for s in range(flat.n_states):
        assignment = {v.name: x for v, x in zip(twin.state_vars, flat.state_values(s)) if x is not UNDEF}
        ls = lazy.state_id(assignment)
        terminal, _r, actions, rewards = lazy.info(ls)
        assert terminal == bool(flat.terminal[s])
        for la, r in zip(actions, rewards):
            a = [str(x.label) for x in twin.actions].index(lazy.action_label(la))
            assert r == pytest.approx(flat.reward[a, s])
            row = flat.P(a)[s]
            want = {_key({"pos": flat.state_values(int(j))[0]}): p for j, p in zip(row.indices, row.data)}
            got = {_key(lazy.state(j)): p for j, p in lazy.successors(ls, la)}
            assert got == pytest.approx(want)


def test_the_grounder_refuses_the_corridor_and_auto_goes_lazy():
    options = DdcOptions(observations=CORRIDOR_OBS, max_ground_values=100)
    with pytest.raises(GroundingLimitError) as err:
        compile_file(CORRIDOR, None, options)
    assert err.value.location.line in (8, 9) and "pos" in err.value.message   # a clause that grows it
    compiled = compile_for_sampling(CORRIDOR, None, options, "auto")
    assert isinstance(compiled.model, LazyDdcModel)
    assert compiled.model.reason is not None and compiled.model.reason.location.line in (8, 9)
    assert any("planned on the lazy path" in n for n in compiled.notes)
    # value iteration needs the finite model: the limit, located at the clause that grows
    with pytest.raises(LimitError) as err:
        solve(get_backend("vi"), Problem(compiled.model), SolveSettings())
    assert "--backend vi needs a finite model" in err.value.message
    assert err.value.location.line in (8, 9)


def _hype(model, seed: int, episodes: int = 300):
    problem = Problem(model)
    return HypeBackend().solve(problem, SolveSettings(seed=seed, options=(("episodes", episodes),)))


def test_hype_plans_on_the_corridor_lazily_as_on_its_twin():
    """Same seeds: the same action, and Q within the spread of the estimates, as HYPE on the
    grounded twin; and the action value iteration finds on the twin."""
    lazy = _lazy(CORRIDOR, CORRIDOR_OBS)
    twin = compile_file(TWIN, None, DdcOptions(observations=CORRIDOR_OBS)).model
    vi = solve(get_backend("vi"), Problem(twin), SolveSettings())
    assert vi.action == "right"
    lazy_q, flat_q = [], []
    for seed in range(3):
        d_lazy, d_flat = _hype(lazy, seed), _hype(twin, seed)
        assert d_lazy.action == d_flat.action == "right"
        assert d_lazy.extra["mode"] == "lazy" and "lazy path" in d_lazy.extra["note"]
        lazy_q.append(d_lazy.q["right"])
        flat_q.append(d_flat.q["right"])
    spread = np.std(lazy_q + flat_q) + 0.5
    assert abs(np.mean(lazy_q) - np.mean(flat_q)) < 3 * spread
    assert abs(np.mean(lazy_q) - vi.q["right"]) < 2.0   # HYPE's optimism at 300 episodes: about +1


def _run(*args):
    result = CliRunner().invoke(cli, list(args), catch_exceptions=False)
    return result.exit_code, result.output


def test_cli_solves_and_simulates_the_corridor_on_the_lazy_path():
    code, out = _run("solve", CORRIDOR, "--observations", CORRIDOR_OBS, "--backend", "hype", "--seed", "0",
                     "--json")
    assert code == 0, out
    data = json.loads(out)
    assert data["action"] == "right" and data["mode"] == "lazy"
    code, out = _run("solve", CORRIDOR, "--observations", CORRIDOR_OBS)   # --backend vi
    assert code == 7
    assert "corridor.pl:" in out and "--backend vi needs a finite model" in out and "Traceback" not in out
    code, out = _run("simulate", CORRIDOR, "--observations", CORRIDOR_OBS, "--episodes", "200", "--seed", "1",
                     "--json")
    assert code == 0, out
    lazy_sim = json.loads(out)
    assert lazy_sim["path"] == "lazy" and lazy_sim["episodes"] == 200
    code, out = _run("simulate", TWIN, "--observations", CORRIDOR_OBS, "--episodes", "2000", "--seed", "1",
                     "--json")
    twin_sim = json.loads(out)
    # the random policy's mean return: the same MDP, within the standard errors
    assert abs(lazy_sim["mean_return"] - twin_sim["mean_return"]) < 4 * (lazy_sim["stderr"] + twin_sim["stderr"])
    code, out = _run("simulate", CORRIDOR, "--observations", CORRIDOR_OBS, "--policy", "vi")
    assert code == 7 and "simulate --policy vi needs a finite model" in out


def test_path_flags():
    code, out = _run("solve", TWIN, "--observations", CORRIDOR_OBS, "--path", "lazy")
    assert code == 5 and "needs a finite model" in out   # vi, and --path lazy grounds nothing
    code, out = _run("solve", TWIN, "--observations", CORRIDOR_OBS, "--path", "ground", "--json")
    assert code == 0 and json.loads(out)["action"] == "right"
    rddl = next(os.path.join(REPO, "domains", "rddl", f) for f in sorted(os.listdir(os.path.join(REPO, "domains",
                                                                                               "rddl")))
                if f.endswith(".rddl"))
    with pytest.raises(UsageError):
        compile_for_sampling(rddl, None, None, "lazy")
    code, out = _run("solve", CORRIDOR, "--observations", CORRIDOR_OBS, "--backend", "hype", "--hype-mode", "flat")
    assert code == 7 and "--hype-mode flat needs a finite model" in out


EXPECTED = json.load(open(os.path.join(SCEN, "expected.json")))["scenarios"]


def _case_decisions(case: str, seeds):
    """HYPE on the flat path and on the lazy path, seed by seed, with the exact solver's action."""
    entry = EXPECTED[case]
    domain, options = os.path.join(DDC, entry["domain"]), DdcOptions(observations=os.path.join(SCEN, case))
    grounded = compile_file(domain, None, options).model
    lazy = _lazy(domain, options.observations)
    vi_action = max(entry["q"], key=entry["q"].get)
    for seed in seeds:
        yield vi_action, _hype(grounded, seed), _hype(lazy, seed)


def _assert_same_decision(vi_action, flat, lazy):
    assert lazy.extra["mode"] == "lazy" and flat.extra["mode"] == "flat"
    assert lazy.action == flat.action == vi_action
    assert lazy.q.keys() == flat.q.keys()
    a = vi_action
    # the two kernels estimate the same Q (the flat one prices terminal successors exactly)
    tol = 3 * (lazy.extra["stderr"][a] + flat.extra["stderr"][a]) + 1.0
    assert abs(lazy.q[a] - flat.q[a]) < tol, (a, lazy.q[a], flat.q[a])


@pytest.mark.parametrize("case", ["wandering_4.json"])
def test_hype_decides_on_the_lazy_path_as_on_the_flat_path(case):
    for vi_action, flat, lazy in _case_decisions(case, seeds=(0, 1)):
        _assert_same_decision(vi_action, flat, lazy)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["wandering_2.txt", "mission_bed_2.txt", "mission_kitchen_4.json"])
def test_hype_decides_on_the_lazy_path_as_on_the_flat_path_on_the_clear_gap_cases(case):
    for vi_action, flat, lazy in _case_decisions(case, seeds=(0, 1)):
        _assert_same_decision(vi_action, flat, lazy)


WALK, WALK_OBS = os.path.join(LAZY, "walk.pl"), os.path.join(LAZY, "walk_obs.txt")


def test_a_continuous_state_is_sampled_and_its_likelihood_is_the_density():
    """p(s'|s,a) of a Gaussian step is the normal density of the sampled pose (scipy's),
    under the action that moved it and under the other action too."""
    from scipy import stats

    compiled = compile_for_sampling(WALK, None, DdcOptions(observations=WALK_OBS), "auto")
    model = compiled.model
    assert isinstance(model, LazyDdcModel) and "gaussian" in model.reason.message
    (root, p), = model.roots()
    assert p == 1.0 and model.state(root) == {"pose": 0.0}
    terminal, _r, actions, rewards = model.info(root)
    assert not terminal and [model.action_label(a) for a in actions] == ["right", "stay"] and rewards == [-1, -1]
    right, stay = actions
    assert model.successors(root, right) is None   # not enumerable
    rng = np.random.default_rng(3)
    poses = []
    for _ in range(400):
        s2 = model.sample(root, right, rng)
        x = model.state(s2)["pose"]
        poses.append(x)
        assert model.likelihood(root, right, s2) == pytest.approx(stats.norm(1.0, 0.5).pdf(x))
        assert model.likelihood(root, stay, s2) == pytest.approx(stats.norm(0.0, 0.5).pdf(x))
    assert abs(np.mean(poses) - 1.0) < 4 * 0.5 / np.sqrt(400)
    assert abs(np.var(poses) - 0.25) < 0.06
    # HYPE plans on it: walking right now reaches the goal a step sooner (staying loses about
    # 1 + 0.1 Q(right): 1.4)
    d = _hype(model, seed=0, episodes=100)
    assert d.action == "right" and d.q["right"] > d.q["stay"]
    code, out = _run("solve", WALK, "--observations", WALK_OBS)
    assert code == 5 and "walk.pl:4:1" in out and "--backend vi needs a finite model" in out


def test_uct_plans_on_the_corridor_lazily_and_solves_it_exactly():
    """Every step of the corridor is finite, so the lazy world's outcomes are exact and UCT's partial
    Bellman backups solve the tree: the root Q is value iteration's on the grounded twin (to 1e-9)."""
    lazy = _lazy(CORRIDOR, CORRIDOR_OBS)
    twin = compile_file(TWIN, None, DdcOptions(observations=CORRIDOR_OBS)).model
    vi = solve(get_backend("vi"), Problem(twin), SolveSettings())
    got = solve(get_backend("uct"), Problem(lazy), SolveSettings(seed=0, options=(("trials", 5000),)))
    assert got.extra["mode"] == "lazy" and "lazy path" in got.extra["note"]
    assert got.extra["solved"] and got.extra["trials"] < 5000
    assert got.action == vi.action == "right"
    assert set(got.q) == set(vi.q)
    for a, q in vi.q.items():
        assert got.q[a] == pytest.approx(q, abs=1e-9), a


def test_uct_on_a_continuous_walk_draws_its_outcomes_and_keeps_its_trial_budget():
    """A Gaussian step: outcomes are drawn (8, topped up as visits come), every trial is counted,
    the answer is an applicable action; `--uct-model flat` says it needs the finite model."""
    walk = _lazy(WALK, WALK_OBS)
    got = solve(get_backend("uct"), Problem(walk), SolveSettings(seed=3, options=(("trials", 60),)))
    assert got.extra["mode"] == "lazy" and not got.extra["solved"]
    assert got.extra["trials"] == 60 == sum(got.extra["visits"].values())
    assert got.action in ("right", "stay") and set(got.q) <= {"right", "stay"}
    again = solve(get_backend("uct"), Problem(_lazy(WALK, WALK_OBS)), SolveSettings(seed=3, options=(("trials", 60),)))
    assert (again.action, again.q) == (got.action, got.q)   # the same seed, the same decision
    with pytest.raises(SymbioError, match="needs a finite model"):
        solve(get_backend("uct"), Problem(walk), SolveSettings(options=(("uct_model", "flat"),)))


def test_evaluate_runs_the_closed_loop_on_the_lazy_path():
    """Every step a fresh decision at the state the episode reached (a rooted view of the one lazy model):
    UCT, whose outcomes are exact on the corridor, earns value iteration's V(s0) on the grounded twin within
    the episodes' standard error; HYPE and the random baseline run the same loop; the same seed gives the
    same episodes."""
    from symbio.backends.evaluate import evaluate
    from symbio.compiler.mdp.lazy import Rooted

    lazy = _lazy(CORRIDOR, CORRIDOR_OBS)
    twin = compile_file(TWIN, None, DdcOptions(observations=CORRIDOR_OBS)).model
    vi = solve(get_backend("vi"), Problem(twin), SolveSettings())
    uct = SolveSettings(seed=4, options=(("trials", 2000),))
    got = evaluate(lazy, "uct", 40, uct, 10**6)
    assert got.optimum is None and "not grounded" in got.notes[0]
    assert all(ep[0] == "right" for ep in got.actions)   # VI's action at the start, every episode
    assert abs(got.mean - vi.value) < 4 * got.stderr + 1e-9
    assert got.random_mean is not None and got.random_mean < got.mean - 10
    again = evaluate(lazy, "uct", 40, uct, 10**6, with_optimum=False)
    assert again.returns == got.returns and again.actions == got.actions
    hype = evaluate(lazy, "hype", 2, SolveSettings(seed=1, options=(("episodes", 100),)), 10**6, with_optimum=False)
    assert len(hype.returns) == 2 and all(len(a) >= 1 for a in hype.actions)
    # the rooted view answers for its state and is the model for everything else
    s = lazy.roots()[0][0]
    view = Rooted(lazy, s)
    assert view.roots() == [(s, 1.0)] and view.info(s) == lazy.info(s) and Rooted(view, s).base is lazy
    with pytest.raises(AttributeError):
        view.horizon = 3


def test_cli_evaluate_on_the_lazy_path_and_vi_refused():
    code, out = _run("evaluate", CORRIDOR, "--observations", CORRIDOR_OBS, "--backend", "uct", "--trials", "500",
                     "--episodes", "3", "--seed", "0", "--json")
    assert code == 0, out
    data = json.loads(out)
    assert data["optimum"] is None and data["episodes"] == 3 and data["random_mean"] is not None
    code, out = _run("evaluate", CORRIDOR, "--observations", CORRIDOR_OBS, "--episodes", "3")   # --backend vi
    assert code == 7 and "corridor.pl:" in out and "--backend vi needs a finite model" in out
    assert "symbio evaluate plan on it lazily" in out and "Traceback" not in out


@pytest.mark.parametrize("path", ["flat", "factored", "lazy"])
def test_storing_auto_is_hypes_max_wherever_no_value_is_drawn(path):
    """HYPE's default ``storing=auto`` is ``max`` bit for bit on a finite model -- on the flat and the
    factored kernel, and on the lazy path where every successor distribution enumerates (its sweeps,
    root floor and propagated errors start only with a continuous draw)."""
    entry = EXPECTED["wandering_2.txt"]
    domain, options = os.path.join(DDC, entry["domain"]), DdcOptions(observations=os.path.join(SCEN, "wandering_2.txt"))
    model = _lazy(domain, options.observations) if path == "lazy" else compile_file(domain, None, options).model
    mode = (("mode", "factored"),) if path == "factored" else ()
    out = {}
    for storing in ("auto", "max"):
        settings = SolveSettings(seed=4, options=(("episodes", 120), ("storing", storing), ("engine", "python")) + mode)
        out[storing] = HypeBackend().solve(Problem(model), settings)
    auto, hype_max = out["auto"], out["max"]
    assert auto.extra["mode"] == path and auto.extra["parameters"]["storing"] == "auto"
    assert auto.action == hype_max.action and auto.q == hype_max.q and auto.extra["stderr"] == hype_max.extra["stderr"]
