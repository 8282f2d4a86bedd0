"""Which (state, action) pairs the lint evaluates: all reachable ones, or sampled ones.

Exactly where the reachable states enumerate within the budget (a
breadth-first search from the initial states, every applicable action,
every branch, as :mod:`symbio.compiler.mdp.flatten` enumerates); past the
budget, by sampling: random rollouts from the initial states with
uniformly chosen applicable actions, one sampled outcome per variable, as
:mod:`symbio.compiler.mdp.sampler` samples. The search runs the lint's own
step (:class:`.coverage.Stepper`), so a model whose probabilities do not sum
to one is explored (renormalised) and reported rather than refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..ir.model import UNDEF, Model
from ..mdp.evaluate import Batch, full
from .coverage import Coverage, Example, Stepper

DEFAULT_MAX_STATES = 100_000
DEFAULT_EPISODES = 2_000
# rule conditions evaluated (rows x rules) before the exact search gives way to sampling: the
# shipped domains need up to 9.3 million; a deterministic budget, not a clock
DEFAULT_MAX_WORK = 30_000_000
DEFAULT_SAMPLE_HORIZON = 40  # the rollouts' length when the model has no horizon
_CHUNK = 4096


@dataclass(frozen=True)
class Exploration:
    """The coverage and how it was obtained."""

    coverage: Coverage
    exact: bool
    states: int           # reachable states (exact) or distinct sampled states
    pairs: int            # (state, action) pairs evaluated
    episodes: int = 0     # sampled rollouts (0 when exact)
    horizon: int = 0      # their length
    note: str = ""        # why it sampled


class _TooManyStates(Exception):
    pass


def initial_rows(model: Model) -> np.ndarray:
    return np.array(
        [[len(v.domain) if x is UNDEF else v.domain.index(x) for v, x in zip(model.state_vars, init.values)]
         for init in model.initial],
        dtype=np.int64,
    ).reshape(len(model.initial), len(model.state_vars))


def explore(model: Model, max_states: int = DEFAULT_MAX_STATES, episodes: int = DEFAULT_EPISODES,
            seed: int = 0, sample: bool = False) -> Exploration:
    """Evaluate the model's reachable pairs: exactly within ``max_states``, else by ``episodes`` rollouts."""
    note = ""
    if not sample:
        try:
            return _exact(model, max_states, seed)
        except _TooManyStates as exc:
            note = f"{exc}: sampled instead (--max-states raises the budget)"
    else:
        note = "sampled, as asked"
    return _sampled(model, episodes, seed, note)


class _Keys:
    """Packs state rows into int64 keys (mixed radix) or, when too wide, bytes."""

    def __init__(self, model: Model):
        radix = [len(v.domain) + 1 for v in model.state_vars]
        total = 1
        for r in radix:
            total *= r
        self.packed = total < (1 << 62)
        mult = np.ones(len(radix), dtype=np.int64)
        if self.packed:
            for i in range(len(radix) - 2, -1, -1):
                mult[i] = mult[i + 1] * radix[i + 1]
        self.mult = mult
        self.known_packed = np.zeros(0, dtype=np.int64)
        self.known_bytes: set[bytes] = set()

    def count(self) -> int:
        return self.known_packed.size if self.packed else len(self.known_bytes)

    def new_rows(self, rows: np.ndarray) -> np.ndarray:
        """The rows never seen before (each once), now remembered."""
        if rows.shape[0] == 0:
            return rows
        if self.packed:
            keys = rows @ self.mult if rows.shape[1] else np.zeros(rows.shape[0], np.int64)
            uniq, first = np.unique(keys, return_index=True)
            fresh = ~np.isin(uniq, self.known_packed, assume_unique=True)
            self.known_packed = np.union1d(self.known_packed, uniq[fresh])
            return rows[np.sort(first[fresh])]
        out = []
        for row in np.unique(rows, axis=0):
            b = row.tobytes()
            if b not in self.known_bytes:
                self.known_bytes.add(b)
                out.append(row)
        return np.array(out, dtype=np.int64).reshape(len(out), rows.shape[1])


