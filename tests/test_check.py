"""``symbio check`` and ``symbio explain``.

The corpus in ``tests/data/check`` is one small errand domain (DDC) and one
lamp domain (RDDL) without a defect, and one file per kind of finding with
that defect planted: the check reports exactly it, at the line marked
``<- planted`` (an overlap's earlier rule: ``<- planted (earlier)``). On
the shipped domains it reports nothing but the findings a ``check:
intended`` comment explains.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time

import pytest

from symbio.cli import cli
from symbio.compiler.lint import KINDS, Settings, check
from symbio.errors import FINDINGS_EXIT_CODE

HERE = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.join(HERE, "data", "check")
REPO = os.path.dirname(HERE)
DDC = os.path.join(REPO, "domains", "ddc")
RDDL = os.path.join(REPO, "domains", "rddl")
LAMP = os.path.join(CORPUS, "lamp_inst.rddl")

PLANTED = {
    "gap.pl": "gap",
    "overlap.pl": "overlap",
    "shadowed_reward.pl": "shadowed-reward",
    "never_fires.pl": "never-fires",
    "never_fires_reward.pl": "never-fires",
    "never_admissible.pl": "never-admissible",
    "stop_unreachable.pl": "stop-unreachable",
    "probabilities.pl": "probabilities",
    "unread_variable.pl": "unread-variable",
    "unread_observation.pl": "unread-observation",
    "action_independent.rddl": "action-independent",
    "invariant.rddl": "invariant",
    "stop_unreachable.rddl": "stop-unreachable",
    "probabilities.rddl": "probabilities",
}


def _marked(path: str, marker: str = "<- planted") -> int | None:
    with open(path, encoding="utf-8") as fh:
        for n, line in enumerate(fh, 1):
            if line.rstrip().endswith(marker):
                return n
    return None


def _check(name: str, **settings):
    path = os.path.join(CORPUS, name)
    instance = LAMP if name.endswith(".rddl") else None
    options = None
    if name == "unread_observation.pl":
        options = {"observations": os.path.join(CORPUS, "unread_observation.txt")}
    return check(path, instance, options, Settings(**settings))


def test_every_kind_has_a_planted_defect():
    assert set(PLANTED.values()) == set(KINDS)


@pytest.mark.parametrize("name", ["clean.pl", "clean.rddl"])
def test_the_clean_domains_have_no_finding(name):
    report = _check(name)
    assert report.findings == []
    assert report.exploration.exact


@pytest.mark.parametrize("name", sorted(PLANTED))
def test_a_planted_defect_is_reported_alone_at_its_line(name):
    report = _check(name)
    assert [f.kind for f in report.defects] == [PLANTED[name]], report.text()
    finding = report.defects[0]
    if name == "unread_observation.pl":
        where, line = os.path.join(CORPUS, "unread_observation.txt"), 2
    else:
        where, line = os.path.join(CORPUS, name), _marked(os.path.join(CORPUS, name))
    assert os.path.samefile(finding.location.file, where) and finding.location.line == line, report.text()
    if name == "overlap.pl":
        assert finding.related.line == _marked(os.path.join(CORPUS, name), "<- planted (earlier)")
    # one concrete example: a state (and the action, where the finding is about a step)
    if PLANTED[name] not in ("unread-variable", "unread-observation", "action-independent") and name != "probabilities.pl":
        assert finding.state and finding.state.startswith("{")
    if PLANTED[name] in ("gap", "overlap", "shadowed-reward", "never-fires", "never-admissible"):
        assert finding.action


def test_the_examples_are_the_states_where_it_happens():
    gap = _check("gap.pl").defects[0]
    assert gap.action == "wait" and "carrying=false" in gap.state
    overlap = _check("overlap.pl").defects[0]
    assert overlap.action == "buy" and "at=shop" in overlap.state
    invariant = _check("invariant.rddl").defects[0]
    assert invariant.state == "{on=true, broken=true}"
    sums = _check("probabilities.rddl").defects[0]  # state-dependent: only evaluation shows it
    assert "sum to 1.1" in sums.message and sums.action == "noop"


def test_sampling_finds_the_planted_overlap_too():
    report = _check("overlap.pl", sample=True, episodes=200)
    assert not report.exploration.exact
    assert [f.kind for f in report.defects] == ["overlap"]


def test_without_frame_axioms_the_missing_rules_are_gaps():
    report = check(os.path.join(CORPUS, "clean.pl"), None, {"frame_axioms": False})
    gaps = {f.subject for f in report.defects if f.kind == "gap"}
    assert gaps == {"at", "carrying"}


def test_cli_exit_codes_and_json(runner):
    res = runner.invoke(cli, ["check", os.path.join(CORPUS, "clean.pl")])
    assert res.exit_code == 0, res.output
    assert "no findings" in res.stdout
    res = runner.invoke(cli, ["check", os.path.join(CORPUS, "overlap.pl"), "--json"])
    assert res.exit_code == FINDINGS_EXIT_CODE == 8, res.output
    out = json.loads(res.stdout)
    assert out["clean"] is False and out["exact"] is True and out["reachable_states"] == 4
    (f,) = out["findings"]
    assert f["kind"] == "overlap" and f["line"] == 15 and f["action"] == "buy" and f["related"].endswith(":14:1")
    res = runner.invoke(cli, ["check", os.path.join(CORPUS, "clean.pl"), "--max-states", "0"])
    assert res.exit_code == 2


def test_cli_text_names_file_line_and_example(runner):
    res = runner.invoke(cli, ["check", os.path.join(CORPUS, "never_fires.pl")])
    assert res.exit_code == 8
    first = res.stdout.splitlines()[0]
    assert first.startswith(os.path.join(CORPUS, "never_fires.pl") + ":14:1: never-fires:")
    assert "at = home is false" in first
    assert "  example: state {at=" in res.stdout and "with action buy" in res.stdout


# --- the shipped domains --------------------------------------------------------------------

SHIPPED = [
    ("ddc/mission.pl", "ddc/scenarios/mission_kitchen_1.pl"),
    ("ddc/mission_hype.pl", "ddc/scenarios/mission_bed_1.txt"),
    ("ddc/mission_clumsy.pl", "ddc/scenarios/mission_kitchen_2.txt"),
    ("ddc/wandering.pl", "ddc/scenarios/wandering_1.pl"),
    ("ddc/wandering_hype.pl", "ddc/scenarios/wandering_4.json"),
    ("rddl/wandering.rddl", "rddl/scenarios/wandering_1.rddl"),
    ("rddl/mission.rddl", "rddl/scenarios/mission_kitchen_1.rddl"),
    # the help library's domains (issue 11): its per-step variables exist only in the steps that ask
    ("ddc/help_coke.pl", "ddc/scenarios/help_coke_unknown.txt"),
    ("ddc/help_tidy.pl", "ddc/scenarios/help_tidy_three.txt"),
    ("ddc/help_mission.pl", None),  # its priors: the start of the mission
    ("rddl/help_coke.rddl", "rddl/scenarios/help_coke_unknown.rddl"),
    ("rddl/help_tidy.rddl", "rddl/scenarios/help_tidy_three.rddl"),
]


def _shipped(domain, scenario):
    d = os.path.join(REPO, "domains", domain)
    s = os.path.join(REPO, "domains", scenario) if scenario else None
    if d.endswith(".rddl"):
        return check(d, s)
    return check(d, None, {"observations": s} if s else None)


@pytest.mark.parametrize("domain,scenario", SHIPPED)
def test_the_shipped_domains_have_no_unexplained_finding(domain, scenario):
    report = _shipped(domain, scenario)
    assert report.defects == [], report.text()
    assert report.exploration.exact
    for f in report.intended:  # each one says why it is meant
        assert len(f.intended) > 20


def test_the_hype_mission_reports_its_overlapping_request_rules():
    """mission_hype.pl: the robot's grasp (line 77) and a pending helper's pick-up (line 78) both decide
    have(coke) while a request is pending; HYPE takes the grasp. No reward rule is unreachable."""
    report = _shipped("ddc/mission_hype.pl", "ddc/scenarios/mission_kitchen_1.pl")
    (f,) = report.findings
    assert f.kind == "overlap" and f.location.line == 78 and f.related.line == 77 and f.subject == "have(coke)"
    assert f.action == "grasp(coke)" and "asked=(coke," in f.state
    assert f.intended is not None
    assert not [x for x in report.findings if x.kind in ("never-fires", "shadowed-reward")]


def test_the_clumsy_world_overrides_the_grasp_as_it_says():
    report = _shipped("ddc/mission_clumsy.pl", "ddc/scenarios/mission_kitchen_1.pl")
    overlaps = [f for f in report.intended if f.kind == "overlap"]
    assert {f.related.file.endswith("mission_clumsy.pl") for f in overlaps} == {True}
    assert {f.location.line for f in overlaps} == {51, 53}


@pytest.mark.slow
def test_check_on_the_ten_person_mission_finishes_in_seconds(tmp_path):
    sys.path.insert(0, os.path.join(REPO, "benchmarks"))
    try:
        from ground_scale import world
    finally:
        sys.path.pop(0)
    shutil.copy(os.path.join(DDC, "mission.pl"), tmp_path)
    facts, obs = world(10, 10, 1)
    (tmp_path / "mission_world.pl").write_text(facts)
    (tmp_path / "obs.txt").write_text(obs)
    t0 = time.process_time()
    report = check(str(tmp_path / "mission.pl"), None, {"observations": str(tmp_path / "obs.txt")})
    cpu = time.process_time() - t0
    assert not report.exploration.exact  # ~10^14 states: sampled
    assert report.defects == [], report.text()
    assert cpu < 60, cpu  # about 9 s of CPU here; the bound only catches a blow-up


# --- explain ------------------------------------------------------------------------------------


def test_explain_names_the_deciding_rule_and_why_the_others_fail(runner):
    args = ["explain", os.path.join(DDC, "mission.pl"), "--observations",
            os.path.join(DDC, "scenarios", "mission_kitchen_2.txt"), "--action", "grasp(coke)", "--json"]
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    have = next(v for v in out["variables"] if v["variable"] == "have(coke)'")
    (rule,) = have["decided_by"]
    assert rule["source"].endswith("mission.pl:51:1") and rule["probability"] == 1.0
    assert have["result"] == {"mbot": pytest.approx(0.7), "none": pytest.approx(0.3)}
    assert any(o["source"].endswith("mission.pl:53:1") and o["why"].startswith("false: asked = (coke,")
               for o in have["not_matching"])
    coke = next(v for v in out["variables"] if v["variable"] == "located(coke)'")
    assert coke["decided_by"][0]["probability"] == pytest.approx(0.7)
    assert coke["default"]["probability"] == pytest.approx(0.3)
    paid = [r for r in out["reward"]["rules"] if r["pays"]]
    assert [(r["value"], r["source"].rsplit(":", 2)[-2]) for r in paid] == [("-25.0", "78")]


def test_explain_reads_a_typed_state_and_lists_admissibility(runner):
    args = ["explain", os.path.join(DDC, "mission.pl"), "--observations",
            os.path.join(DDC, "scenarios", "mission_kitchen_2.txt"), "--state", "have(coke)=mbot, asked=(none,none)"]
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    assert "have(coke)=mbot" in res.stdout.splitlines()[0]
    assert "deliver(coke,lynda): admissible" in res.stdout
    assert "grasp(coke): not admissible: have(coke) = none is false" in res.stdout


@pytest.mark.parametrize("state,message", [
    ("hve(coke)=mbot", "hve(coke) is not a state variable"),
    ("have(coke)=nobody", "nobody is not a value of have(coke)"),
    ("have(coke)", "is not var=value"),
])
def test_explain_refuses_a_state_it_cannot_read(runner, state, message):
    args = ["explain", os.path.join(DDC, "mission.pl"), "--observations",
            os.path.join(DDC, "scenarios", "mission_kitchen_2.txt"), "--state", state, "--action", "wait"]
    res = runner.invoke(cli, args)
    assert res.exit_code == 2 and message in res.stderr, res.output


def test_explain_on_rddl_and_an_unknown_action(runner):
    res = runner.invoke(cli, ["explain", os.path.join(CORPUS, "invariant.rddl"), LAMP, "--state",
                              "on=true", "--action", "flip", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    on = next(v for v in out["variables"] if v["variable"] == "on'")
    assert on["result"] == {"false": 1.0}
    res = runner.invoke(cli, ["explain", os.path.join(CORPUS, "clean.rddl"), LAMP, "--action", "jump"])
    assert res.exit_code == 2 and "jump is not an action" in res.stderr
