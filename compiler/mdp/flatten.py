"""The flat model: the reachable states of a factored model, enumerated.

A breadth-first search from the initial states over the factored model,
vectorised per action over a whole BFS layer: every successor branch of
every (state, action) pair is expanded variable by variable (intermediates in
their order, then next-state variables in theirs), then branches are merged
by their packed state key. The result holds per-action sparse transition
matrices (scipy CSR, stacked action-major), rewards, applicability and
terminal masks. Value iteration, HYPE's fast path and the simulator use it.
"""

from __future__ import annotations

import gc
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ...errors import LimitError, ModelError
from .evaluate import Batch, Compiler, CPDEvaluator, RewardEvaluator, Tables, full
from .kernel import KernelFallback, TooManyBranches, flat_default, kernel_for, vm
from ..ir.expr import Layer
from ..ir.model import UNDEF, Model
from .program import ActionProgram, specialize_cpd, specialize_reward  # noqa: F401 (re-exported)
from ..ir.values import format_value

DEFAULT_MAX_STATES = 2_000_000
# CPU seconds ``symbio compile`` enumerates for when --max-states is not given (benchmarks/enumeration_budget.py:
# the states per CPU second vary a hundredfold across the IPPC corpus, 100 to 20,000, so a budget of states
# cannot bound the time; every instance 1 that enumerates at all does so in under 4 CPU seconds, SysAdmin 1's
# 1,024 states with their 11 million branches the slowest)
COMPILE_BUDGET_S = 5.0
_CHUNK_ROWS = 1 << 18  # rows of one batch of (state, action) pairs
_FLUSH_ROWS = 1 << 22  # successor rows held before they become state ids
# a BFS level of at most this many (state, action) pairs is expanded in one compiled call (the kernel's
# Kernel.expand_level; a call per action and batch costs ~20 us, more than a small level's rows)
_LEVEL_PAIRS = 1 << 14
DEFAULT_MAX_TRANSITIONS = 50_000_000
# CPU seconds the default build runs on the interpreter before it loads the table-driven kernel's evaluator
# (compiled on the machine, not loaded in the process: about a second of numba's start-up and cache). As
# long as the load itself (rent until the rent paid equals the price): a build is then never more than twice
# as slow as it would have been with the right choice made in advance, whatever its size; at 0.5 s the
# mission's build (0.3 s on the interpreter, 0.5-0.6 s of CPU on a busy machine) crossed it and a one-off
# solve paid numba's import
VM_LOAD_AFTER_S = 1.0


@dataclass(frozen=True, eq=False)
class FlatModel:
    """The reachable part of a model as arrays (rows of ``transitions``: a*n + s)."""

    model: Model
    states: np.ndarray            # (n, state vars) value indices; undefined = len(domain)
    transitions: sp.csr_matrix    # (A*n, n), action-major
    reward: np.ndarray            # (A, n) expected reward of applicable pairs
    applicable: np.ndarray        # (A, n) bool; terminal states have no action
    terminal: np.ndarray          # (n,) bool
    terminal_reward: np.ndarray   # (n,)
    init_ids: np.ndarray          # initial state ids
    init_probs: np.ndarray
    default_hits: np.ndarray = field(default=None)  # (A, next vars + interm vars): default firings
    build_time: float = 0.0

    @property
    def n_states(self) -> int:
        return self.states.shape[0]

    @property
    def n_actions(self) -> int:
        return self.reward.shape[0]

    def P(self, a: int) -> sp.csr_matrix:
        """The (n, n) transition matrix of action ``a`` (a view, no copy)."""
        n = self.n_states
        m = self.transitions
        ip = m.indptr[a * n : (a + 1) * n + 1]
        lo, hi = ip[0], ip[-1]
        return sp.csr_matrix((m.data[lo:hi], m.indices[lo:hi], ip - lo), shape=(n, n), copy=False)

    def state_values(self, s: int) -> tuple:
        """The values of state ``s`` (UNDEF where undefined)."""
        out = []
        for var, k in zip(self.model.state_vars, self.states[s]):
            out.append(UNDEF if k == len(var.domain) else var.domain[k])
        return tuple(out)

    def describe_state(self, s: int) -> str:
        return describe_values(self.model, self.states[s])

    def lookup(self, rows: np.ndarray) -> np.ndarray:
        """State ids of value-index rows (-1 for a row that is not reachable)."""
        table = self.__dict__.get("_lookup")
        if table is None:
            radix = [int(r) for r in self.states.max(axis=0, initial=0) + 2]
            codec = _KeyCodec(radix)
            keys = codec.encode(self.states)
            order = np.argsort(keys, kind="stable")
            table = (codec, keys[order], order)
            object.__setattr__(self, "_lookup", table)
        codec, keys, order = table
        rows = np.asarray(rows, dtype=np.int64)
        if self.states.shape[1] == 0:  # no state variables: every row is the one state
            return np.full(rows.shape[0] if rows.ndim == 2 else 1, 0 if self.n_states else -1, dtype=np.int64)
        rows = rows.reshape(-1, self.states.shape[1])
        inside = np.all(rows < np.array(codec.radix) - 1, axis=1) if rows.size else np.ones(rows.shape[0], bool)
        q = codec.encode(np.where(inside[:, None], rows, 0))
        pos = np.clip(np.searchsorted(keys, q), 0, max(keys.size - 1, 0))
        found = inside & (keys.size > 0) & (keys[pos] == q) if keys.size else np.zeros(q.size, bool)
        return np.where(found, order[pos], -1)


