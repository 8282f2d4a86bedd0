"""The kernel of one model: batched entries (thousands of rows) and a single-state entry.

:func:`kernel_for` builds (or finds) the :class:`Kernel` of a model: its
decision lists, rewards, preconditions and terminal test as generated code
(:mod:`.codegen`), loaded and compiled (:mod:`.load`), with the loops of
:mod:`.drivers`. The engine is numba's when it is installed, else the
generated numpy code; ``SYMBIO_KERNEL=numba|numpy|vm|off`` chooses (``off``:
the interpreter everywhere; ``vm``: the model as tables (:mod:`.tables`)
for the evaluator numba compiles once per machine (:mod:`.vm`), the same
entries, nothing compiled per model). A model the emitter cannot translate has no
kernel (``None``): its users keep the interpreter, which reports what is
wrong with it. A row in error (a probability off one, a value outside its
domain) raises :class:`KernelFallback`: the caller re-runs that batch on
the interpreter, whose error names the rule and the state.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass
from functools import partial

import numpy as np

from ...ir.model import Model
from ..pauses import collector_paused
from ..evaluate import Tables
from . import drivers
from .codegen import Unsupported, generate, reads_branch
from .load import available, load
from . import tables as T
from .tables import translate
from .vm import VmModule, evaluator

_UNSET = object()  # (a lazily made attribute not made yet; None is a value)

ENGINES = ("numba", "numpy", "vm")
# the table-driven kernel's tables hold every variable's decision list under every action up to this many
# (action, variable) pairs (a header row each, the lists that differ written once; beyond, the model's own)
MAX_SPECIALISED_LISTS = 200_000
_NO_KEYS = np.zeros(1, np.int64)


class _Cold(Exception):
    """numba has not compiled this model's kernel before (``auto`` does not compile it)."""


class KernelFallback(Exception):
    """A row the kernel cannot decide: evaluate the batch with the interpreter."""


@dataclass(frozen=True)
class Level:
    """A BFS level's expansion (:meth:`Kernel.expand_level`)."""

    aptr: np.ndarray     # action a's pairs are aptr[a]:aptr[a + 1]
    rows: np.ndarray     # each pair's row
    keys: np.ndarray     # the branches, pair after pair: next states' packed keys
    prob: np.ndarray     # and probabilities
    rsum: np.ndarray     # per pair: the expected reward
    counts: np.ndarray   # per pair: its branches
    hits: np.ndarray     # per action: the default hits, next-state variables first
    stop: tuple | None   # (first action not expanded, whether for too many branches (else a row in error), the row)

    @property
    def stop_action(self) -> int | None:
        return None if self.stop is None else self.stop[0]


class TooManyBranches(Exception):
    """Row ``row`` of an expanded batch has more successor branches than allowed."""

    def __init__(self, row: int):
        super().__init__(row)
        self.row = row


def engine() -> str | None:
    """The engine ``SYMBIO_KERNEL`` asks for (``numba``, ``numpy``, ``vm``, ``off``: None), or ``auto``.

    ``vm`` (numpy's target without numba): the table-driven kernel, whose
    evaluator is compiled once per machine (tens of seconds) and loaded by
    later processes in about a second.

    Unset: the interpreter (what every backend was checked against). ``auto``:
    numba's kernel where its machine code is cached from an earlier run, else
    the interpreter (its test is a code generation per model, 0.1-1 s on the
    larger ones, so it is not the default either). A first numba compile of a model takes
    seconds to minutes (it is cached afterwards), more than most flat builds
    and simulations of small models take on the interpreter, so it is never
    paid unasked: ``SYMBIO_KERNEL=numba`` (or ``kernel_for(model, "numba")``)
    asks for it.
    """
    wanted = os.environ.get("SYMBIO_KERNEL", "").strip().lower()
    if wanted in ("", "off", "none", "0"):
        return None
    if wanted == "numpy":
        return "numpy"
    if wanted == "vm":
        return "vm" if available() else "numpy"
    if wanted == "numba":
        return "numba" if available() else "numpy"
    return "auto"


