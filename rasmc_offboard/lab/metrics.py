"""Metrics of one flight, with one definition for offline runs, SITL flights and flight logs.

- Position error: ``|p_d - p|`` (3-D, metres).
- Attitude error: per sample the largest of |roll|, |pitch|, |yaw| error against what the
  position loop commanded (before any command filter); yaw wrapped to [-pi, pi).
- Per phase ``[t0, t1)``: max and RMS of both errors, RMS of the commanded thrust.
- Settling time: from the start, the last time before the first disturbance or fault that
  ``|e_p|`` exceeds ``max(2 % of |e_p(0)|, 0.05 m)``; 0 when it never does.
- Overshoot: the largest excursion of the error vector past zero along the initial error
  direction (``-min(e . e0/|e0|)``), over the same window, in % of ``|e_p(0)|``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rasmc_offboard.core.scenario import Scenario
from rasmc_offboard.lab.flight_record import FlightRecord

SETTLE_FRACTION = 0.02
SETTLE_FLOOR_M = 0.05


def position_error(record: FlightRecord, arrays: dict[str, np.ndarray] | None = None) -> np.ndarray:
    a = arrays if arrays is not None else record.arrays()
    return np.linalg.norm(a["reference"][:, :3] - a["state"][:, :3], axis=1)


def attitude_error(record: FlightRecord, arrays: dict[str, np.ndarray] | None = None) -> np.ndarray:
    a = arrays if arrays is not None else record.arrays()
    diff = a["attitude_cmd"] - a["state"][:, 6:9]
    diff[:, 2] = (diff[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
    return np.abs(diff).max(axis=1)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else float("nan")


def _max(values: np.ndarray) -> float:
    return float(values.max()) if values.size else float("nan")


def transient(t: np.ndarray, error_vectors: np.ndarray, t_end: float) -> dict[str, Any]:
    """Settling time and overshoot of the error from rest (definitions in the module docstring)."""
    window = t < t_end
    t, errors = t[window], error_vectors[window]
    if t.size == 0:
        return {"settling_time_s": None, "overshoot_pct": None, "settled": False, "initial_error_m": None}
    e0 = float(np.linalg.norm(errors[0]))
    magnitude = np.linalg.norm(errors, axis=1)
    threshold = max(SETTLE_FRACTION * e0, SETTLE_FLOOR_M)
    outside = np.nonzero(magnitude > threshold)[0]
    settling = float(t[outside[-1]]) if outside.size else 0.0
    settled = not (outside.size and outside[-1] == t.size - 1)
    if e0 > 0.0:
        along = errors @ (errors[0] / e0)
        overshoot = max(0.0, -float(along.min())) / e0 * 100.0
    else:
        overshoot = 0.0
    return {"settling_time_s": settling, "overshoot_pct": overshoot, "settled": bool(settled),
            "settle_threshold_m": threshold, "initial_error_m": e0}


def compute(record: FlightRecord, scenario: Scenario, dt_s: float, wall_s: float) -> dict[str, Any]:
    """The metrics JSON of one run (keys as the README documents them)."""
    phases = [(p.name, p.start_s, p.end_s) for p in scenario.phases]
    return compute_phases(record, phases, scenario.first_event_s(), dt_s, wall_s)


def compute_phases(record: FlightRecord, phase_windows: list[tuple[str, float, float]], first_event_s: float,
                   dt_s: float, wall_s: float) -> dict[str, Any]:
    """``compute`` from the phase windows and the first event's time (all a flight log keeps)."""
    a = record.arrays()
    t = a["t"]
    e_pos = position_error(record, a)
    e_att = attitude_error(record, a)
    phases = {}
    for name, start_s, end_s in phase_windows:
        m = (t >= start_s) & (t < end_s)
        phases[name] = {
            "t0_s": start_s, "t1_s": end_s,
            "pos_err_max_m": _max(e_pos[m]), "pos_err_rms_m": _rms(e_pos[m]),
            "att_err_max_rad": _max(e_att[m]), "att_err_rms_rad": _rms(e_att[m]),
            "thrust_rms_n": _rms(a["thrust_n"][m]),
            "torque_rms_nm": _rms(np.linalg.norm(a["torques_nm"][m], axis=1)),
        }
    error_vectors = a["reference"][:, :3] - a["state"][:, :3]
    estimates = {name: {"final": float(values[-1]) if values else None, "true": record.truth.get(name)}
                 for name, values in record.estimates.items()}
    finite = bool(np.isfinite(a["state"]).all())
    return {
        "scenario": record.scenario, "controller": record.controller, "plant": record.plant,
        "duration_s": float(t[-1] - t[0]) if t.size else 0.0, "dt_s": dt_s, "wall_s": wall_s,
        "phases": phases,
        "transient": transient(t, error_vectors, first_event_s),
        "estimates": estimates,
        "overall": {"pos_err_max_m": _max(e_pos), "att_err_max_rad": _max(e_att), "finite": finite},
    }