def describe_values(model: Model, row) -> str:
    """A state in its domain's own syntax: ``{located(mbot)=bed, ...}``."""
    style = "rddl" if model.language == "rddl" else "prolog"
    parts = []
    for var, k in zip(model.state_vars, row):
        k = int(k)
        shown = "undefined" if k == len(var.domain) else format_value(var.domain[k], style)
        parts.append(f"{format_value(var.name, style)}={shown}")
    return "{" + ", ".join(parts) + "}"


# --- state keys -------------------------------------------------------------------


class _KeyCodec:
    """Packs a state row into an int64 (mixed radix) or, if too wide, raw bytes; and back."""

    def __init__(self, radix: list[int]):
        self.radix = radix
        total = 1
        for r in radix:
            total *= max(r, 1)
        self.size = total  # the number of distinct packed keys
        self.packed = total < (1 << 62)
        if self.packed:
            mult = np.ones(len(radix), dtype=np.int64)
            for i in range(len(radix) - 2, -1, -1):
                mult[i] = mult[i + 1] * radix[i + 1]
            self.mult = mult
            self.bases = np.array([max(r, 1) for r in radix], dtype=np.int64)
        self.dtype = np.int64 if self.packed else np.dtype((np.void, 8 * max(len(radix), 1)))

    def encode(self, rows: np.ndarray) -> np.ndarray:
        if self.packed:
            if not rows.shape[1]:
                return np.zeros(rows.shape[0], np.int64)
            return (rows if rows.dtype == np.int64 else rows.astype(np.int64)) @ self.mult
        r = np.ascontiguousarray(rows.astype(np.int64))
        return r.view(self.dtype).ravel()

    def decode(self, keys: np.ndarray) -> np.ndarray:
        """The rows of ``keys`` (the inverse of :meth:`encode`)."""
        n_vars = len(self.radix)
        if not self.packed:
            return np.ascontiguousarray(keys).view(np.int64).reshape(-1, n_vars).copy()
        if not n_vars:
            return np.zeros((keys.shape[0], 0), dtype=np.int64)
        rows = np.asarray(keys, dtype=np.int64)[:, None] // self.mult  # (two calls whatever the variables)
        rows %= self.bases
        return rows


# a state table indexed by the packed key itself (no search) while the product of the domains is at most this;
# its pages are allocated lazily (np.zeros), so only the keys met cost memory
_DENSE_KEYS = 1 << 25


