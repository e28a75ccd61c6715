"""Offline experiments as a user runs them: load configs, fly, measure, tabulate.

The glue between the CLI and the pieces (profiles, scenarios, the offline runner,
metrics); kept apart from the CLI so that tests, benchmarks and reports call the same code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rasmc_offboard.core.config import InputError
from rasmc_offboard.core.profile import Profile, load_profile
from rasmc_offboard.core.scenario import DEFAULT_PROFILE, Scenario, load_scenario
from rasmc_offboard.lab import metrics
from rasmc_offboard.lab.flight_record import FlightRecord
from rasmc_offboard.lab.offline import Progress, run_offline
from sim_bridge.plant import Plant


@dataclass
class Experiment:
    """What ``simulate`` flies: ``plant`` is a registered kind or a ready ``Plant`` object (flown as it is)."""

    scenario: Scenario
    profile: Profile
    plant: str | Plant


def prepare(scenario: str, plant: str | None, config: str | None) -> Experiment:
    """Load the scenario and the profile (``--config``, else the plant's shipped default)."""
    scn = load_scenario(scenario)
    plant_kind = plant or scn.plant
    if config is None and plant_kind not in DEFAULT_PROFILE:
        raise InputError(f"plant '{plant_kind}' has no shipped profile: name one with --config")
    profile = load_profile(config or DEFAULT_PROFILE[plant_kind])
    return Experiment(scn, profile, plant_kind)


def simulate(exp: Experiment, controller: str, progress: Progress | None = None) -> tuple[dict[str, Any], FlightRecord]:
    result = run_offline(exp.scenario, exp.profile, controller, exp.plant, progress)
    result_metrics = metrics.compute(result.record, exp.scenario, result.dt_s, result.wall_s)
    result_metrics["profile"] = exp.profile.name
    return result_metrics, result.record


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}"


def metrics_table(runs: Sequence[dict[str, Any]]) -> str:
    """A markdown table: one row per controller and phase, then the transient."""
    lines = ["| controller | phase | pos max [m] | pos RMS [m] | att max [rad] | att RMS [rad] | thrust RMS [N] |",
             "|---|---|---|---|---|---|---|"]
    for run in runs:
        for name, ph in run["phases"].items():
            lines.append(f"| {run['controller']} | {name} [{ph['t0_s']:g}, {ph['t1_s']:g}) s | "
                         f"{_fmt(ph['pos_err_max_m'])} | {_fmt(ph['pos_err_rms_m'])} | {_fmt(ph['att_err_max_rad'])} | "
                         f"{_fmt(ph['att_err_rms_rad'])} | {_fmt(ph['thrust_rms_n'], 2)} |")
    lines += ["", "| controller | settling time [s] | overshoot [%] | settled | wall [s] |", "|---|---|---|---|---|"]
    for run in runs:
        tr = run["transient"]
        lines.append(f"| {run['controller']} | {_fmt(tr['settling_time_s'], 2)} | {_fmt(tr['overshoot_pct'], 1)} | "
                     f"{'yes' if tr['settled'] else 'no'} | {_fmt(run['wall_s'], 2)} |")
    return "\n".join(lines)


def estimates_table(run: dict[str, Any]) -> str:
    lines = ["| estimate | final | true | error |", "|---|---|---|---|"]
    for name, e in run["estimates"].items():
        final, true = e["final"], e["true"]
        err = f"{(final - true) / true * 100:+.0f} %" if final is not None and true else "-"
        lines.append(f"| {name} | {_fmt(final, 4)} | {_fmt(true, 4)} | {err} |")
    return "\n".join(lines)
