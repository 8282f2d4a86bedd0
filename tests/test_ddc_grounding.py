"""Grounding: clingo and the Python grounder give the same IR, in HYPE's order."""

from __future__ import annotations

import os

import pytest

from symbio.compiler import DdcOptions, compile_file
from symbio.compiler.ir.json_form import dumps

from ddc_cases import DDC, PAPER, SCENARIOS, compile_case


@pytest.mark.parametrize("style", ["", "_hype"])
@pytest.mark.parametrize("observations,domain", [(p[0], p[1]) for p in PAPER[::2]], ids=[p[0] for p in PAPER[::2]])
def test_asp_and_python_grounders_give_identical_models(observations, domain, style):
    asp = compile_case(domain + style, observations, grounder="asp")
    py = compile_case(domain + style, observations, grounder="python")
    assert dumps(asp) == dumps(py)


def test_compiling_twice_gives_identical_bytes():
    a = dumps(compile_case("mission", "mission_kitchen_1.pl"))
    b = dumps(compile_case("mission", "mission_kitchen_1.pl"))
    assert a == b


def test_verbose_notes_name_the_clauses_grounded_in_python():
    compiled = compile_file(os.path.join(DDC, "wandering.pl"), None,
                            DdcOptions(observations=os.path.join(SCENARIOS, "wandering_1.pl")))
    python = [n for n in compiled.notes if "grounded in Python" in n]
    lines = open(os.path.join(DDC, "wandering.pl")).read().splitlines()
    line = next(i for i, text in enumerate(lines, 1) if text.startswith("called:t+1 ~ finite(Weights)"))
    assert len(python) == 1 and f"wandering.pl:{line}:1" in python[0] and "computed by the body" in python[0]
