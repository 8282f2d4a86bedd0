"""UCT in the THTS framework (``--backend uct``): an anytime online planner of PROST's class.

Keller & Helmert's trial-based heuristic tree search ("Trial-based Heuristic
Tree Search for Finite Horizon MDPs", ICAPS 2013), the framework of PROST,
the IPPC 2011 and 2014 winner, on symbio's models. One module per concern:

* :mod:`.params`    -- the options (THTS's ingredients) and their defaults;
* :mod:`.world`     -- what the search sees of a model: exact outcomes on the
  flat model, batched and cached samples on the factored one;
* :mod:`.heuristic` -- new nodes' estimates: the most likely determinisation,
  searched (PROST's IDS);
* :mod:`.branches`  -- exact successor distributions where they are small;
* :mod:`.tree`      -- decision and chance nodes, the transposition table;
* :mod:`.backups`   -- Monte-Carlo, MaxUCT and DP-UCT backups;
* :mod:`.search`    -- the trials: selection, expansion, initialisation;
* :mod:`.compiled`, :mod:`.engine` -- the same trials on the flat model over
  arrays, compiled with numba (``--uct-engine``);
* this module       -- :class:`UctBackend`, the ``Backend`` the registry uses.

The backend keeps a session, as HYPE's does: consecutive decisions on
models that differ only in their initial state (the same
:func:`~symbio.backends.value_iteration.model_structure`) keep the world
(the flat model or the factored model's sampled successors, the
determinisation's values) and, when the new root with its steps to go is a
node of the last tree, the tree below it. With a seed and a trial budget
(no deadline) a fresh backend's decision is reproducible.
"""

from __future__ import annotations

import gc
import math
import sys
import time
from dataclasses import asdict, replace

import numpy as np

from ...compiler.mdp.kernel import search_kernel, search_kernel_cold, warm_search_kernel
from ...compiler.mdp.lazy import base as lazy_base
from ...compiler.mdp.lazy import is_lazy
from ...compiler.mdp.sampler import FactoredSampler
from ...errors import LimitError, UsageError
from ...options import build
from .. import Decision, Problem, SolveSettings, resolve_horizon_discount
from ..hype_mc import branching_bound
from ..value_iteration import initial_rows, model_structure
from . import compiled
from .branches import enumerate_pairs
from .engine import CompiledSearch
from .heuristic import FactoredHeuristic, FlatHeuristic
from .params import DEFAULT_TRIALS, MAX_DEPTH, UctOptions
from .search import Search
from .tree import Node
from .world import FactoredWorld, FlatWorld, LazyWorld

__all__ = ["UctBackend", "UctOptions", "Search", "FlatWorld", "FactoredWorld", "LazyWorld", "planning_depth"]

KERNEL_LOAD_S = 5.0  # a decision under a shorter deadline does not load the search kernel (about 1 s); warm_up() does
FINISH_S = 2e-4  # of a deadline, kept for building the answer
FLAT_RATE = 1_000_000  # successor branches the flat builder enumerates a second (0.6-1.2 million here)
# where the estimate of the enumeration's work is past the budget, the builder is tried within this many branches
# (an untimed world: a session's, or a decision without a deadline; about a second of CPU at most) or this
# share of a deadline's budget: IPPC 2014 TriangleTireworld 3 has 2,740 reachable states among 2^31 (0.86
# million branches), and its flat model's determinisation finds the goal where the factored one, searched
# within heuristic_states pairs of its 242 actions, sees two steps
PROBE_WORK = 2_000_000
PROBE_SHARE = 0.25
PROBE_LEVELS = 8  # ... and only where the initial states' branches are at most this share of it
# the options a kept tree does not depend on (the rest: a new search)
_SEARCH_FREE = ("trials", "deadline", "exploration", "reuse")
_WORLD_KEYS = ("uct_model", "samples", "max_samples", "exact_outcomes", "flat_work", "flat_limit")


def planning_depth(horizon: int | None, discount: float, depth: int | None) -> int:
    """The steps a decision looks ahead: the horizon, else ``depth``, else until discount**d < 0.01."""
    if horizon is not None:
        return horizon
    if depth is not None:
        return depth
    return min(MAX_DEPTH, max(1, math.ceil(math.log(0.01) / math.log(discount))))


