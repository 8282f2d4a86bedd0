"""The lazy model of a DDC program: states met one at a time, each step evaluated on demand.

:class:`LazyDdcModel` implements :mod:`symbio.compiler.mdp.lazy`'s interface
over :mod:`.world`. States are frozen assignments (sorted ``(variable,
value)`` pairs, undefined variables left out) numbered as they are met, and
actions likewise. Everything is memoised per state (terminal, admissible
actions, expected rewards) and per (state, action):

* where every choice of the step is finite, the whole successor distribution
  is enumerated once (:func:`.world.enumerate_worlds`, up to
  ``max_branches`` branches): sampling is then one lookup in its cumulative
  table, p(s'|s,a) one dictionary lookup, R(s,a) exact -- the same numbers
  as the grounded model's row;
* where the finite choices enumerate and the continuous values are read by
  no rule of the step (a Gaussian pose the step only carries), the pair is a
  *hybrid* row (:class:`_HybridRow`): its finite branches, each with one
  distribution per continuous variable; a successor is a branch and a draw
  of each, p(s'|s,a) a sum over the branches of s''s finite part of the
  branch's probability times the densities -- no evaluation again;
* where a continuous value is read in the step (or a per-step variable is
  continuous), a successor is sampled by evaluating the step, p(s'|s,a) is
  the product of each variable's probability or density of its value in s'
  (summed over the finite choices of per-step variables), and R(s,a) is
  exact where the reward reads no continuous value, else the mean of
  ``reward_samples`` sampled steps from a generator seeded by the pair (the
  same number every time it is asked).
"""

from __future__ import annotations

import zlib

import numpy as np

from ....errors import LimitError, ModelError, SymbioError
from ...ir.values import format_value, sort_key
from .spec import LazySpec
from .world import ABSENT, NotEnumerable, Sampler, World, enumerate_worlds

MAX_BRANCHES = 4096     # successor branches of one (state, action) pair enumerated exactly
REWARD_SAMPLES = 256    # sampled steps for a reward that reads a continuous value

LAZY_USERS = " (--backend hype or uct, symbio simulate and symbio evaluate plan on it lazily)"


def freeze(assignment: dict) -> tuple:
    """A state as a hashable key: its (variable, value) pairs in the standard order of variables."""
    return tuple(sorted(assignment.items(), key=lambda kv: sort_key(kv[0])))


