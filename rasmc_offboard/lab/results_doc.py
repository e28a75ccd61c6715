"""``make results``: ``docs/results.md``, the paper's claims beside our measurements, all regenerated.

One command (``python -m rasmc_offboard.lab.results_doc``) flies everything the document states, through
the same functions the named commands call: ``compare`` (``experiment.prepare``/``simulate``) on every
shipped scenario that can be flown offline, ``sitl`` (``run_sitl``, instances 83-84) on the two that
need the node and the bridge and (instances 85-86, two at a time) on the benchmark scenarios in every setpoint
mode, the disturbance-rejection sweep defined here, ``campaign``
(``campaign_cli.campaign_command``) and ``rasmc-offboard bench`` (in a process of its own, as a user runs
it: called in this one, which by then holds every earlier section's results, its lockstep SITL measured 6.8x
against 9.4-10.4x standalone on 2026-12-21, before ``8b2bddc``). Offline runs, campaigns and
lockstep SITL are deterministic (fixed seeds); realtime SITL and timings vary within their noise.
``--quick`` (small campaigns, quick bench) is for checking this generator, never for the committed doc.
``--only rotorpy`` regenerates the rotorpy section (``results_rotorpy``) alone, in the existing document;
``--only speed`` the speed section.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rasmc_offboard.core.controllers.factory import CONTROLLERS
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.scenario import (
    Disturbance,
    Initial,
    Scenario,
    Signal,
    Trajectory,
    load_scenario,
    shipped_scenarios,
)
from rasmc_offboard.lab import results_rotorpy
from rasmc_offboard.lab.campaign_cli import campaign_command, write_histograms
from rasmc_offboard.lab.experiment import metrics_table, prepare, simulate
from rasmc_offboard.lab.flight_record import FlightRecord
from rasmc_offboard.lab.offline import run_offline

COMMAND = "make results"
PROFILE_FOR = {"paper": "paper_tuned", "f450": "f450", "rotorpy": "rotorpy_hummingbird"}
TELEMETRY_INSTANCE, OVERRIDE_INSTANCE = 83, 84  # clear of the tests' ports (bench.py)
BRIDGE_INSTANCES = (85, 86)  # the bridge section's two parallel flights, also clear of them
BRIDGE_SCENARIOS = (("paper_helix", "paper", "paper_tuned"), ("motor_loss_30", "f450", "f450"),
                    ("wind_gust", "f450", "f450"), ("prototype_circle", "f450", "f450"))  # the benchmarks
BRIDGE_SETPOINTS = ("actuator", "attitude", "rates")
SWEEP_HZ = (0.2, 0.35, 0.6, 1.0, 1.5, 2.5, 4.0, 6.0, 10.0)
BASELINES = ("adrc", "lqr", "pid")
SWEEP_ACCEL = 1.0  # m/s^2 on x: the paper's d_i amplitude
SWEEPS = {"paper": "paper", "paper_tuned": "paper", "f450": "f450"}  # profile -> plant
DEFAULT_PROFILE_FOR = {"paper_helix": "paper_tuned", "motor_loss_30": "f450"}  # figure names as before
CAMPAIGNS = (("paper_helix", "paper", "paper_tuned", 200), ("paper_helix", "paper", "paper_tuned_noisy", 200),
             ("motor_loss_30", "f450", "f450", 200))  # the 200 draws, seed 0
HALF_POWER = 1.0 / math.sqrt(2.0)


@dataclass
class Setup:
    """One ``compare`` run: every controller on one scenario, plant and profile."""

    scenario: str
    plant: str
    config: str
    runs: list[dict[str, Any]] = field(default_factory=list)
    records: list[FlightRecord] = field(default_factory=list)

    @property
    def command(self) -> str:
        return f"rasmc-offboard compare --scenario {self.scenario} --plant {self.plant} --config {self.config}"

    def run(self, controller: str) -> dict[str, Any]:
        return next(r for r in self.runs if r["controller"] == controller)

    def fly(self) -> Setup:
        exp = prepare(self.scenario, self.plant, self.config)
        for name in CONTROLLERS:
            result, record = simulate(exp, name)
            self.runs.append(result)
            self.records.append(record)
        return self


def sitl_only(scenario: Scenario) -> bool:
    """Link dropouts and the pilot's mode switch are events of the bridge and node, not of the offline runner."""
    return bool(scenario.link.telemetry_dropouts) or scenario.pilot_switch is not None


# --- the disturbance-rejection sweep --------------------------------------------------------------