class _Session:
    """What consecutive decisions share: the world, the heuristic, the search (its tree)."""

    def __init__(self, structure, world_key, world):
        self.structure = structure
        self.world_key = world_key
        self.world = world
        self.search_key = None
        self.search: Search | None = None


class UctBackend:
    """Needs only sampling; plans on the flat model where it is cheap to enumerate."""

    name = "uct"
    needs = frozenset({"sampler"})
    plans_lazily = True   # a lazy model (DDC's lazy path) through LazyWorld, new nodes valued by rollouts
    description = "UCT in the THTS framework (PROST's class: UCB1, partial Bellman backups, IDS heuristic)"
    options = UctOptions

    def __init__(self):
        self._session: _Session | None = None

    def warm_up(self) -> bool:
        """Before many decisions (a session, ``evaluate``): load the compiled search kernel, if numba is installed.

        Decisions on the factored model then expand states through it (about
        twice the trials a second); without it they batch states through the
        numpy sampler. ``SYMBIO_KERNEL=off`` keeps the latter.
        """
        if search_kernel_cold():
            # a one-time wait that would otherwise look like a hang (stderr: stdout may be JSON)
            print("note: compiling symbio's search kernel with numba, once (20-60 s; cached afterwards)",
                  file=sys.stderr, flush=True)
        elif compiled.available() and not compiled.is_warm() and not compiled.cached():
            print("note: compiling UCT's trial loop with numba, once (20-60 s; cached afterwards)",
                  file=sys.stderr, flush=True)
        compiled.warm()  # the flat model's trial loop (--uct-engine auto runs it once loaded)
        return warm_search_kernel()

    def reset(self) -> None:
        """Forget the session (the next decision builds its world and tree afresh)."""
        self._session = None

    def prepare(self, problem: Problem, settings: SolveSettings) -> None:
        """Before a session's first decision: build what it would build for ``problem`` (untimed).

        The world (the flat model where it is cheap, else the factored
        sampler: the same choice the first decision makes under the same
        settings), its determinisation heuristic to the planning depth, and
        an empty tree, so the first decision's deadline goes to trials, as
        PROST's preprocessing runs before its rounds. A lazy model's session
        is left to the first decision (it builds nothing ahead).
        """
        params = build(UctOptions, dict(settings.options), "--backend uct")
        model = problem.model
        if is_lazy(model):
            return
        horizon, discount = resolve_horizon_discount(model, settings)
        session, roots, _probs = self._prepare(problem, params, untimed=True)
        search = self._search(session, params, discount)
        heuristic = search.heuristic
        depth = planning_depth(horizon, discount, params.depth)
        if isinstance(search, CompiledSearch):
            search.prepare(depth, roots[0] if len(roots) == 1 else None)
        elif isinstance(heuristic, FlatHeuristic):
            heuristic.level(max(0, min(depth, heuristic.max_depth) - 1))

    def _search(self, session, params: UctOptions, discount: float):
        """The session's search for these settings (a new one, with its heuristic, when they changed)."""
        engine = _engine(session.world, params)
        search_key = (discount, engine) + tuple(v for k, v in asdict(params).items() if k not in _SEARCH_FREE)
        if session.search is None or session.search_key != search_key:
            heuristic = _heuristic(session.world, params, discount)
            kind = CompiledSearch if engine == "compiled" else Search
            session.search = kind(session.world, heuristic, params, discount)
            session.search_key = search_key
        return session.search

    def solve(self, problem: Problem, settings: SolveSettings) -> Decision:
        # Python's cyclic collector, when it runs over a session's tree and caches (tens of thousands of
        # objects), pauses 50-250 ms: more than a 0.1 s deadline. It waits until the decision is returned
        # (the search makes no cyclic garbage: what it drops, reference counting frees).
        collecting = gc.isenabled()
        gc.disable()
        try:
            return self._solve(problem, settings)
        finally:
            if collecting:
                gc.enable()

    def _solve(self, problem: Problem, settings: SolveSettings) -> Decision:
        t0 = time.perf_counter()
        params = build(UctOptions, dict(settings.options), "--backend uct")
        model = problem.model
        horizon, discount = resolve_horizon_discount(model, settings)
        depth = planning_depth(horizon, discount, params.depth)
        deadline = None if params.deadline is None else t0 + params.deadline
        trials = params.trials if params.trials is not None else (DEFAULT_TRIALS if deadline is None else None)
        rng = np.random.default_rng(settings.seed)

        note = None
        if is_lazy(model):
            if params.uct_model != "auto":
                raise model.finite_error(f"--uct-model {params.uct_model}")
            if params.init == "heuristic":  # the determinisation heuristic reads the factored model
                params = replace(params, init="rollout")
                note = "not grounded: planned on the lazy path, new nodes valued by random rollouts"
            session, roots, probs = self._prepare_lazy(model, params)
        else:
            session, roots, probs = self._prepare(problem, params)
        world = session.world
        search = self._search(session, params, discount)
        if not params.reuse:
            search.clear()
        search.params = params  # the exploration constant may change between decisions
        search.reseed(rng)
        calls0 = world.calls
        if isinstance(search, CompiledSearch) and len(roots) > 1:
            # a distribution of initial states (its root mixes their outcomes): the interpreted search's
            search = Search(world, search.heuristic, params, discount)
            search.reseed(rng)
        if isinstance(search, CompiledSearch):
            index, kept = search.root(roots[0], depth)
            visits_before = sum(c.backups for c in search.root_view(index).chances)
            setup = time.perf_counter() - t0
            stats = search.run(index, trials, deadline, FINISH_S)
            root = search.root_view(index)
        else:
            if len(roots) == 1:
                root, kept = search.root(roots[0], depth, None if deadline is None else deadline - FINISH_S)
            else:
                search.clear()
                root, kept = search.mixture_root(roots, probs, depth), False
            visits_before = sum(c.backups for c in root.chances)
            setup = time.perf_counter() - t0
            stats = search.run(root, trials, deadline, FINISH_S)
        stats["engine"] = "compiled" if isinstance(search, CompiledSearch) else "python"
        decision = _decision(model, world, root, stats, depth, discount, params, settings.seed,
                             setup=setup, kept=kept, visits_before=visits_before, calls=world.calls - calls0,
                             nodes=len(search.tt), t0=t0)
        if note is not None and "note" not in decision.extra:
            decision.extra["note"] = note
        return decision

    def _prepare_lazy(self, model, params: UctOptions):
        """The session on a lazy model (kept while the model object is the same) and its root ids."""
        world_key = ("lazy",) + tuple(getattr(params, k) for k in _WORLD_KEYS)
        s = self._session
        lazy = lazy_base(model)  # one session per lazy model, whichever of its states the decision is at
        if s is None or s.world_key != world_key or s.structure is not lazy:
            self._session = _Session(lazy, world_key, LazyWorld(lazy, params.samples, params.max_samples))
        roots = model.roots()
        return self._session, [k for k, _p in roots], [p for _k, p in roots]

    def _prepare(self, problem: Problem, params: UctOptions, untimed: bool = False):
        """The session for ``problem`` (kept when only the initial state changed) and its root keys.

        ``untimed`` (:meth:`prepare`): the world is chosen as if the decision
        had no deadline (the flat model within ``flat_work``), since its
        enumeration is not paid in a decision; a session's later decisions
        keep that world. The last flat world built is kept for a new
        backend on the same model (``evaluate`` starts one per episode).
        """
        model = problem.model
        structure = model_structure(model)
        world_key = tuple(getattr(params, k) for k in _WORLD_KEYS)
        s = self._session
        if s is not None and s.world_key == world_key and (s.structure is structure or s.structure == structure):
            got = _root_keys(s.world, model)
            if got is not None:
                return s, got[0], got[1]
        world = _last_flat(structure, world_key, model)
        if world is None:
            world = _world(problem, params, None if untimed else params.deadline)
            if isinstance(world, FlatWorld):
                _LAST_FLAT[0] = (structure, world_key, world)
        self._session = _Session(structure, world_key, world)
        got = _root_keys(world, model)
        if got is None:  # cannot happen: the flat model holds its own initial states
            raise LimitError("the initial state is not among the enumerated states")
        return self._session, got[0], got[1]


