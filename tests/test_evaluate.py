"""``symbio evaluate``: closed-loop episodes of a backend, scored against value iteration's optimum."""

from __future__ import annotations

import json
import os

import pytest

from symbio.backends import settings_for
from symbio.backends.evaluate import RandomBackend, evaluate, evaluation_backend
from symbio.cli import cli

from conftest import DOMAINS
from models import corridor

WANDERING = os.path.join(DOMAINS, "ddc", "wandering.pl")
WANDERING_1 = os.path.join(DOMAINS, "ddc", "scenarios", "wandering_1.pl")


def _evaluate(runner, *args):
    result = runner.invoke(cli, ["evaluate", WANDERING, "--observations", WANDERING_1, "--json", *args])
    assert result.exit_code == 0, result.output + result.stderr
    return json.loads(result.stdout)


def test_vi_on_the_wandering_case_study_reaches_its_optimum(runner):
    data = _evaluate(runner, "--backend", "vi", "--episodes", "24", "--seed", "3")
    assert data["backend"] == "vi" and data["episodes"] == 24 and data["horizon"] == 10
    assert data["optimum"] == pytest.approx(-10.8594, abs=1e-3)  # VI's V(s0), as expected.json's step 1
    assert abs(data["mean_return"] - data["optimum"]) <= 3 * data["stderr"]
    assert data["random_mean"] < data["optimum"]
    assert data["decisions"] == sum(len(a) for a in data["actions"])
    assert data["decision_time_s"]["p50"] <= data["decision_time_s"]["p95"] <= data["decision_time_s"]["max"]
    assert {a[0] for a in data["actions"]} == {"wait"}  # the paper's step 1 (Table I), every episode


def test_a_cheap_backend_and_the_same_seed_gives_the_same_episodes(runner):
    first = _evaluate(runner, "--backend", "uct", "--trials", "30", "--episodes", "3", "--seed", "5")
    again = _evaluate(runner, "--backend", "uct", "--trials", "30", "--episodes", "3", "--seed", "5")
    assert first["returns"] == again["returns"] and first["actions"] == again["actions"]
    assert first["settings"] == {"trials": 30}
    assert first["score"] is not None and first["score_clipped"] == min(1.0, max(0.0, first["score"]))
    rand = _evaluate(runner, "--backend", "random", "--episodes", "3", "--seed", "5")
    assert rand["backend"] == "random" and len(rand["returns"]) == 3
    other = _evaluate(runner, "--backend", "random", "--episodes", "3", "--seed", "6")
    assert other["actions"] != rand["actions"]


def test_text_output_names_the_optimum_and_the_latency(runner):
    result = runner.invoke(cli, ["evaluate", WANDERING, "--observations", WANDERING_1, "--backend", "random",
                                 "--episodes", "2", "--seed", "0"])
    assert result.exit_code == 0, result.output
    assert "mean return" in result.stdout and "p95" in result.stdout and "optimum V(s0) -10.8594" in result.stdout


@pytest.mark.parametrize("args, says", [
    (["--episodes", "0"], "--episodes must be at least 1"),
    (["--seed", "-1"], "--seed must be at least 0"),
    (["--horizon", "0"], "--horizon must be at least 1"),
    (["--backend", "nope"], "random"),
    (["--backend", "vi", "--deadline", "0.1"], "--deadline is an option of --backend"),
    (["--backend", "random", "--trials", "3"], "--trials is an option of --backend uct"),
    (["--backend", "uct", "--hype-episodes", "3"], "--hype-episodes is an option of --backend hype"),
    (["--backend", "uct", "--deadline", "0"], "--deadline"),
    (["--max-states", "0"], "--max-states"),
])
def test_bad_flags_are_usage_errors(runner, args, says):
    result = runner.invoke(cli, ["evaluate", WANDERING, *args])
    assert result.exit_code == 2, result.output
    assert says in result.stderr and "Traceback" not in result.stderr


def test_evaluate_on_an_ir_model_pays_terminal_rewards_as_vi_does():
    model = corridor(p_move=0.8, horizon=4)
    settings = settings_for(evaluation_backend("vi"), seed=0)
    result = evaluate(model, "vi", 400, settings, 1000)
    assert result.optimum is not None
    assert abs(result.mean - result.optimum) <= 3 * result.stderr
    assert all(a == "move" for ep in result.actions for a in ep)  # moving is optimal everywhere
    rand = evaluate(model, "random", 50, settings_for(RandomBackend(), seed=0), 1000, with_optimum=False)
    assert rand.optimum is None and rand.score is None and rand.mean < result.optimum


def test_no_optimum_past_max_states_is_a_note_not_an_error():
    model = corridor(horizon=3)
    result = evaluate(model, "random", 2, settings_for(RandomBackend(), seed=1), 1)
    assert result.optimum is None and result.score is None
    assert any("no optimum" in n for n in result.notes)
