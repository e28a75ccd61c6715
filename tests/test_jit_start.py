"""The plants' kernels load without Numba's BLAS search, and SciPy stays importable afterwards."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = """
import sys
from rasmc_offboard.lab.experiment import prepare
from sim_bridge.plant import make_plant
exp = prepare("{scenario}", "{plant}", "{profile}")
make_plant("{plant}", exp.profile, exp.scenario)
import numba.np.arraymath  # loaded by the kernel's first call: its BLAS search ran inside the plant
print("linalg" if "scipy.linalg" in sys.modules else "no linalg", numba.np.arraymath._HAVE_BLAS)
import scipy.linalg
print(scipy.linalg.norm([3.0, 4.0]))
"""


@pytest.mark.parametrize(("scenario", "plant", "profile"),
                         [("paper_helix", "paper", "paper_tuned"), ("motor_loss_30", "f450", "f450")])
def test_a_plant_loads_its_kernel_without_importing_scipy_linalg(scenario: str, plant: str, profile: str) -> None:
    pytest.importorskip("scipy")  # without SciPy there is no search to skip
    done = subprocess.run([sys.executable, "-c", PROBE.format(scenario=scenario, plant=plant, profile=profile)],
                          capture_output=True, text=True, check=True,
                          env={**os.environ, "RASMC_KERNELS": "jit"})  # the search is the JIT's (compiled.py)
    first, second = done.stdout.split("\n")[:2]
    assert first == "no linalg False"  # the search found nothing and cost nothing
    assert second == "5.0"  # and scipy.linalg imports normally afterwards