# the last flat world built, with its model's structure and the world options: (structure, world_key, world)
_LAST_FLAT: list = [None]


def _last_flat(structure, world_key, model):
    """The last flat world built, if it is of this model's structure and options and holds its initial states."""
    got = _LAST_FLAT[0]
    if got is None or got[1] != world_key or not (got[0] is structure or got[0] == structure):
        return None
    return got[2] if _root_keys(got[2], model) is not None else None


def _world(problem: Problem, params: UctOptions, deadline: float | None):
    """The flat world where enumerating is cheap (or asked for), else the factored one.

    "Cheap" is an estimate of the successor branches the enumeration would
    expand: the states it may find (at most the product of the domains, at
    most ``flat_limit``) times the actions times the mean branching of the
    initial states' actions (enumerated, or the model's bound where they
    have more than 256 branches). Within ``flat_work`` -- and, under a
    deadline of T seconds, within ``T * FLAT_RATE``, what the enumeration
    manages in the deadline -- the flat model is built (its enumeration is
    the session's first decision's cost). Past it the builder is tried all
    the same, stopped after ``PROBE_WORK`` branches (a world without a
    deadline: a session's, prepared before its first decision) or
    ``PROBE_SHARE`` of the deadline's: the product of the domains can be far
    above the reachable states. Where that stops, or past ``flat_limit``
    states, the factored sampler is used.
    """
    model = problem.model
    if problem.has_flat() and params.uct_model != "factored":
        return FlatWorld(problem.flat)
    if params.uct_model == "flat":
        return FlatWorld(problem.flat_model(params.flat_limit))
    sampler = FactoredSampler(model)
    if params.uct_model == "auto":
        states = _states_bound(model, params.flat_limit)
        budget = params.flat_work if deadline is None else min(params.flat_work, deadline * FLAT_RATE)
        per_state = len(model.actions) * _mean_branching(sampler, model)
        probe = min(budget, PROBE_WORK) if deadline is None else budget * PROBE_SHARE
        if states * per_state <= budget:
            try:
                return FlatWorld(problem.flat_model(states))
            except LimitError:
                pass
        elif per_state * len(sampler.init_rows) * PROBE_LEVELS <= probe:
            # past the budget by the product of the domains, not by a state's branches: the reachable
            # states may be far fewer (the probe's checks come between the builder's batches, so a state
            # whose branches alone are past it is not tried)
            try:
                return FlatWorld(problem.flat_model(params.flat_limit, work=max(int(probe), 1),
                                                    seconds=None if deadline is None else deadline * PROBE_SHARE))
            except LimitError:
                pass
    return FactoredWorld(model, params.samples, params.max_samples, params.exact_outcomes, sampler=sampler,
                         kernel=search_kernel(model, load=deadline is None or deadline >= KERNEL_LOAD_S))


