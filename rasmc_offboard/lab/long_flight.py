"""The 10-minute flight (issue 11): does any oscillation grow, do the adaptive estimates stay bounded?

``python -m rasmc_offboard.lab.long_flight [--minutes 10] [--controllers ...] [--sitl] [--out DIR]``
flies ``prototype_circle`` (F450, circle r = 1 m at 1 m/s, 3 m/s wind plus 0.6 m/s turbulence, sensor
noise) for ``minutes`` minutes, offline with every controller and, with ``--sitl``, FT-RASMC over the
bridge in lockstep with attitude and with rate setpoints, and writes ``long-flight.md`` (and a figure) to
``--out``.

Per minute (the first from 5 s, after the take-over transient): position and attitude error, max and
RMS. Two verdicts, each with its rule stated in the table:

- **growing oscillation**: the attitude-error RMS of the last three minutes is more than
  ``GROWTH_LIMIT`` times that of minutes 2-4 (the turbulence alone moves a minute's RMS by 10-20 %);
- **estimates bounded**: no adaptive estimate's largest magnitude in the last three minutes exceeds
  ``BOUND_GROWTH`` times its largest in minutes 2-4 (plus 5 % of its peak, for values near zero). A
  bound that ratchets up or an integrator that winds up fails; an observer that follows the
  turbulence wanders within its early range and passes. A bound held at its cap passes too: the
  table's first- and last-minute means show where each estimate sits.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rasmc_offboard.core.controllers.factory import CONTROLLERS
from rasmc_offboard.core.scenario import Phase, Scenario, load_scenario
from rasmc_offboard.lab import metrics
from rasmc_offboard.lab.experiment import Experiment, prepare
from rasmc_offboard.lab.flight_record import FlightRecord
from rasmc_offboard.lab.offline import run_offline

BASE_SCENARIO = "prototype_circle"
TRANSIENT_S = 5.0
GROWTH_LIMIT = 1.5
BOUND_GROWTH = 1.25
NEAR_ZERO = 0.05
COMMAND = "python -m rasmc_offboard.lab.long_flight"


def long_scenario(minutes: int) -> Scenario:
    """``prototype_circle`` flown for ``minutes`` minutes, one phase per minute."""
    base = load_scenario(BASE_SCENARIO)
    duration = 60.0 * minutes
    phases = [Phase(f"minute_{i + 1:02d}", TRANSIENT_S if i == 0 else 60.0 * i, 60.0 * (i + 1)) for i in range(minutes)]
    return dataclasses.replace(base, name=f"long_circle_{minutes}min", duration_s=duration, phases=phases,
                               description=f"{base.description} Flown for {minutes} minutes.")


def per_minute(record: FlightRecord, scenario: Scenario) -> list[dict[str, float]]:
    """Position and attitude error, max and RMS, in each minute."""
    arrays = record.arrays()
    t = arrays["t"]
    pos = metrics.position_error(record, arrays)
    att = metrics.attitude_error(record, arrays)
    rows = []
    for phase in scenario.phases:
        m = (t >= phase.start_s) & (t < phase.end_s)
        rows.append({"pos_max_m": float(pos[m].max()), "pos_rms_m": float(np.sqrt(np.mean(pos[m] ** 2))),
                     "att_max_rad": float(att[m].max()), "att_rms_rad": float(np.sqrt(np.mean(att[m] ** 2)))})
    return rows


def growth(minutes: list[dict[str, float]]) -> float:
    """Attitude-error RMS of the last three minutes over that of minutes 2-4."""
    early = np.mean([m["att_rms_rad"] for m in minutes[1:4]])
    late = np.mean([m["att_rms_rad"] for m in minutes[-3:]])
    return float(late / early)


def estimate_bounds(record: FlightRecord, scenario: Scenario) -> dict[str, dict[str, float]]:
    """Per estimate: its largest |value| in minutes 2-4, in the last three minutes and in the flight, its
    first- and last-minute means, and whether it stayed bounded (the module docstring's rule)."""
    t = np.asarray(record.t)
    phases = scenario.phases

    def window(v: np.ndarray, first: int, last: int) -> np.ndarray:
        return v[(t >= phases[first].start_s) & (t < phases[last].end_s)]

    out = {}
    for name, values in record.estimates.items():
        v = np.asarray(values, dtype=float)
        early, late, peak = (float(np.abs(window(v, 1, 3)).max()), float(np.abs(window(v, -3, -1)).max()),
                             float(np.abs(v).max()))
        out[name] = {"early_peak": early, "late_peak": late, "peak": peak,
                     "first_minute": float(window(v, 0, 0).mean()), "last_minute": float(window(v, -1, -1).mean()),
                     "bounded": late <= BOUND_GROWTH * early + NEAR_ZERO * peak,
                     # rose to its largest value and stays there: held by a cap, not by the law
                     "pinned": abs(float(window(v, -1, -1).mean())) >= 0.99 * peak > 0.0
                     and abs(float(window(v, 0, 0).mean())) < 0.9 * peak}
    return out


def fly_offline(exp: Experiment, controller: str) -> dict[str, Any]:
    result = run_offline(exp.scenario, exp.profile, controller, exp.plant)
    return summarise(controller, "offline", result.record, exp.scenario, result.wall_s)


def fly_sitl(scenario: Scenario, controller: str, instance: int, setpoint: str) -> dict[str, Any]:
    """The same flight over MAVLink: bridge in lockstep, the node with ``setpoint`` setpoints."""
    from rasmc_offboard.lab.report import build_report
    from rasmc_offboard.lab.sitl import SitlOptions, run_sitl

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{scenario.name}.yaml"
        path.write_text(yaml.safe_dump(scenario_dict(scenario), sort_keys=False))
        result, code = run_sitl(SitlOptions(scenario=str(path), controller=controller, plant="f450", config="f450",
                                            instance=instance, setpoint=setpoint, out_dir=Path(tmp)))
        outcome = result["outcome"]
        if outcome["reason"] != "done":  # the minutes after it have no samples to judge
            raise SystemExit(f"long flight: {controller} over the bridge, {setpoint} setpoints, ended at "
                             f"{outcome.get('t_s') or 0.0:.1f} s of {scenario.duration_s:g} s: {outcome['reason']}: "
                             f"{outcome.get('detail', '')} (exit {code})")
        _, record, _ = build_report(result["logs"]["flight_log"])
    summary = summarise(controller, f"sitl, {setpoint} setpoints", record, scenario, result["wall_s"])
    summary["outcome"] = result["outcome"]["reason"]
    summary["exit"] = code
    return summary


def scenario_dict(scenario: Scenario) -> dict[str, Any]:
    """The scenario as YAML data (what ``load_scenario`` reads back)."""
    data = dataclasses.asdict(scenario)
    return {k: v for k, v in data.items() if v is not None}


def summarise(controller: str, how: str, record: FlightRecord, scenario: Scenario, wall_s: float) -> dict[str, Any]:
    minutes = per_minute(record, scenario)
    bounds = estimate_bounds(record, scenario)
    g = growth(minutes)
    return {"controller": controller, "how": how, "minutes": minutes, "growth": g, "growing": g > GROWTH_LIMIT,
            "estimates": bounds, "bounded": all(b["bounded"] for b in bounds.values()),
            "wall_s": wall_s, "record": record}


def markdown(runs: Sequence[dict[str, Any]], minutes: int, command: str) -> str:
    lines = [f"# A {minutes}-minute flight", "",
             f"`{command}`. `prototype_circle` (F450: circle r = 1 m at 1 m/s, 3 m/s wind + 0.6 m/s turbulence, "
             f"sensor noise) for {minutes} minutes; profile `f450`. Offline unless the row says otherwise.", "",
             f"**Growing oscillation**: attitude-error RMS of the last three minutes over minutes 2-4 above "
             f"{GROWTH_LIMIT:g}. **Estimates bounded**: no adaptive estimate's largest magnitude in the last three "
             f"minutes above {BOUND_GROWTH:g} times its largest in minutes 2-4 (plus {NEAR_ZERO:.0%} of its peak).",
             "",
             "| controller | flown | pos RMS min 1 / 5 / last [m] | pos max, worst minute [m] | "
             "att RMS min 2-4 -> last 3 [rad] | growth | growing? | estimates bounded? | growing estimates | "
             "pinned at their largest (a cap) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        m = r["minutes"]
        early = np.mean([x["att_rms_rad"] for x in m[1:4]])
        late = np.mean([x["att_rms_rad"] for x in m[-3:]])
        drifting = ", ".join(f"{n} ({d['early_peak']:.3g} -> {d['late_peak']:.3g})" for n, d in r["estimates"].items()
                             if not d["bounded"])
        mid = m[min(4, len(m) - 1)]
        lines.append(f"| {r['controller']} | {r['how']} | {m[0]['pos_rms_m']:.3f} / {mid['pos_rms_m']:.3f} / "
                     f"{m[-1]['pos_rms_m']:.3f} | {max(x['pos_max_m'] for x in m):.3f} | {early:.3f} -> {late:.3f} | "
                     f"{r['growth']:.2f} | {'**yes**' if r['growing'] else 'no'} | "
                     f"{'yes' if r['bounded'] else '**no**'} | {drifting or '-'} | "
                     f"{', '.join(n for n, d in r['estimates'].items() if d['pinned']) or '-'} |")
    lines += ["", "Each estimate's first-minute and last-minute mean, and its largest magnitude:", ""]
    for r in runs:
        parts = ", ".join(f"{n} {d['first_minute']:.3g} -> {d['last_minute']:.3g} (peak {d['peak']:.3g})"
                          for n, d in r["estimates"].items())
        lines.append(f"- {r['controller']} ({r['how']}): {parts or 'none'}")
    return "\n".join(lines) + "\n"


def figure(runs: Sequence[dict[str, Any]], path: Path, command: str) -> Path:
    from rasmc_offboard.lab.figures import _pyplot, _save

    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for r in runs:
        x = np.arange(1, len(r["minutes"]) + 1)
        label = f"{r['controller']} ({r['how']})"
        axes[0].plot(x, [m["pos_rms_m"] for m in r["minutes"]], marker="o", lw=1.0, label=label)
        axes[1].plot(x, [m["att_rms_rad"] for m in r["minutes"]], marker="o", lw=1.0, label=label)
    axes[0].set_ylabel("position RMS [m]")
    axes[1].set_ylabel("attitude RMS [rad]")
    axes[1].set_xlabel("minute")
    axes[0].set_yscale("log")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].set_title("Error per minute: a growing oscillation shows as a rising line")
    return _save(fig, path, command)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=int, default=10)
    p.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    p.add_argument("--sitl", action="store_true",
                   help="also fly FT-RASMC over the bridge (lockstep, attitude and rates)")
    p.add_argument("--instance", type=int, default=88, help="SITL instance for --sitl")
    p.add_argument("--out", default="docs", help="long-flight.md and long-flight.png go here")
    args = p.parse_args(argv)
    if args.minutes < 6:
        p.error("--minutes: at least 6 (the verdicts compare minutes 2-4 with the last three)")
    command = " ".join([COMMAND, *(argv if argv is not None else sys.argv[1:])])
    scenario = long_scenario(args.minutes)
    exp = prepare(BASE_SCENARIO, "f450", "f450")
    exp = Experiment(scenario, exp.profile, exp.plant)
    runs = []
    for controller in args.controllers:
        print(f"long flight: {controller} offline ...", file=sys.stderr, flush=True)
        runs.append(fly_offline(exp, controller))
    for setpoint in ("attitude", "rates") if args.sitl else ():
        print(f"long flight: ftrasmc over the bridge, {setpoint} setpoints ...", file=sys.stderr, flush=True)
        runs.append(fly_sitl(scenario, "ftrasmc", args.instance, setpoint))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figure(runs, out / "long-flight.png", command)
    text = markdown(runs, args.minutes, command) + "\n![error per minute](long-flight.png)\n"
    (out / "long-flight.md").write_text(text)
    print(text)
    return 0 if all(not r["growing"] and r["bounded"] for r in runs if r["controller"] == "ftrasmc") else 1


if __name__ == "__main__":
    raise SystemExit(main())
