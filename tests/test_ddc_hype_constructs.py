"""DDC as HYPE users write it (issue 13): each construct in a small domain of its own.

The expected values follow HYPE's semantics as ../shared/DDC.md describes it
(first matching clause, undefined variables, per-step variables), worked out
by hand in the comments; the recursive derived predicates are checked against
SWI-Prolog's own SLDNF answers where ``swipl`` is installed.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

from symbio.compiler import DdcOptions, compile_file
from symbio.compiler.ir.json_form import dumps
from symbio.compiler.ir.model import DefaultKind
from symbio.errors import GroundingError

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "data", "ddc", "hype")
GAMMA = 0.9


def path(name: str) -> str:
    return os.path.join(DATA, name)


def compiled(name: str, **options):
    return compile_file(path(name + ".pl"), None, DdcOptions(observations=path(name + "_obs.txt"), **options))


def solve(runner, name: str, grounder: str = "asp") -> dict:
    from symbio.cli import cli

    res = runner.invoke(cli, ["solve", path(name + ".pl"), "--observations", path(name + "_obs.txt"),
                              "--grounder", grounder, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def geometric(first: int, last: int) -> float:
    """GAMMA**first + ... + GAMMA**last."""
    return sum(GAMMA ** k for k in range(first, last + 1))


# --- h:t+1 := Body --------------------------------------------------------------------------


@pytest.mark.parametrize("grounder", ["asp", "python"])
def test_a_deterministic_next_step_fact_holds_after_its_body_and_is_absent_otherwise(runner, grounder):
    out = solve(runner, "next_fact", grounder)
    # switch (light on, switched), wait (switch is not admissible while switched:t; waited),
    # then the stop state pays 20: -1 - 0.9 + 0.81 * 20
    assert out["action"] == "switch"
    assert out["q"]["switch"] == pytest.approx(-1 - 0.9 + 0.81 * 20, abs=1e-9)
    # wait first: waited; switch: waited is absent again (it held at t+1 only); wait; stop
    assert out["q"]["wait"] == pytest.approx(-1 - 0.9 - 0.81 + 0.729 * 20, abs=1e-9)


def test_a_deterministic_fact_never_persists():
    model = compiled("next_fact").model
    defaults = {str(v): cpd.default for v, cpd in zip(model.state_vars, model.next_cpds)}
    assert defaults["switched"].kind is DefaultKind.UNDEF and defaults["waited"].kind is DefaultKind.UNDEF
    assert defaults["light"].kind is DefaultKind.PERSIST
    assert {str(v): v.domain for v in model.state_vars}["switched"] == ("true",)


def test_both_grounders_give_the_same_model_for_every_construct():
    for name in ("next_fact", "recursion", "interm_reward", "caller_bound"):
        assert dumps(compiled(name, grounder="asp").model) == dumps(compiled(name, grounder="python").model), name


# --- recursive derived predicates -----------------------------------------------------------------

SWI_RECURSION = """
cell(1). cell(2). cell(3). cell(4).
edge(1, 2). edge(2, 3). edge(3, 4).
:- dynamic box_at/1.
map(C, box) :- box_at(C).
map(C, no_object) :- cell(C), \\+ map(C, box).
reach(C) :- box_at(C).
reach(D) :- edge(C, D), reach(C).
win(C) :- cell(C), edge(C, D), \\+ win(D).
reward(5) :- map(3, no_object), win(1), \\+ reach(1).
reward(1) :- reach(3).
reward(0).
main :- forall(cell(C), (retractall(box_at(_)), assertz(box_at(C)), once(reward(R)),
                         format("~w ~w~n", [C, R]))).