def _states_bound(model, limit: int) -> int:
    """The product of the state variables' domains (an undefined value counted), at most ``limit``."""
    undef, _ = model.may_be_undefined()
    total = 1
    for var, u in zip(model.state_vars, undef):
        total *= len(var.domain) + (1 if u else 0)
        if total > limit:
            return limit
    return total


def _mean_branching(sampler, model, cap: int = 256) -> float:
    """The mean number of successors of the initial states' applicable actions."""
    rows = sampler.init_rows
    app = sampler.applicable(rows)
    src, act = np.nonzero(app)
    if src.size == 0:
        return 1.0
    got = enumerate_pairs(sampler, rows[src], act, cap)
    bound = branching_bound(model)
    return float(np.mean([bound if g is None else len(g[1]) for g in got]))


def _engine(world, params: UctOptions) -> str:
    """The trial loop a decision runs: ``compiled`` on a flat world (numba), else ``python``.

    ``--uct-engine compiled`` loads numba (an error without it); ``auto``
    runs compiled once :func:`.compiled.warm` has loaded the code -- a robot
    session, ``evaluate`` and the league call ``warm_up`` -- since loading
    it costs about a second, more than a one-off decision's trials. The
    compiled loop has no rollouts: ``--uct-init rollout`` runs interpreted.
    """
    if params.engine == "python" or not isinstance(world, FlatWorld):
        return "python"
    if params.engine == "compiled":
        if params.init == "rollout":
            raise UsageError("uct: --uct-engine compiled initialises nodes by the heuristic or not at all"
                             " (--uct-init heuristic|none), not by rollouts")
        if not compiled.warm():
            raise UsageError("uct: --uct-engine compiled needs numba: pip install 'symbio[fast]'")
        return "compiled"
    return "compiled" if params.init != "rollout" and compiled.is_warm() else "python"


