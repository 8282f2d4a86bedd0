"""The compiled kernel (compiler/mdp/kernel) computes what the interpreter (evaluate.py) computes.

On random factored IR models (every expression kind, every default, interm
and next-state reads, both reward modes), on every shipped domain and on
instance 1 of the IPPC corpus: the flat model is the interpreter's array for
array (the same states in the same order, the same transition probabilities
and rewards), and a sampled step from the same uniforms gives the same next
states and rewards (to 1e-12); on the table-driven kernel (vm) the most
likely determinisation (UCT's heuristic) the likelihoods of successors
and the expected rewards (HYPE's factored path) too. Most cases run the numpy target (no compile);
one random model runs numba's (one compile, cached by numba).
"""

from __future__ import annotations

import glob
import os

import numpy as np
import pytest

from symbio.backends.hype_mc.kernels import FactoredKernel
from symbio.backends.uct.heuristic import most_likely_step
from symbio.compiler import DdcOptions, compile_file
from symbio.compiler.ir.expr import FALSE, TRUE, And, Arith, Call, Cmp, Const, Defined, Ite, Layer, Not, Or, Ref, eq
from symbio.compiler.ir.model import (
    CPD, Action, Categorical, Default, DefaultKind, InitialState, Model, Outcome, Reward, RewardMode, RewardTerm,
    Rule, Variable, VarType,
)
from symbio.compiler.mdp.flatten import EnumerationBudget, build_flat
from symbio.compiler.mdp.kernel import KernelFallback, kernel_for
from symbio.compiler.mdp.kernel.load import available
from symbio.compiler.mdp.sampler import FactoredSampler
from symbio.compiler.mdp.simulator import RandomPolicy, Simulator
from symbio.errors import LimitError, ModelError, SymbioError

from models import corridor
from test_rddl_corpus import CASES, instance

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# the engines compared with the interpreter everywhere: the numpy target (no compile) and the table-driven
# evaluator (compiled once per machine, then loaded); numba's per-model target compiles each model (one case)
VM = pytest.param("vm", marks=pytest.mark.skipif(not available(), reason="numba is not installed"))
ENGINES = ["numpy", VM]


# --- random factored models -----------------------------------------------------------

X, B, C, Y = (Ref(Layer.CUR, i) for i in range(4))
H = Ref(Layer.INTERM, 0)
ACT = Ref(Layer.ACTION, 0)
LABELS = ("a0", "a1", "a2")
COLOURS = ("r", "g", "u")


