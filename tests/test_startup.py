"""A one-off ``symbio solve`` on a finite domain does not import what it does not use.

scipy.stats and scipy.special (1-2 s to import: only continuous
distributions need them) and numba (1-2 s: HYPE's compiled loop, which a
one-off decision does not run) were imported by every command; a robot's
supervisor that calls ``symbio solve`` per decision paid seconds each time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DDC = os.path.join(ROOT, "domains", "ddc")

PROBE = """
import json, sys
from symbio.cli import main
try:
    main(sys.argv[1:])
except SystemExit as stop:
    code = stop.code
print(json.dumps({"code": code, "loaded": sorted(m for m in ("scipy.stats", "scipy.special", "numba") if m in sys.modules)}))
"""


def _loaded(*argv: str) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=300, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_solve_on_a_finite_ddc_domain_imports_neither_scipy_stats_nor_numba():
    for backend in ("vi", "hype"):
        got = _loaded("solve", os.path.join(DDC, "mission.pl"), "--observations",
                      os.path.join(DDC, "scenarios", "mission_kitchen_1.pl"), "--backend", backend, "--json")
        assert got == {"code": 0, "loaded": []}, (backend, got)

