"""Issue 14: input that sets a size (nesting depth, number size) ends in a located error, never a traceback."""

from __future__ import annotations

import json
import os

import pytest

from symbio.cli import cli
from symbio.compiler.ddc.prolog.reader import MAX_DEPTH, read_terms
from symbio.compiler.ir import json_form as ir_json
from symbio.errors import ParseError

from models import corridor

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DDC = os.path.join(REPO, "domains", "ddc")


def _domain_with_reward(tmp_path, reward: str) -> str:
    """wandering.pl (and the world it includes) in ``tmp_path`` with one more reward clause."""
    tmp_path.mkdir()
    for name in ("wandering.pl", "mission_world.pl"):
        (tmp_path / name).write_text(open(os.path.join(DDC, name), encoding="utf-8").read())
    path = tmp_path / "wandering.pl"
    path.write_text(path.read_text() + f"\n{reward}\n")
    return str(path)


def test_a_term_deeper_than_the_bound_is_a_parse_error_at_its_place(tmp_path):
    chain = " * ".join(["x"] * (MAX_DEPTH + 5))
    text = f"a.\np(Y) :- Y is {chain}.\n"
    with pytest.raises(ParseError) as info:
        read_terms(text, "deep.pl")
    err = info.value
    assert err.location.file == "deep.pl" and err.location.line == 2 and err.location.col > 10
    assert f"{MAX_DEPTH:,} levels" in err.message
    # a list of as many elements, and nesting by brackets, are bounded the same way
    with pytest.raises(ParseError):
        read_terms("l([" + ", ".join(["a"] * (MAX_DEPTH + 1)) + "]).\n", "list.pl")
    with pytest.raises(ParseError) as info:
        read_terms("q(" + "f(" * 100_000 + "a" + ")" * 100_000 + ").\n", "nest.pl")
    assert info.value.location.file == "nest.pl"


def test_a_long_chain_within_the_bound_reads_and_solves_like_its_value(runner, tmp_path):
    """A 1,500-long `+` chain walks the reader, the engine and the ASP translation without Python's
    recursion limit (was: RecursionError, fuzz cases 01-06, 37): the same answer as the number it sums to."""
    obs = os.path.join(DDC, "scenarios", "wandering_1.pl")
    chain = " + ".join(["1"] * 1500)
    results = []
    for name, expr in (("short", "1500"), ("long", chain)):
        path = _domain_with_reward(tmp_path / name, f"reward:t ~ val(X) := stop:t, X is {expr}.")
        res = runner.invoke(cli, ["solve", path, "--observations", obs, "--json"])
        assert res.exit_code == 0, res.output[:2000]
        results.append(json.loads(res.stdout))
    short, long = results
    assert short["action"] == long["action"] and abs(short["value"] - long["value"]) < 1e-9


def test_a_long_goal_chain_in_an_observation_is_located(runner, tmp_path):
    obs = tmp_path / "obs.txt"
    obs.write_text("camera_tracker: " + ", ".join(["a"] * (MAX_DEPTH + 10)) + "\n")
    res = runner.invoke(cli, ["solve", os.path.join(DDC, "mission.pl"), "--observations", str(obs), "--json"])
    assert res.exit_code == 3, res.output
    assert res.output.startswith(f"{obs}:1:") and "nested too deeply" in res.output


def test_json_nested_past_the_bound_is_a_parse_error_at_the_bracket(runner, tmp_path):
    text = ir_json.dumps(corridor())
    deep = text.replace('"info": [', '"info": [' + "[" * 5000 + "]" * 5000 + ",", 1)
    path = tmp_path / "deep.json"
    path.write_text(deep)
    res = runner.invoke(cli, ["solve", str(path), "--json"])
    assert res.exit_code == 3, res.output
    line = deep[:deep.index("[" * (ir_json.MAX_JSON_DEPTH + 1))].count("\n") + 1
    assert res.output.startswith(f"{path}:{line}:") and "1,000 levels" in res.output
    assert ir_json.too_deep_at('["[[[[", [[1]]]', limit=2) == 10   # brackets in strings do not count
    assert ir_json.too_deep_at("[[1]]", limit=2) is None

    obs = tmp_path / "obs.json"
    obs.write_text('{"camera_tracker": ' + "[" * 3000 + "]" * 3000 + "}\n")
    res = runner.invoke(cli, ["solve", os.path.join(DDC, "wandering.pl"), "--observations", str(obs), "--json"])
    assert res.exit_code == 3, res.output
    assert res.output.startswith(f"{obs}:1:") and "nested too deeply" in res.output