def rejection(plant: str, config: str, controller: str, frequency_hz: float) -> float:
    """|S(f)|: hovering at 2 m, ``d_x = A sin(2 pi f t)`` from 1 s; the x error's first harmonic over the
    last three periods, over what the same acceleration does to a free mass (``A / w^2``)."""
    w = 2.0 * math.pi * frequency_hz
    duration = 3.0 + 6.0 / frequency_hz
    scn = Scenario(name="rejection_sweep", duration_s=duration, plant=plant,  # type: ignore[arg-type]
                   trajectory=Trajectory(kind="hover", center_m=(0.0, 0.0, 2.0)),
                   initial=Initial(position_m=(0.0, 0.0, 2.0)),
                   disturbances=[Disturbance(start_s=1.0, signal=Signal(amplitude=SWEEP_ACCEL,
                                                                        frequency_hz=frequency_hz), axes=("x",))])
    record = run_offline(scn, load_profile(config), controller, plant, estimates=False).record
    a = record.arrays()
    t, ex = a["t"], a["reference"][:, 0] - a["state"][:, 0]
    window = t >= duration - 3.0 / frequency_hz
    basis = np.column_stack([np.sin(w * t[window]), np.cos(w * t[window]), np.ones(window.sum())])
    coef, *_ = np.linalg.lstsq(basis, ex[window], rcond=None)
    return float(math.hypot(coef[0], coef[1]) * w * w / SWEEP_ACCEL)


def bandwidth(gains: Sequence[float]) -> float:
    """The lowest frequency where |S| reaches 1/sqrt(2), log-interpolated: 0 if it already does at the lowest
    frequency swept (no rejection there), infinity if it never does."""
    for i, g in enumerate(gains):
        if g >= HALF_POWER:
            if i == 0:
                return 0.0
            f0, f1, g0 = math.log(SWEEP_HZ[i - 1]), math.log(SWEEP_HZ[i]), math.log(gains[i - 1])
            return math.exp(f0 + (f1 - f0) * (math.log(HALF_POWER) - g0) / (math.log(g) - g0))
    return math.inf


def _bw(value: float) -> str:
    if value == 0.0:
        return f"< {SWEEP_HZ[0]:g} Hz"
    return f"> {SWEEP_HZ[-1]:g} Hz" if math.isinf(value) else f"{value:.2f} Hz"


def sweep(plant: str, config: str) -> dict[str, dict[str, Any]]:
    out = {}
    for name in CONTROLLERS:
        gains = [rejection(plant, config, name, f) for f in SWEEP_HZ]
        out[name] = {"gains": gains, "bandwidth_hz": bandwidth(gains)}
    return out


# --- SITL -----------------------------------------------------------------------------------------

def sitl_runs(scenario: str, realtime: bool, instance: int) -> list[dict[str, Any]]:
    from rasmc_offboard.lab.sitl import SitlOptions, run_sitl

    runs = []
    for name in CONTROLLERS:
        with tempfile.TemporaryDirectory() as tmp:
            result, _ = run_sitl(SitlOptions(scenario=scenario, controller=name, config="paper_tuned",
                                             instance=instance, realtime=realtime, out_dir=Path(tmp)))
        runs.append(result)
    return runs


def _bridge_flights(jobs: Sequence[tuple[str, str, str, str, str]], instance: int) -> list[dict[str, Any]]:
    """Lockstep flights over the bridge (PX4 personality), one after another on ``instance``; a pool task."""
    from rasmc_offboard.lab.sitl import SitlOptions, run_sitl

    out = []
    for scenario, plant, config, setpoint, controller in jobs:
        with tempfile.TemporaryDirectory() as tmp:
            result, code = run_sitl(SitlOptions(scenario=scenario, controller=controller, plant=plant, config=config,
                                                instance=instance, setpoint=setpoint, out_dir=Path(tmp)))
        out.append({**result, "setpoint": setpoint, "exit_code": code})
    return out