"""


def _swi_rewards(tmp_path) -> dict:
    program = tmp_path / "recursion_swi.pl"
    program.write_text(SWI_RECURSION)
    proc = subprocess.run(["swipl", "-q", "-g", "main", "-t", "halt", str(program)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return {int(c): float(r) for c, r in (line.split() for line in proc.stdout.split("\n") if line.strip())}


def _symbio_rewards() -> dict:
    from symbio.compiler.mdp.flatten import build_flat

    model = compiled("recursion").model
    flat = build_flat(model)
    box = [str(v) for v in model.state_vars].index("box_at")
    wait = next(i for i, a in enumerate(model.actions) if a.label == "wait")
    return {model.state_vars[box].domain[row[box]]: float(flat.reward[wait, s]) for s, row in enumerate(flat.states)}


def test_recursion_through_negation_on_other_atoms_has_prolog_s_answers(tmp_path):
    expected = {1: 1.0, 2: 5.0, 3: 1.0, 4: 5.0}   # win(1) holds (1->2, and 2 loses); reach(1) only from 1
    assert _symbio_rewards() == expected
    if shutil.which("swipl"):
        assert _swi_rewards(tmp_path) == expected


def test_recursive_predicates_are_computed_and_say_so():
    notes = compiled("recursion").notes
    assert any("recursion.pl:16:1: reach/1 is recursive" in n for n in notes)
    assert any("recursion.pl:20:1: win/1 is recursive" in n for n in notes)
    assert not any("map/2 is recursive" in n for n in notes)   # unfolded: map(C, box) has its own clause


def test_the_plan_on_recursive_predicates(runner):
    out = solve(runner, "recursion")
    # the root (box at 1) pays 1; pushing to 2 (or 4) pays 5 at every later step
    assert out["action"] in ("push(2)", "push(4)")
    assert out["q"]["push(2)"] == pytest.approx(1 + 5 * geometric(1, 9), abs=1e-9)
    assert out["q"]["wait"] == pytest.approx(1 + 1 * GAMMA + 5 * geometric(2, 9), abs=1e-9)


@pytest.mark.parametrize("name,message", [
    ("negation_cycle", "dark (" + os.path.join(DATA, "negation_cycle.pl") + ":5:1) -> bright ("
     + os.path.join(DATA, "negation_cycle.pl") + ":6:1) -> dark"),
    ("self_negation", "odd reads its own value of the same step (a cycle: odd ("
     + os.path.join(DATA, "self_negation.pl") + ":3:1) -> odd)"),
])
def test_a_true_cycle_through_negation_names_its_predicates_at_their_lines(name, message):
    with pytest.raises(GroundingError) as err:
        compile_file(path(name + ".pl"), None, DdcOptions(observations=path("negation_cycle_obs.txt")))
    assert message in err.value.message and err.value.location.file == path(name + ".pl")


def test_a_cycle_through_negation_is_exit_4_through_the_cli(runner):
    from symbio.cli import cli

    res = runner.invoke(cli, ["compile", path("negation_cycle.pl"), "--observations", path("negation_cycle_obs.txt")])
    assert res.exit_code == 4 and "in a cycle: dark" in res.stderr and "Traceback" not in res.stderr


# --- a reward reading an action-dependent per-step variable ---------------------------------------


@pytest.mark.parametrize("grounder", ["asp", "python"])
def test_a_reward_reads_an_intermediate_and_the_stop_state_has_none(runner, grounder):
    # moved:t is sampled from the action; at the stop state (no action) it is undefined,
    # so "moved:t ~= no" fails there and the stop state pays 10
    def values(horizon):
        v_start, v_goal = 0.0, 0.0
        for _ in range(horizon):
            q_move = 0.5 * (0 + GAMMA * v_goal) + 0.5 * (-3 + GAMMA * v_start)
            q_wait = -1 + GAMMA * v_start     # \+ moved:t ~= yes holds on wait
            v_start, v_goal = max(q_move, q_wait), 10.0
        return q_move, q_wait

    q_move, q_wait = values(10)
    out = solve(runner, "interm_reward", grounder)
    assert out["action"] == "move"
    assert out["q"]["move"] == pytest.approx(q_move, abs=1e-9)
    assert out["q"]["wait"] == pytest.approx(q_wait, abs=1e-9)


def test_the_terminal_reward_drops_only_what_reads_an_intermediate():
    model = compiled("interm_reward").model
    assert len(model.reward.terms) == 4
    # -3 := moved:t ~= no (gone), 10 := stop:t, -1 := \+ moved:t ~= yes (holds: TRUE), 0 := true
    assert [t.value.value for t in model.terminal_reward.terms] == [10, -1, 0]


# --- heads bound by the caller, if-then-else ------------------------------------------------------


@pytest.mark.parametrize("grounder", ["asp", "python"])
def test_a_head_bound_by_its_caller_and_if_then_else(runner, grounder):
    out = solve(runner, "caller_bound", grounder)
    # root: o2 on the shelf, so the if-then-else pays -2 while neb1(o1) is no_object;
    # take(o2) puts it on the desk: 3 at every later step
    assert out["action"] == "take(o2)"
    assert out["q"]["take(o2)"] == pytest.approx(-2 + 3 * geometric(1, 9), abs=1e-9)
    # take(o1): o1 gets a neighbour place, neb1(o1) is undefined, the clause never pays again
    assert out["q"]["take(o1)"] == pytest.approx(-2, abs=1e-9)
    assert out["q"]["wait"] == pytest.approx(-2 - 2 * GAMMA + 3 * geometric(2, 9), abs=1e-9)


def test_only_the_asked_instances_of_a_caller_bound_head_exist():
    model = compiled("caller_bound").model
    names = [str(v) for v in model.state_vars]
    assert "neb1(o1)" in names and "neb1(o2)" not in names


# --- warnings ---------------------------------------------------------------------------------------


def test_misread_clauses_are_warnings_at_their_lines():
    warnings = compiled("malformed").warnings
    file = path("malformed.pl")
    assert any(w.startswith(f"{file}:5:1: `\\+ action_performed:0` is a negated head") for w in warnings)
    assert any(w.startswith(f"{file}:6:1: `~=` is not a DDC clause operator") and "nothing(no_object):t ~ val(Yes)" in w
               for w in warnings)
    assert any(w.startswith(f"{file}:9:1: HYPE reads the reward of a step as reward:t") for w in warnings)
    assert not any("every Q-value is 0" in w for w in warnings)


def test_a_reward_that_never_pays_from_the_start_is_a_warning(runner):
    from symbio.cli import cli

    res = runner.invoke(cli, ["solve", path("no_reward.pl"), "--observations", path("malformed_obs.txt"), "--json"])
    assert res.exit_code == 0
    assert f"{path('no_reward.pl')}:6:1: no reward clause pays anything but 0 from the given start" in res.stderr
    assert set(json.loads(res.stdout)["q"].values()) == {0.0}


def test_the_shipped_domains_have_none_of_these_warnings():
    ddc = os.path.join(HERE, "..", "domains", "ddc")
    for domain, observations in (("mission", "mission_kitchen_1.pl"), ("wandering", "wandering_1.pl"),
                                 ("mission_hype", "mission_bed_1.txt"), ("wandering_hype", "wandering_2.txt")):
        result = compile_file(os.path.join(ddc, domain + ".pl"), None,
                              DdcOptions(observations=os.path.join(ddc, "scenarios", observations)))
        assert not [w for w in result.warnings if "every Q-value" in w or "negated head" in w]
