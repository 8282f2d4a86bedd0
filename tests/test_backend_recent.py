"""A backend session keeps its few most recent models: a model that comes back is not enumerated again."""

import os

import pytest

import symbio.backends as backends
from symbio.backends import Problem, get_backend, settings_for, solve
from symbio.backends.recent import Recent
from symbio.compiler import DdcOptions, compile_file

DDC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "domains", "ddc")


def model(domain, obs):
    return compile_file(os.path.join(DDC, domain), None,
                        DdcOptions(observations=os.path.join(DDC, "scenarios", obs))).model


@pytest.fixture
def builds(monkeypatch):
    calls = []
    inner = backends.build_flat

    def counting(*args, **kwargs):
        calls.append(1)
        return inner(*args, **kwargs)

    monkeypatch.setattr(backends, "build_flat", counting)
    return calls


@pytest.mark.parametrize("name, options", [("vi", {}), ("hype", {"episodes": 30, "seed": 0})])
def test_a_model_that_comes_back_is_not_enumerated_again(builds, name, options):
    mission, wandering = model("mission.pl", "mission_kitchen_1.pl"), model("wandering.pl", "wandering_1.pl")
    backend = type(get_backend(name))()
    settings = settings_for(backend, **options)
    first = solve(backend, Problem(mission), settings)
    solve(backend, Problem(wandering), settings)
    again = solve(backend, Problem(mission), settings)
    assert len(builds) == 2
    assert set(again.q) == set(first.q)
    if name == "vi":  # exact: the same answer, by one backup from the kept values
        assert again.action == first.action and again.q == first.q and again.extra["reused"]


def test_recent_keeps_the_most_recent_and_finds_by_equality():
    r = Recent(2)
    r.put(("a",), 1)
    r.put(("b",), 2)
    assert r.find(("a",)) == 1          # an equal key, not the same object; now the most recent
    r.put(("c",), 3)                     # ("b",) was the least recent
    assert r.find(("b",)) is None and r.find(("a",)) == 1 and r.find(("c",)) == 3
    assert r.find(("c",), accept=lambda v: v > 5) is None
    r.put(("c",), 4)
    assert len(r) == 2 and r.find(("c",)) == 4
