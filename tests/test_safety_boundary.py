"""The package's folders say where each file runs, and the imports keep that promise.

``rasmc_offboard.core`` (shared), ``rasmc_offboard.onboard`` (the companion computer) and
``rasmc_offboard.lab`` (the workstation). Onboard imports neither the laboratory nor the simulator,
Numba, matplotlib or SciPy; the core imports neither of those nor the onboard service. Checked two
ways: statically, every ``import`` in every file (a lazy import inside a function counts), and in a
fresh interpreter (this test process has imported all of them already) after importing every core
and onboard module and running ``rasmc-offboard fly --help``. ``test_safety_e2e.py`` checks the
same after a whole flight.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "rasmc_offboard"
THIRD_PARTY_FORBIDDEN = ("sim_bridge", "numba", "matplotlib", "scipy")
# What each part may not import, besides THIRD_PARTY_FORBIDDEN.
FORBIDDEN_INSIDE = {
    "core": ("rasmc_offboard.onboard", "rasmc_offboard.lab", "rasmc_offboard.cli"),
    "onboard": ("rasmc_offboard.lab", "rasmc_offboard.cli"),
}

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


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(source: str) -> set[str]:
    """Every module an ``import`` or ``from ... import`` in the source names, lazy ones included."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def violations(part: str, source: str) -> list[str]:
    """The imports in one file of ``part`` that cross its boundary."""
    banned = FORBIDDEN_INSIDE[part]
    return sorted(
        name for name in imported_modules(source)
        if name.split(".")[0] in THIRD_PARTY_FORBIDDEN or any(name == b or name.startswith(b + ".") for b in banned)
    )


def files_of(part: str) -> list[Path]:
    return sorted((PACKAGE / part).rglob("*.py"))


def test_every_module_lives_in_core_onboard_or_lab() -> None:
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert top == ["__init__.py", "cli.py"]
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and not p.name.startswith("__")}
    assert folders == {"core", "onboard", "lab"}


@pytest.mark.parametrize("part", ["core", "onboard"])
def test_no_file_imports_across_its_boundary(part: str) -> None:
    assert len(files_of(part)) > 5
    crossing = {module_name(p): violations(part, p.read_text()) for p in files_of(part)}
    assert {name: bad for name, bad in crossing.items() if bad} == {}


@pytest.mark.parametrize(("part", "line"), [
    ("onboard", "from rasmc_offboard.lab.offline import run_offline"),
    ("onboard", "import sim_bridge.plant"),
    ("onboard", "    from matplotlib import pyplot"),
    ("core", "from rasmc_offboard.onboard import link"),
    ("core", "from rasmc_offboard import lab"),
])
def test_the_check_catches_a_crossing_import(part: str, line: str) -> None:
    source = f"def later():\n{line if line.startswith(' ') else '    ' + line}\n"
    assert violations(part, source) != []
    assert violations(part, "from rasmc_offboard.core import frames\nimport numpy\n") == []


def test_onboard_modules_never_load_the_simulator_numba_matplotlib_or_scipy() -> None:
    modules = [module_name(p) for part in ("core", "onboard") for p in files_of(part)]
    expected = {"rasmc_offboard.onboard.node", "rasmc_offboard.onboard.link", "rasmc_offboard.core.controllers.rasmc"}
    assert expected <= set(modules)
    probe = subprocess.run([sys.executable, "-c", PROBE, json.dumps(modules)], capture_output=True, text=True,
                           cwd=ROOT, timeout=60)
    assert probe.returncode == 0, probe.stderr
    loaded = json.loads(probe.stdout.splitlines()[-1])
    assert set(modules) <= set(loaded)
    assert [m for m in loaded if m.split(".")[0] in THIRD_PARTY_FORBIDDEN] == []
