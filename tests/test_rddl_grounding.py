"""Grounding RDDL to the IR: each construct on a small domain whose answer is worked out by hand."""

from __future__ import annotations

import json
import math
import textwrap

import numpy as np
import pytest

from symbio.compiler.mdp.sampler import FactoredSampler
from symbio.backends.value_iteration import finite_horizon
from symbio.compiler import RddlOptions, compile_file
from symbio.compiler.mdp.flatten import build_flat
from symbio.compiler.ir.model import DefaultKind, RewardMode, VarType
from symbio.compiler.ir.values import format_value
from symbio.errors import GroundingError, LimitError


def rddl(tmp_path, pvariables, cpfs, reward="0", types="", extra="", objects="", nonfluents="", init="",
         max_nondef="1", horizon=3, discount="1.0", name="d"):
    """Write a one-file domain + instance; return its path."""
    types_section = f"types {{ {types} }};" if types else ""
    nf_block, nf_ref = "", ""
    if objects or nonfluents:
        parts = (f"objects {{ {objects} }};" if objects else "") + (f"non-fluents {{ {nonfluents} }};" if nonfluents else "")
        nf_block = f"non-fluents nf_t {{ domain = t_mdp; {parts} }}"
        nf_ref = "non-fluents = nf_t;"
    init_section = f"init-state {{ {init} }};" if init else ""
    text = textwrap.dedent(f"""\
        domain t_mdp {{
            requirements = {{ reward-deterministic }};
            {types_section}
            pvariables {{ {pvariables} }};
            cpfs {{ {cpfs} }};
            reward = {reward};
            {extra}
        }}
        {nf_block}
        instance t_1 {{
            domain = t_mdp; {nf_ref}
            {init_section}
            max-nondef-actions = {max_nondef}; horizon = {horizon}; discount = {discount};
        }}
        """)
    path = tmp_path / f"{name}.rddl"
    path.write_text(text)
    return str(path)


LIGHTS = dict(
    types="light : object;",
    objects="light : {a, b, c};",
    nonfluents="P-FAIL = 0.2;",
    pvariables="""P-FAIL : { non-fluent, real, default = 0.5 };
                  on(light) : { state-fluent, bool, default = false };
                  flip(light) : { action-fluent, bool, default = false };""",
    cpfs="on'(?l) = if (flip(?l)) then Bernoulli(1 - P-FAIL) else on(?l);",
    reward="sum_{?l : light} on(?l)",
    init="on(a);",
)


def model_of(path, **options):
    return compile_file(path, None, RddlOptions(**options)).model


def index_of(model, name):
    return [format_value(v.name, "rddl") for v in model.state_vars].index(name)


def transition(model, state: dict, action: str) -> dict:
    """P(s' | s, a) as {tuple of values: prob} from the flat model's enumeration of ``state``."""
    flat = build_flat(model)
    row = np.array([[v.domain.index(state[format_value(v.name, "rddl")]) for v in model.state_vars]])
    s = int(flat.lookup(row)[0])
    assert s >= 0, "the state is not reachable"
    a = [model.action_label(i) for i in range(len(model.actions))].index(action)
    P = flat.P(a).tocsr()
    out = {}
    for j, p in zip(P[s].indices, P[s].data):
        out[flat.state_values(int(j))] = out.get(flat.state_values(int(j)), 0.0) + float(p)
    return out


def marginal(model, dist: dict, name: str, value) -> float:
    j = index_of(model, name)
    return sum(p for values, p in dist.items() if values[j] == value)


def test_bernoulli_under_an_if_and_the_authors_frame_axiom(tmp_path):
    m = model_of(rddl(tmp_path, **LIGHTS))
    assert [str(v) for v in m.state_vars] == ["on(a)", "on(b)", "on(c)"]
    assert all(v.type is VarType.BOOL for v in m.state_vars)
    # `else on(?l)` is the author's own persistence, not a generated one
    assert all(c.default.kind is DefaultKind.PERSIST and not c.default.generated for c in m.next_cpds)
    assert m.frame_axioms == ()
    dist = transition(m, {"on(a)": True, "on(b)": False, "on(c)": False}, "flip(b)")
    assert marginal(m, dist, "on(b)", True) == pytest.approx(0.8)  # P-FAIL from the instance, not the default
    assert marginal(m, dist, "on(a)", True) == pytest.approx(1.0)