def random_factored(seed: int) -> Model:
    """x in 0..3, b bool, c in {r, g, u}, y in 0..2 (may drop out); h an intermediate bool; three actions."""
    rng = np.random.default_rng(seed)
    pick = lambda seq: seq[int(rng.integers(len(seq)))]  # noqa: E731

    def atom(nxt_upto: int | None = None, interm: bool = False):
        options = [
            lambda: eq(X, int(rng.integers(4))),
            lambda: Cmp(pick(("<", "<=", ">", ">=", "!=")), X, Const(int(rng.integers(4)))),
            lambda: eq(B, bool(rng.integers(2))),
            lambda: eq(C, pick(COLOURS)),
            lambda: Cmp("!=", C, Const(pick(COLOURS))),
            lambda: Defined(Y),
            lambda: Cmp("==", Arith("+", (X, Y)), Const(int(rng.integers(5)))),
            lambda: eq(ACT, pick(LABELS)),
            lambda: Not(eq(ACT, pick(LABELS))),
            lambda: Cmp(">", Ite(B, X, Arith("*", (Y, Const(2)))), Const(1)),
            lambda: Cmp("==", C, Ite(B, Const("r"), Const("g"))),
        ]
        if interm:
            options.append(lambda: H)
            options.append(lambda: Not(H))
        if nxt_upto:
            options.append(lambda: eq(Ref(Layer.NEXT, int(rng.integers(nxt_upto))), 0))
        return pick(options)()

    def cond(**kw):
        k = int(rng.integers(1, 4))
        parts = tuple(atom(**kw) for _ in range(k))
        if rng.random() < 0.2:
            return Or(parts) if k > 1 else parts[0]
        return And(parts) if k > 1 else parts[0]

    def const_dist(values):
        k = int(rng.integers(1, len(values) + 1))
        chosen = [values[i] for i in rng.choice(len(values), size=k, replace=False)]
        w = rng.random(k) + 0.05
        w = w / w.sum()
        w[-1] = 1.0 - w[:-1].sum()
        if rng.random() < 0.2:
            w[0], w[-1] = w[0] + w[-1], 0.0  # an outcome of probability zero
        return Categorical(tuple(Outcome(Const(float(p)), Const(v)) for p, v in zip(w, chosen)))

    def computed_dist(value_a, value_b):
        p = Ite(atom(), Const(float(np.round(rng.random(), 3))), Arith("*", (X, Const(0.25))))
        return Categorical((Outcome(p, value_a), Outcome(Arith("-", (Const(1.0), p)), value_b)))

    def cpd(var_index: int, nxt_upto: int, interm: bool) -> CPD:
        rules = []
        for _ in range(int(rng.integers(1, 5))):
            c = cond(nxt_upto=nxt_upto, interm=interm)
            r = rng.random()
            if var_index == 0:
                if r < 0.4:
                    dist = computed_dist(Call("min", (Arith("+", (X, Const(1))), Const(3))), X)
                else:
                    dist = const_dist((0, 1, 2, 3))
            elif var_index == 1:
                dist = computed_dist(Cmp(">=", X, Const(2)), Const(False)) if r < 0.4 else const_dist((True, False))
            elif var_index == 2:
                dist = computed_dist(Ite(B, Const("u"), C), C) if r < 0.4 else const_dist(COLOURS)
            else:
                dist = computed_dist(Call("max", (Arith("-", (X, Const(1))), Const(0))), Const(2)) if r < 0.3 \
                    else const_dist((0, 1, 2))
            rules.append(Rule(c, dist))
        kinds = [Default(DefaultKind.PERSIST, generated=True)]
        if var_index == 3:
            kinds.append(Default(DefaultKind.UNDEF))
        if var_index == 2:
            kinds.append(Default(DefaultKind.VALUE, "g"))
        return CPD(tuple(rules), pick(kinds))

    h_rules = tuple(Rule(cond(), const_dist((True, False))) for _ in range(2))
    interm_cpd = CPD(h_rules, Default(DefaultKind.VALUE, False))
    next_cpds = tuple(cpd(j, j, True) for j in range(4))

    def reward_value():
        return pick([lambda: Const(float(np.round(rng.normal() * 5, 3))), lambda: Arith("*", (X, Const(0.5))),
                     lambda: Ite(B, Const(2.0), Arith("-", (Y, Const(1)))), lambda: Call("abs", (Arith("-", (X, Const(2))),)),
                     lambda: Arith("+", (Ref(Layer.NEXT, 0), H))])()

    terms = tuple(RewardTerm(cond(nxt_upto=4, interm=True), reward_value()) for _ in range(int(rng.integers(1, 5))))
    mode = pick((RewardMode.ADDITIVE, RewardMode.FIRST_MATCH))
    actions = tuple(Action(label, (i,), TRUE if i == 0 or rng.random() < 0.5 else cond()) for i, label in enumerate(LABELS))
    inits = [InitialState(1.0, (int(rng.integers(4)), bool(rng.integers(2)), pick(COLOURS), int(rng.integers(3))))]
    terminal = And((eq(X, 3), eq(B, True))) if rng.random() < 0.5 else FALSE
    return Model(
        name=f"random-factored-{seed}", language="ir",
        state_vars=(Variable("x", (0, 1, 2, 3), VarType.INT), Variable("b", (False, True), VarType.BOOL),
                    Variable("c", COLOURS, VarType.ENUM), Variable("y", (0, 1, 2), VarType.INT)),
        action_vars=(Variable("action", LABELS, VarType.ENUM),), actions=actions, next_cpds=next_cpds,
        reward=Reward(mode, terms), initial=tuple(inits), discount=0.9, horizon=6,
        interm_vars=(Variable("h", (False, True), VarType.BOOL),), interm_cpds=(interm_cpd,),
        terminal=terminal, terminal_reward=Reward(RewardMode.FIRST_MATCH, (RewardTerm(TRUE, Arith("*", (X, Const(3)))),)),
    )


# --- comparisons ------------------------------------------------------------------------


def assert_same_flat(ref, got):
    assert np.array_equal(ref.states, got.states)
    for name in ("indptr", "indices", "data"):
        assert np.array_equal(getattr(ref.transitions, name), getattr(got.transitions, name)), name
    for name in ("reward", "applicable", "terminal", "terminal_reward", "init_ids", "init_probs", "default_hits"):
        a, b = getattr(ref, name), getattr(got, name)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name


def flat_or_error(model, use_kernel, budget_s=None):
    try:
        return build_flat(model, use_kernel=use_kernel, budget_s=budget_s), None
    except EnumerationBudget:
        raise
    except (ModelError, LimitError) as e:
        return None, (type(e), str(e))


def reference_flat(model, budget_s=None):
    """The interpreter's (flat model, error); None past the budget."""
    try:
        return flat_or_error(model, False, budget_s)
    except EnumerationBudget:
        return None


_LAST: dict = {}


def last_case(key, build):
    """``build()`` of a case, kept for the next engine's test of the same case (the engine varies fastest)."""
    hit = _LAST.get(key)
    if hit is None:
        _LAST.clear()
        hit = _LAST[key] = build()
    return hit


