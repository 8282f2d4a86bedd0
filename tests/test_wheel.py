"""The wheel ``pip install .`` builds holds every module, and each imports from there.

An explicit package list in ``pyproject.toml`` is easy to forget when a
package is added (the repository root is the ``symbio`` package, so
setuptools' discovery cannot be used). This builds the wheel, unpacks it
into a folder of its own, and imports every module of the source tree from
that folder in a fresh interpreter, checking that each one comes from the
wheel, not from the checkout.
"""

from __future__ import annotations

import glob
import json
import os
import subprocess
import sys
import zipfile

import pytest

from test_layout import MODULES, REPO


@pytest.fixture(scope="module")
def unpacked_wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    run = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), REPO],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    (wheel,) = glob.glob(str(out / "symbio-*.whl"))
    site = out / "site"
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)
        names = set(zf.namelist())
    return site, names


def test_the_wheel_holds_every_module_and_the_shipped_domains(unpacked_wheel):
    _, names = unpacked_wheel
    missing = sorted(f"symbio/{os.path.relpath(path, REPO)}" for path in MODULES.values()
                     if f"symbio/{os.path.relpath(path, REPO)}" not in names)
    assert missing == [], "add these packages to [tool.setuptools] packages in pyproject.toml"
    for data in ("symbio/domains/ddc/mission.pl", "symbio/domains/ddc/scenarios/expected.json",
                 "symbio/domains/rddl/mission.rddl", "symbio/domains/rddl/scenarios/wandering_1.rddl"):
        assert data in names
    assert not any(n.startswith(("symbio/tests/", "symbio/benchmarks/", "tests/", "compiler/")) for n in names)


def test_every_module_imports_from_the_installed_package(unpacked_wheel):
    site, _ = unpacked_wheel
    code = (
        "import importlib, json, sys\n"
        f"sys.path.insert(0, {str(site)!r})\n"
        "mods = json.loads(sys.argv[1])\n"
        "print(json.dumps({m: importlib.import_module('symbio' + ('.' + m if m else '')).__file__ for m in mods}))\n"
    )
    run = subprocess.run([sys.executable, "-c", code, json.dumps(sorted(MODULES))], capture_output=True, text=True,
                         cwd=str(site.parent))
    assert run.returncode == 0, run.stderr[-3000:]
    files = json.loads(run.stdout)
    outside = {m: f for m, f in files.items() if not f.startswith(str(site))}
    assert outside == {}


def test_the_wheel_holds_the_help_library_and_the_templates_of_symbio_new(unpacked_wheel):
    _, names = unpacked_wheel
    for data in ("symbio/domains/ddc/help/help.pl", "symbio/domains/ddc/help_coke.pl",
                 "symbio/domains/rddl/help_coke.rddl", "symbio/domains/rddl/scenarios/help_coke_unknown.rddl",
                 "symbio/authoring/templates/domain.pl.tmpl", "symbio/authoring/templates/test.py.tmpl",
                 "symbio/authoring/templates/second.txt.tmpl"):
        assert data in names, data