def test_big_numbers_in_ir_json_are_located(runner, tmp_path):
    """Was: ValueError (4,300 digits) and OverflowError (1e309 as an index), exit 1 (fuzz cases 14, 15)."""
    text = ir_json.dumps(corridor())
    big = tmp_path / "big.json"
    big.write_text(text.replace('"horizon": 3', '"horizon": ' + "9" * 20_000, 1))
    res = runner.invoke(cli, ["solve", str(big), "--json"])
    assert res.exit_code == 3, res.output[:500]
    line = text[:text.index('"horizon"')].count("\n") + 1
    assert res.output.startswith(f"{big}:{line}:12: parse error: a number too large to read: an integer of "
                                 "20000 digits (symbio reads up to 10,000)"), res.output[:500]
    # 5,000 digits read (as DDC reads them, past Python's 4,300, whatever a earlier read set it to);
    # as a horizon that is an error at the file
    big.write_text(text.replace('"horizon": 3', '"horizon": ' + "9" * 5_000, 1))
    res = runner.invoke(cli, ["solve", str(big), "--json"])
    assert res.exit_code == 5 and res.output.startswith(f"{big}: model error: "), res.output[:300]

    inf = tmp_path / "inf.json"
    inf.write_text(text.replace('["ref","cur",0]', '["ref","cur",1e309]', 1))
    assert "1e309" in inf.read_text()
    res = runner.invoke(cli, ["solve", str(inf), "--json"])
    assert res.exit_code == 5 and res.output.startswith(f"{inf}: model error: malformed expression"), res.output


@pytest.mark.parametrize("edit, message", [
    (('"discount": 1.0', '"discount": -1'), "the discount must be in (0, 1]"),
    (('"horizon": 3', '"horizon": -1'), "the horizon must be a positive integer"),
    (('["const",true]', '["konst",true]'), "unknown expression tag 'konst'"),
    (('"terminal": ["cmp","==",["ref","cur",0],["const","goal"]]',
      '"terminal": ["cmp","==",["ref","cur",0],["const","nowhere"]]'), "not one of its values"),
    (('"initial": [{"prob":1.0', '"initial": [{"prob":NaN'), "initial-state probabilities"),
    (('["const",0.8],["const","b"]', '["const",0.8],["const",{"f":0.5,"a":[]}]'), "malformed IR file"),
])
def test_ir_model_errors_name_the_file(runner, tmp_path, edit, message):
    """Was: `model error: ...` with no file (fuzz cases 18, 19, 28-33)."""
    text = ir_json.dumps(corridor())
    assert edit[0] in text, edit
    path = tmp_path / "m.json"
    path.write_text(text.replace(edit[0], edit[1], 1))
    res = runner.invoke(cli, ["solve", str(path), "--json"])
    assert res.exit_code == 5, res.output
    assert res.output.startswith(f"{path}: model error: ") and message in res.output


FUZZ = os.path.join(REPO, "tests", "data", "fuzz")
RDDL = os.path.join(REPO, "domains", "rddl")


def test_an_rddl_domain_without_reward_is_located(runner):
    """Was: KeyError 'reward' from pyRDDLGym's parser, exit 1 (fuzz case 17)."""
    domain = os.path.join(FUZZ, "17-internal-rddl-no-reward", "mission.rddl")
    res = runner.invoke(cli, ["solve", domain, os.path.join(RDDL, "scenarios", "mission_kitchen_1.rddl"), "--json"])
    assert res.exit_code == 3, res.output
    assert res.output.startswith(f"{domain}:") and "the domain has no reward section" in res.output


def test_a_term_where_a_truth_value_is_needed_is_at_its_cpf(runner):
    """Was: found while enumerating, with no place (fuzz case 34): now when the checks compile the cpf."""
    domain = os.path.join(FUZZ, "34-unlocated-rddl-truth-value", "wandering.rddl")
    res = runner.invoke(cli, ["solve", domain, os.path.join(RDDL, "scenarios", "wandering_2.rddl"), "--json"])
    assert res.exit_code == 5, res.output
    assert res.output.startswith(f"{domain}:106:9: model error: a term is used where a truth value is needed")


def test_a_horizon_limit_names_the_line_that_set_the_horizon(runner, tmp_path):
    """Was: `limit exceeded: a horizon of ...` with no place unless --horizon set it (fuzz cases 35, 38)."""
    instance = os.path.join(FUZZ, "35-unlocated-rddl-horizon-limit", "wandering_2.rddl")
    res = runner.invoke(cli, ["solve", os.path.join(RDDL, "wandering.rddl"), instance, "--json"])
    assert res.exit_code == 7, res.output
    assert res.output.startswith(f"{instance}:15:5: limit exceeded: a horizon of 1000000000 steps"), res.output
    # given by the flag, the flag is named and no file
    res = runner.invoke(cli, ["solve", os.path.join(RDDL, "wandering.rddl"),
                              os.path.join(RDDL, "scenarios", "wandering_2.rddl"), "--horizon", "1000000000"])
    assert res.exit_code == 7 and res.output.startswith("limit exceeded: a horizon of 1000000000"), res.output

    for name in ("mission_world.pl",):
        (tmp_path / name).write_text(open(os.path.join(DDC, name), encoding="utf-8").read())
    hype = tmp_path / "mission_hype.pl"
    hype.write_text(open(os.path.join(FUZZ, "38-unlocated-ddc-horizon-limit", "mission_hype.pl"),
                         encoding="utf-8").read())
    res = runner.invoke(cli, ["solve", str(hype), "--observations",
                              os.path.join(DDC, "scenarios", "mission_kitchen_2.txt"), "--json"])
    assert res.exit_code == 7, res.output
    assert res.output.startswith(f"{hype}:133:1: limit exceeded: a horizon of 9223372036854775808 steps")
