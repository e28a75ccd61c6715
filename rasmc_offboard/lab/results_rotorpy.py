"""``docs/results.md``'s rotorpy section: every controller on rotorpy's Hummingbird, through the same commands.

Hover, a circle in light wind, gusts, and a 30 % rotor loss: the shipped scenarios flown with
``compare --plant rotorpy``, and a small ``campaign --plant rotorpy``. ``python -m rasmc_offboard.lab.results_doc
--only rotorpy`` regenerates this section alone, in place (``replace_section``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rasmc_offboard.core.controllers.factory import CONTROLLERS
from rasmc_offboard.lab.campaign_cli import campaign_command
from rasmc_offboard.lab.experiment import metrics_table, prepare, simulate

HEADING = "## rotorpy: a third-party plant"
PROFILE = "rotorpy_hummingbird"
SCENARIOS = ("hover", "prototype_circle", "wind_gust", "motor_loss_30")
# The summary's columns: scenario, phase, what it shows (every phase is in the full tables).
SUMMARY = (("hover", "hold", "hover, at rest at the point"), ("motor_loss_30", "nominal", "hover with sensor noise"),
           ("prototype_circle", "tracking", "circle, 3 m/s wind"), ("wind_gust", "gusts", "circle, gusts to 7 m/s"),
           ("motor_loss_30", "fault", "30 % rotor loss"))
CAMPAIGN = ("motor_loss_30", 20)


@dataclass
class RotorpyResults:
    compares: dict[str, tuple[str, list[dict[str, Any]]]]  # scenario: command, runs
    campaign: tuple[str, str]  # command, its printed tables


def compare_command(scenario: str) -> str:
    return f"rasmc-offboard compare --scenario {scenario} --plant rotorpy --config {PROFILE}"


def measure(quick: bool, log: Callable[[str], None]) -> RotorpyResults:
    """Fly the four scenarios with every controller, then the campaign (``--quick``: a smaller one)."""
    from rasmc_offboard.cli import build_parser

    compares = {}
    for scenario in SCENARIOS:
        log(f"results: {compare_command(scenario)}")
        exp = prepare(scenario, "rotorpy", PROFILE)
        compares[scenario] = (compare_command(scenario), [simulate(exp, c)[0] for c in CONTROLLERS])
    scenario, runs = CAMPAIGN
    argv = ["campaign", "--scenario", scenario, "--plant", "rotorpy", "--config", PROFILE,
            "--runs", str(max(2, runs // 5) if quick else runs), "--seed", "0", "--controllers", *CONTROLLERS]
    command = "rasmc-offboard " + " ".join(argv)
    log(f"results: {command}")
    out = campaign_command(build_parser().parse_args(argv), command)
    text = out.text.split("\n\n", 1)[1] if out.text.startswith("Made by") else out.text
    return RotorpyResults(compares, (command, text.split("\n\nWorst runs", 1)[0]))


def _cell(run: dict[str, Any], phase: str) -> str:
    ph = run["phases"][phase]
    values = (ph["pos_err_max_m"], ph["pos_err_rms_m"])
    return " / ".join("-" if not math.isfinite(v) else f"{v:.3f}" for v in values)


def section(r: RotorpyResults) -> list[str]:
    lines = [HEADING, "",
             "The same controllers and scenarios on rotorpy's `Multirotor` (rotorpy 3.0: rotor lag, parasitic drag, "
             "rotor drag, induced inflow, translational lift; its own RK45) with its AscTec Hummingbird airframe "
             f"(profile `{PROFILE}`: 0.5 kg, gains carried over from `f450` by that profile's stated rules, none "
             "re-tuned), through the adapter `sim_bridge/rotorpy_plant.py` (`docs/plants.md`). Wind enters through "
             "rotorpy's aerodynamics, the rotor loss scales that rotor's thrust in rotorpy's wrench. Regenerate this "
             "section alone with `python -m rasmc_offboard.lab.results_doc --only rotorpy` (about 10 minutes on 2 "
             "cores).", "",
             "Position error max / RMS [m], one phase of each scenario per column (every phase in the tables "
             "below). `hover` starts at rest at its point with no noise: the nominal model is rotorpy's at hover, "
             "so every controller holds it exactly; motor_loss_30's nominal phase is the same hover with sensor "
             "noise.", "",
             "| controller | " + " | ".join(f"{what} ({scn}, {phase})" for scn, phase, what in SUMMARY) + " |",
             "|---|" + "---|" * len(SUMMARY)]
    for i, name in enumerate(CONTROLLERS):
        lines.append(f"| {name} | " + " | ".join(_cell(r.compares[scn][1][i], phase) for scn, phase, _ in SUMMARY)
                     + " |")
    lines.append("")
    best = []
    for scn, phase, what in SUMMARY[1:]:
        winner = min(r.compares[scn][1], key=lambda run: run["phases"][phase]["pos_err_rms_m"])
        best.append(f"{what}: {winner['controller']}")
    lines += ["Lowest RMS: " + "; ".join(best) + ".", ""]
    for scn, (cmd, runs) in r.compares.items():
        lines += [f"### {scn} on rotorpy", "", f"`{cmd}`", "", metrics_table(runs), ""]
    command, text = r.campaign
    lines += ["### Campaign on rotorpy", "",
              "Per-draw campaign (the vectorised twin covers only the paper plant with RASMC): model error as mass, "
              "inertia and one scale on all of rotorpy's aerodynamic coefficients; fault, wind, noise and latency "
              "drawn as for the F450, the thrust bias scaled to this vehicle's hover thrust per rotor "
              "(`rasmc_offboard/lab/campaign.py`). The same wind speeds push a 0.5 kg Hummingbird harder than the "
              "1.5 kg F450 (rotorpy's rotor drag at hover is 0.45 /s per unit mass, the F450's drag 0.17 /s).", "",
              f"`{command}`", "", text, ""]
    return lines


def replace_section(document: str, lines: list[str]) -> str:
    """``document`` with this section replaced (or added before ``## Speed``, else at the end)."""
    new = "\n".join(lines).rstrip() + "\n\n"
    if HEADING in document:
        head, rest = document.split(HEADING, 1)
        tail = rest.split("\n## ", 1)
        return head + new + ("## " + tail[1] if len(tail) == 2 else "")
    if "\n## Speed" in document:
        head, tail = document.split("\n## Speed", 1)
        return head + "\n" + new + "## Speed" + tail
    return document.rstrip() + "\n\n" + new