class LazyDdcModel:
    """A DDC program planned on without grounding (see the module docstring)."""

    lazy = True
    language = "ddc"

    def __init__(self, spec: LazySpec, reason: SymbioError | None = None, max_branches: int = MAX_BRANCHES):
        program = spec.program
        self.spec = spec
        self.reason = reason
        self.name = program.name
        self.sources = tuple(program.sources)
        self.horizon = program.horizon
        self.discount = program.discount
        self.max_branches = max_branches
        self._keys: dict[tuple, int] = {}
        self._states: list[dict] = []
        self._actions: list = []
        self._action_ids: dict = {}
        self._info: dict[int, tuple] = {}
        self._rows: dict[tuple[int, int], object] = {}   # (s, a) -> _Row, or None when not enumerable
        self._lik: dict[tuple[int, int, int], float] = {}
        self._parts: dict = {}   # (s, variables) -> s without them (see _part)
        self._roots = None
        self.max_value = self._max_value(program.static_max_value)

    # --- ids ------------------------------------------------------------------------

    def state_id(self, assignment: dict) -> int:
        key = freeze(assignment)
        got = self._keys.get(key)
        if got is None:
            got = self._keys[key] = len(self._states)
            self._states.append(dict(key))
        return got

    def state(self, s: int) -> dict:
        """The assignment of state ``s`` (variable -> value; undefined variables absent)."""
        return self._states[s]

    def action_id(self, action) -> int:
        got = self._action_ids.get(action)
        if got is None:
            got = self._action_ids[action] = len(self._actions)
            self._actions.append(action)
        return got

    @property
    def n_actions(self) -> int:
        return len(self._actions)

    @property
    def n_states(self) -> int:
        return len(self._states)

    def action_label(self, a: int) -> str:
        return format_value(self._actions[a])

    def action_value(self, a: int):
        return self._actions[a]

    def describe(self, s: int) -> str:
        return ", ".join(f"{format_value(v)}={format_value(x)}" for v, x in freeze(self._states[s]))

    # --- the interface -------------------------------------------------------------------

    def roots(self) -> list[tuple[int, float]]:
        """The real step's states: every variable's first matching rule with the observations known."""
        if self._roots is None:
            try:
                worlds = enumerate_worlds(lambda ch: World(self.spec, None, None, ch, root=True).all_next(),
                                          self.max_branches)
            except NotEnumerable:
                raise ModelError("the real step's state has a continuous prior: the lazy path needs it finite"
                                 " (observe the value, or give it a finite prior)",
                                 self._continuous_loc()) from None
            probs: dict[int, float] = {}
            for p, assignment in worlds:
                s = self.state_id(assignment)
                probs[s] = probs.get(s, 0.0) + p
            total = sum(probs.values())
            self._roots = [(s, p / total) for s, p in probs.items()]
        return list(self._roots)

    def info(self, s: int) -> tuple[bool, float, list[int], list[float]]:
        """(terminal, terminal reward, applicable action ids ascending, their expected rewards)."""
        got = self._info.get(s)
        if got is None:
            state = self._states[s]
            world = World(self.spec, state, None, _NO_CHOICE)
            if world.stopped():
                reward = World(self.spec, state, None, _NO_CHOICE, terminal=True).reward()
                got = (True, reward, [], [])
            else:
                acts = sorted(self.action_id(a) for a in world.actions())
                got = (False, 0.0, acts, [self.expected_reward(s, a) for a in acts])
            self._info[s] = got
        return got

    def expected_reward(self, s: int, a: int) -> float:
        row = self._row(s, a)
        if row is not None:
            return row.reward
        state, action = self._states[s], self._actions[a]
        try:
            worlds = enumerate_worlds(lambda ch: World(self.spec, state, action, ch).reward(), self.max_branches)
            return float(sum(p * r for p, r in worlds))
        except NotEnumerable:
            rng = np.random.default_rng(zlib.crc32(repr((freeze(state), action)).encode()))
            return float(np.mean([World(self.spec, state, action, Sampler(rng)).reward()
                                  for _ in range(REWARD_SAMPLES)]))

    def sample(self, s: int, a: int, rng: np.random.Generator) -> int:
        row = self._row(s, a)
        if row is not None:
            return row.draw(rng) if type(row) is _Row else self.state_id(row.draw(rng))
        return self._sampled_step(s, a, rng)[0]

    def step(self, s: int, a: int, rng: np.random.Generator) -> tuple[int, float]:
        """A successor and the reward of that transition (the simulator's)."""
        return self._sampled_step(s, a, rng)

    def likelihood(self, s: int, a: int, s2: int) -> float:
        row = self._row(s, a)
        if row is not None:
            if type(row) is _Row:
                return row.probs.get(s2, 0.0)
            return row.likelihood(s2, self._part)
        key = (s, a, s2)
        got = self._lik.get(key)
        if got is None:
            state, action, given = self._states[s], self._actions[a], self._states[s2]

            def run(chooser):
                world = World(self.spec, state, action, chooser, given=given)
                world.all_next()
                return world.weight

            try:
                got = float(sum(p * w for p, w in enumerate_worlds(run, self.max_branches)))
            except NotEnumerable:
                raise ModelError("p(s'|s,a) needs the sum over a continuous per-step variable's values,"
                                 " which the lazy path does not compute; make the per-step variable finite"
                                 " or a state variable (h:t+1)", self._continuous_loc()) from None
            self._lik[key] = got
        return got

    def row_probs(self, s: int, a: int) -> dict | None:
        """Successor id -> p(s'|s,a) where the pair's successors are enumerable, else None."""
        row = self._row(s, a)
        return row.probs if type(row) is _Row else None

    def successors(self, s: int, a: int) -> list[tuple[int, float]] | None:
        """The enumerated successor distribution of (s, a), or None where it is not finite."""
        row = self._row(s, a)
        return list(row.probs.items()) if type(row) is _Row else None

    def reward_bounds(self) -> tuple[float | None, float | None]:
        """The largest reward value the reward clauses can pay (None where a value is computed)."""
        values = []
        for rule in self.spec.reward:
            from ..prolog.terms import Number

            if not isinstance(rule.head, Number):
                return None, None
            values.append(float(rule.head.value))
        if not values:
            return 0.0, 0.0
        if self.spec.reward_additive:
            top = float(sum(max(v, 0.0) for v in values))
        else:
            top = max(max(values), 0.0) if self.spec.reward[-1].body else max(values)
        return top, top

    def finite_error(self, what: str) -> SymbioError:
        """The error for ``what`` (a backend, a command) that needs the finite, grounded model."""
        reason = self.reason
        if isinstance(reason, LimitError):
            return LimitError(f"{what} needs a finite model, and grounding stopped: {reason.message}{LAZY_USERS}",
                              reason.location, reason.notes)
        if reason is not None:
            return ModelError(f"{what} needs a finite model: {reason.message}{LAZY_USERS}", reason.location,
                              reason.notes)
        return ModelError(f"{what} needs a finite model, and --path lazy does not ground one"
                          " (leave --path at auto or ground)", self.sources and _file_loc(self.sources[0]))

    # --- the memo of (state, action) ----------------------------------------------------

    def _row(self, s: int, a: int):
        key = (s, a)
        if key in self._rows:
            return self._rows[key]
        state, action = self._states[s], self._actions[a]
        shared: dict = {}

        def run(chooser):
            world = World(self.spec, state, action, chooser, shared=shared, defer=True)
            world.all_next()
            reward = world.reward()      # what it reads is drawn, the rest expanded below
            return world.expand(), world.continuous(), reward

        try:
            worlds = enumerate_worlds(run, self.max_branches)
        except NotEnumerable:
            self._rows[key] = None
            return None
        reward = sum(p * r for p, (_o, _c, r) in worlds)
        if any(cont for _p, (_o, cont, _r) in worlds):
            row = self._rows[key] = _HybridRow(
                [(p * q, nxt, cont) for p, (outcomes, cont, _r) in worlds for q, nxt in outcomes], reward)
            return row
        probs: dict[int, float] = {}
        for p, (outcomes, _c, _r) in worlds:
            for q, nxt in outcomes:
                s2 = self.state_id(nxt)
                probs[s2] = probs.get(s2, 0.0) + p * q
        row = self._rows[key] = _Row(probs, reward)
        return row

    def _part(self, s2: int, names: tuple):
        """State ``s2`` without the variables ``names``: (its key, their values), or None where one is undefined."""
        key = (s2, names)
        got = self._parts.get(key)
        if got is None:
            state = self._states[s2]
            if all(v in state for v in names):
                got = (freeze({v: x for v, x in state.items() if v not in names}), tuple(state[v] for v in names))
            else:
                got = False
            self._parts[key] = got
        return got

    def _sampled_step(self, s: int, a: int, rng) -> tuple[int, float]:
        world = World(self.spec, self._states[s], self._actions[a], Sampler(rng))
        nxt = world.all_next()
        return self.state_id(nxt), world.reward()

    def _max_value(self, static: float | None) -> float | None:
        """The first numeric ``maxV`` the rules give (as the lowering reads it), else the static one."""
        from ..prolog.engine import Env
        from ..prolog.bridge import to_value

        for rule in self.spec.maxv:
            env = Env()
            world = World(self.spec, {}, None, _NO_CHOICE)
            for _ in world.solve(rule.body, env):
                try:
                    v = to_value(env.resolve(rule.head))
                except SymbioError:
                    break
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    return float(v)
                break
        return static

    def _continuous_loc(self):
        rules = self.spec.continuous_rules()
        return rules[0].loc if rules else None