class RandomWalk:
    """A random policy's single-state steps drawing from ``rng``: :meth:`step` is
    ``kernel.step1_random(state, rng.random(), rng.random(kernel.n_vars))`` (the same numbers, so the same
    steps), in one compiled call a step where the kernel is table-driven and ``rng`` numpy's default
    generator (PCG64): the draws made in the call, no numpy call a step (as a gym environment's ``step``
    draws its own). ``rng`` stands where those calls would leave it after :meth:`close` (or the ``with``
    block); in between, it is not advanced."""

    def __init__(self, kernel: "Kernel", rng):
        from .uniforms import pcg_key

        self.kernel, self.rng = kernel, rng
        self.key = pcg_key(rng) if kernel.engine == "vm" else None
        if self.key is not None:
            m = kernel.module
            mask = np.zeros(kernel.n_actions, dtype=np.bool_)
            self._call = partial(m.m.walk_random, m.I1, m.F)
            self._args = (self.key, np.zeros(kernel.n_vars + 1), mask, m.W, m.FW)
            self._nxt, self._fw = m.nxt_view, m.FW

    def step(self, state: np.ndarray) -> tuple[np.ndarray, float, int]:
        """(successor, reward, action) of one step from ``state``; the successor is a buffer the next step
        overwrites. Raises :class:`KernelFallback` when the step is in error, ``ValueError`` when no action
        is applicable (the draws of the step made, as the calls would have made them)."""
        if self.key is None:
            return self.kernel.step1_random(state, self.rng.random(), self.rng.random(self.kernel.n_vars))
        a = self._call(state, *self._args)
        if a < 0:
            if a == -2:
                raise ValueError("no action is applicable")
            raise KernelFallback(0)
        return self._nxt, float(self._fw[-1]), int(a)

    def close(self) -> None:
        if self.key is not None:
            from .uniforms import pcg_store

            pcg_store(self.rng, self.key)

    def __enter__(self) -> "RandomWalk":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Kernel:
    """One model's compiled evaluation (rows are value indices, as :class:`~..evaluate.Batch`)."""

    def __init__(self, model: Model, engine_name: str, tables: Tables | None = None, warm_only: bool = False):
        t0 = time.perf_counter()
        self.model = model
        self.engine = engine_name
        self.vector = engine_name == "numpy"
        self.tables = tables = tables or Tables(model)  # (the flat builder's interpreter shares them)
        self.n_actions = len(model.actions)
        # each action's values of the action variables, and its index last (the generated code
        # picks the decision list of the action's group by it)
        assignment = np.array([a.assignment for a in model.actions], dtype=np.int64).reshape(
            self.n_actions, len(model.action_vars))
        self.assign = np.ascontiguousarray(np.hstack([assignment, np.arange(self.n_actions, dtype=np.int64)[:, None]]))
        self._one = None  # the single-state entry's buffers
        self._draw_runs = _UNSET  # (vm: made with the batched step's tables, at the first step; see draw_runs)
        self.uniform_fill = None  # the evaluator's fill of numpy's PCG64 doubles (:mod:`.uniforms`), on vm
        self.jit_time = 0.0
        if engine_name == "vm":  # the model as tables for the evaluator compiled once per machine
            # with each action's own decision lists for the flat builder, within reason (:meth:`_flat_program`)
            program = translate(model, tables, per_action=self.n_actions * max(len(model.interm_vars) + len(
                model.state_vars), 1) <= MAX_SPECIALISED_LISTS)
            def columns():  # the batched step's jump-free tables, at its first call (the flat builder never asks)
                try:
                    return translate(model, tables, columns=True)
                except (Unsupported, RecursionError):
                    return None  # the batched step runs row by row
            self.codegen_time = time.perf_counter() - t0
            t1 = time.perf_counter()
            self.module = VmModule(program, self.assign, columns=columns)
            self.jit_time = time.perf_counter() - t1
            self.n_interm, self.n_next = program.n_interm, program.n_next
            self.max_outcomes = program.max_outcomes
            self.branch_reward = program.branch_reward
            self.n_vars = self.n_interm + self.n_next
            self.uniform_fill = self.module.m.pcg64_fill
            return
        source = generate(model, tables, self.vector)
        text = source.text
        if not self.vector:
            text += drivers.scalar_drivers(source.n_interm, source.n_next, source.max_outcomes, source.branch_dep)
        self.module = load(text, jit=not self.vector, cached_only=warm_only)
        if self.module is None:
            raise _Cold()
        self.n_interm, self.n_next = source.n_interm, source.n_next
        self.n_vars = self.n_interm + self.n_next
        self.max_outcomes = source.max_outcomes
        self.branch_reward = source.branch_reward
        self.codegen_time = time.perf_counter() - t0

    @property
    def draw_runs(self):
        """The positions whose uniforms :meth:`step` reads, as runs (None: all; :func:`.tables.draw_runs`)."""
        if self._draw_runs is _UNSET:
            columns = self.module.columns if self.engine == "vm" else None
            self._draw_runs = T.draw_runs(columns) if columns is not None else None
        return self._draw_runs

    @draw_runs.setter
    def draw_runs(self, runs) -> None:
        self._draw_runs = runs

    def warm(self) -> float:
        """Compile (or load from numba's cache) every loop, on a tiny input; the seconds it took."""
        if self.vector:
            return 0.0
        if self.engine == "vm":  # its evaluator was compiled or loaded (and warmed) once per process
            return self.jit_time
        t0 = time.perf_counter()
        m = self.module
        s = np.zeros((1, self.n_next), np.int64)
        m.applicable_rows(s, np.zeros((1, self.n_actions), np.bool_))
        m.terminal_rows(s, np.zeros(1, np.bool_), np.zeros(1))
        if self.n_actions:
            m.step_rows(s, np.zeros(1, np.int64), self.assign, np.zeros((self.n_vars, 1)), np.zeros((1, self.n_next), np.int64),
                        np.zeros((1, self.n_interm), np.int64), np.zeros(1))
            m.step_one(s[0], self.assign[0], np.zeros(self.n_vars), np.zeros(self.n_interm, np.int64),
                       np.zeros(self.n_next, np.int64), np.empty(self.max_outcomes, np.int64), np.empty(self.max_outcomes),
                       np.zeros(1))
            m.expand_rows(s, self.assign[0], False, 0, 0, np.zeros((1, self.n_next), np.int64), np.zeros(1, np.int64),
                          np.zeros(1), np.zeros(1), np.zeros(self.n_vars, np.int64), 1)
            m.expand_keys(s, self.assign[0], False, 0, 0, np.zeros(self.n_next, np.int64), np.zeros(1, np.int64),
                          np.zeros(1, np.int64), np.zeros(1), np.zeros(1), np.zeros(self.n_vars, np.int64), 1)
        self.jit_time = time.perf_counter() - t0
        return self.jit_time

    # --- batched entries -------------------------------------------------------------

    def applicable(self, states: np.ndarray) -> np.ndarray:
        """(n, A) mask of the actions whose precondition holds."""
        states = _rows(states)
        out = np.zeros((states.shape[0], self.n_actions), dtype=bool)
        if self.vector:
            with np.errstate(all="ignore"):
                self.module.applicable(states, out)
        else:
            self.module.applicable_rows(states, out)
        return out

    def terminal(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(terminal mask, terminal reward: 0 where not terminal)."""
        states = _rows(states)
        n = states.shape[0]
        if self.vector:
            with np.errstate(all="ignore"):
                term = np.asarray(self.module.terminal(states), dtype=bool) & np.ones(n, bool)
                trew = np.zeros(n)
                if term.any():
                    trew[term] = np.asarray(self.module.terminal_reward(states[term]), dtype=float) + np.zeros(int(term.sum()))
            return term, trew
        term = np.zeros(n, dtype=bool)
        trew = np.zeros(n)
        self.module.terminal_rows(states, term, trew)
        return term, trew

    def step(self, states: np.ndarray, actions: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sample every row's successor and reward; ``u``: (variables, n) uniforms, interm first.

        Raises :class:`KernelFallback` when a row is in error.
        """
        states = _rows(states)
        n = states.shape[0]
        actions = np.ascontiguousarray(actions, dtype=np.int64)
        if self.vector:
            out = drivers.vector_step(self.module, states, self.assign[actions], u)
            if out is None:
                raise KernelFallback()
            return out
        new = np.empty if self.engine == "vm" else np.zeros  # the evaluator writes every row (or fails)
        nxt = new((n, self.n_next), np.int64)
        itm = new((n, self.n_interm), np.int64)
        rew = new(n)
        bad = self.module.step_rows(states, actions, self.assign, np.ascontiguousarray(u, dtype=np.float64), nxt, itm, rew)
        if bad >= 0:
            raise KernelFallback(int(bad))
        return nxt, rew

    def expand(self, states: np.ndarray, a: int, max_branches: int, check=None, max_total: int | None = None,
               mult: np.ndarray | None = None):
        """The successor branches of the first rows of ``states`` under action ``a``, in the interpreter's order.

        Returns (next rows, source row of each, probabilities, expected reward
        per row done, default hits with next-state variables first, as the flat
        builder counts them, rows done). It stops after the row that reaches
        ``max_total`` branches (the caller expands the rest next);
        ``check()`` runs between calls of the compiled loop (a CPU budget).
        ``mult`` (int64, one per state variable): numba's engine may return
        each next state as its packed key ``row @ mult`` instead (a 1-D
        array in place of the rows; the other engines return rows).
        Raises :class:`TooManyBranches`, :class:`KernelFallback`.
        """
        states = _rows(states)
        m = states.shape[0]
        need = bool(self.branch_reward[a])
        if self.vector:
            done = m
            while True:
                out, status = drivers.vector_expand(self.module, states[:done], self.assign[a], need, max_branches)
                if status == drivers.TOO_MANY:
                    if done == 1:
                        raise TooManyBranches(0)
                    done //= 2
                    continue
                if status != drivers.OK:
                    raise KernelFallback()
                nxt, src, prob, rsum, pos_hits = out
                return nxt, src, prob, rsum, self._hits(pos_hits), done
        cap = max(4096, min(8 * m, 1 << 20))  # branches of a buffer (untouched pages of np.empty cost nothing)
        rows_out, src_out, p_out = [], [], []
        rsum = np.zeros(m)
        pos_hits = np.zeros(self.n_vars, np.int64)
        lo = total = 0
        act = self.assign[a]
        keyed = mult is not None and self.engine in ("numba", "vm")
        if keyed:
            mult = np.ascontiguousarray(mult, dtype=np.int64)
        if self.engine == "vm":
            flat = self._flat_program()
            if flat.branch_dep is not None:  # the action's own decision lists and reward
                cbase, dep, roff = (a + 1) * self.n_vars, flat.branch_dep[a], int(flat.reward_at[a])
            else:
                cbase, dep, roff = 0, self._reads_any, int(flat.I[T.H_REW])
            vm_mult = mult if keyed else np.zeros(self.n_next, np.int64)
        while lo < m and (max_total is None or total < max_total):
            if check is not None:
                check()
            buf = np.empty(cap, np.int64) if keyed else np.empty((cap, self.n_next), np.int64)
            src = np.empty(cap, np.int64)
            p = np.empty(cap)
            if self.engine == "vm":
                r, nb, status = self.module.expand_rows(
                    states, act, need, lo, m, keyed, vm_mult, cbase, dep, roff, buf if keyed else _NO_KEYS,
                    _no_rows(self.n_next) if keyed else buf, src, p, rsum[lo:], pos_hits, max_branches, flat)
            elif keyed:
                r, nb, status = self.module.expand_keys(states, act, need, lo, m, mult, buf, src, p, rsum[lo:], pos_hits,
                                                        max_branches)
            else:
                r, nb, status = self.module.expand_rows(states, act, need, lo, m, buf, src, p, rsum[lo:], pos_hits,
                                                        max_branches)
            if status == drivers.ERROR:
                raise KernelFallback(int(r))
            if status == drivers.TOO_MANY:
                raise TooManyBranches(int(r))
            rows_out.append(buf[:nb])
            src_out.append(src[:nb])
            p_out.append(p[:nb])
            total += nb
            if status == drivers.FULL:
                cap = cap * 4 if r == lo else min(cap * 4, 1 << 20)  # a row's branches did not fit: a bigger buffer
            lo = r
        hits = self._hits(pos_hits)
        if len(rows_out) == 1:
            return rows_out[0], src_out[0], p_out[0], rsum[:lo], hits, lo
        return np.concatenate(rows_out), np.concatenate(src_out), np.concatenate(p_out), rsum[:lo], hits, lo

    def expand_level(self, states: np.ndarray, app: np.ndarray, max_branches: int, mult: np.ndarray):
        """Every (row, action) pair of ``app`` (rows x actions) expanded in one call of the compiled loop,
        each next state as its packed key ``row @ mult``; None where the engine has no such loop (not the
        table-driven kernel, or the model's lists are not specialised per action).

        Returns a :class:`Level`: the pairs grouped by action (``aptr``, ``rows``), their branches in that
        order (keys, probabilities), each pair's expected reward and branch count, each action's default
        hits (next-state variables first). ``stop`` names the first action not expanded and why (a row in
        error: the caller expands it another way; too many branches at ``stop_row``); else None.
        """
        flat = self._flat_program() if self.engine == "vm" else None
        if flat is None or flat.branch_dep is None or mult is None:
            return None
        A, nv = self.n_actions, self.n_vars
        lv = self.__dict__.get("_level")
        if lv is None:  # the actions' tables as flat arrays, once
            dptr = np.zeros(A + 1, np.int64)
            np.cumsum([d.size for d in flat.branch_dep], out=dptr[1:])
            lv = self._level = (np.ascontiguousarray(np.concatenate(flat.branch_dep), dtype=np.int64), dptr,
                                np.ascontiguousarray(flat.reward_at, dtype=np.int64),
                                np.array(self.branch_reward, dtype=np.bool_))
        deps, dptr, roffs, need = lv
        mult_ = np.ascontiguousarray(mult, dtype=np.int64)
        states = _rows(states)
        acts, rows = np.nonzero(app.T)  # grouped by action, each action's rows in order
        aptr = np.zeros(A + 1, np.int64)
        np.cumsum(np.bincount(acts, minlength=A), out=aptr[1:])
        P = rows.size
        ratio = self.__dict__.get("_level_ratio", 4.0)  # the most branches a pair had in a level so far
        cap = max(4096, int(P * ratio * 1.125) + 64)
        keys, src, p = np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap)
        rsum, counts, hits = np.zeros(P), np.zeros(P, np.int64), np.zeros((A, nv), np.int64)
        a0 = p0 = nb = 0
        stop = None
        while True:
            a0, p0, nb, status = self.module.expand_level(states, rows, aptr, need, mult_, deps, dptr, roffs, a0, p0, nb,
                                                          keys, src, p, rsum, counts, hits, max_branches)
            if status == drivers.FULL:  # the pair's branches do not fit: larger buffers, from that pair on
                cap *= 4
                keys, src, p = (np.concatenate([x[:nb], np.empty(cap - nb, x.dtype)]) for x in (keys, src, p))
                continue
            if status != drivers.OK:
                stop = (int(a0), status == drivers.TOO_MANY, int(rows[p0]))
                nb = int(counts[:aptr[a0]].sum())  # (the actions before it are whole)
            break
        if P and stop is None:
            self._level_ratio = max(ratio, nb / P)
        return Level(aptr, rows, keys[:nb], p[:nb], rsum, counts, self._hits(hits), stop)

    def _flat_program(self):
        """The table-driven kernel's tables for the enumeration (with each action's own decision lists and
        reward: :func:`.tables.translate` ``per_action``, unless the model has too many of them); what reads
        what where they are the model's lists only (every variable on every branch prefix)."""
        if self.module.program.branch_dep is None and self.__dict__.get("_reads_any") is None:
            nv = self.n_vars
            self._reads_any = np.concatenate([np.ones(nv, np.int64), np.zeros(nv + 1, np.int64)])
        return self.module.program

    def _hits(self, pos_hits: np.ndarray) -> np.ndarray:
        """Positions (interm first, the last axis) to the flat builder's layout (next-state variables first)."""
        if not self.n_interm:
            return pos_hits
        return np.concatenate([pos_hits[..., self.n_interm:], pos_hits[..., : self.n_interm]], axis=-1)

    # --- the single-state entry ------------------------------------------------------------

    def applicable1(self, state: np.ndarray) -> np.ndarray:
        """The applicable-action mask of one state (a buffer the next call overwrites)."""
        if self.vector:
            return self.applicable(np.asarray(state, np.int64)[None, :])[0]
        out = self.__dict__.get("_app1")
        if out is None:
            out = self._app1 = np.zeros(self.n_actions, dtype=np.bool_)
        self.module.applicable(state, out)
        return out

    def step1(self, state: np.ndarray, action: int, u: np.ndarray) -> tuple[np.ndarray, float]:
        """One state's successor and reward (numba: one compiled call, no numpy per variable).

        The returned row is a buffer the next call overwrites: copy it to keep it.
        """
        if self.vector:
            nxt, rew = self.step(np.asarray(state, np.int64)[None, :], np.array([action]), np.asarray(u)[:, None])
            return nxt[0], float(rew[0])
        if self.engine == "vm":
            m = self.module
            if m.m.step_action(m.I1, m.F, state, action, u, m.W, m.FW) < 0:
                raise KernelFallback(0)
            return m.nxt_view, float(m.FW[-1])
        one = self._one
        if one is None:
            one = self._one = (np.zeros(self.n_interm, np.int64), np.zeros(self.n_next, np.int64),
                               np.empty(self.max_outcomes, np.int64), np.empty(self.max_outcomes), np.zeros(1))
        itm, nxt, ok, op, rew = one
        itm[:] = 0
        nxt[:] = 0
        if self.module.step_one(state, self.assign[action], u, itm, nxt, ok, op, rew) < 0:
            raise KernelFallback(0)
        return nxt, float(rew[0])

    def step1_random(self, state: np.ndarray, ua: float, u: np.ndarray) -> tuple[np.ndarray, float, int]:
        """One state's step under a uniformly random applicable action (the ``int(ua * count)``-th in index
        order): (successor, reward, action), one compiled call on the table-driven kernel (a random policy's
        rollout step); the successor is a buffer the next call overwrites. Raises :class:`KernelFallback`
        when the step is in error, ``ValueError`` when no action is applicable."""
        if self.engine != "vm":
            acts = np.flatnonzero(self.applicable1(state))
            if acts.size == 0:
                raise ValueError("no action is applicable")
            a = int(acts[min(int(ua * acts.size), acts.size - 1)])
            nxt, rew = self.step1(state, a, u)
            return nxt, rew, a
        call = self.__dict__.get("_random1")
        if call is None:  # the evaluator's entry with the model's tables bound: one Python frame a step
            m = self.module
            mask = np.zeros(self.n_actions, dtype=np.bool_)
            call = self._random1 = (partial(m.m.step_random, m.I1, m.F), mask, m.W, m.FW, m.nxt_view)
        step, mask, W, FW, nxt = call
        a = step(state, ua, u, mask, W, FW)
        if a < 0:
            if a == -2:
                raise ValueError("no action is applicable")
            raise KernelFallback(0)
        return nxt, float(FW[-1]), int(a)

    def random_walk(self, rng) -> "RandomWalk":
        """Single-state steps under a uniformly random applicable action drawing from ``rng``
        (:class:`RandomWalk`)."""
        return RandomWalk(self, rng)

    def random_actions(self, states: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, int]:
        """A uniformly random applicable action per row (the ``int(u[r] * count)``-th in index order) and
        the first row where none is applicable (-1: none such), one compiled call: a random policy's batch
        (the table-driven kernel only; :class:`KernelFallback` on the others)."""
        if self.engine != "vm":
            raise KernelFallback()
        states = _rows(states)
        n = states.shape[0]
        out = np.zeros(n, np.int64)
        bad = self.module.random_rows(states, np.ascontiguousarray(u, dtype=np.float64), out)
        return out, int(bad)

    def most_likely(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(next rows, rewards) of the most likely determinisation: every variable its most likely value.

        The table-driven kernel only; raises :class:`KernelFallback` on the
        others and for a batch with a row in error (the interpreter decides it).
        """
        if self.engine != "vm":
            raise KernelFallback()
        states = _rows(states)
        n = states.shape[0]
        nxt = np.zeros((n, self.n_next), np.int64)
        rew = np.zeros(n)
        if self.module.likely_rows(states, np.ascontiguousarray(actions, dtype=np.int64), nxt, rew) >= 0:
            raise KernelFallback()
        return nxt, rew

    def likelihood(self, states: np.ndarray, actions: np.ndarray, next_states: np.ndarray) -> np.ndarray:
        """p(next_state | state, action) per row, summed over the intermediates (table-driven kernel only).

        Raises :class:`KernelFallback` as :meth:`most_likely` does.
        """
        if self.engine != "vm":
            raise KernelFallback()
        states = _rows(states)
        out = np.zeros(states.shape[0])
        if self.module.likelihood_rows(states, np.ascontiguousarray(actions, dtype=np.int64), _rows(next_states),
                                       out) >= 0:
            raise KernelFallback()
        return out

    def expected_rewards(self, states: np.ndarray, actions: np.ndarray, needed: np.ndarray) -> np.ndarray:
        """E[reward | state, action] per row, enumerating the variable positions ``needed`` (interm first).

        ``needed``: ascending positions of the variables the reward reads and
        of what they read (the others stay 0). Table-driven kernel only;
        raises :class:`KernelFallback` as :meth:`most_likely` does.
        """
        if self.engine != "vm":
            raise KernelFallback()
        states = _rows(states)
        out = np.zeros(states.shape[0])
        if self.module.expected_reward_rows(states, np.ascontiguousarray(actions, dtype=np.int64),
                                            np.ascontiguousarray(needed, dtype=np.int64), out) >= 0:
            raise KernelFallback()
        return out

    def likelihood_matrix(self, state: np.ndarray, actions: np.ndarray, next_states: np.ndarray) -> np.ndarray:
        """(A, K): p(next_states[k] | state, actions[a]) for a model without intermediates (the distribution of
        a next-state variable that reads no other's next value computed once per action).

        Table-driven kernel only; raises :class:`KernelFallback` for another
        model (:meth:`likelihood` row by row then) or an action in error.
        """
        if self.engine != "vm" or self.n_interm:
            raise KernelFallback()
        acts = np.ascontiguousarray(actions, dtype=np.int64)
        dst = _rows(next_states)
        out = np.zeros((acts.size, dst.shape[0]))
        if self.module.likelihood_matrix(np.ascontiguousarray(state, dtype=np.int64), acts, dst, self.reads_next,
                                         out) >= 0:
            raise KernelFallback()
        return out

    @property
    def reads_next(self) -> np.ndarray:
        """Per next-state variable: 1 where its rules read a next-state (or intermediate) value."""
        got = self.__dict__.get("_reads_next")
        if got is None:
            got = self._reads_next = np.array([int(reads_branch(cpd)) for cpd in self.model.next_cpds],
                                              dtype=np.int64)
        return got


def search_kernel(model: Model, load: bool = True) -> Kernel | None:
    """The kernel an online planner (UCT) steps single states and small batches with, or None.

    It is the table-driven one (``vm``), whose evaluator numba compiles once
    per machine (tens of seconds) and a process loads in about a second.
    ``SYMBIO_KERNEL=vm`` asks for it (compiling it if need be); unset or
    ``auto``, it is used where it is loaded in this process already, or,
    with ``load``, compiled on this machine before (a planner under a short
    deadline passes ``load=False``: its decision does not wait a second for
    the load); any other value (``off``, ``numpy``, ``numba``) keeps the
    interpreter.
    """
    wanted = _search_wanted()
    if wanted is None:
        return None
    from . import vm
    if not vm.loaded() and wanted != "vm" and not (load and vm.cached()):
        return None
    return kernel_for(model, "vm")


def flat_default() -> str:
    """How the flat builder's default (``build_flat(use_kernel=True)`` with ``SYMBIO_KERNEL`` unset, or
    ``auto`` where numba's code of the model is not cached) uses the table-driven kernel: ``now`` (its
    evaluator is loaded in this process), ``later`` (compiled on this machine: worth its load, about a
    second, only for a build that runs longer than that on the interpreter) or ``""`` (not compiled
    here, numba absent, or ``SYMBIO_KERNEL`` names an engine or ``off``: that decides). Never a compile."""
    if os.environ.get("SYMBIO_KERNEL", "").strip().lower() not in ("", "auto") or not available():
        return ""
    from . import vm
    if vm.loaded():
        return "now"
    return "later" if vm.cached() else ""


def warm_search_kernel() -> bool:
    """Load the search kernel's evaluator (compiling it once per machine if need be); False when it is not wanted."""
    if _search_wanted() is None:
        return False
    from . import vm
    vm.evaluator()
    return True


def search_kernel_cold() -> bool:
    """Whether :func:`warm_search_kernel` would compile (not only load) the evaluator."""
    from . import vm
    return _search_wanted() is not None and not vm.cached()


def _search_wanted() -> str | None:
    wanted = os.environ.get("SYMBIO_KERNEL", "").strip().lower()
    if wanted not in ("", "auto", "vm") or not available():
        return None
    return wanted


def _small(model: Model) -> bool:
    """A model whose product of domains is tiny: the interpreter is as fast as loading a kernel."""
    size = max(len(model.actions), 1)
    for v in model.state_vars:
        size *= len(v.domain) + 1
        if size > 50_000:
            return False
    return True


def _no_rows(n: int) -> np.ndarray:
    """A (1, n) placeholder for the rows a keyed expansion does not write."""
    return np.zeros((1, max(n, 1)), np.int64)


def _rows(states) -> np.ndarray:
    s = np.asarray(states)
    if s.dtype != np.int64 or not s.flags.c_contiguous:
        s = np.ascontiguousarray(s, dtype=np.int64)
    return s


_CACHE: dict[tuple[int, str], tuple[Model, Kernel | None]] = {}
_LOCK = threading.Lock()
_CACHE_SIZE = 32


def kernel_for(model: Model, engine_name: str | None = "env", tables: Tables | None = None) -> Kernel | None:
    """The kernel of ``model`` (kept per model object), or None: the interpreter.

    ``engine_name``: ``numba``, ``numpy``, ``auto`` (numba's where it is
    cached, else None), None, or ``env`` (what ``SYMBIO_KERNEL`` says, see
    :func:`engine`). None too for a model the emitter cannot translate.
    """
    if engine_name == "env":
        engine_name = engine()
    warm_only = engine_name == "auto"
    if warm_only:
        if not available() or _small(model):
            return None
        engine_name = "numba"
    if engine_name in ("numba", "vm") and not available():
        engine_name = "numpy"
    if engine_name is None:
        return None
    key = (id(model), "auto" if warm_only else engine_name)
    with _LOCK:
        hit = _CACHE.get(key)
        if hit is not None and hit[0] is model:
            return hit[1]
    try:
        if engine_name == "vm":  # the evaluator's first load (or compile) is numba's: before the pause
            evaluator()
        if engine_name == "numba":  # (numba's own compiler makes cycles to collect)
            kernel = Kernel(model, engine_name, tables, warm_only)
        else:
            with collector_paused():  # (the tables are ~10^4 objects that live on, as a compile's)
                kernel = Kernel(model, engine_name, tables, warm_only)
    except _Cold:
        kernel = None  # kept as None under "auto": an explicit request compiles it
    except (Unsupported, RecursionError):
        kernel = None
    with _LOCK:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = (model, kernel)
    return kernel