def test_joint_actions_up_to_max_nondef_with_rddl_labels(tmp_path):
    m = model_of(rddl(tmp_path, **dict(LIGHTS, max_nondef="2")))
    labels = [m.action_label(i) for i in range(len(m.actions))]
    assert labels == ["noop", "flip(a)", "flip(a) ^ flip(b)", "flip(a) ^ flip(c)", "flip(b)", "flip(b) ^ flip(c)",
                      "flip(c)"]
    assert m.info_dict()["joint_actions"] == 7
    with pytest.raises(LimitError, match=r"more than 5 joint actions .*3 ground action fluents"):
        model_of(rddl(tmp_path, **dict(LIGHTS, max_nondef="pos-inf")), max_joint_actions=5)


def test_preconditions_prune_joint_actions_and_guard_states(tmp_path):
    extra = """action-preconditions {
                   forall_{?l : light} [ flip(?l) => ~on(?l) ];
                   (sum_{?l : light} flip(?l)) <= 1;
               };"""
    m = model_of(rddl(tmp_path, **dict(LIGHTS, max_nondef="pos-inf", extra=extra)))
    labels = [m.action_label(i) for i in range(len(m.actions))]
    assert labels == ["noop", "flip(a)", "flip(b)", "flip(c)"]  # the sum prunes every pair, statically
    s = FactoredSampler(m)
    rows = np.array([[1, 0, 0], [0, 0, 0]])
    assert s.applicable(rows).tolist() == [[True, False, True, True], [True, True, True, True]]


def test_random_inside_a_formula_is_an_independent_draw(tmp_path):
    m = model_of(rddl(
        tmp_path, types="coin : object;", objects="coin : {c1, c2, c3};",
        pvariables="""x : { state-fluent, bool, default = false };
                      heads : { state-fluent, int, default = 0 };
                      go : { action-fluent, bool, default = false };""",
        cpfs="""x' = go ^ (Bernoulli(0.5) | Bernoulli(0.5));
                heads' = if (go) then (sum_{?c : coin} Bernoulli(0.5)) else heads;"""))
    heads = m.state_vars[index_of(m, "heads")]
    assert heads.domain == (0, 1, 2, 3)  # derived from the initial value through the cpf
    dist = transition(m, {"x": False, "heads": 0}, "go")
    assert marginal(m, dist, "x", True) == pytest.approx(0.75)  # two draws, not one
    for k in range(4):
        assert marginal(m, dist, "heads", k) == pytest.approx(math.comb(3, k) / 8)


def test_integer_fluents_get_their_reachable_values_or_are_refused(tmp_path):
    pv = """count : { state-fluent, int, default = 1 };
            inc : { action-fluent, bool, default = false };"""
    m = model_of(rddl(tmp_path, pvariables=pv, cpfs="count' = if (inc ^ count < 4) then count + 1 else count;"))
    assert m.state_vars[0].domain == (1, 2, 3, 4)
    m = model_of(rddl(tmp_path, pvariables=pv, cpfs="count' = min[6, count + 2 * inc];", name="m"))
    assert m.state_vars[0].domain == (1, 3, 5, 6)
    with pytest.raises(GroundingError, match="integer fluent count is unbounded") as err:
        model_of(rddl(tmp_path, pvariables=pv, cpfs="count' = count + inc;", name="u"), max_int_values=50)
    assert err.value.location.line > 0


def test_real_state_fluents_and_continuous_distributions_are_refused_by_name(tmp_path, runner):
    from symbio.cli import cli

    path = rddl(tmp_path, pvariables="""height : { state-fluent, real, default = 0.0 };
                                        a : { action-fluent, bool, default = false };""",
                cpfs="height' = height + Normal(0, 1);")
    result = runner.invoke(cli, ["compile", path])
    assert result.exit_code == 4
    assert "state fluent height is real-valued" in result.stderr
    path = rddl(tmp_path, pvariables="""n : { state-fluent, int, default = 0 };
                                        a : { action-fluent, bool, default = false };""",
                cpfs="n' = round[Normal(0, 1)];", name="n")
    with pytest.raises(GroundingError, match=r"Normal is a continuous distribution.*the cpf of n'"):
        model_of(path)


def test_a_missing_cpf_is_an_error_unless_persistence_is_asked_for(tmp_path):
    pv = LIGHTS["pvariables"] + "\n broken(light) : { state-fluent, bool, default = false };"
    path = rddl(tmp_path, **dict(LIGHTS, pvariables=pv))
    with pytest.raises(GroundingError, match=r"broken has no cpf.*--persistence"):
        model_of(path)
    m = model_of(path, persistence=True)
    generated = [(layer, str(m.state_vars[i])) for layer, i, d in m.frame_axioms if d.generated]
    assert generated == [("next", "broken(a)"), ("next", "broken(b)"), ("next", "broken(c)")]
    dist = transition(m, {"on(a)": True, "on(b)": False, "on(c)": False, "broken(a)": False, "broken(b)": False,
                          "broken(c)": False}, "flip(c)")
    assert marginal(m, dist, "broken(c)", False) == pytest.approx(1.0)


