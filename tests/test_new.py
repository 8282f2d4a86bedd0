"""``symbio new NAME``: a working help-type domain, its second start and a test that passes, in a new folder.

The commands run as an author runs them (``symbio new``, ``symbio solve``,
``pytest`` on the generated test) in a fresh directory; an existing folder
is never touched (exit 9).
"""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys

import pytest

from symbio.authoring.help_rddl import HELP_TYPES
from symbio.authoring.new import FolderExists, create, parse_help_types
from symbio.cli import cli
from symbio.errors import UsageError


@pytest.fixture
def symbio(runner, tmp_path, monkeypatch):
    """``symbio ARGS`` in the fresh directory ``tmp_path`` (in-process: the generated test runs it for real)."""
    monkeypatch.chdir(tmp_path)

    def run(*args, cwd):
        assert cwd == tmp_path
        res = runner.invoke(cli, list(args))
        res.returncode = res.exit_code
        return res
    return run


def test_new_writes_a_domain_that_solves_as_written_and_a_test_that_passes(tmp_path, symbio):
    made = symbio("new", "fetch", cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    folder = tmp_path / "fetch"
    assert sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()) == [
        "fetch.pl", "help/help.pl", "scenarios/second.txt", "test_fetch.py"]
    # the priors give the start: the robot does not know where the cup is, and asks Bob
    solved = symbio("solve", "fetch/fetch.pl", "--json", cwd=tmp_path)
    assert solved.returncode == 0, solved.stderr
    decision = json.loads(solved.stdout)
    assert decision["action"] == "ask_info(bob,where(cup))"
    assert decision["q"]["ask_info(bob,where(cup))"] == pytest.approx(30.5096, abs=5e-5)
    assert decision["q"]["do(goto(cup))"] == pytest.approx(29.2522, abs=5e-5)
    # at the second start (at the cup, its grasp weak) it asks Bob to grasp it
    second = symbio("solve", "fetch/fetch.pl", "--observations", "fetch/scenarios/second.txt", "--json",
                    cwd=tmp_path)
    assert json.loads(second.stdout)["action"] == "ask_replace(bob,grasp(cup))"
    assert json.loads(second.stdout)["q"]["ask_replace(bob,grasp(cup))"] == pytest.approx(63.2422, abs=5e-5)
    tested = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_fetch.py"],
                            cwd=folder, capture_output=True, text=True)
    assert tested.returncode == 0, tested.stdout + tested.stderr
    assert "2 passed" in tested.stdout


def test_new_in_rddl_writes_one_file_that_solves_alone_and_its_test_passes(tmp_path, symbio):
    made = symbio("new", "tidy", "--language", "rddl", "--help-types", "replacement", cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    folder = tmp_path / "tidy"
    assert sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()) == [
        "scenarios/second.rddl", "test_tidy.py", "tidy.rddl"]
    decision = json.loads(symbio("solve", "tidy/tidy.rddl", "--json", cwd=tmp_path).stdout)
    assert decision["action"] == "do(@goto_cup)"
    assert decision["q"]["do(@goto_cup)"] == pytest.approx(48.5994, abs=5e-5)
    second = json.loads(symbio("solve", "tidy/tidy.rddl", "tidy/scenarios/second.rddl", "--json",
                               cwd=tmp_path).stdout)
    assert second["action"] == "ask-replace(@bob, @grasp_cup)"
    assert second["q"]["ask-replace(@bob, @grasp_cup)"] == pytest.approx(63.2422, abs=5e-5)
    tested = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_tidy.py"],
                            cwd=folder, capture_output=True, text=True)
    assert tested.returncode == 0, tested.stdout + tested.stderr


SUBSETS = [c for n in range(len(HELP_TYPES) + 1) for c in itertools.combinations(HELP_TYPES, n)]


@pytest.mark.parametrize("help_types", SUBSETS, ids=lambda c: "+".join(c) or "none")
def test_every_choice_of_help_types_gives_the_same_decisions_in_ddc_and_rddl(help_types, tmp_path):
    ddc = create(str(tmp_path / "d"), help_types, "ddc")
    rddl = create(str(tmp_path / "r"), help_types, "rddl")

    def as_ddc(label):   # do(@goto_cup) -> do(goto(cup)), ...
        return {"do(@goto_cup)": "do(goto(cup))", "do(@grasp_cup)": "do(grasp(cup))",
                "ask-info(@bob, @where_cup)": "ask_info(bob,where(cup))",
                "ask-replace(@bob, @grasp_cup)": "ask_replace(bob,grasp(cup))",
                "ask-demo(@bob, @grasp)": "ask_demo(bob,grasp)"}[label]

    for d, r in ((ddc.start, rddl.start), (ddc.second, rddl.second)):
        assert as_ddc(r[0]) == d[0]
        assert r[1] == pytest.approx(d[1], abs=1e-9)
    # each help type the domain offers is one the start or the second start can use
    text = open(tmp_path / "d" / "d.pl", encoding="utf-8").read()
    for t in HELP_TYPES:
        assert (f"\noffers({t}).\n" in text) == (t in help_types)


def test_new_refuses_an_existing_folder_and_leaves_it_alone(tmp_path, runner):
    folder = tmp_path / "fetch"
    folder.mkdir()
    (folder / "mine.pl").write_text("person(me).\n")
    res = runner.invoke(cli, ["new", str(folder)])
    assert res.exit_code == 9
    assert "exists" in res.stderr and "Traceback" not in res.stderr + res.stdout
    assert [p.name for p in folder.iterdir()] == ["mine.pl"]
    with pytest.raises(FolderExists):
        create(str(folder))
    (tmp_path / "afile").write_text("")
    assert runner.invoke(cli, ["new", str(tmp_path / "afile")]).exit_code == 9


@pytest.mark.parametrize("args, message", [
    (["new", "Fetch"], "cannot name a domain"),
    (["new", "fetch", "--help-types", "replacement,asking"], "'asking' is not a help type"),
    (["new", "fetch", "--language", "pddl"], "Invalid value for '--language'"),
    (["new", "nowhere/fetch"], "is not a directory"),
])
def test_new_bad_arguments_are_usage_errors_and_write_nothing(args, message, tmp_path, runner, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(cli, args)
    assert res.exit_code == 2 and message in res.stderr
    assert os.listdir(tmp_path) == []


def test_help_types_parse_in_the_library_order():
    assert parse_help_types("demonstration, replacement") == ("replacement", "demonstration")
    assert parse_help_types("none") == () == parse_help_types("")
    with pytest.raises(UsageError):
        parse_help_types("replacement,none")


@pytest.mark.parametrize("language, help_types", [("ddc", "replacement"), ("ddc", "information"),
                                                   ("ddc", "demonstration"),
                                                   ("ddc", "replacement,information,demonstration"),
                                                   ("rddl", "replacement,information,demonstration")])
def test_what_new_writes_passes_symbio_check(tmp_path, symbio, language, help_types):
    made = symbio("new", "fetch", "--language", language, "--help-types", help_types, cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    checked = symbio("check", "fetch/fetch." + ("pl" if language == "ddc" else "rddl"), "--json", cwd=tmp_path)
    assert checked.returncode == 0, checked.stdout
    report = json.loads(checked.stdout)
    assert report["clean"] and report["findings"] == []
    # what the library's comments explain is still listed, with the reason
    assert all(f["intended"] for f in report["intended"])