def check_flat(model, engine: str, budget_s=None, reference=None):
    """The flat model of the kernel is the interpreter's (or both give the same error); None past the budget.

    ``reference``: :func:`reference_flat`'s answer when already computed (a list holding it).
    """
    found = reference[0] if reference is not None else reference_flat(model, budget_s)
    if found is None:
        return None
    ref, ref_err = found
    got, got_err = flat_or_error(model, engine)
    assert ref_err == got_err
    if ref is not None:
        assert_same_flat(ref, got)
    return ref


class Replay:
    def __init__(self, u):
        self.u, self.i = u, 0

    def random(self, n):
        out = self.u[self.i]
        self.i += 1
        return out


def check_steps(model, engine: str, states: np.ndarray, seed: int = 0):
    """One sampled step from the same uniforms: the same next states and rewards; single-state entry too."""
    kernel = kernel_for(model, engine)
    assert kernel is not None
    sampler = FactoredSampler(model)
    rng = np.random.default_rng(seed)
    states = np.ascontiguousarray(states, dtype=np.int64)
    app = sampler.applicable(states)
    assert np.array_equal(kernel.applicable(states), app)
    term, trew = kernel.terminal(states)
    assert np.array_equal(term, sampler.terminal(states))
    if term.any():
        np.testing.assert_allclose(trew[term], sampler.terminal_reward(states[term]), rtol=0, atol=1e-12)
    live = ~term & app.any(axis=1)
    states = states[live]
    app = app[live]
    if states.shape[0] == 0:
        return 0
    # a random applicable action per row
    upick = rng.random(states.shape[0])
    pick = (upick * app.sum(axis=1)).astype(np.int64)
    actions = np.argmax(np.cumsum(app, axis=1) > pick[:, None], axis=1)
    if kernel.engine == "vm":  # the random policy's batch in one compiled pass: the same picks
        got_actions, none_row = kernel.random_actions(states, upick)
        assert none_row == -1 and np.array_equal(got_actions, actions)
    u = rng.random((len(model.interm_vars) + len(model.state_vars), states.shape[0]))
    try:
        ref = sampler._step(states, sampler.batch(states, actions), sampler.interm, sampler.next, sampler.reward_fn,
                            Replay(u))
        ref_err = None
    except ModelError as e:
        ref, ref_err = None, str(e)
    try:
        got = kernel.step(states, actions, u)
    except KernelFallback:
        got = None
    if ref_err is not None:
        assert got is None  # the kernel hands a row in error to the interpreter
        return 0
    assert got is not None
    assert np.array_equal(ref[0], got[0])
    np.testing.assert_allclose(got[1], ref[1], rtol=0, atol=1e-12)  # NaN where both are NaN
    few = min(states.shape[0], 5)  # a small batch (the VM steps it row by row, a large one by columns)
    nxt, rew = kernel.step(states[:few], actions[:few], np.ascontiguousarray(u[:, :few]))
    assert np.array_equal(nxt, ref[0][:few])
    np.testing.assert_allclose(rew, ref[1][:few], rtol=0, atol=1e-12)
    for r in range(min(states.shape[0], 20)):
        nxt, rew = kernel.step1(states[r], int(actions[r]), np.ascontiguousarray(u[:, r]))
        assert np.array_equal(nxt, ref[0][r])
        assert abs(rew - ref[1][r]) <= 1e-12 or (np.isnan(rew) and np.isnan(ref[1][r]))
    for r in range(min(states.shape[0], 20)):  # a random applicable action's step (rollouts), in one call
        ua = float(rng.random())
        acts = np.flatnonzero(app[r])
        a = int(acts[min(int(ua * acts.size), acts.size - 1)])
        try:
            want_nxt, want_rew = kernel.step1(states[r], a, np.ascontiguousarray(u[:, r]))
        except KernelFallback:  # this action's step is in error (the sampled rows' actions were not)
            with pytest.raises(KernelFallback):
                kernel.step1_random(states[r], ua, np.ascontiguousarray(u[:, r]))
            continue
        want_nxt = want_nxt.copy()
        nxt, rew, got_a = kernel.step1_random(states[r], ua, np.ascontiguousarray(u[:, r]))
        assert got_a == a and np.array_equal(nxt, want_nxt)
        assert abs(rew - want_rew) <= 1e-12 or (np.isnan(rew) and np.isnan(want_rew))
    check_walks(kernel, states[:5], seed)
    if kernel.engine == "vm":
        check_most_likely(kernel, sampler, states, actions)
        # HYPE's importance weights on the factored model: p(s' | s, a) of the sampled successors, and of
        # successors drawn for other rows (mostly impossible ones: probability 0)
        for nxt in (ref[0], np.roll(ref[0], 1, axis=0)):
            want = sampler._likelihood(sampler.batch(states, actions), nxt, sampler.interm, sampler.next)
            np.testing.assert_allclose(kernel.likelihood(states, actions, nxt), want, rtol=1e-12, atol=1e-15)
        if kernel.n_interm == 0:  # the whole (actions x successors) matrix of one state at once
            for r in range(min(states.shape[0], 5)):
                acts = np.flatnonzero(app[r])
                dst = ref[0][:50]
                src = np.repeat(states[r][None, :], acts.size * dst.shape[0], axis=0)
                act = np.repeat(acts, dst.shape[0])
                want = sampler._likelihood(sampler.batch(src, act), np.tile(dst, (acts.size, 1)), sampler.interm,
                                           sampler.next).reshape(acts.size, dst.shape[0])
                np.testing.assert_allclose(kernel.likelihood_matrix(states[r], acts, dst), want, rtol=1e-12,
                                           atol=1e-15)
        # and its expected rewards R(s, a), enumerating what the reward reads
        ref_k = FactoredKernel(model, FactoredSampler(model), compiled=False)
        got_k = FactoredKernel(model, FactoredSampler(model), compiled=False)
        got_k.sampler.attach_kernel(kernel)
        try:
            want = ref_k.expected_rewards(states, actions)
        except ModelError:
            with pytest.raises(ModelError):
                got_k.expected_rewards(states, actions)
        else:
            np.testing.assert_allclose(got_k.expected_rewards(states, actions), want, rtol=1e-12, atol=1e-12)
    return states.shape[0]


