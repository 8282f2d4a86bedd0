"""Grounding never hangs: a budget on values per variable and on instances (issue 13).

One domain per kind of hang (a +-1 counter with no walls, a term that nests
deeper every step), in both grounders, through the CLI: exit 7 within 10 s,
naming the variable and the clause at file:line that grows it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from symbio.compiler import DdcOptions, compile_file
from symbio.errors import LimitError

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "data", "ddc", "hype")


def _cli(*args, timeout=30):
    env = dict(os.environ)
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "symbio.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)
    return proc, time.monotonic() - start


@pytest.mark.parametrize("grounder", ["asp", "python"])
@pytest.mark.parametrize("domain,variable,line,what", [
    ("counter", "pos", 2, "more than 2000 ground values"),     # X1 is X-1 passes -1000 first
    ("growing_term", "n", 1, "a term nested deeper than 100"),
    ("two_step_cycle", "a", 4, "more than 2000 ground values"),   # a computed, b copied back
    ("growing_actions", "pos", 3, "more than 2000 ground values"),   # through adm(action(go(Y)))
])
def test_a_growing_domain_stops_within_seconds_naming_the_variable_and_clause(domain, variable, line, what,
                                                                              grounder):
    path = os.path.join(DATA, domain + ".pl")
    proc, seconds = _cli("compile", path, "--observations", os.path.join(DATA, domain + "_obs.txt"),
                         "--grounder", grounder)
    assert proc.returncode == 7, proc.stderr
    assert seconds < 10
    first = proc.stderr.strip().splitlines()[0]
    assert first.startswith(f"{path}:{line}:1: limit exceeded: the values of {variable} keep growing")
    assert what in first and "Traceback" not in proc.stderr


@pytest.mark.parametrize("grounder", ["asp", "python"])
def test_a_predicate_whose_ground_variables_grow_stops_too(grounder):
    path = os.path.join(DATA, "growing_family.pl")
    proc, seconds = _cli("compile", path, "--observations", os.path.join(DATA, "growing_family_obs.txt"),
                         "--grounder", grounder)
    assert proc.returncode == 7 and seconds < 10
    assert proc.stderr.startswith(f"{path}:2:1: limit exceeded: the ground variables of visited/1 keep growing")


def test_the_value_budget_is_a_flag():
    path = os.path.join(DATA, "counter.pl")
    proc, _ = _cli("compile", path, "--observations", os.path.join(DATA, "counter_obs.txt"),
                   "--max-ground-values", "30")
    assert proc.returncode == 7 and "more than 30 ground values" in proc.stderr
    proc, _ = _cli("compile", path, "--max-ground-values", "0")
    assert proc.returncode == 2


@pytest.mark.parametrize("grounder", ["asp", "python"])
def test_the_instance_budget_stops_grounding_at_a_clause(grounder):
    path = os.path.join(DATA, "counter_walls.pl")
    with pytest.raises(LimitError) as err:
        compile_file(path, None, DdcOptions(observations=os.path.join(DATA, "counter_obs.txt"),
                                            max_ground_instances=10, grounder=grounder))
    assert "grounding passes 10 ground instances at this clause" in err.value.message
    assert err.value.location.file == path


@pytest.mark.parametrize("grounder", ["asp", "python"])
def test_a_wide_variable_without_a_cycle_stops_at_the_value_budget_in_clingo_too(grounder):
    path = os.path.join(DATA, "wide.pl")
    options = DdcOptions(observations=os.path.join(DATA, "counter_obs.txt"), grounder=grounder)
    with pytest.raises(LimitError) as err:
        compile_file(path, None, options)
    assert err.value.location.file == path and err.value.location.line == 3
    assert "the values of pos keep growing: more than 2000" in err.value.message
    from dataclasses import replace

    model = compile_file(path, None, replace(options, max_ground_values=3001)).model
    assert len(model.state_vars[0].domain) == 3001


@pytest.mark.parametrize("grounder", ["asp", "python"])
def test_a_counter_between_walls_is_finite_and_solved_exactly(grounder, runner):
    from symbio.cli import cli

    res = runner.invoke(cli, ["solve", os.path.join(DATA, "counter_walls.pl"), "--observations",
                              os.path.join(DATA, "counter_obs.txt"), "--grounder", grounder, "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    # four steps right pay -1 each, then the stop state at 4 pays 10
    right = -1 - 0.9 - 0.81 - 0.729 + 0.9 ** 4 * 10
    assert out["action"] == "right" and abs(out["q"]["right"] - right) < 1e-9
    assert out["states"] == 5   # 0..4: the walls (and the stop at 4) bound it


def test_growing_rules_are_found_and_finite_ones_are_not():
    from symbio.compiler.ddc.budget import growing_rules
    from symbio.compiler.ddc.frontend import normalise
    from symbio.compiler.ddc.program import load_program

    def grows(name):
        spec = normalise(load_program(os.path.join(DATA, name)), [])
        return sorted(spec.rules[r].loc.line for r in growing_rules(spec.rules, spec.engine))

    assert grows("counter.pl") == [1, 2]
    assert grows("growing_term.pl") == [1]
    assert grows("counter_walls.pl") == [3, 4]   # walls are tests the analysis does not read
    for shipped in ("mission.pl", "mission_hype.pl", "wandering.pl", "wandering_hype.pl"):
        spec = normalise(load_program(os.path.join(HERE, "..", "domains", "ddc", shipped)), [])
        assert growing_rules(spec.rules, spec.engine) == {}
