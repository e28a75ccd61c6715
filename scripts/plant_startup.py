"""What building a plant costs in a fresh process, with Numba's BLAS search skipped (as the plants now load
their kernels, ``sim_bridge/jit.py``) and with it paid (``scipy.linalg`` imported inside the timing, which
is what the search imported before).

    python scripts/plant_startup.py [runs]

Prints, per plant, the times of each run both ways. Needs SciPy installed (the ``plot`` extra).
"""

from __future__ import annotations

import subprocess
import sys

PROBE = """
import time
from rasmc_offboard.lab.experiment import prepare
from sim_bridge.plant import make_plant
exp = prepare("{scenario}", "{plant}", "{profile}")
started = time.perf_counter()
if {search}:
    import scipy.linalg  # noqa: F401 - what Numba's BLAS search imported
make_plant("{plant}", exp.profile, exp.scenario)
print(time.perf_counter() - started)
"""


def build_s(plant: str, scenario: str, profile: str, search: bool) -> float:
    code = PROBE.format(plant=plant, scenario=scenario, profile=profile, search=search)
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    for plant, scenario, profile in (("paper", "paper_helix", "paper_tuned"), ("f450", "motor_loss_30", "f450")):
        skipped = [build_s(plant, scenario, profile, False) for _ in range(runs)]
        paid = [build_s(plant, scenario, profile, True) for _ in range(runs)]
        print(f"{plant}: search skipped {' / '.join(f'{t:.2f}' for t in skipped)} s; "
              f"search paid {' / '.join(f'{t:.2f}' for t in paid)} s")


if __name__ == "__main__":
    main()
