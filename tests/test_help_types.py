"""The help library's three help types, each deciding VI's action where it should and nowhere else.

``domains/ddc/help/help.pl`` provides action replacement, information
gathering and policy demonstration as actions, and the paper's cost factors
as summed terms; ``authoring/help_rddl.py`` writes the same model in RDDL.
Each domain built on it has a scenario made for one help type, where VI
chooses that help (and, with the help type withdrawn from the domain's
``offers``, another action), and control scenarios where the help type is
offered but VI chooses otherwise (and withdrawing it changes nothing). Every
number is VI's (horizon 10, discount 0.9), in DDC and in RDDL.
"""

from __future__ import annotations

import os
import shutil

import pytest

from symbio.authoring.help_rddl import generate, read_declarations, render_domain, render_instance, start_state
from symbio.backends import Problem
from symbio.backends.value_iteration import finite_horizon
from symbio.compiler import DdcOptions, compile_file
from symbio.errors import ModelError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DDC = os.path.join(ROOT, "domains", "ddc")
RDDL = os.path.join(ROOT, "domains", "rddl")
SCENARIOS = os.path.join(DDC, "scenarios")

# scenario -> (help type it is about, VI's action, its Q, the action and Q without that help type)
CASES = {
    # information gathering pays when the robot does not know where the coke is ...
    "help_coke_unknown": ("information", "ask_info(lynda,where(coke))", 40.1206, "do(goto(coke))", 27.0956),
    # ... and not when it knows, or when it no longer needs to know
    "help_coke_known": ("information", "do(goto(coke))", 51.2931, "do(goto(coke))", 51.2931),
    "help_coke_found": ("information", "do(grasp(coke))", 66.2689, "do(grasp(coke))", 66.2689),
    # a demonstration pays when three grasps lie ahead ...
    "help_tidy_three": ("demonstration", "ask_demo(lynda,grasp)", 34.1263,
                        "ask_replace(lynda,grasp(cup))", 22.9666),
    # ... not for the last one (Lynda grasps it), nor once the robot was taught
    "help_tidy_last": ("demonstration", "ask_replace(lynda,grasp(bowl))", 74.1413,
                       "ask_replace(lynda,grasp(bowl))", 74.1413),
    "help_tidy_taught": ("demonstration", "do(grasp(plate))", 68.8443, "do(grasp(plate))", 68.8443),
    # replacement pays while Lynda was not asked yet ...
    "help_mission_grasp": ("replacement", "ask_replace(lynda,grasp(coke))", 42.3640, "do(grasp(coke))", 21.6582),
    # ... not once she and Robert were asked twice (each request costs 12 more)
    "help_mission_asked": ("replacement", "do(grasp(coke))", 21.6583, "do(grasp(coke))", 21.6581),
}


def domain_of(scenario: str) -> str:
    return scenario.rsplit("_", 1)[0]


def root_q(model) -> dict[str, float]:
    result = finite_horizon(Problem(model).flat, 10, 0.9)
    return {model.action_label(a): float(q) for a, q in enumerate(result.q_root) if q > float("-inf")}


def best(q: dict[str, float]) -> str:
    top = max(q.values())
    (action,) = [a for a, v in q.items() if v > top - 1e-9]   # no ties: the choice is the model's
    return action


def ddc_q(domain: str, observations: str) -> dict[str, float]:
    return root_q(compile_file(domain, None, DdcOptions(observations=observations)).model)


def rddl_q(ddc_domain: str, rddl_domain: str, instance: str) -> dict[str, float]:
    labels = read_declarations(ddc_domain).ddc_labels
    return {labels[k.replace(" ", "")]: v for k, v in root_q(compile_file(rddl_domain, instance).model).items()}


