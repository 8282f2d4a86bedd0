"""Value iteration against two peers on the same models: Storm (stormpy) and pymdptoolbox.

The models are IR models (``symbio.testing.random_model``) with terminal
states and inapplicable actions, sent through JSON and the flat builder, so
the whole pipeline is checked, not only the solver. The peers see the flat
model through ``symbio.peers``' embedding (terminal pay-out into a sink; no
choice, or a prohibitive penalty, for an inapplicable action).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from symbio import peers
from symbio.backends.value_iteration import discounted, finite_horizon
from symbio.compiler.ir import json_form as ir_json
from symbio.compiler.mdp.flatten import build_flat
from symbio.testing import random_flat, random_model

from models import corridor

STORM_TOL = 1e-6     # the bound for Storm's Rmax=? [C<=H]
TOOLBOX_TOL = 1e-8   # the bound for pymdptoolbox

# (states, actions, successors, terminal fraction, inapplicable fraction, seed)
CASES = {
    "small": (60, 3, 3, 0.10, 0.30, 1),
    "medium": (800, 4, 4, 0.05, 0.25, 2),
    "large": (3000, 4, 3, 0.03, 0.20, 3),
}


def _through_json(model):
    return ir_json.loads(ir_json.dumps(model))


@functools.lru_cache(maxsize=None)
def flat_case(name: str):
    """A random IR model run through JSON and the flat builder (built once per test run)."""
    n, A, succ, term, inapp, seed = CASES[name]
    flat = build_flat(_through_json(random_model(n, A, succ, seed=seed, terminal_fraction=term,
                                                 inapplicable_fraction=inapp)))
    assert flat.terminal.any() and not flat.applicable[:, ~flat.terminal].all()  # both features present
    return flat


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    return request.param, flat_case(request.param)


@pytest.fixture(scope="module")
def storm_model(case):
    return peers.to_storm(case[1])


@pytest.fixture(scope="module")
def toolbox_arrays(case):
    return peers.to_mdptoolbox(case[1])


# --- the embedding and Storm's import ----------------------------------------------


def _storm_rows(mdp) -> dict:
    """Storm's transition matrix as {(choice, target): probability}."""
    m = mdp.transition_matrix
    return {(row, e.column): e.value for row in range(m.nr_rows) for e in m.get_row(row)}


def test_umb_archive_and_matrix_builder_give_the_same_storm_model():
    flat = random_flat(120, 4, 3, seed=5, terminal_fraction=0.1, inapplicable_fraction=0.4)
    umb = peers.to_storm(flat, "umb").mdp
    built = peers.to_storm(flat, "builder").mdp
    assert (umb.nr_states, umb.nr_choices, umb.nr_transitions) == (built.nr_states, built.nr_choices,
                                                                   built.nr_transitions)
    assert umb.nr_states == flat.n_states + 1
    assert umb.nr_choices == flat.applicable.sum() + flat.terminal.sum() + 1
    assert _storm_rows(umb) == _storm_rows(built)  # exact doubles, same rows
    assert list(umb.nondeterministic_choice_indices) == list(built.nondeterministic_choice_indices)
    r_umb = umb.get_reward_model("reward").state_action_rewards
    r_built = built.get_reward_model("reward").state_action_rewards
    assert list(r_umb) == list(r_built)
    assert list(umb.initial_states) == list(built.initial_states) == [0]
    for s in range(flat.n_states):  # row groups: one per applicable action, or the pay-out
        want = max(int(flat.applicable[:, s].sum()), 1)
        assert umb.get_nr_available_actions(s) == built.get_nr_available_actions(s) == want