def test_intermediate_fluents_are_marginalised_in_level_order(tmp_path):
    m = model_of(rddl(
        tmp_path,
        pvariables="""coin : { interm-fluent, bool, level = 1 };
                      both : { interm-fluent, bool, level = 2 };
                      y : { state-fluent, bool, default = false };
                      x : { state-fluent, bool, default = false };
                      go : { action-fluent, bool, default = false };""",
        cpfs="""both = coin ^ Bernoulli(0.5);
                coin = Bernoulli(0.4);
                x' = go ^ (both | y);
                y' = y;"""))
    assert [str(v) for v in m.interm_vars] == ["coin", "both"]  # by level, not by text order
    dist = transition(m, {"x": False, "y": False}, "go")
    assert marginal(m, dist, "x", True) == pytest.approx(0.2)


def test_enums_switch_discrete_and_enum_parameters(tmp_path):
    m = model_of(rddl(
        tmp_path,
        types="grade : {@low, @mid, @high};",
        pvariables="""mode : { state-fluent, grade, default = @low };
                      seen(grade) : { state-fluent, bool, default = false };
                      push : { action-fluent, bool, default = false };""",
        cpfs="""mode' = if (~push) then mode else switch (mode) {
                    case @low : Discrete(grade, @low : 0.25, @mid : 0.75, @high : 0.0),
                    case @mid : KronDelta(@high),
                    default : KronDelta(@low) };
                seen'(?v) = seen(?v) | (mode == ?v);""",
        reward="exists_{?v : grade} [seen(?v) ^ (?v == @high)]"))
    mode = m.state_vars[index_of(m, "mode")]
    assert mode.type is VarType.ENUM and mode.domain == ("@low", "@mid", "@high")
    assert [format_value(v.name, "rddl") for v in m.state_vars][1:] == ["seen(@low)", "seen(@mid)", "seen(@high)"]
    start = {"mode": "@low", "seen(@low)": False, "seen(@mid)": False, "seen(@high)": False}
    dist = transition(m, start, "push")
    assert marginal(m, dist, "mode", "@mid") == pytest.approx(0.75)
    assert marginal(m, dist, "seen(@low)", True) == pytest.approx(1.0)
    assert len(m.reward.terms) == 1 and m.reward.mode is RewardMode.ADDITIVE


ROOMS = dict(
    types="room : object;", objects="room : {r1, r2, r3};",
    pvariables="""NEXT(room, room) : { non-fluent, bool, default = false };
                  at : { state-fluent, room, default = r1 };
                  move : { action-fluent, bool, default = false };""",
    nonfluents="NEXT(r1, r2); NEXT(r2, r3); NEXT(r3, r1);",
    reward="at == r3",
)


def test_object_valued_fluents_and_object_variable_comparisons(tmp_path):
    cpfs = """at' = if (move ^ exists_{?r : room, ?s : room} [(?r ~= ?s) ^ (at == ?r) ^ NEXT(?r, ?s) ^ (?s == @r2)])
                    then @r2
                  else if (move ^ (at == @r2)) then r3
                  else if (move) then r1
                  else at;"""
    m = model_of(rddl(tmp_path, cpfs=cpfs, **ROOMS))
    at = m.state_vars[0]
    assert at.type is VarType.ENUM and at.domain == ("r1", "r2", "r3")
    for here, there in (("r1", "r2"), ("r2", "r3"), ("r3", "r1")):
        assert transition(m, {"at": here}, "move") == {(there,): pytest.approx(1.0)}
    assert finite_horizon(build_flat(m), 3).root_value == pytest.approx(1.0)  # r1, r2, then r3 pays


def test_an_object_used_as_a_number_is_refused(tmp_path):
    with pytest.raises(GroundingError, match="used as a number"):
        model_of(rddl(tmp_path, cpfs="at' = if (at + 1 > 2) then r1 else at;", **ROOMS))


def test_reward_terms_terminal_horizon_discount_and_a_hand_computed_value(tmp_path):
    path = rddl(tmp_path, **dict(LIGHTS, horizon=2, discount="0.5"))
    m = model_of(path)
    assert (m.horizon, m.discount) == (2, 0.5)
    assert [str(t.condition) for t in m.reward.terms] and len(m.reward.terms) == 3  # one per light
    result = finite_horizon(build_flat(m), 2, 0.5)
    # V_1(s) = lights on now; flipping one that is off: 1 + 0.5 * (1 + 0.8) = 1.9 from {a}
    assert result.root_value == pytest.approx(1.9)