def check_most_likely(kernel, sampler, states, actions):
    """UCT's determinisation (every variable its most likely value, ties the smallest index) on both."""
    try:
        ref = most_likely_step(sampler, states, actions)
    except ModelError:
        with pytest.raises(KernelFallback):
            kernel.most_likely(states, actions)
        return
    nxt, rew = kernel.most_likely(states, actions)
    assert np.array_equal(nxt, ref[0])
    np.testing.assert_allclose(rew, ref[1], rtol=0, atol=1e-12)


def check_walks(kernel, starts: np.ndarray, seed: int, steps: int = 12) -> None:
    """A random walk from each start (:meth:`Kernel.random_walk`, its draws made in the call) takes
    step1_random's steps on the uniforms ``rng.random()`` and ``rng.random(n_vars)`` draw, raises where
    that does, and leaves the generator where those calls leave it."""
    nv = kernel.n_vars
    for i, start in enumerate(starts):
        ref_rng, rng = np.random.default_rng([seed, i]), np.random.default_rng([seed, i])
        state = want = start.copy()
        with kernel.random_walk(rng) as walk:
            for _ in range(steps):
                ua, u = ref_rng.random(), ref_rng.random(nv)
                try:
                    want_nxt, want_rew, want_a = kernel.step1_random(want, ua, u)
                except (KernelFallback, ValueError) as e:
                    with pytest.raises(type(e)):
                        walk.step(state)
                    break
                want = want_nxt.copy()
                nxt, rew, a = walk.step(state)
                assert a == want_a and np.array_equal(nxt, want)
                assert abs(rew - want_rew) <= 1e-12 or (np.isnan(rew) and np.isnan(want_rew))
                state = nxt.copy()
        assert rng.bit_generator.state == ref_rng.bit_generator.state