class _StateIndex:
    """State ids of packed keys, assigned in discovery order: a dense table, or a sorted key table."""

    def __init__(self, codec: _KeyCodec, n_vars: int, max_states: int = DEFAULT_MAX_STATES):
        self.codec = codec
        self.dense = codec.packed and codec.size <= _DENSE_KEYS
        if self.dense:  # id + 1 of each key's state; 0: not met
            self.table = np.zeros(codec.size, dtype=np.int32 if max_states < 2**31 - 2 else np.int64)
        else:
            self.keys = np.zeros(0, dtype=codec.dtype)
            self.ids = np.zeros(0, dtype=np.int64)
        # the rows in the narrowest unsigned type that holds every value index (booleans: a byte a variable,
        # an eighth of int64's memory, so a large instance stops at --max-states before memory runs out)
        widest = max((max(r, 1) - 1 for r in codec.radix), default=0)
        self.row_dtype = next(t for t in (np.uint8, np.uint16, np.uint32, np.int64) if widest <= np.iinfo(t).max)
        self.buffer = np.zeros((1024, n_vars), dtype=self.row_dtype)
        self.count = 0
        self.n_vars = n_vars

    def lookup_or_add(self, keys: np.ndarray, limit: int) -> tuple[np.ndarray, np.ndarray]:
        """Ids of the states of ``keys`` (adding new states, in order of first appearance); also the new ids."""
        if self.dense and vm.loaded():  # the same ids and fresh keys in one compiled pass, where it is loaded
            ids = np.empty(keys.shape[0], dtype=self.table.dtype)  # (int32 for the CSR indices, mostly)
            fresh = np.empty(keys.shape[0], dtype=np.int64)
            nf = vm.evaluator().dense_ids(self.table, np.ascontiguousarray(keys, dtype=np.int64), self.count, ids, fresh)
            return ids, self._add(fresh[:nf], limit)
        if self.dense:
            ids = self.table[keys]  # (int32 for the CSR indices, mostly)
            miss = np.flatnonzero(ids == 0)
            if miss.size == 0:
                ids -= 1
                return ids, np.zeros(0, dtype=np.int64)
            missed = keys[miss]
            uniq, first = np.unique(missed, return_index=True)
            fresh = uniq[np.argsort(first, kind="stable")]  # new states get ids in order of first appearance
            new_ids = self._add(fresh, limit)
            self.table[fresh] = new_ids + 1
            ids[miss] = self.table[missed]
            ids -= 1
            return ids, new_ids
        uniq, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        pos = np.searchsorted(self.keys, uniq)
        pos_c = np.minimum(pos, max(self.keys.size - 1, 0))
        known = (self.keys.size > 0) & (self.keys[pos_c] == uniq) if self.keys.size else np.zeros(uniq.size, bool)
        uid = np.empty(uniq.size, dtype=np.int64)
        uid[known] = self.ids[pos_c[known]]
        new = np.flatnonzero(~known)
        # new states get ids in order of first appearance (deterministic BFS order)
        new = new[np.argsort(first[new], kind="stable")]
        new_ids = self._add(uniq[new], limit)
        uid[new] = new_ids
        if new.size:
            by_key = np.sort(new)  # uniq is sorted, so these keys are too
            ins = np.searchsorted(self.keys, uniq[by_key])
            self.keys = np.insert(self.keys, ins, uniq[by_key])
            self.ids = np.insert(self.ids, ins, uid[by_key])
        return uid[inverse.ravel()], new_ids

    def _add(self, fresh: np.ndarray, limit: int) -> np.ndarray:
        """Ids for the keys ``fresh`` (new states, in their order); their rows join the buffer."""
        new_ids = np.arange(self.count, self.count + fresh.size, dtype=np.int64)
        if self.count + fresh.size > limit:
            raise LimitError(
                f"more than {limit} reachable states (found {self.count + fresh.size} so far); "
                "raise --max-states, or use a sampling backend (--backend hype)"
            )
        if fresh.size:
            need = self.count + fresh.size
            if need > self.buffer.shape[0]:
                # doubling, but never past the state limit (the last doubling would be most of the memory)
                room = max(need, min(2 * self.buffer.shape[0], limit))
                grown = np.zeros((room, self.n_vars), dtype=self.row_dtype)
                grown[: self.count] = self.buffer[: self.count]
                self.buffer = grown
            self.buffer[self.count : need] = self.codec.decode(fresh)
            self.count = need
        return new_ids

    def rows_of(self, ids: np.ndarray) -> np.ndarray:
        return self.buffer[ids].astype(np.int64)

    def all_rows(self) -> np.ndarray:
        return self.buffer[: self.count].astype(np.int64)


# --- the builder ---------------------------------------------------------------------


class EnumerationBudget(LimitError):
    """The enumeration ran out of its CPU budget (``build_flat(budget_s=...)``): not a failure of the model."""