def _heuristic(world, params: UctOptions, discount: float):
    if params.init != "heuristic":
        return None
    if isinstance(world, FlatWorld):
        return FlatHeuristic(world.flat, discount, params.heuristic_depth)
    return FactoredHeuristic(world, discount, params.heuristic_depth, params.heuristic_states)


def _root_keys(world, model):
    """The initial states as the world's keys with their probabilities (None: one is not in the world)."""
    keys, probs = [], []
    for row, init in zip(initial_rows(model), model.initial):
        k = world.key_of_row(row)
        if k is None:
            return None
        if k in keys:
            probs[keys.index(k)] += init.prob
        else:
            keys.append(k)
            probs.append(init.prob)
    return keys, probs


TIE = 1e-9  # Q values this close (relative, at least absolute) are a tie


def _best(tried: list, seed) -> tuple:
    """The (action, q, backups) of largest Q, then most backups; a tie among several drawn uniformly (from
    the decision's seed: reproducible, and one step's draw unlike the next's). Not the first in index order:
    where the search could not tell the actions apart (no trial within the deadline, the immediate rewards
    all equal, as in Traffic at 0.01 s) that would play one action throughout, worse than the random
    policy; a uniform draw among equals is no worse than it."""
    top = max(q for _, q, _ in tried)
    near = [t for t in tried if t[1] >= top - TIE * max(1.0, abs(top))]
    most = max(b for _, _, b in near)
    near = [t for t in near if t[2] == most]
    if len(near) == 1:
        return near[0]
    rng = np.random.default_rng(None if seed is None else [seed, 0x7B])
    return near[int(rng.integers(len(near)))]


def _mean_reward(out) -> float:
    return sum(p * out.rewards[o] for o, p in enumerate(out.probs))


def _decision(model, world, root: Node, stats: dict, depth: int, discount: float, params: UctOptions, seed,
              *, setup: float, kept: bool, visits_before: int, calls: int, nodes: int, t0: float) -> Decision:
    label = model.action_label
    info = root.info
    tried = [(a, ch.q, ch.backups) for a, ch in zip(info.actions, root.chances) if ch.n > 0]
    note = None
    if not info.terminal and not tried:
        # the deadline left no time for an estimate past the root's expansion: the immediate reward
        tried = [(a, _mean_reward(info.outcome(i)), 0) for i, a in enumerate(info.actions)]
        note = "no search within the deadline: the action with the best expected immediate reward"
    if info.terminal:
        action, value = None, info.terminal_reward
    else:
        action, value, _ = _best(tried, seed)
    extra = {
        "trials": stats["trials"],
        "engine": stats["engine"],
        "aborted_trials": stats["aborted_trials"],
        "deadline_hit": stats["deadline_hit"],
        "visits": {label(a): ch.backups for a, ch in zip(info.actions, root.chances)},
        "solved": root.solved,
        "nodes": nodes,
        "reused_tree": kept,
        "reused_visits": visits_before,
        "mode": world.kind,
        "kernel": None if getattr(world, "kernel", None) is None else world.kernel.engine,
        "sampler_calls": calls,
        "setup_s": setup,
        "depth": depth,
        "seed": seed,
        "parameters": {k: v for k, v in asdict(params).items()},
    }
    if note:
        extra["note"] = note
    return Decision(
        action=None if action is None else label(action),
        q={label(a): float(q) for a, q, _ in tried},
        value=float(value),
        backend="uct",
        horizon=depth,
        discount=discount,
        time_s=time.perf_counter() - t0,
        states=world.flat.n_states if isinstance(world, FlatWorld) else None,
        extra=extra,
    )
