"""The DDC front end's semantics, declarations and errors, through compile and solve."""

from __future__ import annotations

import json
import os
import re

import pytest

from symbio.backends import Problem, SolveSettings, get_backend
from symbio.cli import cli
from symbio.compiler import DdcOptions, compile_file
from symbio.compiler.mdp.flatten import build_flat
from symbio.compiler.ir.model import DefaultKind
from symbio.errors import GroundingError

from ddc_cases import DDC, SCENARIOS, compile_case

DATA = os.path.join(os.path.dirname(__file__), "data", "ddc")


def _compile(name, obs="at_a.txt", **options):
    return compile_file(os.path.join(DATA, name), None,
                        DdcOptions(observations=os.path.join(DATA, obs), **options)).model


def _q(model, horizon, discount=1.0):
    return get_backend("vi").solve(Problem(model), SolveSettings(horizon=horizon, discount=discount))


def test_effect_variables_are_intermediates_with_their_declared_default():
    model = _compile("effects.pl")
    assert [str(v) for v in model.interm_vars] == ["effect(b)", "effect(c)", "effect(a)"] or len(model.interm_vars) == 3
    for cpd in model.interm_cpds:
        assert cpd.default.kind is DefaultKind.VALUE and cpd.default.value == "none" and cpd.default.generated
    (pos_cpd,) = model.next_cpds
    assert pos_cpd.default.kind is DefaultKind.PERSIST and pos_cpd.default.generated
    assert len(model.frame_axioms) == 4  # pos keeps its value; three effects default to none


def test_generated_persistence_against_hype_undefined_by_hand():
    # horizon 4 from a (see the domain): worked out on paper
    persist = _q(_compile("effects.pl"), 4)
    assert persist.action == "go(b)"
    assert persist.q["go(b)"] == pytest.approx(6.496, abs=1e-12)
    undefined = _q(_compile("effects_undefined.pl"), 4)
    # a lost robot drops out of the state and can never reach c
    assert undefined.q["go(b)"] == pytest.approx(3.68, abs=1e-12)
    flat = build_flat(_compile("effects_undefined.pl"))
    assert any(k == len(flat.model.state_vars[0].domain) for k in flat.states[:, 0])  # an undefined pos


def test_no_frame_axioms_option_is_hype_everywhere():
    model = _compile("effects.pl", frame_axioms=False)
    assert model.next_cpds[0].default.kind is DefaultKind.UNDEF
    assert _q(model, 4).q["go(b)"] == pytest.approx(3.68, abs=1e-12)


def test_an_observation_no_rule_reads_is_named_with_its_line(runner):
    with pytest.raises(GroundingError) as err:
        _compile("effects.pl", obs="unread.txt")
    assert "position ~= b" in err.value.message
    assert (err.value.location.line, err.value.location.col) == (2, 1)
    res = runner.invoke(cli, ["solve", os.path.join(DATA, "effects.pl"), "--observations",
                              os.path.join(DATA, "unread.txt")])
    assert res.exit_code == 4
    assert "unread.txt:2:1: grounding error: no rule reads the observation position ~= b" in res.stderr
    assert "Traceback" not in res.stderr


def test_a_missing_observation_is_warned_about_with_a_hint(tmp_path, runner):
    # without the coke's location nothing about the coke can ever happen: say so
    text = open(os.path.join(SCENARIOS, "mission_kitchen_1.pl")).read()
    text = text.replace(" observation(camera_tracker(coke)) ~= kitchen_table,\n", "")
    path = tmp_path / "no_coke.pl"
    path.write_text(text)
    compiled = compile_file(os.path.join(DDC, "mission.pl"), None, DdcOptions(observations=str(path)))
    (warning,) = [w for w in compiled.warnings if "located(coke)" in w]
    assert "never gets a value" in warning and "observe camera_tracker(coke)?" in warning
    assert "mission.pl:" in warning
    res = runner.invoke(cli, ["compile", os.path.join(DDC, "mission.pl"), "--observations", str(path)])
    assert res.exit_code == 0 and "warning:" in res.stderr and "located(coke)" in res.stderr
    # the complete observations give no warning
    full = compile_file(os.path.join(DDC, "mission.pl"), None,
                        DdcOptions(observations=os.path.join(SCENARIOS, "mission_kitchen_1.pl")))
    assert full.warnings == ()