class _Budget:
    """A CPU-time budget (the process's, so a busy machine does not change where it stops)."""

    def __init__(self, seconds: float | None):
        self.seconds = seconds
        self.end = None if seconds is None else time.process_time() + seconds
        self.states = 0
        self.branches = 0

    def check(self) -> None:
        if self.end is not None and time.process_time() > self.end:
            raise EnumerationBudget(
                f"not enumerated: the budget of {self.seconds:g} CPU seconds ran out after {self.states:,} states"
                f" and {self.branches:,} successor branches (give --max-states N to enumerate up to N states)")


def _too_many_branches(model: Model, row: np.ndarray, a: int) -> LimitError:
    return LimitError(
        f"the state {describe_values(model, row)} has more than {MAX_BRANCHES} successor branches under"
        f" {model.action_label(a)}; the flat model cannot hold them (use a sampling backend: --backend hype)")


def _too_many_transitions(limit: int, states: int) -> LimitError:
    return LimitError(
        f"more than {limit} transitions (at {states} states so far); the flat model would not fit in memory:"
        " use a sampling backend (--backend hype)")


def build_flat(model: Model, max_states: int = DEFAULT_MAX_STATES, timings: dict | None = None,
               max_transitions: int = DEFAULT_MAX_TRANSITIONS, budget_s: float | None = None,
               use_kernel: bool | str = True) -> FlatModel:
    """Enumerate the states reachable from the initial states of ``model``.

    Python's cyclic garbage collector is paused meanwhile (the builder makes no cycles; its many small
    arrays set off collections that walk every live object of the process, the model's included: ~5 %
    of a 10^5-state build).

    ``budget_s``: stop (:class:`EnumerationBudget`, a LimitError) after that
    many CPU seconds of the process; checked between batches and between
    the variables a batch branches on.

    ``use_kernel``: expand successors with the model's compiled kernel
    (:func:`~symbio.compiler.mdp.kernel.kernel_for`: True is what
    ``SYMBIO_KERNEL`` says; unset, the table-driven kernel where its
    evaluator is compiled on the machine (:func:`~symbio.compiler.mdp.kernel.flat_default`:
    at once where it is loaded in the process, else after
    :data:`VM_LOAD_AFTER_S` CPU seconds on the interpreter), never
    compiling it; an engine name asks for that one; False the interpreter).
    The flat model is the same array for array: the same branches in the
    same order.
    """
    with _collector_paused():
        return _build_flat(model, max_states, timings, max_transitions, budget_s, use_kernel)


