"""Metric definitions on synthetic signals whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rasmc_offboard.core.scenario import Disturbance, Phase, Scenario, Trajectory
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState
from rasmc_offboard.lab import metrics
from rasmc_offboard.lab.flight_record import FlightRecord


def synthetic(error_x, att_err=lambda t: 0.0, duration: float = 10.0, dt: float = 0.005) -> FlightRecord:
    rec = FlightRecord("synthetic", "none", "none")
    for k in range(int(duration / dt) + 1):
        t = k * dt
        state = VehicleState(x=-error_x(t), phi=att_err(t), psi=0.1)
        rec.append(t, state, Reference(psi=0.1), AttitudeTarget(thrust_n=2.0, yaw=0.1 - 2 * math.pi),
                   BodyTorques(), {"kx": 0.5 * t})
    rec.truth = {"kx": 1.0}
    return rec


def scenario(event_s: float = 8.0) -> Scenario:
    return Scenario(name="s", duration_s=10.0, trajectory=Trajectory(kind="hover"),
                    phases=[Phase("a", 0.0, 4.0), Phase("b", 4.0, 10.0)],
                    disturbances=[Disturbance(start_s=event_s)])


def test_settling_time_of_an_exponential() -> None:
    # e = 3 exp(-t): threshold max(0.06, 0.05) = 0.06, crossed at t = ln(50)
    m = metrics.compute(synthetic(lambda t: 3.0 * math.exp(-t)), scenario(), 0.001, 0.0)
    assert m["transient"]["settling_time_s"] == pytest.approx(math.log(50.0), abs=0.006)
    assert m["transient"]["overshoot_pct"] == 0.0
    assert m["transient"]["settled"]


def test_overshoot_of_an_underdamped_response() -> None:
    zeta, wn = 0.3, 2.0
    wd = wn * math.sqrt(1 - zeta**2)
    phase = math.atan2(math.sqrt(1 - zeta**2), zeta)

    def err(t: float) -> float:  # error of a unit step response of a 2nd-order system
        return math.exp(-zeta * wn * t) * math.sin(wd * t + phase) / math.sqrt(1 - zeta**2)

    m = metrics.compute(synthetic(err), scenario(), 0.001, 0.0)
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert m["transient"]["overshoot_pct"] == pytest.approx(expected, rel=1e-3)


def test_never_settling_is_reported() -> None:
    m = metrics.compute(synthetic(lambda t: 1.0), scenario(), 0.001, 0.0)
    assert not m["transient"]["settled"]
    assert m["transient"]["settling_time_s"] == pytest.approx(8.0 - 0.005)


def test_phase_statistics_and_yaw_wrap() -> None:
    m = metrics.compute(synthetic(lambda t: 0.2 if t < 4 else 0.1, att_err=lambda t: 0.03 * math.sin(t)),
                        scenario(), 0.001, 1.5)
    a, b = m["phases"]["a"], m["phases"]["b"]
    assert a["pos_err_max_m"] == pytest.approx(0.2) and a["pos_err_rms_m"] == pytest.approx(0.2)
    assert b["pos_err_max_m"] == pytest.approx(0.1)
    # commanded yaw is 0.1 - 2 pi against 0.1 measured: zero error once wrapped; roll error dominates
    assert a["att_err_max_rad"] == pytest.approx(0.03, abs=1e-4)
    assert a["att_err_rms_rad"] == pytest.approx(0.03 * np.sqrt(np.mean(np.sin(np.arange(0, 4, 0.005)) ** 2)),
                                                 rel=1e-3)
    assert a["thrust_rms_n"] == pytest.approx(2.0)
    assert m["estimates"]["kx"] == {"final": pytest.approx(5.0), "true": 1.0}
    assert m["wall_s"] == 1.5
    assert set(m) >= {"scenario", "controller", "plant", "duration_s", "dt_s", "wall_s", "phases", "transient",
                      "estimates"}


def test_torque_rms_is_the_rms_of_the_commanded_torque_vector() -> None:
    """(3, 4, 0) N m in phase a: 5 N m; a 2 N m yaw sine in phase b: 2/sqrt(2) N m."""
    rec, dt = FlightRecord("synthetic", "none", "none"), 0.005
    for k in range(int(10.0 / dt) + 1):
        t = k * dt
        torques = BodyTorques(3.0, 4.0, 0.0) if t < 4.0 else BodyTorques(0.0, 0.0, 2.0 * math.sin(2 * math.pi * t))
        rec.append(t, VehicleState(), Reference(), AttitudeTarget(thrust_n=2.0), torques, {})
    m = metrics.compute(rec, scenario(), dt, 0.0)
    assert m["phases"]["a"]["torque_rms_nm"] == pytest.approx(5.0)
    assert m["phases"]["b"]["torque_rms_nm"] == pytest.approx(math.sqrt(2.0), rel=1e-3)
