"""The retuned profiles against the ones they started from: every controller, every scenario the search
scored, worst phase's max / RMS position error, offline. Writes docs/tuning.md's table to stdout.

Usage, from the repository root, after ``sh scripts/retune.sh``: ``.venv/bin/python scripts/tuned_table.py``.
"""

from __future__ import annotations

from rasmc_offboard.core.controllers.factory import CONTROLLERS
from rasmc_offboard.lab.experiment import prepare, simulate

SETS = {"F450": ("f450", "f450_tuned", ("motor_loss_30", "wind_gust", "prototype_circle")),
        "paper": ("paper_tuned", "paper_tuned_search", ("paper_helix",))}


def worst(run: dict) -> tuple[float, float]:
    phases = run["phases"].values()
    return max(p["pos_err_max_m"] for p in phases), max(p["pos_err_rms_m"] for p in phases)


def main() -> None:
    for plant, (base, tuned, scenarios) in SETS.items():
        print(f"\n### {plant} plant: `{base}` against `{tuned}` (worst phase, max / RMS position error [m])\n")
        print("| scenario | " + " | ".join(CONTROLLERS) + " |")
        print("|---|" + "---|" * len(CONTROLLERS))
        for scenario in scenarios:
            cells = []
            for controller in CONTROLLERS:
                before = worst(simulate(prepare(scenario, None, base), controller)[0])
                after = worst(simulate(prepare(scenario, None, tuned), controller)[0])
                cells.append(f"{before[0]:.3f} / {before[1]:.3f} -> **{after[0]:.3f} / {after[1]:.3f}**")
            print(f"| {scenario} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