@contextmanager
def _collector_paused():
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _build_flat(model: Model, max_states: int, timings: dict | None, max_transitions: int, budget_s: float | None,
                use_kernel: bool | str) -> FlatModel:
    t0 = time.perf_counter()
    budget = _Budget(budget_s)
    engine = "env" if use_kernel is True else (use_kernel or None)
    kernel = kernel_for(model, engine) if engine else None
    tables = kernel.tables if kernel is not None else Tables(model)
    compiler = Compiler(tables)
    undef_state, undef_interm = model.may_be_undefined()
    radix = [len(v.domain) + (1 if u else 0) for v, u in zip(model.state_vars, undef_state)]
    codec = _KeyCodec(radix)
    index = _StateIndex(codec, len(model.state_vars), max_states)
    A = len(model.actions)
    Vs, Vi = len(model.state_vars), len(model.interm_vars)
    mult = codec.mult if codec.packed else None  # the kernel may pack the successors itself

    current_action = [None]  # the index of the action being expanded (its label is written only for a message)

    def describe(batch: Batch, row: int) -> str:
        text = "state " + describe_values(model, batch.cur[row])
        if current_action[0] is not None:
            text += f" with action {model.action_label(current_action[0])}"
        return text

    # the default: the table-driven kernel where its evaluator is loaded; where it is only compiled on the
    # machine, loaded once the interpreter has run for longer than the load takes (the same arrays either way)
    switch = flat_default() if use_kernel is True and kernel is None else ""
    if switch == "now":
        kernel = kernel_for(model, "vm", tables=tables)
        switch = ""
    started = time.process_time()
    programs: list[ActionProgram | None] = [None] * A

    def program(a: int) -> ActionProgram:  # the interpreter's, built when first needed
        if programs[a] is None:
            programs[a] = ActionProgram(model, compiler, tables, a, describe)
        return programs[a]

    terminal_fn = compiler.bool_fn(model.terminal) if kernel is None else None
    term_reward = None
    if kernel is None:
        for a in range(A):
            program(a)
        term_reward = RewardEvaluator(
            compiler, specialize_reward(model.terminal_reward, None, [v.domain for v in model.action_vars])
        )

    # initial states
    init_rows = np.zeros((len(model.initial), Vs), dtype=np.int64)
    for i, init in enumerate(model.initial):
        for j, (var, v) in enumerate(zip(model.state_vars, init.values)):
            init_rows[i, j] = len(var.domain) if v is UNDEF else var.domain.index(v)
    init_ids_all, _ = index.lookup_or_add(codec.encode(init_rows), max_states)
    init_probs_full = np.zeros(index.count)
    np.add.at(init_probs_full, init_ids_all, [i.prob for i in model.initial])
    init_ids = np.flatnonzero(init_probs_full > 0)
    init_probs = init_probs_full[init_ids]

    # per action, in the order of their source states (a BFS expands states in id order): each expanded
    # state's id and branch count, the branches' target ids and probabilities; assembled into CSR at the end
    trip_src, trip_cnt = [[] for _ in range(A)], [[] for _ in range(A)]
    trip_cols, trip_p = [[] for _ in range(A)], [[] for _ in range(A)]
    last_src = np.full(A, -1, dtype=np.int64)
    rew_v = [[] for _ in range(A)]  # per action: the expected rewards of the states in trip_src
    terminal_ids, terminal_vals = [], []
    hits = np.zeros((A, Vs + Vi), dtype=np.int64)

    frontier = np.arange(index.count, dtype=np.int64)
    branches = 0
    successor_keys, successor_meta, discovered = [], [], []

    def flush():
        """Turn the pending successor keys into state ids (new states join the next frontier)."""
        if not successor_keys:
            return
        keys = successor_keys[0] if len(successor_keys) == 1 else np.concatenate(successor_keys)
        ids, new_ids = index.lookup_or_add(keys, max_states)
        off = 0
        for a, cnt in successor_meta:
            trip_cols[a].append(ids[off : off + cnt])
            off += cnt
        discovered.append(new_ids)
        successor_keys.clear()
        successor_meta.clear()

    def record(a, chunk, nxt, counts, prob, rsum, chunk_hits) -> None:
        """The branches of rows ``chunk`` of the level (``counts`` per row, ``nxt`` rows or keys) under ``a``."""
        hits[a] += chunk_hits
        sources = frontier[chunk]
        rew_v[a].append(rsum)
        if sources.size and sources[0] <= last_src[a]:
            raise AssertionError("the flat builder expanded a state out of order")  # the CSR below needs it
        last_src[a] = sources[-1] if sources.size else last_src[a]
        trip_src[a].append(sources)
        trip_cnt[a].append(counts)
        trip_p[a].append(prob)
        successor_keys.append(nxt if nxt.ndim == 1 else codec.encode(nxt))  # (the kernel's keys, or rows)
        successor_meta.append((a, nxt.shape[0]))

    while frontier.size:
        if switch and time.process_time() - started > VM_LOAD_AFTER_S:
            switch = ""
            kernel = kernel_for(model, "vm", tables=tables)
        S = index.rows_of(frontier)
        if kernel is not None:
            term, trew = kernel.terminal(S)
        else:
            term = full(terminal_fn(Batch(S)), frontier.size, bool)
        if term.any():
            tid = frontier[term]
            terminal_ids.append(tid)
            terminal_vals.append(trew[term] if kernel is not None else full(term_reward(Batch(S[term])), tid.size, float))
        live = np.flatnonzero(~term)
        pending_rows = 0
        app_all = kernel.applicable(_take(S, live)) if kernel is not None and live.size else None
        first_a = 0
        if app_all is not None and mult is not None and int(np.count_nonzero(app_all)) <= _LEVEL_PAIRS:
            # a small level: its pairs in one call of the compiled loop (per action, the calls cost more)
            budget.states, budget.branches = index.count, branches
            budget.check()
            level = kernel.expand_level(_take(S, live), app_all, MAX_BRANCHES, mult)
            if level is not None:
                first_a = A if level.stop is None else level.stop_action
                bptr = np.zeros(level.counts.size + 1, dtype=np.int64)
                np.cumsum(level.counts, out=bptr[1:])
                for a in range(first_a):
                    lo, hi = int(level.aptr[a]), int(level.aptr[a + 1])
                    if lo == hi:
                        continue
                    b0, b1 = int(bptr[lo]), int(bptr[hi])
                    branches += b1 - b0
                    if branches > max_transitions:
                        raise _too_many_transitions(max_transitions, index.count)
                    record(a, live[level.rows[lo:hi]], level.keys[b0:b1], level.counts[lo:hi], level.prob[b0:b1],
                           level.rsum[lo:hi], level.hits[a])
                    pending_rows += b1 - b0
                if level.stop is not None and level.stop[1]:  # too many branches at a row
                    raise _too_many_branches(model, S[live[level.stop[2]]], first_a)
        for a in range(first_a, A):
            current_action[0] = a
            if live.size == 0:
                break
            if app_all is not None:
                app = app_all[:, a]
            else:
                app = full(program(a).precondition(Batch(S[live])), live.size, bool)
            rows_a = live[app]
            if rows_a.size == 0:
                continue
            pending = [rows_a[lo : lo + _CHUNK_ROWS] for lo in range(0, rows_a.size, _CHUNK_ROWS)][::-1]
            while pending:
                chunk = pending.pop()
                budget.states, budget.branches = index.count, branches
                budget.check()
                expanded = None
                if kernel is not None:
                    try:
                        nxt, src, prob, rsum, chunk_hits, done = kernel.expand(
                            _take(S, chunk), a, MAX_BRANCHES, budget.check, MAX_BRANCHES, mult)
                        expanded = True
                        if done < chunk.size:  # the rest in the next batch (bounded memory, as below)
                            pending.append(chunk[done:])
                            chunk = chunk[:done]
                    except TooManyBranches as e:
                        raise _too_many_branches(model, S[chunk[e.row]], a) from None
                    except KernelFallback:
                        expanded = None  # the interpreter names the error
                if expanded is None:
                    try:
                        nxt, src, prob, rsum, chunk_hits = _expand_chunk(program(a), S[chunk], Vs, Vi, budget.check)
                    except _TooManyBranches:
                        if chunk.size == 1:
                            raise _too_many_branches(model, S[chunk[0]], a) from None
                        half = chunk.size // 2
                        pending.extend([chunk[half:], chunk[:half]])
                        continue
                branches += nxt.shape[0]
                if branches > max_transitions:
                    raise _too_many_transitions(max_transitions, index.count)
                record(a, chunk, nxt, np.bincount(src, minlength=chunk.size), prob, rsum, chunk_hits)
                pending_rows += nxt.shape[0]
                if pending_rows > _FLUSH_ROWS:
                    flush()
                    pending_rows = 0
        current_action[0] = None
        flush()
        frontier = np.concatenate(discovered) if discovered else np.zeros(0, dtype=np.int64)
        discovered.clear()

    n = index.count
    states = index.all_rows()
    P = _transitions(n, A, trip_src, trip_cnt, trip_cols, trip_p)
    R = np.zeros((A, n))
    applicable = np.zeros((A, n), dtype=bool)
    for a in range(A):  # the states expanded under an action are those where it is applicable
        if trip_src[a]:
            src_a = np.concatenate(trip_src[a])
            R[a, src_a] = np.concatenate(rew_v[a])
            applicable[a, src_a] = True
    terminal = np.zeros(n, dtype=bool)
    terminal_reward = np.zeros(n)
    if terminal_ids:
        tid = np.concatenate(terminal_ids)
        terminal[tid] = True
        terminal_reward[tid] = np.concatenate(terminal_vals)
    dead = np.flatnonzero(~terminal & ~applicable.any(axis=0))
    if dead.size:
        raise ModelError(
            f"no action is applicable in the reachable non-terminal state {describe_values(model, states[dead[0]])}"
            f" ({dead.size} such state{'s' if dead.size > 1 else ''})"
        )
    elapsed = time.perf_counter() - t0
    if timings is not None:
        timings["flatten"] = elapsed
    return FlatModel(
        model, states, P, R, applicable, terminal, terminal_reward, init_ids, init_probs, hits, elapsed
    )


