"""Reading RDDL: errors point at the text, the fallback parser, and a quiet, clean import."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from symbio.compiler import compile_file
from symbio.compiler.rddl import read as rddl_read
from symbio.errors import GroundingError, ParseError

from test_rddl_corpus import instance

DOMAIN = textwrap.dedent("""\
    domain toggle_mdp {
        requirements = { reward-deterministic };
        types { light : object; };
        pvariables {
            P-FAIL : { non-fluent, real, default = 0.2 };
            on(light) : { state-fluent, bool, default = false };
            flip(light) : { action-fluent, bool, default = false };
        };
        cpfs {
            on'(?l) = if (flip(?l)) then Bernoulli(1 - P-FAIL) else on(?l);
        };
        reward = sum_{?l : light} on(?l);
    }
    """)
INSTANCE = textwrap.dedent("""\
    non-fluents nf_toggle { domain = toggle_mdp; objects { light : {a, b}; }; }
    instance toggle_1 {
        domain = toggle_mdp;
        non-fluents = nf_toggle;
        init-state { on(a); };
        max-nondef-actions = 1;
        horizon = 3;
        discount = 1.0;
    }
    """)


def write(tmp_path, name, text, encoding="utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding) if isinstance(text, str) else text)
    return str(path)


def test_a_syntax_error_is_a_parse_error_at_its_line_and_column(tmp_path, capfd):
    bad = DOMAIN.replace("on'(?l) = if (flip(?l))", "on'(?l) = if (flip(?l) ^)")
    dom, inst = write(tmp_path, "d.rddl", bad), write(tmp_path, "i.rddl", INSTANCE)
    with pytest.raises(ParseError) as err:
        compile_file(dom, inst)
    line = bad.splitlines().index(next(line for line in bad.splitlines() if "^)" in line)) + 1
    col = bad.splitlines()[line - 1].index("^)") + 2  # the ")" after "^"
    assert err.value.location.file == dom
    assert (err.value.location.line, err.value.location.col) == (line, col)
    assert "')'" in err.value.message
    out, errout = capfd.readouterr()
    assert out == "" and errout == ""  # pyrddl's own printing is captured


@pytest.mark.parametrize("wrong, right, name", [("on(?l);", "onn(?l);", "onn"),
                                                ("if (flip(?l))", "if (flipp(?l))", "flipp"),
                                                ("else on(?l)", "else on(?k)", "?k"),
                                                ("if (flip(?l))", "if (flip(?l, ?l))", "flip")])
def test_a_wrong_name_or_arity_in_a_cpf_is_a_grounding_error_at_the_name(tmp_path, wrong, right, name):
    bad = DOMAIN.replace(wrong, right)
    dom, inst = write(tmp_path, "d.rddl", bad), write(tmp_path, "i.rddl", INSTANCE)
    with pytest.raises(GroundingError) as err:
        compile_file(dom, inst)
    lines = bad.splitlines()
    line = next(n for n, text in enumerate(lines, 1) if right in text)
    col = lines[line - 1].index(right) + right.index(name) + 1
    assert (err.value.location.file, err.value.location.line, err.value.location.col) == (dom, line, col)
    assert name in err.value.message


def test_an_illegal_character_is_a_parse_error(tmp_path, capfd):
    dom = write(tmp_path, "d.rddl", DOMAIN.replace("reward = ", "reward = # "))
    with pytest.raises(ParseError) as err:
        compile_file(dom, write(tmp_path, "i.rddl", INSTANCE))
    assert "illegal character '#'" in err.value.message and err.value.location.line == 12
    assert capfd.readouterr() == ("", "")


def test_a_missing_brace_at_the_end_is_reported_at_the_end(tmp_path):
    dom = write(tmp_path, "d.rddl", DOMAIN.rstrip().rstrip("}"))
    with pytest.raises(ParseError) as err:
        compile_file(dom, write(tmp_path, "i.rddl", INSTANCE))
    assert "end of file" in err.value.message and err.value.location.line == 12


def test_rddl_2018_syntax_needs_the_extra_when_pyrddlgym_is_missing(monkeypatch):
    dom, inst = instance("IPPC2018/PushYourLuck", 1)
    monkeypatch.setattr(rddl_read, "gym_parser_available", lambda: False)
    with pytest.raises(ParseError) as err:
        compile_file(dom, inst)
    assert "symbio[rddl-full]" in err.value.message
    assert "enum literals" in err.value.message and "interm-fluents without a level" not in err.value.message
    assert err.value.location.file == dom and err.value.location.line > 0


def test_rddl_2018_syntax_reads_with_pyrddlgyms_parser():
    dom, inst = instance("IPPC2018/PushYourLuck", 1)
    program = rddl_read.read_program(dom, inst)
    assert program.readers == ("pyRDDLGym", "pyRDDLGym")
    dom14, inst14 = instance("IPPC2014/Tamarisk", 1)  # ?s ~= ?s2 in the domain only
    assert rddl_read.read_program(dom14, inst14).readers == ("pyRDDLGym", "pyrddl")


@pytest.mark.parametrize("case", ["IPPC2011/Elevators", "IPPC2011/SysAdmin", "IPPC2014/AcademicAdvising"])
def test_both_parse_trees_adapt_to_the_same_ast(case):
    """pyRDDLGym's tree differs from pyrddl's in small ways; the one adapter evens them out."""
    dom, inst = instance(case, 1)
    for path in (dom, inst):
        text = rddl_read.read_text(path)
        adapter = rddl_read._Adapter(rddl_read._SourceIndex(path, text))
        trees = [rddl_read.pyrddl_parser().parse_blocks(text), rddl_read.gym_parser().parse_blocks(text)]
        asts = []
        for blocks in trees:
            out = {}
            for key, block in blocks.items():
                out[key] = getattr(adapter, key)(block) if key != "non_fluents" else adapter.non_fluents(block)
            asts.append(out)
        assert asts[0] == asts[1]


def test_non_utf8_bytes_are_fine_in_comments_and_located_elsewhere(tmp_path):
    good = DOMAIN.replace("types {", "// caf\xe9 \u2013 note\n    types {").encode("cp1252")
    dom, inst = write(tmp_path, "d.rddl", good), write(tmp_path, "i.rddl", INSTANCE)
    assert compile_file(dom, inst).model.name == "toggle_1"
    bad = DOMAIN.replace("light : object", "l\xe9ght : object").encode("latin-1")
    with pytest.raises(ParseError) as err:
        compile_file(write(tmp_path, "b.rddl", bad), inst)
    assert (err.value.location.line, err.value.location.col) == (3, 14)


def test_an_instance_of_another_domain_is_refused(tmp_path):
    dom = write(tmp_path, "d.rddl", DOMAIN)
    inst = write(tmp_path, "i.rddl", INSTANCE.replace("domain = toggle_mdp;\n    non", "domain = other;\n    non"))
    with pytest.raises(GroundingError, match="for domain other"):
        compile_file(dom, inst)


def test_the_cli_prints_the_location_and_exits_3(tmp_path, runner):
    from symbio.cli import cli

    bad = write(tmp_path, "d.rddl", DOMAIN.replace("reward = sum", "reward = = sum"))
    result = runner.invoke(cli, ["compile", bad, write(tmp_path, "i.rddl", INSTANCE)])
    assert result.exit_code == 3
    assert f"{bad}:12:" in result.stderr and "parse error" in result.stderr


_PROBE = """
import json, sys
import symbio
after_import = sorted(m for m in sys.modules if m.split('.')[0] in ('gymnasium', 'pygame', 'matplotlib', 'pyRDDLGym'))
from symbio.compiler import compile_file
m = compile_file(sys.argv[1], sys.argv[2]).model
after_compile = sorted(m for m in sys.modules if m.split('.')[0] in ('gymnasium', 'pygame', 'matplotlib', 'pyRDDLGym'))
print(json.dumps({"import": after_import, "compile": after_compile, "readers": list(m.info_dict()["readers"])}))
"""


def test_importing_and_compiling_through_the_fallback_stays_light_and_clean(tmp_path):
    """No gymnasium, pygame or matplotlib; no ply tables or warnings; the real pyRDDLGym still imports."""
    dom, inst = instance("IPPC2018/EarthObservation", 1)
    probe = write(tmp_path, "probe.py", _PROBE)
    work = tmp_path / "cwd"
    work.mkdir()
    env = dict(os.environ, PYTHONWARNINGS="default")
    run = subprocess.run([sys.executable, probe, dom, inst], cwd=work, capture_output=True, text=True, env=env,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stderr == ""
    data = json.loads(run.stdout)
    assert data == {"import": [], "compile": [], "readers": ["pyRDDLGym", "pyRDDLGym"]}
    assert os.listdir(work) == []  # no parsetab.py, no parser.out
    later = subprocess.run(
        [sys.executable, "-c",
         "import sys; from symbio.compiler import compile_file; compile_file(sys.argv[1], sys.argv[2]);"
         " from pyRDDLGym.core.env import RDDLEnv; import pyRDDLGym; print(pyRDDLGym.RDDLEnv is RDDLEnv)", dom, inst],
        cwd=work, capture_output=True, text=True, timeout=120)
    assert later.returncode == 0 and later.stdout.strip() == "True", later.stderr
