"""``rasmc-offboard campaign``: options to a campaign, and its results to tables, histograms and JSON.

Kept apart from ``campaign.py`` so that what workers import stays free of argparse and matplotlib.
Printed (and written to ``--out DIR/campaign.md``): per controller the success rate with its 95 %
interval, failure counts and error percentiles, per phase the same percentiles, and the five worst runs
per controller with the command that reruns each alone. ``--out`` also gets ``max_error_hist.png``; with
``--only-run K``, the run's figures instead.
"""

from __future__ import annotations

import argparse
import math
import os
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rasmc_offboard.core.config import InputError
from rasmc_offboard.lab.campaign import (
    ERROR_MAX_M,
    GROUND_Z_M,
    TILT_MAX_RAD,
    CampaignSpec,
    draw_run,
    fly_run,
    run_campaign,
    summarise,
    worst,
)
from rasmc_offboard.lab.executors import RAY_REFUSAL
from rasmc_offboard.lab.experiment import metrics_table, prepare

CRITERION = (f"success = no crash (state finite, tilt <= {math.degrees(TILT_MAX_RAD):.0f} deg, z >= {GROUND_Z_M:g} m), "
             f"inside the profile's geofence, and max position error over the scenario's phases < {ERROR_MAX_M:g} m")


@dataclass
class CampaignOutput:
    text: str
    data: dict[str, Any]


def _m(value: float | None, digits: int = 3) -> str:
    """A metre figure; ``None`` in a percentile means the run there crashed."""
    return "crash" if value is None else f"{value:.{digits}f}"


def _rerun(args: argparse.Namespace, plant: str, controller: str, index: int) -> str:
    parts = ["rasmc-offboard", "campaign", "--scenario", args.scenario, "--plant", plant,
             *(["--config", args.config] if args.config else []), "--seed", str(args.seed), "--runs", str(args.runs),
             "--controller", controller, "--only-run", str(index)]
    return " ".join(shlex.quote(p) for p in parts)


def describe(draw: dict[str, Any]) -> str:
    """One line for a run's draw: fault, wind, model error, noise and latency."""
    f, w, m = draw["fault"], draw["wind"], draw["model"]
    if "effectiveness" in f:
        fault = f"loss to {f['effectiveness']:.2f}"
    elif "amplitude" in f:
        fault = f"oscillation {f['amplitude']:.2f} at {f['frequency_hz']:.2f} Hz"
    elif "bias" in f or "bias_n" in f:
        unit = "N" if "bias_n" in f or f["target"] == "thrust" else "N m"
        fault = f"bias {f.get('bias', f.get('bias_n')):+.2f} {unit}"
    else:
        fault = f["kind"]
    inertia = "/".join(f"{v:.2f}" for v in m["inertia_scale"])
    return (f"{f['target']} {fault} from {f['t_s']:.1f} s; wind {w['steady_mps']:.1f} m/s, "
            f"gust {w['gust_peak_mps']:.1f} m/s at {w['gust_start_s']:.1f} s; mass x{m['mass_scale']:.2f}, "
            f"inertia x{inertia}; noise x{draw['sensor_noise_scale']:.2f}, latency {draw['latency_ms']:.0f} ms")


def summary_tables(summary: dict[str, dict[str, Any]]) -> str:
    lines = ["| controller | runs | success | 95 % interval | crashed | outside geofence | error >= 0.3 m | "
             "max error p50 / p90 / p99 / worst [m] |", "|---|---|---|---|---|---|---|---|"]
    for name, s in summary.items():
        lo, hi = s["success_ci95"]
        e = s["max_error_m"]
        lines.append(f"| {name} | {s['runs']} | {s['success_rate'] * 100:.1f} % | {lo * 100:.1f}-{hi * 100:.1f} % | "
                     f"{s['crashed']} | {s['outside_geofence']} | {s['error_over_threshold']} | "
                     f"{_m(e['p50'])} / {_m(e['p90'])} / {_m(e['p99'])} / {_m(e['max'])} |")
    lines += ["", "| controller | phase | max error p50 / p90 / p99 [m] | RMS error p50 / p90 / p99 [m] |",
              "|---|---|---|---|"]
    for name, s in summary.items():
        for phase, ph in s["phases"].items():
            mx, rms = ph["pos_err_max_m"], ph["pos_err_rms_m"]
            lines.append(f"| {name} | {phase} | {_m(mx['p50'])} / {_m(mx['p90'])} / {_m(mx['p99'])} | "
                         f"{_m(rms['p50'])} / {_m(rms['p90'])} / {_m(rms['p99'])} |")
    return "\n".join(lines)


def worst_table(worst_runs: dict[str, list[dict[str, Any]]]) -> str:
    lines = ["| controller | run | max error [m] | outcome | draw | rerun alone |", "|---|---|---|---|---|---|"]
    for name, runs in worst_runs.items():
        for r in runs:
            outcome = r["crash"] or r["geofence"] or ("ok" if r["success"] else f"error >= {ERROR_MAX_M:g} m")
            lines.append(f"| {name} | {r['run']} | {_m(r['max_error_m'])} | {outcome} | {describe(r['draw'])} | "
                         f"`{r['command']}` |")
    return "\n".join(lines)


