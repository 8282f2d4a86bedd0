"""Peer solvers on symbio's flat models: Storm (through stormpy) and pymdptoolbox.

Tests and benchmarks check symbio's value iteration against these on the same
models, so the conversions live here, once. Both peers import lazily: neither
is a runtime dependency of symbio (they are in the ``test`` extra).

The peers know neither terminal states nor applicability, so a flat model is
first *embedded* into a plain MDP with one extra absorbing ``sink`` state
(:func:`embed`):

* every applicable (state, action) pair becomes one choice of its state, with
  that pair's transition row and expected reward;
* a terminal state gets a single choice that pays its terminal reward and
  moves to the sink; the sink loops on itself with reward 0.

Then a terminal state is worth its terminal reward once (when a step remains)
and nothing more, exactly symbio's semantics. For Storm the choices form the
row groups of an MDP; pymdptoolbox has a fixed action set, so there a missing
choice becomes a move to the sink under a penalty no optimal policy can take
(:func:`to_mdptoolbox`).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tarfile
import tempfile
import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .compiler.mdp.flatten import FlatModel

#: ``Embedding.choice_action`` of a terminal state's pay-out and of the sink's loop
NO_ACTION = -1


@dataclass(frozen=True, eq=False)
class Embedding:
    """A flat model as a choice-per-row MDP with an absorbing sink (the peers' view).

    States are the flat model's states in order, then the sink (``n_states - 1``).
    Choices are ordered state-major (a state's choices are contiguous, actions
    ascending); ``choices`` is a (choices, states) CSR matrix of transition rows.
    """

    n_states: int                 # flat states + 1 (the sink)
    state_choices: np.ndarray     # (n_states + 1,) offsets into the choices
    choice_action: np.ndarray     # (choices,) action index, or NO_ACTION
    choices: sp.csr_matrix        # (choices, n_states) transition rows
    reward: np.ndarray            # (choices,) expected reward of each choice
    initial: np.ndarray           # initial state ids

    @property
    def sink(self) -> int:
        return self.n_states - 1

    @property
    def n_choices(self) -> int:
        return self.choice_action.size


def embed(flat: FlatModel) -> Embedding:
    """Embed ``flat`` as a plain MDP with a sink (see the module docstring)."""
    n, A = flat.n_states, flat.n_actions
    sink = n
    # state-major order of the applicable pairs; terminal states have none
    state_of, action_of = np.nonzero(flat.applicable.T)
    special = np.flatnonzero(flat.terminal)
    # one choice per applicable pair, one per terminal state, one for the sink
    choice_state = np.concatenate([state_of, special, [sink]])
    choice_action = np.concatenate([action_of, np.full(special.size + 1, NO_ACTION)])
    order = np.argsort(choice_state, kind="stable")  # terminal states have no other choice
    choice_state, choice_action = choice_state[order], choice_action[order]
    # rows of the stacked matrix, with one extra row (index A*n) that moves to the sink
    P = flat.transitions
    index_dtype = np.int64 if max(A * n, P.nnz) + 1 >= 2**31 - 1 else P.indices.dtype
    extended = sp.csr_matrix(
        (
            np.concatenate([P.data, np.ones(1)]),
            np.concatenate([P.indices.astype(index_dtype, copy=False), np.array([sink], index_dtype)]),
            np.concatenate([P.indptr.astype(index_dtype, copy=False), np.array([P.nnz + 1], index_dtype)]),
        ),
        shape=(A * n + 1, n + 1),
    )
    rows = np.where(choice_action >= 0, choice_action.astype(np.int64) * n + choice_state, A * n)
    choices = extended[rows]  # scipy's C++ row gather
    reward = np.zeros(choice_action.size)
    real = choice_action >= 0
    reward[real] = flat.reward[choice_action[real], choice_state[real]]
    is_term = ~real & (choice_state < n)
    reward[is_term] = flat.terminal_reward[choice_state[is_term]]
    state_choices = np.zeros(n + 2, dtype=np.int64)
    np.cumsum(np.bincount(choice_state, minlength=n + 1), out=state_choices[1:])
    return Embedding(n + 1, state_choices, choice_action, choices, reward, np.asarray(flat.init_ids))


# --- Storm -------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StormModel:
    """A stormpy sparse MDP built from a flat model (with the sink last)."""

    mdp: object            # stormpy SparseMdp (double)
    n_flat_states: int
    build_time_s: float    # embedding, file writing and Storm's import


@dataclass(frozen=True, eq=False)
class PeerValues:
    """Values a peer computed for the flat model's states (sink dropped)."""

    values: np.ndarray     # (n,) value of every flat state
    time_s: float          # the solve only (model checking), not model building


def to_storm(flat: FlatModel, method: str = "umb") -> StormModel:
    """Build the Storm MDP of ``flat`` (one choice per applicable action, plus the sink).

    ``method="umb"`` writes Storm's binary UMB archive straight from the numpy
    arrays and imports it: no per-entry Python work and exact doubles. For
    10^6 states and 5*10^7 transitions that is about 12-17 s here, most of it
    Storm's own import. ``method="builder"`` feeds stormpy's
    ``SparseMatrixBuilder`` through Python lists (already about 3 s at
    5*10^6 transitions, and a Python object per entry): an independent path,
    for small models and for checking the UMB writer.
    """
    t0 = time.perf_counter()
    emb = embed(flat)
    if method == "umb":
        mdp = _storm_via_umb(emb)
    elif method == "builder":
        mdp = _storm_via_builder(emb)
    else:
        raise ValueError(f"unknown method {method!r} (umb or builder)")
    return StormModel(mdp, flat.n_states, time.perf_counter() - t0)


def storm_cumulative_reward(model: StormModel | FlatModel, horizon: int, environment=None) -> PeerValues:
    """Storm's ``Rmax=? [C<=horizon]`` in every state: symbio's finite horizon, discount 1."""
    import stormpy

    if isinstance(model, FlatModel):
        model = to_storm(model)
    prop = stormpy.parse_properties(f"Rmax=? [C<={int(horizon)}]")[0]
    t0 = time.perf_counter()
    result = stormpy.model_checking(model.mdp, prop, only_initial_states=False, environment=environment)
    elapsed = time.perf_counter() - t0
    values = np.asarray(result.get_value_vector(), dtype=float)
    return PeerValues(values[: model.n_flat_states], elapsed)


def _storm_via_builder(emb: Embedding):
    import stormpy.datastructures as ds
    import stormpy.models as sm

    C = emb.choices
    builder = ds.SparseMatrixBuilder[float](
        rows=emb.n_choices, columns=emb.n_states, entries=C.nnz, force_dimensions=True,
        has_custom_row_grouping=True, row_groups=emb.n_states,
    )
    row_of_entry = np.repeat(np.arange(emb.n_choices), np.diff(C.indptr))
    builder.add_next_values(row_of_entry.tolist(), C.indices.tolist(), C.data.tolist(),
                            emb.state_choices[:-1].tolist())
    labeling = sm.StateLabeling(emb.n_states)
    labeling.add_label("init")
    for s in emb.initial:
        labeling.add_label_to_state("init", int(s))
    rewards = sm.SparseRewardModel[float](optional_state_action_reward_vector=emb.reward.tolist())
    components = sm.SparseModelComponents[float](
        transition_matrix=builder.build(), state_labeling=labeling, reward_models={"reward": rewards}
    )
    return sm.SparseMdp[float](components)


def _storm_via_umb(emb: Embedding):
    import stormpy
    import stormpy.io as sio

    with tempfile.TemporaryDirectory(prefix="symbio-umb-") as tmp:
        path = os.path.join(tmp, "model.umb")
        write_umb(emb, path)
        options = sio.UmbImportOptions()
        options.build_state_valuations = False  # we write none
        return stormpy.build_model_from_umb(path, options=options)


def write_umb(emb: Embedding, path: str) -> None:
    """Write ``emb`` as an uncompressed UMB archive (Storm's binary exchange format).

    A UMB archive is a tar of ``index.json`` and little-endian binary arrays:
    CSR offsets state -> choices and choice -> branches (uint64), branch
    targets (uint64) and probabilities (double), the initial states as a bit
    vector (uint64 words, bit i of word i // 64) and one choice reward
    annotation. The arrays are written from numpy buffers as they are.
    """
    C = emb.choices
    initial = np.zeros((emb.n_states + 63) // 64, dtype="<u8")
    np.bitwise_or.at(initial, emb.initial // 64, np.left_shift(np.uint64(1), (emb.initial % 64).astype(np.uint64)))
    index = {
        "format-version": 1,
        "format-revision": 0,
        "file-data": {"tool": "symbio"},
        "transition-system": {
            "time": "discrete",
            "#players": 1,
            "#states": int(emb.n_states),
            "#initial-states": int(np.unique(emb.initial).size),
            "#choices": int(emb.n_choices),
            "#choice-actions": 0,
            "#branches": int(C.nnz),
            "#branch-actions": 0,
            "#observations": 0,
            "branch-probability-type": {"type": "double", "size": 64},
        },
        "annotations": {
            "rewards": {
                "reward": {"alias": "reward", "applies-to": ["choices"], "type": {"type": "double", "size": 64}}
            }
        },
    }
    members = [
        ("index.json", np.frombuffer(json.dumps(index, indent=1).encode(), dtype=np.uint8)),
        ("state-to-choices.bin", emb.state_choices.astype("<u8")),
        ("choice-to-branches.bin", C.indptr.astype("<u8")),
        ("branch-to-target.bin", C.indices.astype("<u8")),
        ("branch-to-probability.bin", C.data.astype("<f8", copy=False)),
        ("state-is-initial.bin", initial),
        ("annotations/rewards/reward/choices/values.bin", emb.reward.astype("<f8", copy=False)),
    ]
    with open(path, "wb") as out:
        for name, array in members:
            _write_tar_member(out, name, np.ascontiguousarray(array))
        out.write(b"\0" * (2 * tarfile.BLOCKSIZE))  # end-of-archive marker


def _write_tar_member(out, name: str, array: np.ndarray) -> None:
    """One tar member written from the array's buffer, without an in-memory copy."""
    info = tarfile.TarInfo(name)
    info.size = array.nbytes
    info.mode = 0o644
    out.write(info.tobuf(format=tarfile.USTAR_FORMAT))
    out.write(memoryview(array).cast("B"))
    pad = -array.nbytes % tarfile.BLOCKSIZE
    if pad:
        out.write(b"\0" * pad)


# --- pymdptoolbox ------------------------------------------------------------------


def to_mdptoolbox(flat: FlatModel, penalty: float | None = None) -> tuple[list[sp.csr_matrix], np.ndarray]:
    """``(P, R)`` in pymdptoolbox's form: A sparse (S, S) matrices and an (S, A) reward array.

    S is the flat model's states plus the sink (last). A terminal state moves
    to the sink under every action, paying its terminal reward; an inapplicable
    action moves to the sink paying ``-penalty``, by default far below any
    value the model can reach, so an optimal policy never takes it.
    """
    emb = embed(flat)
    A, S = flat.n_actions, emb.n_states
    if penalty is None:
        scale = float(np.abs(flat.reward).max(initial=0.0) + np.abs(flat.terminal_reward).max(initial=0.0))
        penalty = 1e6 * (1.0 + scale)
    # the choices, then S rows "move to the sink" for the (state, action) pairs without one
    to_sink = sp.csr_matrix((np.ones(S), (np.arange(S), np.full(S, emb.sink))), shape=(S, S))
    rows = sp.vstack([emb.choices, to_sink], format="csr")
    choice_state = np.repeat(np.arange(S), np.diff(emb.state_choices))
    special = emb.choice_action == NO_ACTION  # terminal pay-outs and the sink loop
    P, R = [], np.full((S, A), -penalty)
    for a in range(A):
        # a state's own choice for a, else its special choice, else the penalised sink move
        pick = emb.n_choices + np.arange(S)
        mine = special | (emb.choice_action == a)
        pick[choice_state[mine]] = np.flatnonzero(mine)
        P.append(rows[pick])
        R[choice_state[mine], a] = emb.reward[mine]
    return P, R


def mdptoolbox_finite_horizon(flat: FlatModel, horizon: int, discount: float = 1.0,
                              arrays: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """pymdptoolbox's backward induction: values (n,) with ``horizon`` steps to go, and
    the policy (horizon, n), row h-1 for h steps to go (symbio's layout).

    ``arrays`` is ``to_mdptoolbox(flat)`` when the caller already has it.
    """
    import mdptoolbox.mdp

    P, R = arrays if arrays is not None else to_mdptoolbox(flat)
    with _quiet():
        solver = mdptoolbox.mdp.FiniteHorizon(P, R, discount, horizon)
        solver.run()
    n = flat.n_states
    # pymdptoolbox's column t is stage t, i.e. horizon - t steps to go
    policy = np.asarray(solver.policy)[:n, ::-1].T
    return np.asarray(solver.V)[:n, 0], policy


def mdptoolbox_discounted(flat: FlatModel, discount: float, arrays: tuple | None = None) -> PeerValues:
    """pymdptoolbox's policy iteration (exact policy evaluation by a linear solve)."""
    import mdptoolbox.mdp

    P, R = arrays if arrays is not None else to_mdptoolbox(flat)
    with _quiet():
        solver = mdptoolbox.mdp.PolicyIteration(P, R, discount, eval_type="matrix", max_iter=10_000)
        t0 = time.perf_counter()
        solver.run()
    return PeerValues(np.asarray(solver.V, dtype=float).ravel()[: flat.n_states], time.perf_counter() - t0)


@contextlib.contextmanager
def _quiet():
    """pymdptoolbox prints a warning for discount 1 and its checks warn on sparse input."""
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore", sp.SparseEfficiencyWarning)
        yield