def _invariants(model: Model, stepper: Stepper, states: np.ndarray) -> None:
    cov = stepper.cov
    for i, inv in enumerate(model.invariants):
        if i in cov.invariants:
            continue
        ok = full(stepper.compiler.bool_fn(inv.condition)(Batch(states)), states.shape[0], bool)
        bad = np.flatnonzero(~ok)
        if bad.size:
            cov.invariants[i] = Example(tuple(int(x) for x in states[bad[0]]), None)


def _visit(model: Model, stepper: Stepper, states: np.ndarray):
    """Invariants, terminal states and applicability of a batch of states; the live rows and their mask."""
    _invariants(model, stepper, states)
    term = stepper.terminal(states)
    stepper.terminal_states(states[term])
    live = states[~term]
    app = stepper.applicable(live)
    cov = stepper.cov
    for a in np.flatnonzero(app.any(axis=0)):
        if int(a) not in cov.applicable:
            row = live[int(np.flatnonzero(app[:, a])[0])]
            cov.applicable[int(a)] = Example(tuple(int(x) for x in row), int(a))
    return live, app


def _exact(model: Model, max_states: int, seed: int, max_work: int | None = None) -> Exploration:
    cov = Coverage()
    stepper = Stepper(model, cov, np.random.default_rng(seed))
    keys = _Keys(model)
    frontier = keys.new_rows(initial_rows(model))
    # the work budget grows with the state budget (the default 100,000 states: DEFAULT_MAX_WORK)
    max_work = max_work or DEFAULT_MAX_WORK * max(1, max_states // DEFAULT_MAX_STATES)

    def over() -> None:
        if keys.count() > max_states:
            raise _TooManyStates(f"more than {max_states} reachable states")
        if stepper.work > max_work:
            raise _TooManyStates(f"more than {max_work:,} rule evaluations before the reachable states were"
                                 f" all found ({keys.count()} so far)")

    while frontier.shape[0]:
        over()
        live, app = _visit(model, stepper, frontier)
        successors = []
        for a in range(len(model.actions)):
            rows = live[app[:, a]]
            for lo in range(0, rows.shape[0], _CHUNK):
                nxt, _base, _prob = stepper.expand(rows[lo:lo + _CHUNK], a)
                successors.append(keys.new_rows(nxt))
                over()
        frontier = np.concatenate(successors) if successors else frontier[:0]
    cov.states = keys.count()
    return Exploration(cov, True, cov.states, cov.pairs)


def _sampled(model: Model, episodes: int, seed: int, note: str) -> Exploration:
    cov = Coverage()
    rng = np.random.default_rng(seed)
    stepper = Stepper(model, cov, rng)
    keys = _Keys(model)
    init = initial_rows(model)
    probs = np.array([i.prob for i in model.initial])
    rows = init[rng.choice(len(probs), size=episodes, p=probs / probs.sum())]
    horizon = model.horizon or DEFAULT_SAMPLE_HORIZON
    for _step in range(horizon):
        if rows.shape[0] == 0:
            break
        keys.new_rows(rows)
        live, app = _visit(model, stepper, rows)
        has = app.any(axis=1)
        live, app = live[has], app[has]
        if live.shape[0] == 0:
            break
        # a uniformly chosen applicable action per row
        u = rng.random(live.shape[0]) * app.sum(axis=1)
        chosen = np.argmax(np.cumsum(app, axis=1) > u[:, None], axis=1)
        nxt_rows = []
        for a in np.unique(chosen):
            sub = live[chosen == a]
            nxt, _base, _prob = stepper.expand(sub, int(a), sample=True)
            nxt_rows.append(nxt)
        rows = np.concatenate(nxt_rows)
    cov.states = keys.count()
    return Exploration(cov, False, cov.states, cov.pairs, episodes, horizon, note)
