"""The plants' kernels compiled ahead of time (``sim_bridge/compiled.py``): the same results as Numba's JIT,
bit for bit, no Numba in a process that steps a plant, and never a stale build."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sim_bridge import compiled

# Each plant through a shipped scenario's disturbances, actuator or motor faults and wind, under a command
# that keeps every axis moving; prints the final state exactly and whether Numba was imported.
FLY = """
import json, math, sys
from rasmc_offboard.lab.experiment import prepare
from rasmc_offboard.core.types import ControlInput
from sim_bridge.compiled import is_ahead_of_time
from sim_bridge.plant import make_plant
exp = prepare("{scenario}", "{plant}", "{profile}")
plant = make_plant("{plant}", exp.profile, exp.scenario)
weight = exp.profile.vehicle.mass_kg * exp.profile.vehicle.gravity_mps2
for n in range(300):  # 15 s in 50 ms batches, the command changing with each
    t = n * 0.05
    plant.advance(ControlInput(weight * (1.0 + 0.05 * math.sin(t)), 0.02 * math.sin(3 * t),
                               0.02 * math.cos(2 * t), 0.01 * math.sin(t)), 50)
print(json.dumps({{"state": [v.hex() for v in plant._s.tolist()], "truth": plant.truth(),
                  "aot": is_ahead_of_time("{kernel}"), "numba": "numba" in sys.modules}}))
"""

CASES = [("paper_helix", "paper", "paper", "paper_advance"),  # disturbances from 5 s, actuator faults from 10 s
         ("motor_loss_30", "f450", "f450", "f450_advance"),
         ("wind_gust", "f450", "f450", "f450_advance")]

needs_build = pytest.mark.skipif(compiled._extension() is None,
                                 reason="the kernels are not built for this source (make builds them: "
                                        "python -m sim_bridge.compiled; a C compiler is needed)")


def _fly(case: tuple[str, str, str, str], kernels: str) -> dict:
    scenario, plant, profile, kernel = case
    env = {**os.environ, compiled.FORCE_JIT_ENV: kernels}
    done = subprocess.run([sys.executable, "-c", FLY.format(scenario=scenario, plant=plant, profile=profile,
                                                            kernel=kernel)],
                          capture_output=True, text=True, check=True, env=env)
    return json.loads(done.stdout)


@needs_build
@pytest.mark.parametrize("case", CASES, ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_the_compiled_kernel_flies_exactly_as_numbas_jit(case: tuple[str, str, str, str]) -> None:
    ahead, jit = _fly(case, "aot"), _fly(case, "jit")
    assert ahead["aot"] and not ahead["numba"]  # the extension, and Numba never imported
    assert not jit["aot"] and jit["numba"]
    assert all(math.isfinite(float.fromhex(v)) for v in jit["state"])
    assert ahead["state"] == jit["state"]  # every bit of every state after 15 s
    assert ahead["truth"] == jit["truth"]  # the lumped-disturbance maxima too


def test_an_edited_kernel_source_is_not_served_by_an_old_build(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    edited = tmp_path / "kernels.py"
    edited.write_bytes(compiled.SOURCE.read_bytes() + b"\n# edited\n")
    before = compiled.module_name()
    monkeypatch.setattr(compiled, "SOURCE", edited)
    assert compiled.module_name() != before
    assert compiled._extension() is None  # the build of the old source is not found: the JIT serves


@needs_build
def test_the_environment_can_force_the_jit(monkeypatch: pytest.MonkeyPatch) -> None:
    assert compiled._extension() is not None
    monkeypatch.setenv(compiled.FORCE_JIT_ENV, "jit")
    assert compiled._extension() is None


def test_numbas_version_is_read_as_importlib_metadata_reads_it() -> None:
    import importlib.metadata

    assert compiled.numba_version() == importlib.metadata.version("numba")


def test_without_numba_installed_no_build_is_looked_for(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.metadata

    def missing(name: str) -> str:
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(compiled.importlib.util, "find_spec", lambda name: None)
    monkeypatch.setattr(importlib.metadata, "version", missing)
    assert compiled._extension() is None  # and kernel() then imports kernels.py: "No module named 'numba'"