MAX_BRANCHES = 1 << 21  # successor branches of one batch at most (then the batch is split)


def _transitions(n: int, A: int, trip_src, trip_cnt, trip_cols, trip_p) -> sp.csr_matrix:
    """The (A*n, n) CSR matrix of the branches, duplicates summed, columns sorted.

    The branches of each action come in the order of their source states, so
    concatenating them action by action lays them out row by row as
    ``coo_matrix(...).tocsr()`` would (its counting sort keeps their order
    within a row), and ``sum_duplicates`` then sorts and sums each row the
    same way: the same arrays, without the scatter.
    """
    nnz = sum(p.size for per in trip_p for p in per)
    index_dtype = np.int32 if max(n, A * n, nnz) < 2**31 - 1 else np.int64
    if nnz == 0:
        return sp.csr_matrix((A * n, n), dtype=np.float64)
    counts = np.zeros(A * n, dtype=np.int64)
    for a in range(A):
        if trip_src[a]:
            counts[a * n + np.concatenate(trip_src[a])] = np.concatenate(trip_cnt[a])
    indptr = np.zeros(A * n + 1, dtype=index_dtype)
    indptr[1:] = np.cumsum(counts)  # (a cumsum into the narrower type would cast element by element)
    indices = np.concatenate([c for per in trip_cols for c in per]).astype(index_dtype, copy=False)
    data = np.concatenate([p for per in trip_p for p in per])
    P = sp.csr_matrix((data, indices, indptr), shape=(A * n, n))
    P.sum_duplicates()
    P.sort_indices()
    return P


