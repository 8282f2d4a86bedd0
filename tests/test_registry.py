"""Front ends and backends plug in through their registries, with no edit to the CLI.

A toy language (``.toy`` files: one line ``corridor P_MOVE``) and a toy
backend (it answers the first applicable action, with VI's values scaled by
its one option) are registered here, in the test only, and the ordinary
``symbio compile`` / ``symbio solve`` commands use them: their options
become flags, ``--help`` lists them, and their mistakes are usage errors.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest

from symbio import backends
from symbio.backends import Decision, Problem, SolveSettings, settings_for
from symbio.cli import cli
from symbio.compiler import compile_file, frontends
from symbio.compiler.frontends import Compiled
from symbio.errors import Location, ParseError, UsageError
from symbio.options import option

from models import corridor


@dataclass(frozen=True)
class ToyOptions:
    toy_horizon: int = option(3, "steps of the toy corridor", minimum=1)


class ToyFrontEnd:
    name = "toy"
    title = "a corridor in one line (tests only)"
    extensions = (".toy",)
    options = ToyOptions
    takes_instance = False

    def recognises(self, head: str) -> bool:
        return head.startswith("corridor ")

    def compile(self, path, instance, options: ToyOptions) -> Compiled:
        text = open(path, encoding="utf-8").read().split()
        if len(text) != 2 or text[0] != "corridor":
            raise ParseError("expected: corridor P_MOVE", Location(path, 1, 1))
        model = corridor(p_move=float(text[1]), horizon=options.toy_horizon)
        return Compiled(model, self.name, {"read": 0.0}, notes=("a toy",))


@dataclass(frozen=True)
class ToyBackendOptions:
    scale: float = option(1.0, "multiply every Q by this", minimum=0, exclusive_minimum=True)
    # declared by hype too: one shared flag, checked per backend
    episodes: int | None = option(None, "ignored; shares --episodes with hype", minimum=1)


class ToyBackend:
    name = "toy"
    description = "VI's values, scaled (tests only)"
    needs = frozenset({"enumerable"})
    options = ToyBackendOptions

    def __init__(self):
        self.seen: list[SolveSettings] = []

    def solve(self, problem: Problem, settings: SolveSettings) -> Decision:
        self.seen.append(settings)
        exact = backends.get_backend("vi").solve(problem, SolveSettings(horizon=settings.horizon))
        scale = settings.option("scale", 1.0)
        return Decision(exact.action, {a: q * scale for a, q in exact.q.items()}, exact.value * scale, self.name,
                        exact.horizon, exact.discount, 0.0, exact.states)


@pytest.fixture
def toy():
    fe, be = ToyFrontEnd(), ToyBackend()
    frontends.register(fe)
    backends.register(be)
    yield fe, be
    frontends.unregister("toy")
    backends.unregister("toy")


def _toy_file(tmp_path, text="corridor 0.8\n", name="model.toy"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_compile_reads_a_registered_language(runner, toy, tmp_path):
    res = runner.invoke(cli, ["compile", _toy_file(tmp_path), "--json", "--toy-horizon", "4"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["language"] == "toy" and out["reachable_states"] == 3 and out["actions"] == 2


def test_a_registered_language_is_found_by_content_too(toy, tmp_path):
    compiled = compile_file(_toy_file(tmp_path, name="model.txt"))
    assert compiled.language == "toy" and compiled.model.horizon == 3


def test_solve_uses_a_registered_backend_and_its_options(runner, toy, tmp_path):
    path = _toy_file(tmp_path)
    plain = json.loads(runner.invoke(cli, ["solve", path, "--json"]).stdout)
    res = runner.invoke(cli, ["solve", path, "--backend", "toy", "--scale", "2", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["backend"] == "toy" and out["action"] == plain["action"] == "move"
    assert out["q"] == {a: 2 * q for a, q in plain["q"].items()}
    assert toy[1].seen[-1].options == (("scale", 2.0),)


def test_help_of_a_chosen_backend_shows_its_options_only(runner, toy):
    res = runner.invoke(cli, ["solve", "--backend", "toy", "--help"])
    assert res.exit_code == 0
    assert "--scale" in res.output and "--eps-start" not in res.output
    assert "--toy-horizon" in res.output  # front ends' options stay
    everything = runner.invoke(cli, ["solve", "--help"]).output
    assert "--scale" in everything and "--eps-start" in everything


def test_an_option_of_another_backend_is_a_usage_error(runner, toy, tmp_path):
    res = runner.invoke(cli, ["solve", _toy_file(tmp_path), "--backend", "toy", "--eps-start", "0.1"])
    assert res.exit_code == 2
    assert "--eps-start is an option of --backend hype" in res.stderr
    res = runner.invoke(cli, ["solve", _toy_file(tmp_path), "--backend", "hype", "--scale", "2"])
    assert res.exit_code == 2 and "--scale is an option of --backend toy" in res.stderr


def test_a_shared_flag_reaches_each_backend_that_declares_it(toy, tmp_path):
    backend = backends.get_backend("toy")
    assert settings_for(backend, episodes=7).options == (("episodes", 7),)
    with pytest.raises(UsageError, match="--episodes of --backend toy must be at least 1"):
        settings_for(backend, episodes=0)


def test_an_option_of_another_language_is_a_usage_error(runner, toy, tmp_path):
    res = runner.invoke(cli, ["compile", _toy_file(tmp_path), "--grounder", "python"])
    assert res.exit_code == 2
    assert "--grounder is an option of ddc files; this is a toy file" in res.stderr


def test_a_registered_language_reports_its_errors_located(runner, toy, tmp_path):
    res = runner.invoke(cli, ["compile", _toy_file(tmp_path, "corridor\n")])
    assert res.exit_code == 3
    assert res.stderr.startswith(f"{tmp_path / 'model.toy'}:1:1: parse error: expected: corridor P_MOVE")


def test_an_unknown_extension_lists_the_known_languages(runner, tmp_path):
    path = tmp_path / "model.xyz"
    path.write_text("nothing any language reads\n")
    res = runner.invoke(cli, ["compile", str(path)])
    assert res.exit_code == 2
    for name in ("ddc (.pl", "rddl (.rddl", "ir (.json"):
        assert name in res.stderr


def test_declared_options_are_checked(toy, tmp_path):
    with pytest.raises(UsageError, match="--toy-horizon of toy must be at least 1"):
        compile_file(_toy_file(tmp_path), None, {"toy_horizon": 0})
    with pytest.raises(UsageError, match="not options of toy files"):
        from symbio.compiler import DdcOptions

        compile_file(_toy_file(tmp_path), None, DdcOptions())


def test_a_backend_gets_what_it_declares_it_needs_or_a_usage_error(runner, toy, tmp_path):
    path = tmp_path / "endless.json"
    from symbio.compiler.ir import json_form

    path.write_text(json_form.dumps(corridor(horizon=None, discount=0.9)))
    toy[1].needs = frozenset({"enumerable", "finite_horizon"})
    res = runner.invoke(cli, ["solve", str(path), "--backend", "toy"])
    assert res.exit_code == 2 and "--backend toy needs a finite horizon: give --horizon H" in res.stderr
    assert runner.invoke(cli, ["solve", str(path), "--backend", "toy", "--horizon", "2"]).exit_code == 0
    res = runner.invoke(cli, ["solve", str(path), "--backend", "toy", "--horizon", "2", "--max-states", "1"])
    assert res.exit_code == 7 and "--backend toy needs an enumerable state space" in res.stderr