def test_embedding_routes_terminal_states_through_the_sink():
    flat = random_flat(50, 3, 2, seed=9, terminal_fraction=0.3, inapplicable_fraction=0.3)
    emb = peers.embed(flat)
    sink = emb.sink
    for s in np.flatnonzero(flat.terminal):
        lo, hi = emb.state_choices[s], emb.state_choices[s + 1]
        assert hi - lo == 1 and emb.choice_action[lo] == peers.NO_ACTION
        assert emb.choices[lo].toarray().ravel().tolist() == [0.0] * sink + [1.0]
        assert emb.reward[lo] == flat.terminal_reward[s]
    lo = emb.state_choices[sink]
    assert emb.choices[lo].toarray().ravel()[sink] == 1.0 and emb.reward[lo] == 0.0
    for s in np.flatnonzero(~flat.terminal):
        lo, hi = emb.state_choices[s], emb.state_choices[s + 1]
        assert emb.choice_action[lo:hi].tolist() == np.flatnonzero(flat.applicable[:, s]).tolist()
        for c, a in zip(range(lo, hi), emb.choice_action[lo:hi]):
            got = emb.choices[c].toarray().ravel()[:sink]
            assert np.array_equal(got, flat.P(a)[s].toarray().ravel())
            assert emb.reward[c] == flat.reward[a, s]


# --- Storm: expected total reward over the horizon ---------------------------------


@pytest.mark.parametrize("horizon", [1, 3, 25])
def test_finite_horizon_matches_storm_in_every_state(case, storm_model, horizon):
    _, flat = case
    ours = finite_horizon(flat, horizon, discount=1.0)
    storm = peers.storm_cumulative_reward(storm_model, horizon)
    np.testing.assert_allclose(ours.values, storm.values, rtol=0, atol=STORM_TOL)
    assert ours.root_value == pytest.approx(storm.values[flat.init_ids[0]], abs=STORM_TOL)
    assert np.all(ours.values[flat.terminal] == flat.terminal_reward[flat.terminal])


def test_hand_model_matches_storm():
    flat = build_flat(corridor(p_move=0.8))
    storm = peers.storm_cumulative_reward(flat, 2)
    np.testing.assert_allclose(storm.values, [-2.0, 6.8, 10.0], atol=1e-12)  # the values worked out by hand
    np.testing.assert_allclose(finite_horizon(flat, 2).values, storm.values, atol=STORM_TOL)


def test_larger_flat_model_matches_storm():
    flat = random_flat(20_000, 6, 4, seed=11, terminal_fraction=0.02, inapplicable_fraction=0.3)
    storm = peers.storm_cumulative_reward(flat, 15)
    np.testing.assert_allclose(finite_horizon(flat, 15, keep_policy=False).values, storm.values,
                               rtol=0, atol=STORM_TOL)


# --- pymdptoolbox: backward induction and policy iteration -------------------------


@pytest.mark.parametrize("discount", [1.0, 0.9])
@pytest.mark.parametrize("horizon", [1, 4, 12])
def test_finite_horizon_matches_mdptoolbox(case, toolbox_arrays, horizon, discount):
    _, flat = case
    ours = finite_horizon(flat, horizon, discount)
    values, policy = peers.mdptoolbox_finite_horizon(flat, horizon, discount, toolbox_arrays)
    np.testing.assert_allclose(ours.values, values, rtol=0, atol=TOOLBOX_TOL)
    live = ~flat.terminal  # a terminal state has no action to compare
    assert np.array_equal(ours.policy[:, live], policy[:, live])


@pytest.mark.parametrize("name", ["small", "medium", pytest.param("large", marks=pytest.mark.slow)])
def test_discounted_matches_mdptoolbox_policy_iteration(name):
    # policy iteration solves a dense linear system per step: several seconds at 3000 states
    flat = flat_case(name)
    ours = discounted(flat, 0.95, eps=1e-12)
    theirs = peers.mdptoolbox_discounted(flat, 0.95)
    np.testing.assert_allclose(ours.values, theirs.values, rtol=0, atol=TOOLBOX_TOL)


def test_mdptoolbox_never_takes_an_inapplicable_action(case, toolbox_arrays):
    _, flat = case
    _, policy = peers.mdptoolbox_finite_horizon(flat, 6, 1.0, toolbox_arrays)
    live = np.flatnonzero(~flat.terminal)
    assert flat.applicable[policy[:, live], live].all()