def write_histograms(results: list[dict[str, Any]], controllers: tuple[str, ...], path: Path, command: str) -> Path:
    """Max position error per run, overall and per phase, one step histogram per controller (log x)."""
    import numpy as np

    from rasmc_offboard.lab.figures import _pyplot, _save

    plt = _pyplot()
    phases = list(dict.fromkeys(p for r in results for p in r["phases"]))
    panels = [("all phases", lambda r: r["max_error_m"])]
    panels += [(p, lambda r, p=p: r["phases"].get(p, {}).get("pos_err_max_m")) for p in phases]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.6 * len(panels)), squeeze=False)
    bins = np.logspace(-3, 2, 51)
    for ax, (title, value) in zip(axes[:, 0], panels, strict=True):
        for name in controllers:
            runs = [r for r in results if r["controller"] == name]
            values = [v for r in runs if not r["crashed"] and (v := value(r)) is not None and math.isfinite(v)]
            crashed = sum(r["crashed"] for r in runs)
            ax.hist(np.clip(values, bins[0], bins[-1]), bins=bins, histtype="step", lw=1.2,
                    label=f"{name} ({crashed} of {len(runs)} crashed: not shown)" if crashed else name)
        ax.axvline(ERROR_MAX_M, color="k", ls="--", lw=1.0)
        ax.set_xscale("log")
        ax.set_title(f"max position error, {title}")
        ax.set_ylabel("runs")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel(f"max position error [m] (dashed: the {ERROR_MAX_M:g} m threshold)")
    return _save(fig, path, command)


def _spec(args: argparse.Namespace) -> tuple[CampaignSpec, str]:
    if args.runs < 1:
        raise InputError(f"--runs must be at least 1, got {args.runs}")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    if args.executor == "ray":
        raise InputError(RAY_REFUSAL)
    if args.scheduler and args.executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    if args.only_run is not None and not 0 <= args.only_run < args.runs:
        raise InputError(f"--only-run must be a run of this campaign: 0..{args.runs - 1}")
    exp = prepare(args.scenario, args.plant, args.config)
    spec = CampaignSpec(exp.scenario, exp.profile, exp.plant, args.seed, tuple(args.controllers or [args.controller]))
    draw_run(spec, 0)  # a profile that cannot build this plant fails here, once, not in every worker
    return spec, exp.plant


def campaign_command(args: argparse.Namespace, command: str) -> CampaignOutput:
    """Run what the options ask for; returns what to print and the JSON."""
    spec, plant = _spec(args)
    meta = {"command": command, "scenario": spec.scenario.name, "plant": plant, "profile": spec.profile.name,
            "seed": spec.seed, "runs": args.runs, "controllers": list(spec.controllers), "criterion": CRITERION,
            "phases": [{"name": p.name, "t0_s": p.start_s, "t1_s": p.end_s} for p in spec.scenario.phases]}
    head = (f"Made by: `{command}`\n\n{spec.scenario.name} on the {plant} plant, profile {spec.profile.name}, "
            f"seed {spec.seed}")
    if args.only_run is not None:
        return _only_run(args, spec, meta, head)
    from rasmc_offboard.core.progress import progress_bar

    workers = args.workers or os.cpu_count() or 1
    results, wall = run_campaign(spec, args.runs, executor=args.executor, workers=workers, scheduler=args.scheduler,
                                 progress=progress_bar(f"campaign {spec.scenario.name}"))
    summary = summarise(results, spec.controllers)
    worst_runs = {c: [{**r, "command": _rerun(args, plant, c, r["run"])} for r in worst(results, c)]
                  for c in spec.controllers}
    meta.update(executor=args.executor, workers=workers if not args.scheduler else None, wall_s=wall)
    where = f"{args.executor}, {'cluster ' + args.scheduler if args.scheduler else f'{workers} workers'}"
    text = (f"{head}, {args.runs} runs ({where}, {wall:.1f} s)\n\n{CRITERION}.\n\n{summary_tables(summary)}\n\n"
            f"Worst runs (largest max error; crashes first):\n\n{worst_table(worst_runs)}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "campaign.md").write_text(text + "\n")
        text += f"\n\nfigure: {write_histograms(results, spec.controllers, out / 'max_error_hist.png', command)}"
    keys = ("run", "max_error_m", "crashed", "crash", "geofence", "command")
    worst_json = {c: [{k: r[k] for k in keys} for r in runs] for c, runs in worst_runs.items()}
    return CampaignOutput(text, {"campaign": meta, "summary": summary, "worst": worst_json, "results": results})


def _only_run(args: argparse.Namespace, spec: CampaignSpec, meta: dict[str, Any], head: str) -> CampaignOutput:
    """Run K alone: its draw, each controller's metrics table and verdict, and with ``--out`` its figures."""
    index = args.only_run
    draw = draw_run(spec, index)
    flights = [fly_run(spec, index, c, draw, estimates=True) for c in spec.controllers]
    lines = [f"{head}, run {index} of {args.runs} alone (seed pair [{spec.seed}, {index}])", "",
             f"draw: {describe(draw.summary)}", "", CRITERION + "."]
    for f in flights:
        r = f.result
        outcome = r["crash"] or r["geofence"] or ("success" if r["success"] else f"error >= {ERROR_MAX_M:g} m")
        lines.append(f"- {r['controller']}: {outcome}; max error {_m(r['max_error_m'])} m")
    flown = [f for f in flights if f.metrics is not None]
    if flown:
        lines += ["", metrics_table([f.metrics for f in flown])]  # type: ignore[misc]
    if args.out and flown:
        from rasmc_offboard.lab.figures import write_figures

        lines += [f"figure: {p}" for p in write_figures([f.record for f in flown], args.out, meta["command"])]  # type: ignore[misc]
    meta["only_run"] = index
    return CampaignOutput("\n".join(lines), {"campaign": meta, "results": [f.result for f in flights]})
