"""The seed paper's case studies: one observation file per decision (Tables I-III)."""

from __future__ import annotations

import json
import os

from conftest import DOMAINS

DDC = os.path.join(DOMAINS, "ddc")
SCENARIOS = os.path.join(DDC, "scenarios")

# (observation file, domain, the action the paper reports for that step)
PAPER = [
    ("wandering_1.pl", "wandering", "wait"),
    ("wandering_2.txt", "wandering", "navigate(bed)"),
    ("wandering_3.txt", "wandering", "respond(robert,ready_to_help)"),
    ("wandering_4.json", "wandering", "respond(robert,confirm_mission,want(robert,coke))"),
    ("mission_bed_1.txt", "mission", "grasp(coke)"),
    ("mission_bed_2.txt", "mission", "deliver(coke,robert)"),
    ("mission_kitchen_1.pl", "mission", "navigate(kitchen_table)"),
    ("mission_kitchen_2.txt", "mission", "ask_help(coke,lynda)"),
    ("mission_kitchen_3.txt", "mission", "navigate(bed)"),
    ("mission_kitchen_4.json", "mission", "receive(coke,lynda)"),
    ("mission_kitchen_5.txt", "mission", "deliver(coke,robert)"),
]


def expected() -> dict:
    with open(os.path.join(SCENARIOS, "expected.json")) as fh:
        return json.load(fh)


def compile_case(domain: str, observations: str, **options):
    from symbio.compiler import DdcOptions, compile_file

    return compile_file(
        os.path.join(DDC, domain + ".pl"), None,
        DdcOptions(observations=os.path.join(SCENARIOS, observations), **options),
    ).model
