"""What building a plant costs in a fresh process, from its first import (the profile's and scenario's
included, the same each way) to the plant ready to step: with the kernels compiled ahead of time
(``sim_bridge/compiled.py``), and with Numba's JIT (``RASMC_KERNELS=jit``), its BLAS search skipped (as
the plants load a jitted kernel, ``sim_bridge/jit.py``) and paid (``scipy.linalg`` imported inside the
timing, which is what the search imported before).

    python scripts/plant_startup.py [runs]

Prints, per plant, the times of each run each way; the first needs ``make`` to have built the kernels
(``python -m sim_bridge.compiled``), the last SciPy (the ``plot`` extra).
"""

from __future__ import annotations

import os
import subprocess
import sys

PROBE = """
import time
started = time.perf_counter()
from rasmc_offboard.lab.experiment import prepare
from sim_bridge.plant import make_plant
exp = prepare("{scenario}", "{plant}", "{profile}")
if {search}:
    import scipy.linalg  # noqa: F401 - what Numba's BLAS search imported
make_plant("{plant}", exp.profile, exp.scenario)  # imports the plant's module, and with it the kernel
print(time.perf_counter() - started)
"""

WAYS = (("ahead of time", "aot", False), ("JIT, search skipped", "jit", False), ("JIT, search paid", "jit", True))


def build_s(plant: str, scenario: str, profile: str, kernels: str, search: bool) -> float:
    code = PROBE.format(plant=plant, scenario=scenario, profile=profile, search=search)
    env = {**os.environ, "RASMC_KERNELS": kernels}
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                env=env).stdout)


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    for plant, scenario, profile in (("paper", "paper_helix", "paper_tuned"), ("f450", "motor_loss_30", "f450")):
        times = {name: [build_s(plant, scenario, profile, kernels, search) for _ in range(runs)]
                 for name, kernels, search in WAYS}
        print(f"{plant}: " + "; ".join(f"{name} {' / '.join(f'{t:.2f}' for t in ts)} s" for name, ts in times.items()))


if __name__ == "__main__":
    main()
