"""The factored sampler agrees with the flat model it never enumerates."""

from __future__ import annotations

import os

import numpy as np
import pytest

from symbio.compiler.mdp.sampler import FactoredSampler
from symbio.compiler.mdp.flatten import build_flat
from symbio.testing import random_model

from models import corridor

DDC = os.path.join(os.path.dirname(__file__), "..", "domains", "ddc")


def _pairs(flat):
    a_idx, s_idx = np.nonzero(flat.applicable)
    return s_idx, a_idx


def test_likelihood_equals_the_flat_transition_table():
    model = random_model(60, 3, 4, seed=11, terminal_fraction=0.1, inapplicable_fraction=0.3)
    flat = build_flat(model)
    sampler = FactoredSampler(model)
    s, a = _pairs(flat)
    P = flat.transitions.tocsr()
    for t in range(flat.n_states):
        lik = sampler.likelihood(flat.states[s], a, np.repeat(flat.states[t : t + 1], s.size, axis=0))
        expected = np.asarray(P[a * flat.n_states + s, t].todense()).ravel()
        assert np.allclose(lik, expected, atol=1e-12)


def test_sampled_frequencies_match_the_transition_table():
    model = corridor(p_move=0.7)
    flat = build_flat(model)
    sampler = FactoredSampler(model)
    rng = np.random.default_rng(0)
    n = 40_000
    start = np.zeros((n, 1), dtype=np.int64)  # pos = a
    nxt, rew = sampler.step(start, np.zeros(n, dtype=np.int64), rng)
    frac_b = np.mean(nxt[:, 0] == 1)
    # 4 sigma of a binomial proportion
    assert abs(frac_b - 0.7) < 4 * np.sqrt(0.7 * 0.3 / n)
    assert np.all(rew == -1.0)
    assert flat.lookup(nxt).tolist()[:5] == [int(x) for x in nxt[:5, 0]]


def test_masks_match_the_flat_model():
    model = random_model(50, 4, 3, seed=5, terminal_fraction=0.2, inapplicable_fraction=0.4)
    flat = build_flat(model)
    sampler = FactoredSampler(model)
    assert np.array_equal(sampler.terminal(flat.states), flat.terminal)
    live = ~flat.terminal
    assert np.array_equal(sampler.applicable(flat.states)[live], flat.applicable.T[live])
    assert np.allclose(sampler.terminal_reward(flat.states)[flat.terminal], flat.terminal_reward[flat.terminal])
    assert np.array_equal(flat.lookup(flat.states), np.arange(flat.n_states))
    assert flat.lookup(np.array([[10_000]])).tolist() == [-1]


def _outcome_map(r, k, p):
    out = {}
    for key in zip(r.tolist(), k.tolist()):
        out[key] = out.get(key, 0.0)
    for row, idx, prob in zip(r.tolist(), k.tolist(), p.tolist()):
        out[(row, idx)] += prob
    return {key: v for key, v in out.items() if v > 0}


@pytest.mark.parametrize("source", ["ddc:mission", "ddc:wandering", "rddl:IPPC2014/CrossingTraffic",
                                    "rddl:IPPC2018/ChromaticDice", "rddl:IPPC2011/SysAdmin"])
def test_tabulated_and_memoised_cpds_give_the_decision_lists_outcomes(source, monkeypatch):
    """A CPD's table (built up front, or filled as rows meet it) answers as its rules would."""
    from symbio.compiler import DdcOptions, compile_file
    from symbio.compiler.mdp import evaluate

    kind, name = source.split(":")
    if kind == "ddc":
        obs = {"mission": "mission_kitchen_1.pl", "wandering": "wandering_1.pl"}[name]
        model = compile_file(os.path.join(DDC, name + ".pl"), None,
                             DdcOptions(observations=os.path.join(DDC, "scenarios", obs))).model
    else:
        from test_rddl_corpus import instance

        model = compile_file(*instance(name, 1)).model
    seen = {"table": 0, "memo": 0}
    tabulated = evaluate.CPDEvaluator.outcomes

    def checked(self, batch):
        cpt = self.cpt
        got = tabulated(self, batch)
        if cpt is not None and self.cpt is not None:
            before = self.default_rows
            want = self._direct(batch)
            self.default_rows = before
            a, b = _outcome_map(*got), _outcome_map(*want)
            assert a.keys() == b.keys(), (str(self.table.var), self.layer)
            assert all(abs(a[x] - b[x]) < 1e-12 for x in a)
            seen["memo" if cpt.lazy else "table"] += 1
        return got

    monkeypatch.setattr(evaluate.CPDEvaluator, "outcomes", checked)
    sampler = FactoredSampler(model)
    rng = np.random.default_rng(0)
    states = sampler.initial(200, rng)
    for _ in range(8):  # random applicable actions; ended episodes restart
        app = sampler.applicable(states)
        acts = np.array([rng.choice(np.flatnonzero(row)) for row in app])
        states, _ = sampler.step(states, acts, rng)
        done = sampler.terminal(states)
        states[done] = sampler.initial(int(done.sum()), rng)
    assert seen["table"] + seen["memo"] > 0



def _several_variables():
    from symbio.testing import service_robot

    from test_hype_models import MISSION_STATES, mission_model

    return [mission_model(**MISSION_STATES["kitchen step 2"]), service_robot(4, 3, 3),
            random_model(40, 3, 4, seed=3, terminal_fraction=0.1, inapplicable_fraction=0.3)]


@pytest.mark.parametrize("case", [0, 1, 2], ids=["mission", "service robot", "random"])
def test_one_states_step_is_the_batched_steps_row_and_draws(case):
    """``step_one`` (HYPE's successor sampling, on the kernel's single-state entry where there is one) draws
    what ``step`` draws for a one-row batch, gives its successor, and leaves the generator where it does."""
    from symbio.compiler.mdp.kernel import search_kernel

    model = _several_variables()[case]
    flat = build_flat(model)
    s_idx, a_idx = _pairs(flat)
    pick = np.random.default_rng(case).choice(s_idx.size, size=min(300, s_idx.size), replace=False)
    batched = FactoredSampler(model)  # (the interpreter's)
    one = FactoredSampler(model)
    kernel = search_kernel(model)
    if kernel is None:
        pytest.skip("no compiled kernel on this machine")
    one.attach_kernel(kernel)
    r1, r2 = np.random.default_rng(case), np.random.default_rng(case)
    for i in pick:
        state = flat.states[s_idx[i]]
        got = one.step_one(state, int(a_idx[i]), r1)
        want, _ = batched.step(state[None, :], np.array([a_idx[i]]), r2)
        assert np.array_equal(got, want[0])
    assert r1.bit_generator.state == r2.bit_generator.state
