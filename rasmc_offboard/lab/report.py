"""``rasmc-offboard report LOG --out DIR``: metrics, events and figures rebuilt from a flight log.

Works on a log cut short (SIGKILL, power loss): it reads every whole line and says so.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rasmc_offboard.lab import metrics
from rasmc_offboard.lab.fault_estimate_report import injected_motor_faults, motor_fault_estimates
from rasmc_offboard.lab.flight_record import FlightRecord
from rasmc_offboard.onboard.flight_log import LogContents, read_flight_log


def record_from_log(log: LogContents) -> FlightRecord:
    h = log.header
    rec = FlightRecord(h.get("scenario", "?"), h.get("controller", "?"), f"MAVLink ({h.get('autopilot', '?')})")
    for row in log.steps:
        if row.get("stopping"):
            continue  # braking to rest after the scenario: not part of what the metrics measure
        rec.t.append(row["t"])
        rec.state.append(tuple(row["state"]))
        rec.reference.append(tuple(row["ref"]))
        rec.attitude_cmd.append(tuple(row["cmd"]))
        rec.thrust_n.append(row["thrust_n"])
        rec.torques_nm.append(tuple(row["torques"]))
        for name, value in row.get("estimates", {}).items():
            rec.estimates.setdefault(name, []).append(value)
        if row.get("hover_thrust") is not None:
            rec.estimates.setdefault("hover_thrust", []).append(row["hover_thrust"])
    return rec


def build_report(path: str | Path) -> tuple[dict[str, Any], FlightRecord, LogContents]:
    log = read_flight_log(path)
    record = record_from_log(log)
    h = log.header
    phases = [(p["name"], p["start_s"], p["end_s"]) for p in h.get("phases", [])]
    result: dict[str, Any] = {"log": str(path), "truncated": log.truncated, "bad_lines": log.bad_lines,
                              "steps": len(log.steps)}
    if record.t:
        dt = (record.t[-1] - record.t[0]) / max(1, len(record.t) - 1)
        result.update(metrics.compute_phases(record, phases, h.get("first_event_s", float("inf")), dt, 0.0))
    result["events"] = [{k: v for k, v in e.items() if k != "kind"} for e in log.events if e.get("event") != "summary"]
    result["fault_events"] = [e for e in result["events"] if e.get("event", "").startswith("fault")]
    result["motor_faults"] = motor_fault_estimates(record, injected_motor_faults(log))
    return result, record, log