def _take(rows: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """rows[ids] for sorted ids: a view where they are a run of consecutive rows (no copy), else the copy."""
    if ids.size and ids[-1] - ids[0] == ids.size - 1:
        return rows[ids[0] : ids[-1] + 1]
    return rows[ids]


class _TooManyBranches(Exception):
    pass


def _expand_chunk(prog: ActionProgram, cur: np.ndarray, Vs: int, Vi: int, check=None):
    """Successor branches of the states ``cur`` under one action.

    Returns next-state rows, the source row of each, their probabilities, the
    expected reward per state and how often each variable's default applied.
    ``check()`` is called between variables (a budget that may stop it).
    """
    m = cur.shape[0]
    batch = Batch(cur, None, np.zeros((m, Vi), np.int64), np.zeros((m, Vs), np.int64))
    base = np.arange(m)
    prob = np.ones(m)
    hits = np.zeros(Vs + Vi, dtype=np.int64)
    for k, ev in enumerate(prog.interm):
        if check is not None:
            check()
        before = ev.default_rows
        batch, base, prob = branch_on(ev, batch, base, prob, Layer.INTERM, k)
        hits[Vs + k] += ev.default_rows - before
    for j, ev in enumerate(prog.next):
        if check is not None:
            check()
        before = ev.default_rows
        batch, base, prob = branch_on(ev, batch, base, prob, Layer.NEXT, j)
        hits[j] += ev.default_rows - before
    if prog.reward_needs_branches:
        r = full(prog.reward(batch), batch.n, float)
        rsum = np.bincount(base, weights=prob * r, minlength=m)
    else:
        rsum = full(prog.reward(Batch(cur)), m, float)
    return batch.nxt, base, prob, rsum, hits


def branch_on(ev: CPDEvaluator, batch: Batch, base, prob, layer: Layer, col: int):
    """Evaluate one variable on every branch and split branches by its outcomes."""
    r, k, p = ev.outcomes(batch)
    n = batch.n
    target = batch.interm if layer is Layer.INTERM else batch.nxt
    if r.size == n:
        counts = np.bincount(r, minlength=n)
        if counts.max(initial=0) == 1:  # deterministic on every branch
            target[r, col] = k
            return batch, base, prob
    if r.size > MAX_BRANCHES:
        raise _TooManyBranches()
    order = np.argsort(r, kind="stable")
    r, k, p = r[order], k[order], p[order]
    batch = batch.take(r)
    target = batch.interm if layer is Layer.INTERM else batch.nxt
    target[:, col] = k
    return batch, base[r], prob[r] * p
