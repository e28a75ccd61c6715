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
# Scenario, and the phase whose errors the summary shows (the others are in the full tables).
SCENARIOS = (("hover", "hold"), ("prototype_circle", "tracking"), ("wind_gust", "gusts"), ("motor_loss_30", "fault"))
CAMPAIGN = ("motor_loss_30", 10)


@dataclass
class RotorpyResults:
    compares: list[tuple[str, str, list[dict[str, Any]]]]  # command, summary phase, runs
    campaign: tuple[str, str]  # command, its printed tables


def compare_command(scenario: str) -> str:
    return f"rasmc-offboard compare --scenario {scenario} --plant rotorpy --config {PROFILE}"


def measure(quick: bool, log: Callable[[str], None]) -> RotorpyResults:
    """Fly the four scenarios with every controller, then the campaign (``--quick``: a smaller one)."""
    from rasmc_offboard.cli import build_parser

    compares = []
    for scenario, phase in SCENARIOS:
        log(f"results: {compare_command(scenario)}")
        exp = prepare(scenario, "rotorpy", PROFILE)
        compares.append((compare_command(scenario), phase, [simulate(exp, c)[0] for c in CONTROLLERS]))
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
             "section alone with `python -m rasmc_offboard.lab.results_doc --only rotorpy` (about 6 minutes on 2 "
             "cores).", "",
             "Position error max / RMS [m] in each scenario's main phase (the full tables below):", "",
             "| controller | " + " | ".join(f"{cmd.split()[3]} ({phase})" for cmd, phase, _ in r.compares) + " |",
             "|---|" + "---|" * len(r.compares)]
    for i, name in enumerate(CONTROLLERS):
        lines.append(f"| {name} | " + " | ".join(_cell(runs[i], phase) for _, phase, runs in r.compares) + " |")
    lines.append("")
    best = []
    for cmd, phase, runs in r.compares:
        winner = min(runs, key=lambda run: run["phases"][phase]["pos_err_rms_m"])
        best.append(f"{cmd.split()[3]}: {winner['controller']}")
    lines += ["Lowest RMS per scenario: " + "; ".join(best) + ".", ""]
    for cmd, _, runs in r.compares:
        lines += [f"### {cmd.split()[3]} on rotorpy", "", f"`{cmd}`", "", metrics_table(runs), ""]
    command, text = r.campaign
    lines += ["### Campaign on rotorpy", "",
              "Per-draw campaign (the vectorised twin covers only the paper plant with RASMC): model error as mass, "
              "inertia and one scale on all of rotorpy's aerodynamic coefficients; fault, wind, noise and latency "
              "drawn as for the F450 (`rasmc_offboard/lab/campaign.py`).", "", f"`{command}`", "", text, ""]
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