def without(help_type: str, domain: str, tmp_path) -> str:
    """A copy of ``domain`` (with the library beside it) that does not offer ``help_type``."""
    text = open(os.path.join(DDC, domain + ".pl"), encoding="utf-8").read()
    line = f"offers({help_type}).\n"
    assert line in text
    shutil.copytree(os.path.join(DDC, "help"), tmp_path / "help")
    path = tmp_path / (domain + ".pl")
    path.write_text(text.replace(line, ""), encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("scenario", sorted(CASES))
def test_vi_chooses_the_help_the_scenario_is_built_for_in_ddc_and_rddl(scenario):
    _, action, q, _, _ = CASES[scenario]
    domain = domain_of(scenario)
    q_ddc = ddc_q(os.path.join(DDC, domain + ".pl"), os.path.join(SCENARIOS, scenario + ".txt"))
    assert best(q_ddc) == action
    assert q_ddc[action] == pytest.approx(q, abs=5e-5)
    q_rddl = rddl_q(os.path.join(DDC, domain + ".pl"), os.path.join(RDDL, domain + ".rddl"),
                    os.path.join(RDDL, "scenarios", scenario + ".rddl"))
    assert set(q_rddl) == set(q_ddc)   # the same applicable actions: the twins are equal under VI
    for a, v in q_ddc.items():
        assert q_rddl[a] == pytest.approx(v, abs=1e-9), a


@pytest.mark.parametrize("scenario", sorted(CASES))
def test_withdrawing_the_help_type_changes_the_action_only_where_it_was_chosen(scenario, tmp_path):
    help_type, action, _, action_without, q_without = CASES[scenario]
    domain = domain_of(scenario)
    plain = without(help_type, domain, tmp_path)
    observations = os.path.join(SCENARIOS, scenario + ".txt")
    q_ddc = ddc_q(plain, observations)
    assert best(q_ddc) == action_without
    assert q_ddc[action_without] == pytest.approx(q_without, abs=5e-5)
    prefix = {"replacement": "ask_replace", "information": "ask_info", "demonstration": "ask_demo"}[help_type]
    assert (action_without != action) == action.startswith(prefix)   # it changes where that help was chosen
    assert not any(a.startswith(prefix) for a in q_ddc)
    # the RDDL generated from the same declarations agrees
    generate(plain, [observations], str(tmp_path / "rddl"))
    q_rddl = rddl_q(plain, str(tmp_path / "rddl" / (domain + ".rddl")),
                    str(tmp_path / "rddl" / "scenarios" / (scenario + ".rddl")))
    assert set(q_rddl) == set(q_ddc)
    for a, v in q_ddc.items():
        assert q_rddl[a] == pytest.approx(v, abs=1e-9), a


@pytest.mark.parametrize("domain", ["help_coke", "help_tidy", "help_mission"])
def test_the_shipped_rddl_is_what_the_generator_writes_from_the_ddc_declarations(domain):
    decl = read_declarations(os.path.join(DDC, domain + ".pl"))
    assert open(os.path.join(RDDL, domain + ".rddl"), encoding="utf-8").read() == render_domain(decl)
    for scenario in (s for s in CASES if domain_of(s) == domain):
        from symbio.authoring.help_rddl import scenario_comment

        observations = os.path.join(SCENARIOS, scenario + ".txt")
        text = render_instance(decl, scenario, start_state(os.path.join(DDC, domain + ".pl"), observations),
                               scenario_comment(observations))
        assert open(os.path.join(RDDL, "scenarios", scenario + ".rddl"), encoding="utf-8").read() == text


def test_the_cost_factors_order_the_people_asked():
    q = ddc_q(os.path.join(DDC, "help_mission.pl"), os.path.join(SCENARIOS, "help_mission_grasp.txt"))
    # Lynda (6 + 2 for a replacement, refuses when busy) before Robert (20 + 2: he asked for the coke);
    # Melanie never helps: asking her is a wasted step that costs 8
    assert q["ask_replace(lynda,grasp(coke))"] > q["ask_replace(robert,grasp(coke))"] > q[
        "ask_replace(melanie,grasp(coke))"]
    # a demonstration is the costliest request (complexity 10): never worth it for one grasp
    assert max(v for a, v in q.items() if a.startswith("ask_demo")) < q["do(grasp(coke))"]
    # the factors as read from the declarations
    decl = read_declarations(os.path.join(DDC, "help_mission.pl"))
    assert decl.never_helps == {"melanie"} and decl.cost_person == {"robert": 20.0, "lynda": 6.0, "melanie": 6.0}
    assert (decl.per_request, decl.max_requests) == (12.0, 2)


def test_an_incomplete_declaration_is_an_error_that_names_it(tmp_path):
    text = open(os.path.join(DDC, "help_tidy.pl"), encoding="utf-8").read()
    shutil.copytree(os.path.join(DDC, "help"), tmp_path / "help")
    bad = tmp_path / "bad.pl"
    bad.write_text(text.replace("capability(mbot, T, taught, 0.9) :- uses(T, grasp).\n", ""), encoding="utf-8")
    with pytest.raises(ModelError, match=r"declare capability\(mbot, grasp\(cup\), L, C\) for L = taught"):
        read_declarations(str(bad))
