"""The paper's domestic domains say the same thing in RDDL as in DDC.

``domains/rddl/mission.rddl`` and ``wandering.rddl`` model the dynamics of
``domains/ddc/mission.pl`` and ``wandering.pl``; an instance file per
case-study start state (``domains/rddl/scenarios``) sets the state the DDC
scenario's observations give. Value iteration (horizon 10, discount 0.9, the
paper's settings) must give every root action the same Q value in both.
"""

from __future__ import annotations

import json
import os
import re

import pytest

from symbio.backends import Problem
from symbio.backends.value_iteration import finite_horizon
from symbio.compiler import DdcOptions, compile_file

DOMAINS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "domains")
DDC = os.path.join(DOMAINS, "ddc")
RDDL = os.path.join(DOMAINS, "rddl")
with open(os.path.join(DDC, "scenarios", "expected.json"), encoding="utf-8") as fh:
    EXPECTED = json.load(fh)
SCENARIOS = sorted(EXPECTED["scenarios"])
HORIZON, DISCOUNT = EXPECTED["horizon"], EXPECTED["discount"]


def ddc_label(rddl_label: str) -> str:
    """The DDC name of an RDDL joint action of these domains (see the domain files' headers)."""
    m = re.fullmatch(r"([\w-]+)(?:\(@(\w+)\))?", rddl_label)
    name, arg = m.group(1), m.group(2)
    if name == "navigate":
        return f"navigate({arg})"
    if name in ("wait",):
        return name
    if name == "grasp":
        return "grasp(coke)"
    if name in ("deliver", "receive"):
        return f"{name}(coke,{arg})"
    if name == "ask-help":
        return f"ask_help(coke,{arg})"
    if name == "respond-ready":
        return f"respond({arg},ready_to_help)"
    if name == "confirm-mission":
        return f"respond({arg},confirm_mission,want({arg},coke))"
    raise ValueError(rddl_label)


def root_q(model) -> dict[str, float]:
    result = finite_horizon(Problem(model).flat, HORIZON, DISCOUNT)
    return {model.action_label(a): float(q) for a, q in enumerate(result.q_root) if q > float("-inf")}


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_vi_gives_the_same_root_q_values_in_rddl_and_ddc(scenario):
    case = EXPECTED["scenarios"][scenario]
    stem = os.path.splitext(scenario)[0]
    ddc = compile_file(os.path.join(DDC, case["domain"]), None,
                       DdcOptions(observations=os.path.join(DDC, "scenarios", scenario))).model
    domain = os.path.splitext(case["domain"])[0] + ".rddl"
    rddl = compile_file(os.path.join(RDDL, domain), os.path.join(RDDL, "scenarios", stem + ".rddl")).model
    q_ddc = root_q(ddc)
    q_rddl = {ddc_label(label): q for label, q in root_q(rddl).items()}
    assert set(q_rddl) == set(q_ddc)  # the same applicable actions
    for action, q in q_ddc.items():
        assert q_rddl[action] == pytest.approx(q, abs=1e-9), action
    assert max(q_rddl, key=q_rddl.get) == case["paper_action"]


@pytest.mark.parametrize("domain", ["mission.rddl", "wandering.rddl"])
def test_the_domestic_domains_compile_without_notes_of_trouble(domain):
    instance = "mission_bed_1.rddl" if domain.startswith("mission") else "wandering_1.rddl"
    compiled = compile_file(os.path.join(RDDL, domain), os.path.join(RDDL, "scenarios", instance))
    m = compiled.model
    assert m.frame_axioms == ()  # every fluent has its cpf: nothing generated
    assert (m.horizon, m.discount) == (10, 0.9)
    labels = {m.action_label(a) for a in range(len(m.actions))}
    assert "noop" not in labels and "wait" in labels