class _Row:
    """One enumerated (state, action) pair: successor ids with probabilities, and R(s, a)."""

    __slots__ = ("probs", "reward", "_ids", "_cdf")

    def __init__(self, probs: dict, reward: float):
        self.probs = probs
        self.reward = reward
        self._ids = list(probs)
        self._cdf = np.cumsum([probs[k] for k in self._ids])

    def draw(self, rng) -> int:
        k = int(np.searchsorted(self._cdf, rng.random() * self._cdf[-1], side="right"))
        return self._ids[min(k, len(self._ids) - 1)]


class _HybridRow:
    """A (state, action) pair whose finite choices enumerate and whose continuous values no rule of the
    step reads: each branch is a probability, the finite part of the successor and one distribution per
    continuous variable, independent of each other. p(s'|s,a) is then the sum over the branches whose
    finite part is s''s of the branch's probability times the densities of s''s continuous values -- the
    number the evaluation with ``given`` computes, without evaluating the step again."""

    __slots__ = ("branches", "reward", "_cdf", "_groups")

    def __init__(self, branches: list, reward: float):
        self.branches = branches      # (probability, finite assignment, ((variable, distribution), ...))
        self.reward = reward
        self._cdf = np.cumsum([p for p, _a, _c in branches])
        groups: dict = {}   # continuous variables -> finite part's key -> [(probability, distributions)]
        for p, assignment, cont in branches:
            names = tuple(v for v, _d in cont)
            table = groups.setdefault(names, {})
            table.setdefault(freeze(assignment), []).append((p, tuple(d for _v, d in cont)))
        self._groups = tuple(groups.items())

    def draw(self, rng) -> dict:
        """A successor's assignment: a branch by its probability, then its continuous values."""
        k = int(np.searchsorted(self._cdf, rng.random() * self._cdf[-1], side="right"))
        p, assignment, cont = self.branches[min(k, len(self.branches) - 1)]
        out = dict(assignment)
        for var, dist in cont:
            out[var] = dist.sample(rng)
        return out

    def likelihood(self, s2: int, part) -> float:
        total = 0.0
        for names, table in self._groups:
            got = part(s2, names)
            if not got:
                continue
            entries = table.get(got[0])
            if entries is None:
                continue
            values = got[1]
            for p, dists in entries:
                for dist, x in zip(dists, values):
                    p *= dist.density(x)
                total += p
        return total


class _NoChoice:
    """Evaluations that make no random choice (stop, adm): one would be the domain's mistake."""

    prob = 1.0

    def pick(self, dist):
        raise ModelError("a precondition or stop condition reads a value sampled in the step")


_NO_CHOICE = _NoChoice()


def _file_loc(path: str):
    from ....errors import Location

    return Location(path)


__all__ = ["ABSENT", "LazyDdcModel", "freeze"]
