"""The onboard install stays small: nothing the node runs imports the simulator, Numba, matplotlib or SciPy.

Checked in a fresh interpreter (this test process has imported all of them already): every module
of ``rasmc_offboard`` but the laboratory's is imported, ``rasmc-offboard fly --help`` is run, and
``sys.modules`` is inspected. ``test_safety_e2e.py`` checks the same after a whole flight.
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import rasmc_offboard

ROOT = Path(__file__).resolve().parent.parent
FORBIDDEN = ("sim_bridge", "numba", "matplotlib", "scipy")
# The laboratory: offline runs, campaigns, figures, benchmarks, SITL launching. Everything else is onboard.
LABORATORY = {"bench", "campaign", "campaign_cli", "campaign_vector", "demo", "experiment", "figures", "offline",
              "paper_figures", "progress", "report", "results_doc", "sitl"}

PROBE = """
import importlib, json, sys
for name in json.loads(sys.argv[1]):
    importlib.import_module(name)
from rasmc_offboard.cli import main
try:
    main(["fly", "--help"])
except SystemExit as exc:
    assert exc.code == 0, exc.code
print(json.dumps(sorted(sys.modules)))
"""


def onboard_modules() -> list[str]:
    found = pkgutil.walk_packages(rasmc_offboard.__path__, "rasmc_offboard.")
    return sorted(m.name for m in found if m.name.split(".")[1] not in LABORATORY)


def test_onboard_modules_never_import_the_simulator_numba_matplotlib_or_scipy() -> None:
    modules = onboard_modules()
    assert {"rasmc_offboard.node", "rasmc_offboard.link", "rasmc_offboard.controllers.rasmc"} <= set(modules)
    probe = subprocess.run([sys.executable, "-c", PROBE, json.dumps(modules)], capture_output=True, text=True,
                           cwd=ROOT, timeout=60)
    assert probe.returncode == 0, probe.stderr
    loaded = json.loads(probe.stdout.splitlines()[-1])
    assert set(modules) <= set(loaded)
    assert [m for m in loaded if m.split(".")[0] in FORBIDDEN] == []
