"""docs/authoring.md runs as written: every command block, in order, in a fresh directory.

A block is one bash script (``set -e``); its fence's ``exit=N`` is the exit
status expected of it (0 otherwise). ``symbio`` and ``python`` are this
interpreter's; ``domains/`` is the repository's, for the case-study blocks
that say "from the repository's root". A few figures the prose quotes are
checked against what the commands print.
"""

from __future__ import annotations

import os
import re
import stat
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(REPO, "docs", "authoring.md")
FENCE = re.compile(r"^```sh(?: exit=(\d+))?\n(.*?)^```$", re.M | re.S)


def blocks() -> list[tuple[int, str]]:
    with open(DOC, encoding="utf-8") as f:
        return [(int(code or 0), body) for code, body in FENCE.findall(f.read())]


def test_the_tutorial_has_its_steps():
    found = blocks()
    assert len(found) >= 9
    commands = " ".join(body for _, body in found)
    for step in ("symbio new", "symbio solve", "symbio check", "symbio explain", "symbio compare", "pytest"):
        assert step in commands


@pytest.mark.slow
def test_every_command_of_the_tutorial_runs_as_written(tmp_path):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for name, line in (("symbio", f'exec "{sys.executable}" -m symbio.cli "$@"'),
                       ("python", f'exec "{sys.executable}" "$@"')):  # a wrapper: a symlink loses the venv
        wrapper = bin_dir / name
        wrapper.write_text(f"#!/bin/sh\n{line}\n")
        wrapper.chmod(wrapper.stat().st_mode | stat.S_IEXEC)
    work = tmp_path / "work"
    work.mkdir()
    os.symlink(os.path.join(REPO, "domains"), work / "domains")
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}", COLUMNS="120")
    outputs = []
    for expected, body in blocks():
        done = subprocess.run(["bash", "-e", "-c", body], cwd=work, env=env, capture_output=True, text=True,
                              timeout=600)
        assert done.returncode == expected, f"{body}\n{done.stdout}\n{done.stderr}"
        assert "Traceback" not in done.stderr
        outputs.append(done.stdout)
    text = "\n".join(outputs)
    # the figures the prose quotes
    for quoted in ("ask_info(bob,where(cup))", "30.5096", "ask_replace(bob,grasp(cup))", "63.2422",
                   "shadowed-reward", "45.5934", "ask_info(lynda,where(coke))", "40.1206", "51.2931"):
        assert quoted in text, quoted