def test_solve_json_keys_are_the_joint_action_labels(tmp_path, runner):
    from symbio.cli import cli

    path = rddl(tmp_path, **dict(LIGHTS, max_nondef="2"))
    result = runner.invoke(cli, ["solve", path, "--json", "--horizon", "2"])
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    assert "flip(b) ^ flip(c)" in data["q"] and "noop" in data["q"]
    assert data["q"]["flip(b) ^ flip(c)"] == pytest.approx(1 + (1 + 0.8 + 0.8))
    assert data["action"] == "flip(b) ^ flip(c)"


def test_a_termination_block_makes_terminal_states(tmp_path):
    path = rddl(tmp_path, **dict(LIGHTS, extra="termination { forall_{?l : light} [on(?l)]; };", horizon=4))
    m = model_of(path)
    flat = build_flat(m)
    done = [flat.state_values(int(s)) for s in np.flatnonzero(flat.terminal)]
    assert done == [(True, True, True)]
    # RDDL pays nothing at the end: the episode just stops
    assert finite_horizon(flat, 1).values[np.flatnonzero(flat.terminal)[0]] == 0.0


def test_verbose_notes_say_what_was_read_and_left_out(tmp_path, runner):
    from symbio.cli import cli

    extra = "state-invariants { forall_{?l : light} [on(?l) | ~on(?l)]; };"
    path = rddl(tmp_path, **dict(LIGHTS, extra=extra))
    result = runner.invoke(cli, ["compile", path, "--check", "-v"])
    assert result.exit_code == 0, result.stderr
    assert "with pyrddl's parser" in result.stderr
    assert "1 state invariant(s) are assumptions about the states, not checked" in result.stderr


def test_lifting_random_subexpressions_is_guarded(tmp_path):
    # every light's draw multiplies a different state fluent: 2^8 distinct outcome values
    lights = ", ".join(f"l{i}" for i in range(8))
    path = rddl(tmp_path, **dict(LIGHTS, objects=f"light : {{{lights}}};", init="",
                                 cpfs="on'(?l) = (sum_{?m : light} [Bernoulli(0.5) * on(?m)]) >= 4;"))
    with pytest.raises(LimitError, match=r"more than 64 outcomes .*the cpf of on\(l0\)'"):
        model_of(path, max_lifted_outcomes=64)
    # equal values merge: a sum of draws of constants has only 9 outcomes
    path = rddl(tmp_path, **dict(LIGHTS, objects=f"light : {{{lights}}};", init="", name="c",
                                 cpfs="on'(?l) = (sum_{?m : light} [Bernoulli(0.5)]) >= 4;"))
    m = model_of(path, max_lifted_outcomes=16)
    dist = transition(m, {f"on(l{i})": False for i in range(8)}, "noop")
    assert marginal(m, dist, "on(l0)", True) == pytest.approx(sum(math.comb(8, k) for k in range(4, 9)) / 256)


def test_integer_and_enum_valued_action_fluents(tmp_path):
    m = model_of(rddl(
        tmp_path,
        types="gear : {@low, @high};",
        pvariables="""pos : { state-fluent, int, default = 0 };
                      speed : { action-fluent, int, default = 0 };
                      shift : { action-fluent, gear, default = @low };""",
        cpfs="pos' = min[4, pos + abs[speed] * (if (shift == @high) then 2 else 1)];",
        extra="""state-action-constraints { speed >= -1 ^ speed <= 1; };""",
        max_nondef="2", reward="DiracDelta(pos)"))
    assert [v.domain for v in m.action_vars] == [(-1, 0, 1), ("@low", "@high")]
    labels = sorted(m.action_label(i) for i in range(len(m.actions)))
    assert labels == sorted(["noop", "speed = -1", "speed = 1", "shift = @high", "speed = -1 ^ shift = @high",
                             "speed = 1 ^ shift = @high"])
    assert m.state_vars[0].domain == (0, 1, 2, 3, 4)
    dist = transition(m, {"pos": 1}, "speed = -1 ^ shift = @high")
    assert dist == {(3,): pytest.approx(1.0)}
    with pytest.raises(GroundingError, match="integer action fluent speed needs constant bounds"):
        model_of(rddl(tmp_path, name="u", pvariables="""pos : { state-fluent, int, default = 0 };
                      speed : { action-fluent, int, default = 0 };""", cpfs="pos' = pos;"))
