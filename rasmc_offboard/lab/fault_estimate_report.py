"""For ``report``: the controller's motor-effectiveness estimate (ftrasmc) beside the faults injected.

A flight log row carries ``eff_m1..eff_m4`` in its estimates when the controller estimates them
(``controllers/ftrasmc.py``). The injected faults come from the scenario's ``motor_faults`` (the
bridge injects them) and from the fault plan's ``fired`` events (PX4's motor_off / motor_wrong).
For each: which motor the estimate names (the lowest after the onset), how much it reads, and how
soon it was seen (first crossing of half the injected loss) and settled (within ``TOLERANCE`` of it
from then on).

Over MAVLink the node turns newtons into the autopilot's normalised thrust with its hover-thrust
estimate ``h`` (``onboard/hover_thrust.py``), which keeps learning in flight as PX4's own does. A
motor loss raises ``h``: the vehicle then gets ``h(t) / h_ref`` times the thrust the controller
commanded, and the controller's estimate reads ``eta_i h(t) / h_ref`` (a 30 % loss on motor 1 read
0.75 and the healthy motors 1.10). The estimate is reported against the thrust calibration before
the first fault: ``eta_i = eta_hat_i h_ref / h(t)``, ``h_ref`` the hover estimate just before it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rasmc_offboard.core.config import ConfigError, InputError
from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.lab.flight_record import FlightRecord
from rasmc_offboard.onboard.flight_log import LogContents

MOTORS = (1, 2, 3, 4)
TOLERANCE = 0.05  # effectiveness


def injected_motor_faults(log: LogContents) -> list[dict[str, Any]]:
    """``{motor, effectiveness (None if unknown), t_s, end_s, source}`` for each injected motor fault."""
    out: list[dict[str, Any]] = []
    name = log.header.get("scenario")
    if isinstance(name, str):
        try:
            scenario = load_scenario(name)
        except (ConfigError, InputError, OSError):
            scenario = None
        for f in scenario.motor_faults if scenario is not None else []:
            effectiveness = {"loss": f.effectiveness, "off": 0.0}.get(f.kind)
            out.append({"motor": f.motor, "effectiveness": effectiveness, "t_s": f.start_s, "end_s": f.end_s,
                        "source": f"scenario {name}: {f.kind}"})
    open_faults: dict[int, dict[str, Any]] = {}
    for e in log.events:
        if e.get("event") != "fault_plan" or e.get("motor") is None:
            continue
        if e.get("what") == "fired":
            effectiveness = 0.0 if e.get("fault") == "motor_off" else None
            open_faults[e["motor"]] = {"motor": e["motor"], "effectiveness": effectiveness, "t_s": e.get("t"),
                                       "end_s": None, "source": f"fault plan: {e.get('fault')}"}
            out.append(open_faults[e["motor"]])
        elif e.get("what") in ("ended", "stopped", "abort") and e["motor"] in open_faults:
            open_faults.pop(e["motor"])["end_s"] = e.get("t")
    return out


def motor_fault_estimates(record: FlightRecord, injected: list[dict[str, Any]]) -> dict[str, Any]:
    """The estimate's summary and, per injected fault, what it saw; empty without motor estimates."""
    if "eff_m1" not in record.estimates or not record.t:
        return {}
    t = np.asarray(record.t)
    eff = {m: np.asarray(record.estimates[f"eff_m{m}"]) * thrust_calibration(record, injected) for m in MOTORS}
    last = t >= t[-1] - 1.0
    out: dict[str, Any] = {"final": {f"m{m}": float(np.median(eff[m][last])) for m in MOTORS}, "faults": []}
    for fault in injected:
        start = fault["t_s"] if fault["t_s"] is not None else t[0]
        end = fault["end_s"] if fault["end_s"] is not None else np.inf
        window = (t >= start) & (t < end)
        if not window.any():
            continue
        named = min(MOTORS, key=lambda m: float(np.median(eff[m][window])))
        row: dict[str, Any] = {**fault, "named_motor": named,
                               "estimate": float(np.median(eff[fault["motor"]][window & (t >= t[window][-1] - 1.0)]))}
        expected = fault["effectiveness"]
        if expected is not None:
            seen = window & (eff[fault["motor"]] <= 1.0 - 0.5 * (1.0 - expected))
            row["seen_after_s"] = float(t[seen][0] - start) if seen.any() else None
            outside = np.nonzero(window & (np.abs(eff[fault["motor"]] - expected) > TOLERANCE))[0]
            settled_t = t[outside[-1] + 1] if outside.size and outside[-1] + 1 < len(t) else (
                None if outside.size else t[window][0])
            row["within_tolerance_after_s"] = float(settled_t - start) if settled_t is not None else None
        healthy = [m for m in MOTORS if m != fault["motor"]]
        row["healthy_min"] = float(min(eff[m][window].min() for m in healthy))
        out["faults"].append(row)
    return out


def thrust_calibration(record: FlightRecord, injected: list[dict[str, Any]]) -> np.ndarray | float:
    """``h_ref / h(t)``: how much of the commanded thrust the node's hover-thrust estimate took back
    since before the first fault (1.0 offline, where there is no such estimate)."""
    hover = record.estimates.get("hover_thrust")
    if not hover:
        return 1.0
    t, h = np.asarray(record.t), np.asarray(hover)
    onsets = [f["t_s"] for f in injected if f["t_s"] is not None]
    before = t < min(onsets) if onsets else np.zeros_like(t, dtype=bool)
    h_ref = float(h[before][-1]) if before.any() else float(h[0])
    return h_ref / h


def motor_fault_lines(summary: dict[str, Any]) -> list[str]:
    """What ``report`` prints."""
    if not summary:
        return []
    final = ", ".join(f"{k} {v:.2f}" for k, v in summary["final"].items())
    lines = [f"motor effectiveness estimate at the end: {final}"]
    for f in summary["faults"]:
        expected = "?" if f["effectiveness"] is None else f"{f['effectiveness']:.2f}"
        text = (f"injected ({f['source']}) motor {f['motor']} -> {expected} at t={f['t_s']:.2f} s: estimate names "
                f"motor {f['named_motor']}, reads {f['estimate']:.2f}")
        if f.get("seen_after_s") is not None:
            text += f", seen after {f['seen_after_s']:.2f} s"
        if f.get("within_tolerance_after_s") is not None:
            text += f", within {TOLERANCE} after {f['within_tolerance_after_s']:.2f} s"
        lines.append(text + f"; healthy motors at least {f['healthy_min']:.2f}")
    return lines