def all_rows(model) -> np.ndarray:
    """Every row of the product of the domains (undefined included where a variable may drop out)."""
    undef, _ = model.may_be_undefined()
    sizes = [len(v.domain) + (1 if u else 0) for v, u in zip(model.state_vars, undef)]
    grids = np.meshgrid(*[np.arange(s) for s in sizes], indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


# --- the tests ----------------------------------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("seed", range(40))
def test_random_models_agree(seed, engine):
    model = random_factored(seed)
    check_flat(model, engine)
    check_steps(model, engine, all_rows(model), seed)


def action_gated(model: Model, seed: int) -> Model:
    """``model`` with every rule's condition c behind action tests, as RDDL's ``if (move-east ^ x) | (move-west
    ^ y)`` grounds: an ``or`` of ``and``s whose action conjuncts each action's own lists decide (one that
    holds: left out; an operand that cannot: dropped; an operand of the action test alone: the or holds)."""
    from dataclasses import replace

    rng = np.random.default_rng(seed)
    label = lambda: LABELS[int(rng.integers(len(LABELS)))]  # noqa: E731
    forms = (
        lambda c: Or((And((eq(ACT, label()), c)), And((eq(ACT, label()), Not(c))))),
        lambda c: Or((And((eq(ACT, label()), c)), eq(ACT, label()))),
        lambda c: Or((And((eq(ACT, label()),)), And((Not(eq(ACT, label())), c)))),
        lambda c: Or((And((Not(eq(ACT, label())), c, eq(B, True))), And((eq(ACT, label()), eq(X, 2))), c)),
    )

    def gate(cpd):
        rules = tuple(replace(r, condition=forms[int(rng.integers(len(forms)))](r.condition)) for r in cpd.rules)
        return replace(cpd, rules=rules)

    return replace(model, name=model.name + "-gated", next_cpds=tuple(gate(c) for c in model.next_cpds),
                   interm_cpds=tuple(gate(c) for c in model.interm_cpds))


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("seed", range(12))
def test_action_gated_conditions_agree(seed, engine):
    """Each action's own decision lists with the action tests of an ``or`` decided give the interpreter's
    flat model and steps (the table-driven kernel's single-state, row and enumeration entries read them)."""
    model = action_gated(random_factored(seed), seed)
    check_flat(model, engine)
    check_steps(model, engine, all_rows(model), seed)


def bool_set_to_tests(model: Model, seed: int) -> Model:
    """``model`` with b's rules setting it to a test of the state (``KronDelta(x == 2 ^ c != r)``, one
    variable's value, a test of y, which may be undefined): each action's lists hold such a rule as two
    constant rules where its variables are always defined, and evaluate it where one may not be."""
    from dataclasses import replace

    rng = np.random.default_rng(seed)
    values = (
        And((eq(X, 2), Not(eq(C, "r")))), B, Not(eq(X, 0)), And((eq(Y, 1), eq(B, True))), eq(C, "g"),
        And((Not(B), eq(X, 1), eq(C, "u"))),
    )

    def is_(v):
        return Categorical((Outcome(Const(1.0), v),))

    cpd = model.next_cpds[1]
    rules = tuple(replace(r, dist=is_(values[int(rng.integers(len(values)))])) if rng.random() < 0.7 else r
                  for r in cpd.rules)
    rules += (Rule(TRUE, is_(values[int(rng.integers(len(values)))])),)
    return replace(model, name=model.name + "-tests", next_cpds=(model.next_cpds[0], replace(cpd, rules=rules))
                   + model.next_cpds[2:])


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("seed", range(12))
def test_a_variable_set_to_a_test_of_the_state_agrees(seed, engine):
    model = bool_set_to_tests(random_factored(seed), seed)
    check_flat(model, engine)
    check_steps(model, engine, all_rows(model), seed)


@pytest.mark.skipif(not available(), reason="numba is not installed")
@pytest.mark.parametrize("model", [random_factored(1000)], ids=["random"])
def test_numba_target_agrees(model):
    check_flat(model, "numba")
    check_steps(model, "numba", all_rows(model))


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("broken", ["negative probability", "outside the domain", "no rule", "sum off one"])
def test_a_model_in_error_fails_alike(broken, engine):
    """A row in error: the kernel hands it to the interpreter, whose message names rule and state."""
    from dataclasses import replace

    model = random_factored(0)
    p = Arith("*", (X, Const(0.5)))  # 1.5 at x = 3: the complement is negative
    rules = {
        "negative probability": Rule(TRUE, Categorical((Outcome(p, Const(0)), Outcome(Arith("-", (Const(1.0), p)), Const(1))))),
        "outside the domain": Rule(eq(ACT, "a0"), Categorical((Outcome(Const(1.0), Arith("+", (X, Const(1)))),))),
        "no rule": Rule(eq(X, 7), Categorical((Outcome(Const(1.0), Const(0)),))),
        "sum off one": Rule(TRUE, Categorical((Outcome(Arith("*", (X, Const(0.1))), Const(0)), Outcome(Const(0.5), Const(1))))),
    }
    default = Default(DefaultKind.ERROR) if broken == "no rule" else Default(DefaultKind.PERSIST)
    model = replace(model, next_cpds=(CPD((rules[broken],), default),) + model.next_cpds[1:],
                    initial=(InitialState(1.0, (3, True, "r", 0)),), terminal=FALSE)
    ref, ref_err = flat_or_error(model, False)
    assert ref_err is not None and ref_err[0] is ModelError
    check_flat(model, engine)
    assert check_steps(model, engine, all_rows(model)) == 0  # the interpreter raised; the kernel fell back


@pytest.mark.parametrize("engine", ENGINES)
def test_the_simulator_draws_the_interpreters_episodes(engine):
    model = random_factored(3)
    results = []
    for use in (False, True):
        sim = Simulator(model, kernel=False)
        if use:
            sim.sampler.attach_kernel(kernel_for(model, engine))
        try:
            results.append(sim.run(RandomPolicy(sim.sampler), 300, 6, 0.9, np.random.default_rng(5)).returns)
        except ModelError as e:
            results.append(str(e))
    if isinstance(results[0], str):
        assert results[0] == results[1]
    else:
        np.testing.assert_allclose(results[1], results[0], rtol=0, atol=1e-12)


@pytest.mark.skipif(not available(), reason="numba is not installed")
@pytest.mark.parametrize("bits", [np.random.PCG64, np.random.PCG64DXSM, np.random.MT19937])
def test_skipped_draws_leave_the_interpreters_stream(bits):
    """The sampler skips over the uniforms of the variables whose every rule has one outcome (Elevators: all
    but the arrivals): the interpreter's successors and rewards, the generator left where its draws leave it
    (MT19937 cannot skip: drawn)."""
    model = compile_file(*instance("IPPC2011/Elevators", 1)).model
    kernel = kernel_for(model, "vm")
    assert kernel.draw_runs is not None and {d for _, _, d in kernel.draw_runs} == {True, False}
    ref, got = FactoredSampler(model), FactoredSampler(model)
    got.attach_kernel(kernel)
    states = ref.initial(300, np.random.default_rng(0))
    for t in range(8):
        actions = np.random.default_rng(t).integers(0, len(model.actions), states.shape[0])
        actions = np.where(ref.applicable(states)[np.arange(states.shape[0]), actions], actions, 0)
        r_ref, r_got = np.random.Generator(bits(t)), np.random.Generator(bits(t))
        want = ref.step(states, actions, r_ref)
        nxt, rew = got.step(states, actions, r_got)
        assert np.array_equal(nxt, want[0])
        np.testing.assert_allclose(rew, want[1], rtol=0, atol=1e-12)
        assert r_got.random() == r_ref.random()
        states = nxt


@pytest.mark.skipif(not available(), reason="numba is not installed")
@pytest.mark.parametrize("shape", [(16, 2000), (3, 1001), (1, 4096), (7, 4099), (2, 10)])
@pytest.mark.parametrize("skip", [False, True])
def test_the_compiled_fill_draws_numpys_doubles(shape, skip):
    """The evaluator's PCG64 fill (and the jumps over skipped rows): numpy's numbers, numpy's state after."""
    from symbio.compiler.mdp.kernel import vm
    from symbio.compiler.mdp.kernel.uniforms import draw

    fill = vm.evaluator().pcg64_fill
    runs = ((0, 1, True), (1, 2, False), (2, shape[0], True)) if skip and shape[0] > 2 else None
    for seed in range(3):
        want_rng, got_rng = np.random.default_rng(seed), np.random.default_rng(seed)
        want_rng.random(seed)  # any position in the stream
        got_rng.random(seed)
        want = want_rng.random(shape)
        got, saved = draw(got_rng, shape, runs, fill)
        read = [i for i in range(shape[0]) if runs is None or i != 1]
        assert np.array_equal(got[read], want[read])
        assert got_rng.random() == want_rng.random() and got_rng.integers(1 << 62) == want_rng.integers(1 << 62)
        if saved is not None:  # the state before: the interpreter's redraw
            got_rng.bit_generator.state = saved
            assert np.array_equal(got_rng.random(shape), want)


@pytest.mark.skipif(not available(), reason="numba is not installed")
def test_a_row_in_error_after_skipped_draws_gets_the_interpreters_error():
    """A kernel step in error hands the batch to the interpreter on every variable's draws (the skipped ones
    drawn again from the generator's state before): its message, the generator where a step that draws them
    all leaves it."""
    from dataclasses import replace

    model = random_factored(0)
    bad = Rule(eq(ACT, "a0"), Categorical((Outcome(Const(1.0), Arith("+", (X, Const(1)))),)))  # x + 1 at x = 3
    model = replace(model, next_cpds=(CPD((bad,), Default(DefaultKind.PERSIST)),) + model.next_cpds[1:],
                    terminal=FALSE)
    kernel = kernel_for(model, "vm")
    assert kernel.draw_runs is not None and not kernel.draw_runs[0][2]  # x's draw is skipped
    states = np.ascontiguousarray(all_rows(model), dtype=np.int64)
    states = states[states[:, 0] == 3]
    actions = np.zeros(states.shape[0], np.int64)
    errors, after = [], []
    runs = kernel.draw_runs
    for use, skip in ((False, False), (True, False), (True, True)):
        sampler = FactoredSampler(model)
        if use:
            sampler.attach_kernel(kernel)
            kernel.draw_runs = runs if skip else None
        rng = np.random.default_rng(4)
        with pytest.raises(ModelError) as e:
            sampler.step(states, actions, rng)
        errors.append(str(e.value))
        after.append(rng.random())
    kernel.draw_runs = runs
    assert errors[0] == errors[1] == errors[2] and after[1] == after[2]


def shipped_cases():
    cases = []
    scenarios = sorted(glob.glob(os.path.join(REPO, "domains", "ddc", "scenarios", "*")))
    for path in sorted(glob.glob(os.path.join(REPO, "domains", "ddc", "*.pl"))):
        base = os.path.basename(path)
        family = base.removesuffix(".pl").split("_")[0]
        cases.append((f"ddc/{base}", path, None, None))
        for obs in scenarios:
            name = os.path.basename(obs)
            if name.startswith(base.removesuffix(".pl") + "_") and not name.endswith(".json") and family:
                cases.append((f"ddc/{base}+{name}", path, None, DdcOptions(observations=obs)))
    for path in sorted(glob.glob(os.path.join(REPO, "domains", "rddl", "*.rddl"))):
        base = os.path.basename(path).removesuffix(".rddl")
        insts = sorted(glob.glob(os.path.join(REPO, "domains", "rddl", "scenarios", base + "_*.rddl")))
        for inst in insts or [None]:
            cases.append((f"rddl/{base}+{os.path.basename(inst) if inst else ''}", path, inst, None))
    return cases


SHIPPED = shipped_cases()


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("case", SHIPPED, ids=[c[0] for c in SHIPPED])
def test_every_shipped_domain_agrees(case, engine):
    _, path, inst, options = case

    def build():
        model = compile_file(path, inst, options).model
        return model, [reference_flat(model, 3.0)]

    try:
        model, reference = last_case(("shipped", case[0]), build)
    except SymbioError as e:  # a domain that needs its scenario (observations): nothing to compare alone
        pytest.skip(str(e))
    flat = check_flat(model, engine, budget_s=3.0, reference=reference)
    rows = flat.states if flat is not None else FactoredSampler(model).initial(50, np.random.default_rng(0))
    assert check_steps(model, engine, rows[:1000]) >= 0


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("case", CASES)
def test_ippc_instance_1_agrees(case, engine):
    dom, inst = instance(case, 1)

    def build():
        model = compile_file(dom, inst).model
        return model, [reference_flat(model, 1.0)]

    try:
        model, reference = last_case(("ippc", str(case)), build)
    except LimitError as e:
        pytest.skip(str(e))
    flat = check_flat(model, engine, budget_s=1.0, reference=reference)
    if flat is not None:
        rows = flat.states[:1000]
    else:  # states along simulated episodes
        sim = Simulator(model, kernel=False)
        rng = np.random.default_rng(1)
        rows_list = [sim.sampler.initial(100, rng)]
        policy = RandomPolicy(sim.sampler)
        s = rows_list[0]
        for _ in range(5):
            term = sim.sampler.terminal(s)
            s = s[~term]
            if s.shape[0] == 0:
                break
            s, _ = sim.sampler.step(s, policy.act(s, 5, rng), rng)
            rows_list.append(s)
        rows = np.concatenate(rows_list)
    assert check_steps(model, engine, rows) > 0


@pytest.mark.parametrize("engine", ENGINES)
def test_a_type_error_keeps_the_interpreter(engine):
    """What the code generator cannot translate, the tables do not either: no kernel, the interpreter reports it."""
    from dataclasses import replace

    model = random_factored(2)
    bad = Rule(TRUE, Categorical((Outcome(C, Const(1)),)))  # a term (a colour) as a probability
    model = replace(model, next_cpds=(CPD((bad,), Default(DefaultKind.PERSIST)),) + model.next_cpds[1:])
    assert kernel_for(model, engine) is None
    assert flat_or_error(model, False)[1][0] is ModelError


# --- the flat builder's small levels, in one compiled call ---------------------------------------------


def coins(n: int) -> Model:
    """n fair coins flipped by ``flip`` (2^n branches; only while every coin shows tails), kept by ``keep``."""
    coins_ = tuple(Variable(f"c{i}", (False, True), VarType.BOOL) for i in range(n))
    flip = eq(ACT, "flip")
    cpds = tuple(CPD((Rule(flip, Categorical((Outcome(Const(0.5), Const(True)), Outcome(Const(0.5), Const(False))))),),
                     Default(DefaultKind.PERSIST, generated=True)) for _ in range(n))
    heads = Arith("+", tuple(Ref(Layer.CUR, i) for i in range(n)))
    return Model(
        name=f"coins-{n}", language="ir", state_vars=coins_,
        action_vars=(Variable("action", ("flip", "keep"), VarType.ENUM),),
        actions=(Action("flip", (0,), And(tuple(eq(Ref(Layer.CUR, i), False) for i in range(n)))),
                 Action("keep", (1,), TRUE)), next_cpds=cpds,
        reward=Reward(RewardMode.ADDITIVE, (RewardTerm(TRUE, heads),)),
        initial=(InitialState(1.0, (False,) * n),), discount=0.9, horizon=3)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_level_whose_branches_overflow_the_buffer(engine):
    """13 coins: the first level (one state) has 8,192 branches, past the level's first buffer (4,096)."""
    ref = check_flat(coins(13), engine)
    assert ref.n_states == 2 ** 13 and ref.transitions.nnz == 2 ** 13 + 2 ** 13


@pytest.mark.parametrize("engine", ENGINES)
def test_too_many_branches_are_named_alike(engine, monkeypatch):
    """A state with more branches than a batch may hold: the same located limit on every engine."""
    from symbio.compiler.mdp import flatten

    monkeypatch.setattr(flatten, "MAX_BRANCHES", 100)
    _, err = flat_or_error(coins(7), False)
    assert err is not None and err[0] is LimitError and "more than 100 successor branches under flip" in err[1]
    assert flat_or_error(coins(7), engine)[1] == err


def arithmetic_model(step_past_end: bool = False) -> Model:
    """x in 0..3 and z in {0, 2, 4, 6}, their next values computed from one variable and constants (x + 1,
    3 - x, 2 * x, z, and x - 0.5, in no domain, where the precondition rules it out); the branches' order and probabilities set by the actions.
    ``step_past_end``: ``go`` adds 1 at x = 3 too (outside the domain: the model is in error)."""
    Z = Ref(Layer.CUR, 1)
    go = Ref(Layer.ACTION, 0)
    labels = ("go", "flip", "double", "half")
    step = Rule(And((eq(go, "go"), Cmp("<", X, Const(3)))) if not step_past_end else eq(go, "go"),
                Categorical((Outcome(Const(0.7), Arith("+", (X, Const(1)))), Outcome(Const(0.3), X))))
    x_cpd = CPD((step, Rule(eq(go, "flip"), Categorical((Outcome(Const(1.0), Arith("-", (Const(3), X))),))),
                 Rule(And((eq(go, "double"), Cmp("<=", X, Const(1)))),
                      Categorical((Outcome(Const(0.5), Arith("*", (X, Const(2)))), Outcome(Const(0.5), X))))),
                Default(DefaultKind.PERSIST, generated=True))
    z_cpd = CPD((Rule(Or((eq(go, "double"), eq(go, "flip"))),
                      Categorical((Outcome(Const(0.6), Arith("*", (X, Const(2)))), Outcome(Const(0.4), Z)))),
                 Rule(And((eq(go, "half"), eq(X, 0))), Categorical((Outcome(Const(1.0), Arith("-", (X, Const(0.5)))),))),
                 Rule(eq(go, "half"), Categorical((Outcome(Const(1.0), Arith("*", (Z, Const(1.0)))),)))),
                Default(DefaultKind.PERSIST, generated=True))
    return Model(
        name="arithmetic", language="ir",
        state_vars=(Variable("x", (0, 1, 2, 3), VarType.INT), Variable("z", (0, 2, 4, 6), VarType.INT)),
        action_vars=(Variable("action", labels, VarType.ENUM),),
        actions=tuple(Action(label, (i,), TRUE if label != "half" else Not(eq(X, 0))) for i, label in enumerate(labels)),
        next_cpds=(x_cpd, z_cpd), reward=Reward(RewardMode.ADDITIVE, (RewardTerm(TRUE, Arith("+", (X, Z))),)),
        initial=(InitialState(1.0, (0, 0)),), discount=0.9, horizon=5, terminal=FALSE,
        terminal_reward=Reward(RewardMode.ADDITIVE, ()))


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("past_end", [False, True], ids=["in-domain", "past-the-end"])
def test_a_number_of_one_variable_reads_its_table(engine, past_end):
    """Where an outcome's value is one variable's, or that with constants added, subtracted or multiplied,
    the enumeration reads the target index off a table (tables.VAL_NUMMAP) built with the stack machine's
    float operations: the flat model is the interpreter's, and a value outside the domain is the same
    located error."""
    from symbio.compiler.mdp.kernel import tables as T

    model = arithmetic_model(past_end)
    program = T.translate(model, per_action=True)
    I = program.I
    modes = []  # of the outcomes of every list (the model's, then each action's)
    for row in range(2 * (len(model.actions) + 1)):
        c = int(I[T.H_CPDS]) + T.CPD_WIDTH * row
        for q in range(int(I[c]), int(I[c]) + T.RULE_WIDTH * int(I[c + 1]), T.RULE_WIDTH):
            if I[q + 1] == T.RULE_COMPUTED:
                modes += [int(I[I[q + 3] + T.OUT_WIDTH * j]) for j in range(int(I[q + 2]))]
    assert modes.count(T.VAL_NUMMAP) >= 8 and T.VAL_NUM not in modes
    ref = check_flat(model, engine)
    if past_end:
        _, err = flat_or_error(model, False)
        assert err[0] is ModelError and "outside" in err[1]
    else:
        assert ref.n_states == 16  # every (x, z)
