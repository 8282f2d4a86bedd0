"""``symbio compile`` does not enumerate past its CPU budget unless --max-states asks it to."""

from __future__ import annotations

import json
import time

import pytest

from symbio.cli import cli
from symbio.compiler.ir import json_form as ir_json
from symbio.compiler.mdp import flatten
from symbio.compiler.mdp.flatten import EnumerationBudget, build_flat
from symbio.errors import LimitError

from models import corridor


def _write(tmp_path, model):
    path = tmp_path / "m.json"
    path.write_text(ir_json.dumps(model))
    return str(path)


def test_a_spent_budget_stops_the_enumeration_with_a_limit_error():
    with pytest.raises(EnumerationBudget) as err:
        build_flat(corridor(), budget_s=1e-12)
    assert isinstance(err.value, LimitError) and "CPU seconds" in err.value.message
    assert build_flat(corridor(), budget_s=60).n_states == 3


def test_compile_past_its_budget_says_so_and_exits_0(runner, tmp_path, monkeypatch):
    path = _write(tmp_path, corridor())
    monkeypatch.setattr(flatten, "COMPILE_BUDGET_S", 0.0)
    res = runner.invoke(cli, ["compile", path, "--json"])
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["reachable_states"] is None and "budget of 0 CPU seconds" in out["note"]
    assert "--max-states" in out["note"]
    # asked: --max-states N enumerates up to N states, without the budget
    res = runner.invoke(cli, ["compile", path, "--json", "--max-states", "10"])
    assert res.exit_code == 0 and json.loads(res.stdout)["reachable_states"] == 3
    res = runner.invoke(cli, ["compile", path])
    assert res.exit_code == 0 and "not enumerated" in res.stdout


@pytest.mark.slow
def test_compile_answers_within_seconds_on_every_ippc_instance_1(runner):
    from test_rddl_corpus import CASES, instance

    slow = []
    for case in CASES:
        dom, inst = instance(case, 1)
        c0 = time.process_time()
        res = runner.invoke(cli, ["compile", dom, inst, "--json"])
        cpu = time.process_time() - c0
        out = json.loads(res.stdout)
        assert res.exit_code in (0, 7), (case, res.stderr)  # 7: a flat model that would not fit in memory
        assert out["reachable_states"] is not None or out.get("note"), case
        if cpu > 30:
            slow.append(f"{case}: {cpu:.1f} CPU s")
    assert not slow, slow
