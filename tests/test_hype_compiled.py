"""HYPE's compiled episode loop (numba) against the interpreted one: the same decisions, to the last bit.

The interpreted loop is the reference; the compiled one must make the same
draws in the same order and form every sum in numpy's order, so a seeded
decision gives the same action, greedy counts and Q values, and the store
it leaves behind (rings and per-state sums) is the same array for array.
"""

import os

import numpy as np
import pytest

from symbio.compiler import DdcOptions, compile_file

numba = pytest.importorskip("numba")

from symbio.backends import Problem  # noqa: E402
from symbio.backends.hype_mc import HypeParams, HypePlanner, compiled  # noqa: E402
from symbio.backends.hype_mc.kernels import flat_kernel  # noqa: E402
from symbio.errors import UsageError  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
DDC = os.path.join(os.path.dirname(HERE), "domains", "ddc")
CASES = {
    "mission": ("mission.pl", "mission_kitchen_1.pl"),
    "wandering": ("wandering.pl", "wandering_1.pl"),
}
_KERNELS = {}


def kernel_of(case):
    if case not in _KERNELS:
        domain, obs = CASES[case]
        c = compile_file(os.path.join(DDC, domain), None,
                         DdcOptions(observations=os.path.join(DDC, "scenarios", obs)))
        _KERNELS[case] = (c.model, flat_kernel(Problem(c.model).flat_model(100_000)))
    return _KERNELS[case]


def plan_both(case, roots=None, probs=None, decisions=1, **settings):
    """Each engine's planner over ``decisions`` consecutive roots (each the previous root's sampled successor)."""
    model, k = kernel_of(case)
    if roots is None:
        roots, probs = k.roots()
    out = {}
    for engine in ("python", "numba"):
        params = HypeParams(engine=engine, **settings)
        planner = HypePlanner(k, params, model.max_value)
        results, r = [], (roots, probs)
        for _ in range(decisions):
            res = planner.plan(r[0], r[1], params)
            results.append(res)
            # the next root: a successor the store holds at the top level (so the samples move up)
            top = planner.store.level(params.depth)
            nxt = [int(s) for s in top.dst[: top.size] if not k.info(int(s)).terminal]
            if not nxt:
                break
            r = ([nxt[0]], np.ones(1))
        out[engine] = (results, planner.store)
    return out


def assert_same(out):
    (rp, sp), (rn, sn) = out["python"], out["numba"]
    assert len(rp) == len(rn)
    for a, b in zip(rp, rn):
        assert a.action == b.action
        assert a.q == b.q  # bit for bit
        assert a.greedy_counts == b.greedy_counts and list(a.greedy_counts) == list(b.greedy_counts)
        assert a.episodes == b.episodes and a.reused_samples == b.reused_samples
    for name in ("src", "dst", "act", "value", "episode", "g", "count"):
        assert np.array_equal(getattr(sp, name), getattr(sn, name)), name
    assert sp.e0 == sn.e0 and sp.episodes == sn.episodes
    for x, y in zip(sp.weights.sums(), sn.weights.sums()):
        assert np.array_equal(x, y)


@pytest.mark.parametrize("n", [1, 2, 7, 8, 9, 16, 17, 127, 128, 129, 130, 300, 1000, 4099])
def test_segment_sums_are_numpys(n):
    x = np.random.default_rng(n).standard_normal(n) * 1e3
    at = np.zeros(1, np.int64)
    assert compiled._segment_sum(x, n) == np.add.reduceat(x, at)[0]
    wide = np.ascontiguousarray(np.stack([x, -x, 2 * x], axis=1))
    assert compiled._segment_sum(x, n) == np.add.reduceat(wide, at, axis=0)[0, 0]


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("seed", [0, 1])
def test_case_study_decisions_are_identical(case, seed):
    assert_same(plan_both(case, episodes=300, depth=10, seed=seed))


@pytest.mark.parametrize("storing", ["max", "return", "bellman"])
@pytest.mark.parametrize("unseen", ["renormalise", "explore", "optimistic"])
def test_every_storing_and_unseen_mode(storing, unseen):
    assert_same(plan_both("mission", episodes=80, depth=6, seed=3, storing=storing, unseen=unseen))


def test_a_session_of_decisions_moves_the_samples_up_identically():
    out = plan_both("mission", decisions=4, episodes=120, depth=8, seed=5, previous_episodes=40)
    assert any(r.reused_samples for r in out["python"][0][1:])  # the shift ran
    assert_same(out)


def test_ring_eviction_and_the_growth_restart():
    # decay 0.9: the age factors pass 1e200 after ~200 episodes and restart; a ring of 7 wraps often
    assert_same(plan_both("wandering", episodes=260, depth=5, seed=2, decay=0.9, previous_episodes=7))


def test_several_roots():
    model, k = kernel_of("mission")
    roots = [int(s) for s in np.flatnonzero(~k.flat.terminal)[:3]]
    assert_same(plan_both("mission", roots=roots, probs=np.array([0.5, 0.3, 0.2]), episodes=90, depth=6, seed=4))


def test_a_deadline_stops_between_episodes():
    out = plan_both("mission", episodes=50_000, depth=10, seed=0, deadline=0.3)
    res = out["numba"][0][0]
    assert res.deadline_hit and 1 <= res.episodes < 50_000


def test_engine_numba_without_numba_is_a_usage_error(monkeypatch):
    model, k = kernel_of("wandering")
    monkeypatch.setattr(compiled, "_NUMBA", [False])
    monkeypatch.setattr(compiled, "_WARM", [False])
    params = HypeParams(engine="numba", episodes=5, seed=0)
    with pytest.raises(UsageError, match=r"symbio\[fast\]"):
        HypePlanner(k, params, model.max_value).plan(*k.roots(), params)


def test_the_first_compile_is_announced_and_a_cached_one_is_not(tmp_path, monkeypatch, capsys):
    from symbio.backends.hype_mc import HypeBackend

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compiled, "_WARM", [False])
    monkeypatch.setattr(compiled, "warm", lambda: True)  # the note only: no 20-90 s compile here
    assert not compiled.cached()
    HypeBackend().warm_up()
    assert "compiling HYPE's episode loop" in capsys.readouterr().err
    (tmp_path / "hype_mc").mkdir()
    (tmp_path / "hype_mc" / "compiled.run_episodes-313.py311.nbi").write_bytes(b"")
    assert compiled.cached()
    HypeBackend().warm_up()
    assert capsys.readouterr().err == ""


def test_episodes_run_in_calls_of_bounded_size_with_the_same_stream(monkeypatch):
    from symbio.backends.hype_mc import planner

    monkeypatch.setattr(planner, "EPISODES_PER_CALL", 7)  # 60 episodes: 9 calls, the uniforms refilled between
    assert_same(plan_both("mission", episodes=60, depth=6, seed=8))