def bridge_runs() -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Every benchmark scenario in every setpoint mode, every controller: one process per instance, each
    flying every n-th flight, so no two flights share an instance's ports."""
    jobs = [(scenario, plant, config, setpoint, name)
            for scenario, plant, config in BRIDGE_SCENARIOS for setpoint in BRIDGE_SETPOINTS for name in CONTROLLERS]
    n = len(BRIDGE_INSTANCES)
    with ProcessPoolExecutor(n) as pool:
        shares = [pool.submit(_bridge_flights, jobs[i::n], instance) for i, instance in enumerate(BRIDGE_INSTANCES)]
        flown = [share.result() for share in shares]
    out: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for k, (scenario, _, _, setpoint, _) in enumerate(jobs):  # back in the jobs' order
        out.setdefault((scenario, setpoint), []).append(flown[k % n][k // n])
    return out


def bridge_command(scenario: str, plant: str, config: str, setpoint: str) -> str:
    return (f"rasmc-offboard sitl --scenario {scenario} --plant {plant} --config {config} --setpoint {setpoint} "
            "--controller NAME")


def sitl_command(scenario: str, realtime: bool, instance: int) -> str:
    return (f"rasmc-offboard sitl --scenario {scenario} --controller NAME --config paper_tuned "
            f"{'--realtime ' if realtime else ''}--instance {instance}")


# --- formatting -----------------------------------------------------------------------------------

def _f(value: float | None, digits: int = 3, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}{unit}"


def _verdict(holds: bool) -> str:
    return "yes" if holds else "**no**"


def _worst_phase(run: dict[str, Any], phases: Sequence[str], key: str) -> float:
    values = [run["phases"][p][key] for p in phases if p in run["phases"]]
    return max(values) if values else math.nan


def altitude_error_max(record: FlightRecord, t0: float, t1: float) -> float:
    """Largest |z_ref - z| over ``[t0, t1)`` (the paper's motor-loss claim is about altitude alone)."""
    a = record.arrays()
    m = (a["t"] >= t0) & (a["t"] < t1)
    return float(np.abs(a["reference"][m, 2] - a["state"][m, 2]).max())


def estimates_within(run: dict[str, Any], tolerance: float = 0.10) -> tuple[int, int, str]:
    """How many of RASMC's estimates end within ``tolerance`` of the truth, of how many, and the worst one."""
    judged = [(name, (e["final"] - e["true"]) / e["true"]) for name, e in run["estimates"].items()
              if e["final"] is not None and e["true"]]
    worst = max(judged, key=lambda item: abs(item[1]))
    return sum(abs(err) <= tolerance for _, err in judged), len(judged), f"{worst[0]} {worst[1] * 100:+.0f} %"


@dataclass
class Measured:
    setups: dict[tuple[str, str, str], Setup]
    sweeps: dict[str, dict[str, dict[str, Any]]]
    sitl: dict[str, list[dict[str, Any]]]
    bridge: dict[tuple[str, str], list[dict[str, Any]]]  # (scenario, setpoint mode) -> one run per controller
    campaigns: list[tuple[str, dict[str, Any], str]]
    rotorpy: results_rotorpy.RotorpyResults
    bench: dict[str, Any]


Cell = tuple[str, bool]  # what we measured, and whether the claim holds there


def _summary(verdicts: Sequence[bool]) -> str:
    return "yes" if all(verdicts) else "**no**" if not any(verdicts) else "only in part"


def claims_section(m: Measured) -> list[str]:
    s = m.setups
    paper, tuned, f450 = (s[("paper_helix", "paper", "paper")], s[("paper_helix", "paper", "paper_tuned")],
                          s[("paper_helix", "f450", "f450")])
    motor, circle, gusts = (s[("motor_loss_30", "f450", "f450")], s[("prototype_circle", "f450", "f450")],
                            s[("wind_gust", "f450", "f450")])
    helix = (paper, tuned, f450)
    rows: list[tuple[str, list[Cell], list[Cell]]] = []  # claim, one cell per column, F450 extras

    def error_bound(key: str, limit: float, unit: str) -> Callable[[Setup], Cell]:
        def cell(setup: Setup) -> Cell:
            phases = ("fault",) if setup is motor else ("disturbance", "fault")
            value = _worst_phase(setup.run("rasmc"), phases, key)
            where = f"{setup.scenario} fault phase " if setup is motor else ""
            return f"{where}{_f(value, 3, ' ' + unit)}", value < limit
        return cell

    def transient(key: str, factor: float, unit: str) -> Callable[[Setup], Cell]:
        def cell(setup: Setup) -> Cell:
            r, a, q = (setup.run(c)["transient"] for c in ("rasmc", "adrc", "lqr"))
            holds = r[key] is not None and r[key] <= factor * min(a[key], q[key])
            if key == "settling_time_s":
                holds = holds and bool(r["settled"])
            return (f"RASMC {_f(r[key], 2, unit)}{'' if r['settled'] else ' (not settled)'}, "
                    f"ADRC {_f(a[key], 2, unit)}, LQR {_f(q[key], 2, unit)}"), holds
        return cell

    def estimates(setup: Setup) -> Cell:
        ok, n, worst = estimates_within(setup.run("rasmc"))
        return f"{setup.scenario}: {ok} of {n} within 10 % (worst {worst})", ok == n

    def rejection_bandwidth(setup: Setup) -> Cell:
        bw = {c: m.sweeps[setup.config][c]["bandwidth_hz"] for c in ("rasmc", "adrc", "lqr")}
        text = f"RASMC {_bw(bw['rasmc'])}, ADRC {_bw(bw['adrc'])}, LQR {_bw(bw['lqr'])}"
        return text, bw["rasmc"] >= 3.0 * max(bw["adrc"], bw["lqr"]) > 0.0

    def better(setup: Setup) -> Cell:
        ours = setup.run("rasmc")["phases"]
        wins = [p for p in ours if ours[p]["pos_err_rms_m"]
                < min(setup.run(c)["phases"][p]["pos_err_rms_m"] for c in ("adrc", "lqr"))]
        return f"{setup.scenario}: lower RMS than both in {len(wins)} of {len(ours)} phases", len(wins) == len(ours)

    def ft_better(setup: Setup) -> Cell:
        wins, _, phases = ft_phase_wins(setup.runs)
        return f"{setup.scenario}: {ft_verdict(setup.runs)}", wins == phases

    def per_column(label: str, cell: Callable[[Setup], Cell], extras: Sequence[Setup] = ()) -> None:
        rows.append((label, [cell(x) for x in helix], [cell(x) for x in extras]))

    per_column("position error < 0.05 m under disturbance + faults (max over those phases)",
               error_bound("pos_err_max_m", 0.05, "m"), (motor,))
    per_column("attitude error < 0.02 rad under disturbance + faults (max over those phases)",
               error_bound("att_err_max_rad", 0.02, "rad"), (motor,))
    per_column("settling time > 50 % shorter than ADRC and LQR (paper_helix)", transient("settling_time_s", 0.5, " s"))
    per_column("overshoot > 70 % smaller than ADRC and LQR (paper_helix)", transient("overshoot_pct", 0.3, " %"))
    per_column("drag and disturbance-bound estimates within +-10 % (end of run against the truth)", estimates,
               (motor,))
    per_column("disturbance rejection bandwidth 3x that of ADRC and LQR (sweep below)", rejection_bandwidth)
    per_column("RASMC tracks better than ADRC and LQR (position RMS, per phase)", better, (motor,))
    per_column("(not the paper's) FT-RASMC tracks better than ADRC, LQR and PID (position max and RMS, per phase)",
               ft_better, (motor, circle, gusts))

    value = circle.run("rasmc")["phases"]["tracking"]["pos_err_max_m"]
    no_wind = ("no wind model", True)
    rows.append(("circle r = 1 m, wind < 5 m/s: max deviation 0.15 m (prototype_circle, tracking phase)",
                 [no_wind, no_wind, (f"{value:.3f} m", value <= 0.15)], []))
    value = gusts.run("rasmc")["phases"]["gusts"]["pos_err_max_m"]
    rows.append(("wind > 5 m/s: 0.3 m oscillation (wind_gust, gusts phase, max error)",
                 [no_wind, no_wind, (f"{value:.3f} m", value <= 0.3)], []))
    fault = next(p for p in load_scenario("motor_loss_30").phases if p.name == "fault")
    value = altitude_error_max(motor.records[list(CONTROLLERS).index("rasmc")], fault.start_s, fault.end_s)
    no_motors = ("no motors", True)
    rows.append(("30 % motor loss: altitude error 0.22 m, under the 0.3 m safety threshold (motor_loss_30)",
                 [no_motors, no_motors, (f"max altitude error {value:.3f} m", value < 0.3)], []))

    lines = ["## The paper's claims against our runs", "",
             "Claims from the paper's abstract, Sec. 4.2 and Sec. 5 (`shared/docs/paper-math.md` section 6), "
             "measured on RASMC. Columns: paper_helix on the paper's plant with the paper's printed gains "
             f"(`{paper.command}`), on the paper's plant re-tuned (`{tuned.command}`), and on the F450 plant "
             f"(`{f450.command}`); F450 rows also from `{motor.command}`, `{circle.command}` and `{gusts.command}`. "
             "Bandwidths come from the sweep below. Each cell ends in whether the claim holds there.", "",
             "| claim (paper) | paper plant, paper's gains | paper plant, re-tuned | F450 plant | holds? |",
             "|---|---|---|---|---|"]
    for claim, cells, extras in rows:
        shown = [f"{text}: {_verdict(ok)}" if text not in ("no wind model", "no motors") else text
                 for text, ok in cells]
        if extras:
            shown[2] += "; " + "; ".join(f"{text}: {_verdict(ok)}" for text, ok in extras)
        judged = [ok for text, ok in [*cells, *extras] if text not in ("no wind model", "no motors")]
        lines.append(f"| {claim} | {' | '.join(shown)} | {_summary(judged)} |")
    lines += ["", "Where a cell says **no**, the claim does not hold for our implementation of the paper's laws there. "
              "The paper's gains column flies the paper as printed, with no actuator limits (the paper has none): "
              "RASMC tracks the helix. Under the 50 N m torque limit of `paper_limited` (next section) the same gains "
              "diverge: the 3.6 m start saturates the torque, and the slow attitude surface (c = 1.5, a = 2) does not "
              "recover (README, Results). On the F450 plant paper_helix's fault (2 sin(3 pi t) "
              "on every input: 2 N m of torque bias, about 8x the F450's yaw authority) downs every controller (next "
              "section), so its F450 cells are dominated by that phase. The paper's own Sec. 4.1 says its Lyapunov "
              "argument does not make the estimates converge to the true values; a disturbance bound's 'truth' is "
              "the largest lumped disturbance the plant applied.", ""]
    return lines


def comparison_section(m: Measured) -> list[str]:
    lines = ["## Four controllers on every shipped scenario", "",
             "Offline (controller and plant in one process, 1 kHz physics), each table made by the command above it. "
             "paper_helix is flown with the paper's printed gains twice, with no limits (`paper`, as the paper) and "
             "under this project's limits (`paper_limited`: there RASMC diverges); other scenarios on the paper plant "
             "use the re-tuned profile `paper_tuned` (which keeps `paper_limited`'s limits); F450 scenarios use "
             "`f450`.", ""]
    for setup in m.setups.values():
        lines += [f"### {setup.scenario}, {setup.plant} plant, profile {setup.config}", "", f"`{setup.command}`", "",
                  metrics_table(setup.runs), ""]
    lines += ["### SITL-only scenarios: telemetry_loss and pilot_override", "",
              "Their events (the telemetry link going silent, the pilot's mode switch) are the bridge's and the "
              "node's; the offline runner has neither, so these fly the node against the bridge over MAVLink. "
              "Telemetry loss runs in real time (the node's watchdog reads its own clock), the override in lockstep.",
              ""]
    for scenario, realtime, instance in (("telemetry_loss", True, TELEMETRY_INSTANCE),
                                         ("pilot_override", False, OVERRIDE_INSTANCE)):
        runs = m.sitl[scenario]
        lines += [f"#### {scenario}", "", f"`{sitl_command(scenario, realtime, instance)}` for each controller", "",
                  metrics_table(runs), "",
                  "| controller | outcome | failsafe | detection latency [s] | pilot override at [s] | vehicle at the "
                  "end |", "|---|---|---|---|---|---|"]
        for r in runs:
            fs, po, v = r["failsafe"], r["pilot_override"], r["vehicle_final"]
            lines.append(f"| {r['controller']} | {r['outcome']['reason']} | {fs['reason'] or '-'} | "
                         f"{_f(fs['detection_latency_s'], 3)} | {_f(po['t_s'], 2)} | {v['mode']}, "
                         f"{'armed' if v['armed'] else 'disarmed'}, {'landed' if v['landed'] else 'airborne'}, "
                         f"{'crashed' if v['crashed'] else 'not crashed'} |")
        lines.append("")
    return lines


TIE_M = 0.001  # position errors closer than this are the same (e.g. a start offset every controller inherits)


def ft_phase_wins(runs: Sequence[dict[str, Any]]) -> tuple[int, int, int]:
    """Over FT-RASMC's phases: in how many its position max and RMS are both below every baseline's (a
    missing or non-finite value, a crash, loses), in how many of the rest every value it does not beat is
    within ``TIE_M`` of the best baseline's, and how many phases there are."""
    def value(run: dict[str, Any], phase: str, key: str) -> float:
        v = run["phases"].get(phase, {}).get(key)
        return v if v is not None and math.isfinite(v) else math.inf

    ft = next(r for r in runs if r["controller"] == "ftrasmc")
    base = [r for r in runs if r["controller"] in BASELINES]
    wins = ties = 0
    for p in ft["phases"]:
        margins = [value(ft, p, k) - min(value(r, p, k) for r in base) for k in ("pos_err_max_m", "pos_err_rms_m")]
        if all(m < 0.0 for m in margins):
            wins += 1
        elif all(m < TIE_M for m in margins):
            ties += 1
    return wins, ties, len(ft["phases"])


def ft_verdict(runs: Sequence[dict[str, Any]]) -> str:
    """What ``ft_phase_wins`` found, as the predicate of a sentence about FT-RASMC."""
    wins, ties, phases = ft_phase_wins(runs)
    tied = f" (and within {TIE_M * 1000:.0f} mm of the best in {ties} more)" if ties else ""
    return f"lower max and RMS than every baseline in {wins} of {phases} phases{tied}"


def bridge_section(m: Measured) -> list[str]:
    lines = ["## Over the bridge, per setpoint mode", "",
             "The benchmark scenarios flown by the node against the built-in bridge (PX4 personality, lockstep, "
             "MAVLink on loopback): `actuator` sends torque and thrust (the bridge then announces PX4 1.13, the last "
             "to act on them), `attitude` and `rates` leave the attitude loop to the bridge's model of PX4's (lag "
             "and delay identified on real PX4 SIH, docs/real-sitl.md), so there only the position loops differ "
             "and each is fitted to that inner loop (README, Results). Each table is the command above it, once "
             "per controller.", ""]
    for (scenario, setpoint), runs in m.bridge.items():
        plant, config = next((p, c) for s, p, c in BRIDGE_SCENARIOS if s == scenario)
        outcomes = ", ".join(f"{r['controller']} {r['outcome']['reason']} ({r['outcome']['detail']})" for r in runs
                             if r["outcome"]["reason"] != "done")
        lines += [f"### {scenario}, {setpoint} setpoints", "", f"`{bridge_command(scenario, plant, config, setpoint)}`",
                  "", metrics_table(runs), "",
                  f"FT-RASMC {ft_verdict(runs)}." + (f" Not completed: {outcomes}." if outcomes else ""), ""]
    return lines


def sweep_section(m: Measured) -> list[str]:
    lines = ["## Disturbance rejection", "",
             f"Made by `python -m rasmc_offboard.lab.results_doc` (`rejection`): hover at 2 m, `d_x = {SWEEP_ACCEL:g} "
             "sin(2 pi f t)` m/s^2 from 1 s; |S(f)| is the x error's first harmonic over the last three periods "
             "divided by what the same acceleration does to a free mass (A / (2 pi f)^2). Small is good; the "
             "rejection bandwidth is where |S| first reaches 1/sqrt(2) (-3 dB), log-interpolated.", ""]
    for config, plant in SWEEPS.items():
        lines += [f"### {plant} plant, profile {config}", "",
                  "| controller | " + " | ".join(f"{f:g} Hz" for f in SWEEP_HZ) + " | bandwidth |",
                  "|---|" + "---|" * (len(SWEEP_HZ) + 1)]
        for name, row in m.sweeps[config].items():
            gains = " | ".join(f"{g:.3f}" for g in row["gains"])
            lines.append(f"| {name} | {gains} | {_bw(row['bandwidth_hz'])} |")
        lines.append("")
    return lines


def success_by(results: Sequence[dict[str, Any]], what: str, key: Callable[[dict[str, Any]], Any],
               unit: str = "") -> list[str]:
    """Success rate per controller for each value of one drawn factor (from the campaign's JSON)."""
    values = sorted({key(r) for r in results})
    lines = [f"| controller | {' | '.join(f'{what} {v}{unit}' for v in values)} |", "|---|" + "---|" * len(values)]
    for name in dict.fromkeys(r["controller"] for r in results):
        cells = []
        for v in values:
            runs = [r for r in results if r["controller"] == name and key(r) == v]
            cells.append(f"{sum(r['success'] for r in runs) / len(runs) * 100:.0f} % of {len(runs)}")
        lines.append(f"| {name} | {' | '.join(cells)} |")
    return lines


def campaign_section(m: Measured) -> list[str]:
    lines = ["## Campaigns", "",
             "Monte Carlo over fault time, target, kind and size, wind and gusts, mass / inertia / drag errors of the "
             "true plant, sensor noise and latency (ranges in `rasmc_offboard/lab/campaign.py`); every controller "
             "flies "
             "the same draws. Each block is the output of the command above it (wall time varies; nothing else does).",
             ""]
    for command, data, figure in m.campaigns:
        text = data["text"]
        body = text.split("\n\n", 1)[1] if text.startswith("Made by") else text
        lines += [f"### {data['scenario']} on the {data['plant']} plant, profile {data['profile']}", "",
                  f"`{command}`", "", body, "",
                  f"![max position error per run]({figure})", "",
                  "Success by the drawn latency and fault kind (same runs, from the command's `--json`):", ""]
        lines += [*success_by(data["results"], "latency", lambda r: round(r["draw"]["latency_ms"]), " ms"), ""]
        lines += [*success_by(data["results"], "fault", lambda r: r["draw"]["fault"]["kind"]), ""]
    return lines


def _campaign_wall(value: float | None, detail: dict[str, Any] | None) -> str:
    if value is None and detail:
        return f"({detail['runs']} runs: {detail['wall_s']:.1f} s)"
    return _f(value, 1, " s")


def _lockstep_flights(detail: dict[str, Any] | None) -> str:
    """`` (48.8 s in 4.9 s, the median of 9.9x / 9.2x / 9.5x; run_sitl alone 4.4 s, 11.2x)`` for a
    ``bench.sitl_lockstep`` detail."""
    if not detail:
        return ""
    each = " / ".join(f"{f['rtf']:.1f}x" for f in detail.get("flights", []))
    return (f" ({detail['sim_s']:.1f} s in {detail['whole_s']:.1f} s" + (f", the median of {each}" if each else "")
            + f"; `run_sitl` alone {detail['wall_s']:.1f} s, {detail['rtf_run_sitl']:.1f}x)")


def speed_section(b: dict[str, Any]) -> list[str]:
    d = b.get("details", {})
    machine = b["machine"]
    lines = ["## Speed", "",
             "`rasmc-offboard bench --json out/bench.json` (its own process; timings vary from run to run). "
             f"Machine: Python {machine['python']}, {machine['processor']}, {machine['cpus']} CPUs; the plants' "
             f"kernels {machine.get('kernels', 'numba jit')} (`sim_bridge/compiled.py`).", "",
             "| figure | value | what |", "|---|---|---|"]
    for name, us in (b["controller_step_us"] or {}).items():
        lines.append(f"| controller_step_us.{name} | {us:.1f} us | one position + attitude step |")
    for name, us in (b["plant_step_us"] or {}).items():
        lines.append(f"| plant_step_us.{name} | {_f(us, 2)} us | one 1 kHz RK4 physics step |")
    latency = b["latency_ms"] or {}
    rows = [("offline_rtf", _f(b["offline_rtf"], 1, "x"), "paper_helix offline, simulated / wall seconds"),
            ("sitl_lockstep_rtf", _f(b["sitl_lockstep_rtf"], 1, "x"),
             "paper_helix via `sitl` in lockstep: bridge sim time / wall time of the whole command, "
             "process start to exit"
             + _lockstep_flights(d.get("sitl_lockstep"))),
            ("sitl_lockstep_rtf_f450", _f(b.get("sitl_lockstep_rtf_f450"), 1, "x"),
             "motor_loss_30 on the F450 plant, the same way" + _lockstep_flights(d.get("sitl_lockstep_f450"))),
            ("latency_ms", f"p50 {_f(latency.get('p50'), 3)}, p99 {_f(latency.get('p99'), 3)} ms",
             "node: telemetry in to setpoint out, realtime SITL of paper_helix flown by FT-RASMC"),
            ("campaign_1000_wall_s", _campaign_wall(b["campaign_1000_wall_s"], d.get("campaign")),
             "1000 runs of paper_helix, RASMC, a process per core"),
            ("campaign_1000_vectorised_wall_s", _campaign_wall(b["campaign_1000_vectorised_wall_s"],
                                                               d.get("vectorised")),
             "the same 1000 draws, paper plant + RASMC vectorised in NumPy, one process"),
            ("node_peak_rss_mb", _f(b["node_peak_rss_mb"], 1, " MiB"), "peak RSS of `rasmc-offboard fly --auto` "
             f"through a {d.get('memory', {}).get('flight_s', 60):.0f} s realtime flight")]
    bridge = b.get("bridge")
    if bridge:
        jitter = ", ".join(f"{k} p50 {v['p50']} p99 {v['p99']}" for k, v in bridge["telemetry_jitter_ms"].items())
        rows += [("bridge.step_cost_us", f"{bridge['step_cost_us']:.1f} us", "bridge loop per physics step"),
                 ("bridge.telemetry_jitter_ms", jitter, "realtime telemetry interval error"),
                 ("bridge.lockstep_paper_helix.rtf", f"{bridge['lockstep_paper_helix']['rtf']}x",
                  "reference client in lockstep at 50 Hz")]
    lines += [f"| {a} | {v} | {w} |" for a, v, w in rows]
    walls = {"processes": b["campaign_1000_wall_s"], "vectorised": b["campaign_1000_vectorised_wall_s"]}
    verdicts = [f"{how} {wall:.1f} s: {'met' if wall <= 120.0 else '**not met**'}"
                for how, wall in walls.items() if wall is not None]
    lines += ["", "The issue's target, 1,000 runs of paper_helix within 120 s on this machine: "
              + ("; ".join(verdicts) if verdicts else "not measured (quick or skipped)") + ".", ""]
    return lines


def measure(quick: bool, figures: Path) -> Measured:
    from rasmc_offboard.cli import build_parser

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    wanted = [("paper_helix", "paper", "paper"), ("paper_helix", "paper", "paper_limited"),
              ("paper_helix", "paper", "paper_tuned"), ("paper_helix", "f450", "f450")]
    for name in shipped_scenarios():
        scn = load_scenario(name)
        if not sitl_only(scn) and (name, scn.plant, PROFILE_FOR[scn.plant]) not in wanted:
            wanted.append((name, scn.plant, PROFILE_FOR[scn.plant]))
    setups = {}
    for key in wanted:
        log(f"results: compare {' '.join(key)}")
        setups[key] = Setup(*key).fly()
    sweeps = {}
    for config, plant in SWEEPS.items():
        log(f"results: rejection sweep, {plant} plant, profile {config}")
        sweeps[config] = sweep(plant, config)
    sitl = {}
    for scenario, realtime, instance in (("telemetry_loss", True, TELEMETRY_INSTANCE),
                                         ("pilot_override", False, OVERRIDE_INSTANCE)):
        log(f"results: sitl {scenario}")
        sitl[scenario] = sitl_runs(scenario, realtime, instance)
    log("results: every benchmark scenario over the bridge, per setpoint mode")
    bridge = bridge_runs()
    campaigns = []
    figures.mkdir(parents=True, exist_ok=True)
    for scenario, plant, config, runs in CAMPAIGNS:
        runs = max(8, runs // 25) if quick else runs
        argv = ["campaign", "--scenario", scenario, "--plant", plant, "--config", config, "--runs", str(runs),
                "--seed", "0", "--controllers", *CONTROLLERS]
        command = "rasmc-offboard " + " ".join(argv)
        log(f"results: {command}")
        out = campaign_command(build_parser().parse_args(argv), command)
        name = scenario if config == DEFAULT_PROFILE_FOR.get(scenario) else f"{scenario}_{config}"
        path = write_histograms(out.data["results"], tuple(CONTROLLERS), figures / f"campaign_{name}.png", command)
        campaigns.append((command, {**out.data["campaign"], "text": out.text, "results": out.data["results"]},
                          f"{figures.name}/{path.name}"))
    rotorpy = results_rotorpy.measure(quick, log)
    return Measured(setups, sweeps, sitl, bridge, campaigns, rotorpy, measure_bench(quick, log))


def measure_bench(quick: bool, log: Callable[[str], None]) -> dict[str, Any]:
    """``rasmc-offboard bench --json`` in a process of its own (module docstring), its JSON."""
    log("results: rasmc-offboard bench" + (" --quick" if quick else ""))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.json"
        subprocess.run([sys.executable, "-m", "rasmc_offboard.cli", "bench", "--json", str(path),
                        *(["--quick"] if quick else [])], check=True, stdout=subprocess.DEVNULL)
        return json.loads(path.read_text())


def cpu_model() -> str:
    """The CPU the tables were made on, and whether it has AVX-512 (NumPy's SIMD maths differ with it)."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or platform.machine()
    model = next((line.split(":", 1)[1].strip() for line in info.splitlines() if line.startswith("model name")),
                 platform.machine())
    return f"{model}{', AVX-512' if ' avx512f' in info else ''}"


def render(m: Measured, quick: bool) -> str:
    lines = ["# Results", "",
             f"Regenerated by one command: `{COMMAND}` (`python -m rasmc_offboard.lab.results_doc`; about 20 minutes "
             "on "
             "2 cores). Every table names the command that produced it. Offline runs, campaigns and lockstep SITL are "
             "deterministic and come out the same on a rerun on the same machine; on another CPU the last bits of "
             "NumPy's vectorised maths can differ, which is enough to flip a chaotic draw (the motor_loss_30 "
             "campaign's FT-RASMC: 71.5 % on 2026-12-22's machine, 72.0 % on 2026-12-25's, the same code). "
             "Realtime SITL and the speed figures vary within their "
             f"noise. Python {platform.python_version()}, {cpu_model()}.", ""]
    if quick:
        lines += ["**QUICK RUN (`--quick`): small campaigns and a quick bench, for checking the generator. These are "
                  "not the numbers to commit.**", ""]
    lines += (claims_section(m) + comparison_section(m) + bridge_section(m) + sweep_section(m) + campaign_section(m)
              + results_rotorpy.section(m.rotorpy) + speed_section(m.bench))
    return "\n".join(lines).rstrip() + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rasmc_offboard.lab.results_doc",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/results.md", help="the document (figures go beside it, in results/)")
    parser.add_argument("--quick", action="store_true", help="small campaigns and a quick bench (not for committing)")
    parser.add_argument("--only", choices=("rotorpy", "speed"),
                        help="regenerate this one section of the existing document, in place")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if args.only == "rotorpy":
        measured_rotorpy = results_rotorpy.measure(args.quick, lambda line: print(line, file=sys.stderr, flush=True))
        out.write_text(results_rotorpy.replace_section(out.read_text(), results_rotorpy.section(measured_rotorpy)))
        print(f"wrote {out} (section {results_rotorpy.HEADING[3:]})")
        return 0
    if args.only == "speed":
        head = out.read_text().split("\n## Speed", 1)[0]
        speed = speed_section(measure_bench(args.quick, lambda line: print(line, file=sys.stderr, flush=True)))
        out.write_text(head.rstrip() + "\n\n" + "\n".join(speed).rstrip() + "\n")
        print(f"wrote {out} (section Speed)")
        return 0
    measured = measure(args.quick, out.parent / "results")
    out.write_text(render(measured, args.quick))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
