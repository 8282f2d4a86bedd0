"""Bounded on any input (issue 14): what used to be a silent wrong answer is the same
model from both grounders, a warning at its line, or an error at its source."""

from __future__ import annotations

import json

import pytest

from symbio.compiler import DdcOptions, compile_file
from symbio.compiler.ir.json_form import dumps
from symbio.errors import GroundingError, ModelError, ParseError

OBS = "pos: a\n"
WORLD = """\
region(a).
pos:t+1 ~ val(R) := observation(pos) ~= R.
pos:t+1 ~ val(R) := pos:t ~= R, action(wait).
adm(action(wait)):t := true.
"""


def write(tmp_path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def compile_ddc(tmp_path, domain: str, observations: str = OBS, **options):
    dom = write(tmp_path, "d.pl", domain)
    obs = write(tmp_path, "obs.txt", observations)
    return compile_file(dom, None, DdcOptions(observations=obs, **options))


def both_grounders(tmp_path, domain: str, observations: str = OBS):
    asp = compile_ddc(tmp_path, domain, observations, grounder="asp")
    py = compile_ddc(tmp_path, domain, observations, grounder="python")
    return asp, py


def reward_values(compiled) -> list:
    return [t.value.value for t in compiled.model.reward.terms]


# --- 1. integers beyond clingo's 32 bits ----------------------------------------------------


@pytest.mark.parametrize("body", [
    "X is 2147483647 + 1",          # a constant sum past 2**31 - 1
    "X is 2 ** 31",
    "n(N), X is N + 1",             # a fact at the limit, plus one
    "n(N), X is N * 2 - 2147483646",
    "m(M), X is -M",                # -(-2**31 + ...) computed from a fact
])
def test_arithmetic_past_32_bits_is_the_same_model_from_both_grounders(tmp_path, body):
    domain = WORLD + "n(2147483647).\nm(-2147483648).\n" + f"big(X) :- {body}.\n" + \
        "reward:t ~ val(X) := big(X).\n"
    asp, py = both_grounders(tmp_path, domain)
    assert dumps(asp.model) == dumps(py.model)
    assert reward_values(asp) == [2147483648.0]


def test_arithmetic_past_32_bits_in_a_timed_body_grounds_in_python_with_a_note(tmp_path):
    # the counter doubles; clingo would wrap 2**30 * 2 to -2**31
    domain = """\
cnt:t+1 ~ val(N) := observation(cnt) ~= N.
cnt:t+1 ~ val(M) := cnt:t ~= N, action(wait), N < 2000000000, M is N * 2.
cnt:t+1 ~ val(N) := cnt:t ~= N, action(wait).
adm(action(wait)):t := true.
reward:t ~ val(N) := cnt:t ~= N.
"""
    asp, py = both_grounders(tmp_path, domain, "cnt: 1\n")
    assert dumps(asp.model) == dumps(py.model)
    assert 2**31 in asp.model.state_vars[0].domain
    assert -(2**31) not in asp.model.state_vars[0].domain
    # the rule computes cnt from cnt in a cycle: Python grounds it step by step (exact integers)
    notes = [n for n in asp.notes if "grounded in Python" in n]
    assert len(notes) == 1 and "d.pl:2:" in notes[0] and "may grow without bound" in notes[0]


def test_arithmetic_within_32_bits_stays_in_clingo(tmp_path):
    domain = WORLD + "n(5). n(7).\nbig(X) :- n(N), X is N * 1000 + 2147483.\n" + \
        "reward:t ~ val(X) := big(X).\n"
    asp, py = both_grounders(tmp_path, domain)
    assert dumps(asp.model) == dumps(py.model)
    assert not [n for n in asp.notes if "32 bits" in n]


@pytest.mark.parametrize("arith", ["X is V + 1", "X is V * 2", "V < 3", "X is abs(V)"])
def test_arithmetic_on_a_big_integer_is_exact(tmp_path, arith):
    # clingo holds -5000000000 as a term, not a number: its arithmetic on it fails silently
    # and its comparison orders it after every number
    head = "X" if "X" in arith else "V"
    domain = WORLD + "v(-5000000000). v(2).\n" + f"r({head}) :- v(V), {arith}.\n" + \
        f"reward:t ~ val({head}) := r({head}).\n"
    asp, py = both_grounders(tmp_path, domain)
    assert dumps(asp.model) == dumps(py.model)
    assert len(reward_values(asp)) == 2


def test_a_predicate_encoded_for_one_that_falls_back_to_python_keeps_its_rules(tmp_path):
    # r/1 was encoded while p/1 was, and lost its rules when p/1 fell back to Python facts
    domain = """\
q(1). q(2).
r(X) :- q(X).
p(X) :- r(X), findall(Y, q(Y), L), length(L, 2).
cnt:t+1 ~ val(N) := observation(cnt) ~= N.
cnt:t+1 ~ val(N) := p(N), action(wait).
cnt:t+1 ~ val(N) := r(N), action(go).
adm(action(wait)):t := true.
adm(action(go)):t := true.
reward:t ~ val(1) := true.
"""
    asp, py = both_grounders(tmp_path, domain, "cnt: 1\n")
    assert dumps(asp.model) == dumps(py.model)


def test_a_5000_digit_integer_is_read_and_refused_where_a_float_is_needed(tmp_path):
    big = "1" * 5000
    with pytest.raises(GroundingError) as err:
        compile_ddc(tmp_path, WORLD + f"reward:t ~ val({big}) := true.\n")
    assert (err.value.location.line, "5000 digits") == (5, "5000 digits") and "float" in err.value.message
    # as an observed value: a big integer, compared exactly, then refused as a number
    domain = WORLD.replace("region(a).\n", "") + "reward:t ~ val(1) := true.\n"
    for name, text in (("lines", f"pos: {big}\n"), ("json", json.dumps({"pos": "x"}).replace('"x"', big))):
        with pytest.raises(ModelError) as err:
            compile_ddc(tmp_path, domain, text)
        assert "5000 digits" in err.value.message and err.value.location.line == 1, name


def test_a_5000_digit_integer_compares_exactly(tmp_path):
    big = int("7" * 5000)
    domain = WORLD + f"reward:t ~ val(1) := X is {big} - {big - 1}, X =:= 1.\n"
    asp, py = both_grounders(tmp_path, domain)
    assert dumps(asp.model) == dumps(py.model) and reward_values(asp) == [1.0]


def test_integers_past_the_reading_limit_are_a_parse_error_at_the_number(tmp_path):
    huge = "3" * 20000
    with pytest.raises(ParseError) as err:
        compile_ddc(tmp_path, WORLD + f"reward:t ~ val({huge}) := true.\n")
    assert err.value.location.line == 5 and "too long" in err.value.message
    with pytest.raises(ParseError) as err:
        compile_ddc(tmp_path, WORLD + "reward:t ~ val(1) := true.\n", '{"pos": ' + huge + "}")
    assert err.value.location.col == 9 and "20000 digits" in err.value.message


@pytest.mark.parametrize("number", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_non_finite_json_numbers_are_a_parse_error(tmp_path, number):
    with pytest.raises(ParseError) as err:
        compile_ddc(tmp_path, WORLD + "reward:t ~ val(1) := true.\n", '{"pos": ' + number + "}")
    assert err.value.location.col == 9


# --- 4. rewards that are not finite --------------------------------------------------------


@pytest.mark.parametrize("reward, message", [
    ("R is inf", "not a finite number"),
    ("R is -inf", "not a finite number"),
    ("R is nan", "not a finite number"),
    ("R = 1.0e308", "too large"),
    ("R = 1.0e300", "too large"),   # 1e300 x 10 steps
])
def test_a_non_finite_or_overflowing_reward_is_a_model_error_at_its_clause(tmp_path, reward, message):
    with pytest.raises(ModelError) as err:
        compile_ddc(tmp_path, WORLD + f"reward:t ~ val(R) := {reward}.\n")
    assert err.value.location.line == 5 and message in err.value.message


def test_a_large_finite_reward_within_the_bound_compiles(tmp_path):
    compiled = compile_ddc(tmp_path, WORLD + "reward:t ~ val(1.0e290) := true.\n")
    assert reward_values(compiled) == [1e290]


def test_a_non_finite_reward_through_the_cli_json_is_a_model_error(tmp_path, runner):
    from symbio.cli import cli

    dom = write(tmp_path, "d.pl", WORLD + "reward:t ~ val(R) := R is inf.\n")
    obs = write(tmp_path, "obs.txt", OBS)
    res = runner.invoke(cli, ["solve", dom, "--observations", obs, "--json"])
    assert res.exit_code == ModelError.exit_code
    assert f"{dom}:5:1: model error" in res.stderr and "Traceback" not in res.stderr


# --- 2. probabilities that do not sum to one -----------------------------------------------


def test_probabilities_that_do_not_sum_to_one_are_renormalised_with_a_warning_at_the_clause(tmp_path):
    compiled = compile_ddc(tmp_path, WORLD.replace("region(a).\n", "region(a). region(b). region(c).\n")
                           + "pos:t+1 ~ finite([0.9:a, 0.05:b, 1.7:c]) := action(go).\n"
                           + "adm(action(go)):t := true.\nreward:t ~ val(1) := true.\n")
    (warning,) = compiled.warnings
    assert warning.startswith(f"{tmp_path}/d.pl:5:1: ") and "sum to 2.65" in warning and "renormalised" in warning
    (rule,) = [r for cpd in compiled.model.next_cpds for r in cpd.rules if r.source.line == 5]
    assert [round(o.prob.value, 6) for o in rule.dist.outcomes] == [round(w / 2.65, 6) for w in (0.9, 0.05, 1.7)]


def test_computed_probabilities_are_checked_per_instance(tmp_path):
    compiled = compile_ddc(tmp_path, WORLD + "p(0.6).\n"
                           + "pos:t+1 ~ finite([P:a, P:b]) := action(go), p(P).\n"
                           + "adm(action(go)):t := true.\nreward:t ~ val(1) := true.\n")
    (warning,) = compiled.warnings
    assert ":6:1: " in warning and "sum to 1.2" in warning


@pytest.mark.parametrize("weights", ["[9:a, 1:b]", "[1:a]", "[0.25:a, 0.75:b]", "[0.1:a, 0.2:b, 0.7:a]"])
def test_integer_weights_and_probabilities_summing_to_one_give_no_warning(tmp_path, weights):
    compiled = compile_ddc(tmp_path, WORLD.replace("region(a).\n", "region(a). region(b).\n")
                           + f"pos:t+1 ~ finite({weights}) := action(go).\n"
                           + "adm(action(go)):t := true.\nreward:t ~ val(1) := true.\n")
    assert compiled.warnings == ()


@pytest.mark.parametrize("weight, message", [("-0.1", "not a number >= 0"), ("W", "not a number"),
                                             ("inf", "not a finite number"), ("1" * 400, "not a finite number")])
def test_a_negative_or_non_finite_weight_is_an_error_at_the_clause(tmp_path, weight, message):
    with pytest.raises(GroundingError) as err:
        compile_ddc(tmp_path, WORLD + f"pos:t+1 ~ finite([{weight}:a, 0.5:a]) := action(go).\n"
                    + "adm(action(go)):t := true.\nreward:t ~ val(1) := true.\n")
    assert err.value.location.line == 5 and message in err.value.message


# --- 3. HYPE's own settings out of range -------------------------------------------------------


def hype_settings(discount: str = "0.9", horizon: str = "10") -> str:
    """A par/4 clause as HYPE's domains write it: the horizon on line 7, the discount on line 9."""
    args = ["10", "best", "propfalse", "0.1", "0.1", "100"] + ["x"] * 12
    return (WORLD + "reward:t ~ val(1) := true.\n"
            + "par(d, N, UsedD, End) :-\n"
            + f"    N = 100, UsedD = {horizon},\n"
            + "    End = 100,\n"
            + f"    setparam({', '.join(args[:6])},\n"
            + f"        {discount},\n"
            + f"        {', '.join(args[6:])}).\n")


def test_hype_settings_in_range_are_used(tmp_path):
    model = compile_ddc(tmp_path, hype_settings("0.5", "4")).model
    assert (model.discount, model.horizon) == (0.5, 4)


@pytest.mark.parametrize("discount", ["1.5", "0", "-0.1", "0.0", "inf", "1" * 400, "high"])
def test_a_hype_discount_out_of_range_is_an_error_at_the_setparam_value(tmp_path, discount):
    with pytest.raises(GroundingError) as err:
        compile_ddc(tmp_path, hype_settings(discount=discount))
    loc = err.value.location
    assert (loc.line, loc.col) == (10, 9) and loc.file.endswith("d.pl")
    assert "discount" in err.value.message and "(0, 1]" in err.value.message


@pytest.mark.parametrize("horizon", ["2.5", "0", "-3", "ten"])
def test_a_hype_horizon_that_is_not_a_positive_integer_is_an_error_at_used_d(tmp_path, horizon):
    with pytest.raises(GroundingError) as err:
        compile_ddc(tmp_path, hype_settings(horizon=horizon))
    assert err.value.location.line == 7 and "positive integer" in err.value.message


def test_a_static_max_value_that_is_not_finite_is_an_error_at_it(tmp_path):
    with pytest.raises(GroundingError) as err:
        compile_ddc(tmp_path, WORLD + "reward:t ~ val(1) := true.\nmaxV(" + "9" * 400 + ").\n")
    assert err.value.location.line == 6 and "maxV" in err.value.message


# --- 5. RDDL: a user's mistake is a located error -------------------------------------------

from test_rddl_reader import DOMAIN as RDDL_DOMAIN, INSTANCE as RDDL_INSTANCE  # noqa: E402

COUNTER = """\
domain cnt_mdp {
    requirements = { reward-deterministic };
    pvariables {
        cnt : { state-fluent, int, default = 1 };
        go : { action-fluent, bool, default = false };
    };
    cpfs {
        cnt' = cnt * 2;
    };
    reward = cnt;
}
"""
COUNTER_INSTANCE = """\
non-fluents nf_cnt { domain = cnt_mdp; }
instance cnt_1 { domain = cnt_mdp; non-fluents = nf_cnt; max-nondef-actions = 1; horizon = 20; discount = 1.0; }
"""


def compile_rddl(tmp_path, domain: str = RDDL_DOMAIN, instance: str = RDDL_INSTANCE):
    return compile_file(write(tmp_path, "d.rddl", domain), write(tmp_path, "i.rddl", instance))


def line_of(text: str, needle: str) -> int:
    return next(n for n, line in enumerate(text.splitlines(), 1) if needle in line)


def test_an_rddl_domain_without_a_reward_is_a_parse_error_at_the_domain(tmp_path):
    domain = RDDL_DOMAIN.replace("    reward = sum_{?l : light} on(?l);\n", "")
    assert domain != RDDL_DOMAIN
    with pytest.raises(ParseError) as err:
        compile_rddl(tmp_path, domain)
    assert err.value.location.line == 1 and "no reward section" in err.value.message


def test_an_int_fluent_that_keeps_doubling_is_a_grounding_error_at_its_cpf(tmp_path):
    with pytest.raises(GroundingError) as err:
        compile_rddl(tmp_path, COUNTER, COUNTER_INSTANCE)
    assert err.value.location.line == line_of(COUNTER, "cnt' =") and "cnt" in err.value.message
    assert "2**53" in err.value.message


@pytest.mark.parametrize("digits", [400, 5000, 20000])
def test_a_huge_rddl_number_is_a_parse_error_at_it(tmp_path, digits):
    domain = RDDL_DOMAIN.replace("default = 0.2", "default = 1" + "0" * (digits - 1))
    with pytest.raises(ParseError) as err:
        compile_rddl(tmp_path, domain)
    line = line_of(domain, "P-FAIL :")
    assert (err.value.location.line, err.value.location.col) == (line, domain.splitlines()[line - 1].index("100") + 1)
    assert f"{digits} digits" in err.value.message


def test_a_long_number_within_the_float_range_still_reads(tmp_path):
    domain = RDDL_DOMAIN.replace("default = 0.2", "default = 0." + "2" * 400)
    assert compile_rddl(tmp_path, domain).model is not None


@pytest.mark.parametrize("setting, value, message", [
    ("discount = 1.0", "discount = 1.9", "discount of instance toggle_1 must be in (0, 1] (got 1.9)"),
    ("discount = 1.0", "discount = 0.0", "must be in (0, 1]"),
    ("horizon = 3", "horizon = 0", "horizon of instance toggle_1 must be a positive integer"),
])
def test_an_rddl_setting_out_of_range_is_an_error_at_its_line(tmp_path, setting, value, message):
    instance = RDDL_INSTANCE.replace(setting, value)
    with pytest.raises(ParseError) as err:
        compile_rddl(tmp_path, instance=instance)
    assert err.value.location.file.endswith("i.rddl")
    assert err.value.location.line == line_of(instance, value) and message in err.value.message


def test_no_joint_action_satisfying_the_preconditions_is_an_error_at_the_instance(tmp_path):
    domain = RDDL_DOMAIN.replace("    reward = sum", "    action-preconditions { forall_{?l : light} flip(?l); };\n"
                                 "    reward = sum")
    with pytest.raises(GroundingError) as err:
        compile_rddl(tmp_path, domain)
    assert err.value.location.file.endswith("i.rddl")
    assert err.value.location.line == line_of(RDDL_INSTANCE, "instance toggle_1")
    assert "no joint action" in err.value.message and "max-nondef-actions 1" in err.value.message


# --- 6. DDC errors name their clause -----------------------------------------------------------


def test_no_applicable_action_is_an_error_at_the_first_adm_clause(tmp_path):
    domain = WORLD.replace("adm(action(wait)):t := true.", "adm(action(wait)):t := pos:t ~= nowhere.") + \
        "adm(action(go)):t := fail.\nreward:t ~ val(1) := true.\n"
    with pytest.raises(GroundingError) as err:
        compile_ddc(tmp_path, domain)
    assert err.value.location.line == 4 and "no applicable action" in err.value.message


def test_a_domain_without_adm_clauses_is_an_error_at_its_file(tmp_path):
    domain = WORLD.replace("adm(action(wait)):t := true.\n", "") + "reward:t ~ val(1) := true.\n"
    with pytest.raises(GroundingError) as err:
        compile_ddc(tmp_path, domain)
    assert err.value.location.file.endswith("d.pl") and "no adm(action(A)):t clause" in err.value.message


@pytest.mark.parametrize("grounder", ["asp", "python"])
def test_grounding_that_keeps_growing_is_an_error_at_the_clause_that_grows(tmp_path, grounder):
    from symbio.errors import LimitError

    domain = """\
cnt:t+1 ~ val(N) := observation(cnt) ~= N.
cnt:t+1 ~ val(N) := cnt:t ~= N, action(wait).
cnt:t+1 ~ val(M) := cnt:t ~= N, action(wait), M is N + 1.
adm(action(wait)):t := true.
reward:t ~ val(1) := true.
"""
    with pytest.raises(LimitError) as err:
        compile_ddc(tmp_path, domain, "cnt: 1\n", grounder=grounder, max_ground_values=50)
    assert err.value.location.line == 3 and "values of cnt keep growing" in err.value.message


def test_a_rank_clingo_cannot_give_falls_back_to_python_at_the_clause(tmp_path, monkeypatch):
    # an answer of a static predicate that is not ground ("variable _R1 is not bound to a value")
    from symbio.compiler.ddc import asp

    def unbound(self, goal, env):
        raise GroundingError("variable _R1 is not bound to a value")

    monkeypatch.setattr(asp.AspGrounder, "_static_rank", unbound)
    domain = WORLD + "q(a).\nreward:t ~ val(1) := q(X).\n"
    compiled = compile_ddc(tmp_path, domain)
    (note,) = [n for n in compiled.notes if "Prolog order" in n]
    assert "d.pl:6:1:" in note and "grounded in Python" in note
    py = compile_ddc(tmp_path, domain, grounder="python")
    assert dumps(compiled.model) == dumps(py.model)


def test_a_strict_equality_binds_nothing_in_clingo_as_in_prolog(tmp_path):
    # Y == X with Y unbound fails in Prolog; clingo read it as Y = X
    domain = WORLD.replace("region(a).", "region(a). region(b).") + \
        "p(X, Y) :- region(X), Y == X.\npos:t+1 ~ val(R) := action(go), p(R, _).\n" + \
        "adm(action(go)):t := true.\nreward:t ~ val(1) := true.\n"
    asp, py = both_grounders(tmp_path, domain)
    assert dumps(asp.model) == dumps(py.model)


# --- big integers computed by the Prolog engine ------------------------------------------------


@pytest.mark.parametrize("expr", ["10 ** 50000", "10 ** 1000000000", "7 << 100000", "2 ^ 40000",
                                  "10 ** 4000 * 10 ** 4000 * 10 ** 4000"])
def test_an_integer_result_past_10000_digits_is_an_error_at_the_expression(tmp_path, expr):
    with pytest.raises(GroundingError) as err:
        compile_ddc(tmp_path, WORLD + f"reward:t ~ val(X) := X is {expr}.\n", grounder="python")
    assert err.value.location.line == 5 and "more than 10000 digits" in err.value.message


def test_integer_division_of_big_integers_is_exact(tmp_path):
    # int(a / b) went through a float: 10**20 // 3 was 33333333333333331968
    domain = WORLD + "reward:t ~ val(1) := X is 10 ** 20 // 3, X =:= 33333333333333333333," \
        " Y is 10 ** 20 rem 7, Y =:= 2.\n"
    asp, py = both_grounders(tmp_path, domain)
    assert reward_values(asp) == reward_values(py) == [1.0]


def test_a_runaway_recursion_names_the_goal_that_started_it(tmp_path):
    domain = WORLD + "loop(X) :- loop(X).\nloop(a).\nreward:t ~ val(1) := loop(a).\n"
    with pytest.raises(GroundingError) as err:
        compile_ddc(tmp_path, domain)
    assert err.value.location.line == 7 and "recursion" in err.value.message