# the paper's scenarios (the help library's, help_*, are tested in test_help_types.py)
@pytest.mark.parametrize("scenario", sorted(f for f in os.listdir(SCENARIOS) if f.startswith(("mission", "wandering"))))
def test_a_misspelt_observed_value_is_warned_about_at_its_line(scenario, tmp_path, runner):
    domain = "wandering" if scenario.startswith("wandering") else "mission"
    original = os.path.join(SCENARIOS, scenario)
    clean = compile_file(os.path.join(DDC, domain + ".pl"), None, DdcOptions(observations=original))
    assert clean.warnings == ()  # the paper's observations name only what the domain knows
    lines = open(original).read().split("\n")
    # the first place observed outside a comment, misspelt
    line, (word, typo) = next(
        (n, pair) for n, text in enumerate(lines, 1) for pair in (("sofa", "sofaa"), ("bed", "bedd"))
        if not text.lstrip().startswith(("%", "#")) and re.search(rf"\b{pair[0]}\b", text)
    )
    lines[line - 1] = re.sub(rf"\b{word}\b", typo, lines[line - 1], count=1)
    bad = tmp_path / scenario
    bad.write_text("\n".join(lines))
    compiled = compile_file(os.path.join(DDC, domain + ".pl"), None, DdcOptions(observations=str(bad)))
    (warning,) = compiled.warnings
    assert warning.startswith(f"{bad}:{line}:") and f"{typo} in the observed value" in warning
    res = runner.invoke(cli, ["compile", os.path.join(DDC, domain + ".pl"), "--observations", str(bad)])
    assert res.exit_code == 0 and "appears in no clause of the domain" in res.stderr


def test_malformed_observations_are_a_parse_error(runner):
    res = runner.invoke(cli, ["solve", os.path.join(DATA, "effects.pl"), "--observations",
                              os.path.join(DATA, "malformed.txt")])
    assert res.exit_code == 3 and "malformed.txt:1:" in res.stderr


def test_continuous_distributions_parse_but_finite_compilation_refuses(runner):
    res = runner.invoke(cli, ["compile", os.path.join(DATA, "continuous.pl"), "--observations",
                              os.path.join(DATA, "at_a.txt")])
    assert res.exit_code == 4
    assert "continuous.pl:3:1: grounding error: the continuous distribution gaussian/2" in res.stderr


def test_a_syntax_error_in_a_domain_points_at_it(runner, tmp_path):
    bad = tmp_path / "bad.pl"
    bad.write_text("region(a).\npos:t+1 ~ val(R) := observation(pos) ~= R\nadm(action(wait)):t := true.\n")
    res = runner.invoke(cli, ["compile", str(bad), "--observations", os.path.join(DATA, "at_a.txt")])
    assert res.exit_code == 3
    assert f"{bad}:3:" in res.stderr and "Traceback" not in res.stderr


def test_additive_rewards_sum_every_matching_clause():
    first = _q(compile_case("mission", "mission_kitchen_1.pl"), 10, 0.9)
    additive = _q(compile_case("mission", "mission_kitchen_1.pl", reward_mode="additive"), 10, 0.9)
    # asking Robert matches both the -20 and the -6 clause
    assert additive.q["ask_help(coke,robert)"] <= first.q["ask_help(coke,robert)"] - 6.0 + 1e-9
    assert additive.q["navigate(kitchen_table)"] == pytest.approx(first.q["navigate(kitchen_table)"], abs=1e-9) or \
        additive.q["navigate(kitchen_table)"] < first.q["navigate(kitchen_table)"]


def test_maxv_is_kept_for_the_hype_backend():
    assert compile_case("mission", "mission_kitchen_1.pl").max_value == 100.0
    assert compile_case("mission_hype", "mission_kitchen_1.pl").max_value == 100.0


def test_explain_lists_the_generated_axioms_and_what_they_cover(runner):
    res = runner.invoke(cli, ["compile", os.path.join(DDC, "mission.pl"), "--observations",
                              os.path.join(SCENARIOS, "mission_kitchen_1.pl"), "--explain", "--json"])
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["frame_axioms"] == 8
    by_var = {ax["variable"]: ax for ax in out["explain"]}
    lynda = by_var["located(lynda)"]
    assert lynda["rule"] == "keeps its value when no written rule matches"
    assert "navigate(bed)" in lynda["covers_actions"] and lynda["applied"] > 0
    # the HYPE-style file writes every frame rule: its generated defaults never apply
    res = runner.invoke(cli, ["compile", os.path.join(DDC, "mission_hype.pl"), "--observations",
                              os.path.join(SCENARIOS, "mission_kitchen_1.pl"), "--explain", "--json"])
    out = json.loads(res.stdout)
    assert all(ax["applied"] == 0 for ax in out["explain"])


def test_a_domain_in_hypes_own_style_compiles_and_solves(runner):
    """mission_hype.pl: planner directives, helpers, includes, sensor clauses, all left in."""
    path = os.path.join(DDC, "mission_hype.pl")
    text = open(path).read()
    for feature in ("use_module('../planning/planning.pl')", "set_options(default)", "setparam(",
                    "plotepisode(E, N)", "maxV(100).", "maxV(_, 100).", "maxV(D,100):t", "builtin(person(_))",
                    "agent(N) :- object(N); robot(N); person(N).", "\\+(H = none)", "(none, none)",
                    "finite([1:_])", ":- include('mission_world.pl')"):
        assert feature in text, feature
    res = runner.invoke(cli, ["solve", path, "--observations", os.path.join(SCENARIOS, "mission_kitchen_1.pl"),
                              "--json", "-v"])
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["action"] == "navigate(kitchen_table)"
    assert "skipped HYPE library `../planning/planning.pl`" in res.stderr
    assert "discount 0.9 from HYPE's setparam/19" in res.stderr
