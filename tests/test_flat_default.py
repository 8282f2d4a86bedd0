"""The flat builder's default engine: the table-driven kernel where its evaluator is compiled, never a compile.

``build_flat(model)`` with ``SYMBIO_KERNEL`` unset expands on the VM when its
evaluator is loaded in the process (the session's conftest loads it), on the
interpreter for a CPU second (the VM's load) and then on the VM when it is only compiled
on the machine, and on the interpreter when ``SYMBIO_KERNEL=off`` or the
evaluator was never compiled; every way gives the interpreter's arrays.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from symbio.compiler.ir.validate import validate
from symbio.compiler.mdp import flatten
from symbio.compiler.mdp.flatten import build_flat
from symbio.compiler.mdp.kernel import entries, flat_default, vm
from symbio.compiler.mdp.kernel.load import available
from symbio.compiler.mdp.kernel.tables import translate
from symbio.testing import service_robot

pytestmark = pytest.mark.skipif(not available(), reason="numba is not installed")


def same(a, b) -> None:
    assert np.array_equal(a.states, b.states)
    for name in ("indptr", "indices", "data"):
        assert np.array_equal(getattr(a.transitions, name), getattr(b.transitions, name)), name
    for name in ("reward", "applicable", "terminal", "terminal_reward", "init_ids", "init_probs", "default_hits"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.fixture
def model():
    return validate(service_robot(6, 5, 4))


@pytest.fixture
def engines(monkeypatch):
    """The engines build_flat asks kernel_for for (None: the interpreter)."""
    asked = []
    real = flatten.kernel_for

    def spy(model, engine_name="env", tables=None):
        got = real(model, engine_name, tables=tables)
        asked.append(got.engine if got is not None else None)
        return got

    monkeypatch.setattr(flatten, "kernel_for", spy)
    return asked


def test_the_default_is_the_vm_where_loaded(model, engines, monkeypatch):
    monkeypatch.delenv("SYMBIO_KERNEL", raising=False)
    vm.evaluator()
    assert flat_default() == "now"
    got = build_flat(model)
    assert "vm" in engines
    same(build_flat(model, use_kernel=False), got)


def test_off_keeps_the_interpreter(model, engines, monkeypatch):
    monkeypatch.setenv("SYMBIO_KERNEL", "off")
    assert flat_default() == ""
    build_flat(model)
    assert "vm" not in engines


class _Clock:
    """The builder's or the simulator's clock: each reading of the CPU time one second later."""

    def __init__(self):
        self.now = 0.0

    def process_time(self):
        self.now += 1.0
        return self.now

    perf_counter = staticmethod(time.perf_counter)


def test_only_compiled_it_switches_after_the_interpreter_ran_a_while(model, engines, monkeypatch):
    monkeypatch.delenv("SYMBIO_KERNEL", raising=False)
    monkeypatch.setattr(flatten, "flat_default", lambda: "later")
    monkeypatch.setattr(flatten, "time", _Clock())
    monkeypatch.setattr(flatten, "VM_LOAD_AFTER_S", 2.5)  # two layers on the interpreter, then the VM
    got = build_flat(model)
    assert engines == [None, "vm"]  # (the env's engine: none; then the switch)
    monkeypatch.setattr(flatten, "time", time)
    same(build_flat(model, use_kernel=False), got)
    monkeypatch.setattr(flatten, "VM_LOAD_AFTER_S", 1e9)  # a build shorter than the load: no switch
    engines.clear()
    same(build_flat(model), got)
    assert "vm" not in engines


def episodes(simulator, seed=3):
    from symbio.compiler.mdp.simulator import RandomPolicy

    return simulator.run(RandomPolicy(simulator.sampler), 200, 12, 0.95, np.random.default_rng(seed)).returns


def test_the_simulator_steps_on_the_vm_where_loaded_and_after_a_while_where_compiled(model, monkeypatch):
    """``Simulator(model)`` with SYMBIO_KERNEL unset follows the flat builder's default: the VM where it is
    loaded; where it is only compiled, the interpreter until the episodes have run longer than the load
    takes, then the VM, mid-episode; the interpreter with SYMBIO_KERNEL=off. The same episodes every way."""
    from symbio.compiler.mdp import simulator as S

    monkeypatch.delenv("SYMBIO_KERNEL", raising=False)
    vm.evaluator()
    reference = episodes(S.Simulator(model, kernel=False))
    loaded = S.Simulator(model)
    assert loaded.sampler.kernel is not None and loaded.sampler.kernel.engine == "vm"
    assert np.array_equal(episodes(loaded), reference)

    monkeypatch.setattr(S, "flat_default", lambda: "later")
    monkeypatch.setattr(S, "time", _Clock())  # (a step a second)
    monkeypatch.setattr(flatten, "VM_LOAD_AFTER_S", 4.5)  # four steps on the interpreter, then the VM
    later = S.Simulator(model)
    assert later.sampler.kernel is None
    assert np.array_equal(episodes(later), reference)
    assert later.sampler.kernel is not None and later.sampler.kernel.engine == "vm"

    monkeypatch.setattr(flatten, "VM_LOAD_AFTER_S", 1e9)  # shorter than the load: no switch
    short = S.Simulator(model)
    assert np.array_equal(episodes(short), reference) and short.sampler.kernel is None

    monkeypatch.undo()
    monkeypatch.setenv("SYMBIO_KERNEL", "off")
    assert S.Simulator(model).sampler.kernel is None


def test_never_a_compile(monkeypatch):
    monkeypatch.delenv("SYMBIO_KERNEL", raising=False)
    monkeypatch.setattr(vm, "loaded", lambda: False)
    monkeypatch.setattr(vm, "cached", lambda: False)
    assert flat_default() == ""


def test_each_actions_lists(model):
    """The enumeration's tables: every action's own decision lists after the model's, what reads what."""
    program = translate(model, per_action=True)
    plain = translate(model)
    nv = len(model.state_vars) + len(model.interm_vars)
    assert len(program.branch_dep) == len(model.actions)
    # each table: NV flags, NV + 1 offsets, then the readers; the robot's rules read only the current state
    for table in program.branch_dep:
        assert table.size == 2 * nv + 1 and not table.any()
    assert plain.branch_dep is None and program.I.size > plain.I.size
    assert entries.MAX_SPECIALISED_LISTS >= len(model.actions) * nv


