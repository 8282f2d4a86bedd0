"""The command line: JSON contracts, exit codes, atomic output."""

from __future__ import annotations

import json
import os
import stat

from symbio.cli import cli
from symbio.compiler.ir import json_form as ir_json

from models import corridor


def _write(tmp_path, model, name="m.json"):
    path = tmp_path / name
    path.write_text(ir_json.dumps(model))
    return str(path)


def test_solve_json_contract(runner, tmp_path):
    path = _write(tmp_path, corridor(horizon=2))
    res = runner.invoke(cli, ["solve", path, "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    for key in ("action", "q", "value", "backend", "horizon", "discount", "time_s", "states"):
        assert key in out
    assert out["action"] == "move" and out["backend"] == "vi" and out["states"] == 3
    assert set(out["q"]) == {"move", "wait"}
    assert abs(out["value"] - (-2.0)) < 1e-12


def test_compile_json_contract_and_output_round_trip(runner, tmp_path):
    path = _write(tmp_path, corridor())
    target = tmp_path / "out.json"
    res = runner.invoke(cli, ["compile", path, "--json", "-o", str(target)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["language"] == "ir"
    assert (out["state_vars"], out["actions"], out["reachable_states"], out["frame_axioms"]) == (1, 2, 3, 1)
    assert ir_json.loads(target.read_text()) == corridor()
    # compiling twice gives identical bytes
    again = tmp_path / "again.json"
    runner.invoke(cli, ["compile", str(target), "-o", str(again)])
    assert again.read_bytes() == target.read_bytes()


def test_exit_codes(runner, tmp_path):
    path = _write(tmp_path, corridor())
    assert runner.invoke(cli, ["solve", path, "--backend", "nope"]).exit_code == 2
    assert "vi (exact value iteration" in runner.invoke(cli, ["solve", path, "--backend", "nope"]).stderr
    assert runner.invoke(cli, ["solve", str(tmp_path / "missing.json")]).exit_code == 2
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "symbio-ir",\n "version": 1,, }')
    res = runner.invoke(cli, ["solve", str(bad)])
    assert res.exit_code == 3 and f"{bad}:2:" in res.stderr and "Traceback" not in res.stderr
    broken = json.loads(ir_json.dumps(corridor()))
    broken["initial"][0]["prob"] = 0.5
    bad.write_text(json.dumps(broken))
    res = runner.invoke(cli, ["solve", str(bad)])
    assert res.exit_code == 5 and "model error" in res.stderr
    res = runner.invoke(cli, ["solve", path, "--max-states", "1"])
    assert res.exit_code == 7 and "more than 1 reachable states" in res.stderr


def test_failed_output_leaves_no_partial_file(runner, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    target = tmp_path / "out.json"
    res = runner.invoke(cli, ["compile", str(bad), "-o", str(target)])
    assert res.exit_code == 3
    assert not target.exists()
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".symbio-")]


def test_output_file_gets_the_permissions_open_would_give(runner, tmp_path):
    path = _write(tmp_path, corridor())
    target = tmp_path / "out.json"
    old = os.umask(0o022)
    try:
        assert runner.invoke(cli, ["compile", path, "-o", str(target)]).exit_code == 0
        assert stat.S_IMODE(target.stat().st_mode) == 0o644  # a new file: 0666 under the umask
        target.chmod(0o664)
        assert runner.invoke(cli, ["compile", path, "-o", str(target)]).exit_code == 0
        assert stat.S_IMODE(target.stat().st_mode) == 0o664  # an existing file keeps its mode
    finally:
        os.umask(old)
