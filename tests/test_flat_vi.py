"""The flat model and value iteration on models worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from symbio.backends.value_iteration import discounted, finite_horizon
from symbio.compiler.mdp.flatten import build_flat
from symbio.errors import LimitError
from symbio.testing import random_model, service_robot

from models import corridor


def test_corridor_transitions_and_masks():
    flat = build_flat(corridor(p_move=0.8))
    labels = [flat.model.state_vars[0].domain[k] for k in flat.states[:, 0]]
    assert labels == ["a", "b", "goal"]  # BFS order from the initial state
    a, b, goal = 0, 1, 2
    move = flat.P(0).toarray()
    assert move[a].tolist() == pytest.approx([0.2, 0.8, 0.0])
    assert move[b].tolist() == pytest.approx([0.0, 0.2, 0.8])
    assert move[goal].sum() == 0  # terminal: no action
    wait = flat.P(1).toarray()
    assert wait[a].tolist() == [1.0, 0.0, 0.0]  # the frame axiom keeps pos
    assert flat.terminal.tolist() == [False, False, True]
    assert flat.terminal_reward[goal] == 10.0
    assert flat.reward[:, a].tolist() == [-1.0, -2.0]
    assert flat.applicable[:, goal].tolist() == [False, False]
    # the generated default applied for wait in a and b only
    assert flat.default_hits[1, 0] == 2 and flat.default_hits[0, 0] == 0


def test_finite_horizon_values_by_hand():
    flat = build_flat(corridor(p_move=0.8))
    r = finite_horizon(flat, horizon=2, discount=1.0)
    # V1(b) = -1 (act, then the horizon ends); V1(a) = -1; V1(goal) = 10
    # V2(b) = -1 + 0.8*10 + 0.2*(-1) = 6.8 ; V2(a) = -1 + 0.8*V1(b) + 0.2*V1(a) = -2
    assert r.values.tolist() == pytest.approx([-2.0, 6.8, 10.0])
    assert r.q_root.tolist() == pytest.approx([-2.0, -3.0])
    assert r.action == 0
    assert r.policy.shape == (2, 3)


def test_discounted_fixed_point_by_hand():
    flat = build_flat(corridor(p_move=0.8, horizon=None, discount=0.9))
    r = discounted(flat, 0.9, eps=1e-13)
    vb = (-1 + 0.9 * 0.8 * 10) / (1 - 0.9 * 0.2)
    va = (-1 + 0.9 * 0.8 * vb) / (1 - 0.9 * 0.2)
    assert r.values[:2].tolist() == pytest.approx([va, vb], abs=1e-10)
    assert r.residual < 1e-13


def test_ties_go_to_the_earlier_action():
    flat = build_flat(corridor(p_move=0.0))  # move never works: both actions only cost
    r = finite_horizon(flat, horizon=3, discount=1.0)
    assert r.action == 0  # move (-1) beats wait (-2)
    flat.reward[:] = -1.0  # now they tie exactly
    r = finite_horizon(flat, horizon=3, discount=1.0)
    assert r.action == 0


def test_max_states_guard_stops_with_a_clear_message():
    with pytest.raises(LimitError, match="more than 10 reachable states"):
        build_flat(random_model(200, 2, 3, seed=1), max_states=10)


def test_flat_matches_a_direct_construction():
    m = random_model(40, 3, 4, seed=7, inapplicable_fraction=0.3, terminal_fraction=0.1)
    flat = build_flat(m)
    # every applicable row is a distribution; inapplicable and terminal rows are empty
    sums = np.asarray(flat.transitions.sum(axis=1)).ravel().reshape(flat.n_actions, flat.n_states)
    assert np.allclose(sums[flat.applicable], 1.0)
    assert np.all(sums[~flat.applicable] == 0)


@pytest.mark.parametrize("make", [lambda: random_model(300, 4, 5, seed=3, terminal_fraction=0.1),
                                  lambda: service_robot(6, 4, 3)], ids=["random", "service_robot"])
def test_the_sorted_state_index_builds_what_the_dense_table_builds(make, monkeypatch):
    """States are ids by a table indexed by their packed key while the domains' product is small, else by a
    sorted key table (binary search): both give the same flat model, array for array."""
    from symbio.compiler.mdp import flatten

    model = make()
    dense = build_flat(model, use_kernel=False)
    monkeypatch.setattr(flatten, "_DENSE_KEYS", 0)
    assert not flatten._StateIndex(flatten._KeyCodec([3, 4]), 2).dense
    sorted_ = build_flat(model, use_kernel=False)
    for name in ("states", "reward", "applicable", "terminal", "terminal_reward", "init_ids", "init_probs",
                 "default_hits"):
        assert np.array_equal(getattr(dense, name), getattr(sorted_, name)), name
    for name in ("indptr", "indices", "data"):
        a, b = getattr(dense.transitions, name), getattr(sorted_.transitions, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
    assert dense.n_states > 50 and dense.transitions.nnz > dense.n_states