def test_each_actions_lists_skip_the_rules_a_state_rules_out():
    """The enumeration's decision lists drop the tests of the action (they hold wherever the list is read)
    and are indexed by a variable set before they are read (the current state's, or a next-state one of
    an earlier position: the mission's near/2 lists by the robot's next location): for each of its values, the rules scanned are the list's rules in
    order less exactly those that test the variable for another value, and their conjunctions no longer
    test it. First match then finds the rule the whole list finds (the flat models are the interpreter's:
    tests/test_kernel.py)."""
    import os

    import symbio
    from symbio.compiler import DdcOptions, compile_file
    from symbio.compiler.mdp.kernel import tables as T

    repo = os.path.dirname(symbio.__file__)
    model = compile_file(os.path.join(repo, "domains", "ddc", "mission.pl"), None, DdcOptions(
        observations=os.path.join(repo, "domains", "ddc", "scenarios", "mission_kitchen_1.pl"))).model
    ns, nv = len(model.state_vars), len(model.state_vars) + len(model.interm_vars)
    action_addr = 2 * ns + len(model.interm_vars)

    def lists(program):
        """Per header row of the actions' lists: (rule index offset, per rule its conjunction's tests)."""
        I = program.I
        got = []
        for row in range(nv, nv * (len(model.actions) + 1)):
            c = int(I[T.H_CPDS]) + T.CPD_WIDTH * row
            first, n = int(I[c]), int(I[c + 1])
            tests = []
            for i in range(n):
                q = first + T.RULE_WIDTH * i
                kind, b, k = int(I[q + 4]), int(I[q + 5]), int(I[q + 6])
                if kind == T.TEST_CONJ:
                    tests.append([(int(x) >> 32, (int(x) >> 1) & 0x7FFFFFFF, int(x) & 1) for x in I[b:b + k]])
                elif kind in (T.TEST_VAR, T.TEST_NVAR):  # (one test, kept as it is)
                    tests.append(((b, k, int(kind == T.TEST_NVAR)),))
                else:
                    tests.append(None)
            got.append((int(I[c + 4]), tests))
        return got

    program = translate(model, per_action=True)
    plain = lists(translate(model, per_action=True, rule_index=False))
    conj = indexed = 0
    branch_indexed = 0
    for row, ((ix, tests), (no_ix, full)) in enumerate(zip(lists(program), plain), start=nv):
        assert no_ix == 0 and len(tests) == len(full)
        conj += sum(isinstance(t, list) for t in full)
        assert all(a < action_addr for t in full if isinstance(t, list) for a, _, _ in t)  # no action test left
        if not ix:
            assert tests == full
            continue
        indexed += 1
        I = program.I
        x, size = int(I[ix]), int(I[ix + 1])
        pos = row % nv  # a current-state variable, or one of a position before the list's (set on the branch)
        assert x < ns or x - ns < pos
        var = model.state_vars[x] if x < ns else (model.interm_vars + model.state_vars)[x - ns]
        assert size == len(var.domain) + 1
        branch_indexed += x >= ns
        for t, f in zip(tests, full):
            assert t == ([r for r in f if r[0] != x] if isinstance(f, list) else f)
        n = len(full)
        for v in range(size):
            got = [int(r) for r in I[ix + int(I[ix + 2 + v]):ix + int(I[ix + 3 + v])]]
            ruled_out = [i for i, f in enumerate(full) if f and any(a == x and (k == v) == bool(neg) for a, k, neg in f)]
            assert got == [i for i in range(n) if i not in ruled_out], v
        assert sum(int(I[ix + 3 + v]) - int(I[ix + 2 + v]) for v in range(size)) <= T.INDEX_SHARE * n * size
    assert conj > 100 and indexed > 50 and branch_indexed > 10, (conj, indexed, branch_indexed)
