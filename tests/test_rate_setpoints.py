"""Body-rate setpoints (``--setpoint rates``): the reduction of the torque law, and flights on both personalities."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink import mavutil

from rasmc_offboard.core.types import AttitudeTarget, VehicleState
from rasmc_offboard.lab.sitl import SitlOptions, run_sitl
from rasmc_offboard.onboard.flight_log import read_flight_log
from rasmc_offboard.onboard.rate_command import RateCommand


def test_rate_command_puts_the_error_on_the_sliding_surface() -> None:
    """Level, no command motion: p, q, r = c e, so e' = -c e (s = e' + c e = 0)."""
    rc = RateCommand((10.0, 8.0, 2.0), (3.84, 3.84, 3.49), 0.02)
    target = AttitudeTarget(10.0, 0.05, -0.02, 0.3)
    rc.new_target(target)
    rc.new_target(target)
    p, q, r = rc.body_rates(VehicleState(), target)
    assert (p, q, r) == pytest.approx((0.5, -0.16, 0.6))
    assert rc.body_rates(VehicleState(), AttitudeTarget(10.0, 1.0, 0.0, 0.0))[0] == pytest.approx(3.84)  # limited


def test_rate_command_feeds_forward_the_commands_own_rate() -> None:
    rc = RateCommand((10.0, 10.0, 2.0), (10.0, 10.0, 10.0), 0.02)
    for k in range(200):  # roll command ramping at 0.5 rad/s, tracked exactly
        rc.new_target(AttitudeTarget(10.0, 0.01 * k, 0.0, 0.0))
    state = VehicleState(phi=1.99)
    assert rc.body_rates(state, AttitudeTarget(10.0, 1.99, 0.0, 0.0))[0] == pytest.approx(0.5, rel=1e-3)


@pytest.mark.parametrize(("autopilot", "instance"), [("px4", 136), ("ardupilot", 137)])
def test_rates_fly_hover_on_both_personalities(tmp_path: Path, autopilot: str, instance: int) -> None:
    result, code = run_sitl(SitlOptions(scenario="motor_loss_30", config="f450", setpoint="rates", autopilot=autopilot,
                                        instance=instance, out_dir=tmp_path))
    assert code == 0 and result["outcome"]["reason"] == "done", result["outcome"]
    assert result["phases"]["nominal"]["pos_err_max_m"] < 0.15
    assert result["phases"]["fault"]["pos_err_max_m"] < 0.3
    conn = mavutil.mavlink_connection(result["logs"]["tlog"], dialect="common")
    sent = []
    while (msg := conn.recv_match(type="SET_ATTITUDE_TARGET")) is not None:
        if msg.get_srcComponent() == 191:
            sent.append(msg)
    assert sent and all(m.type_mask == 128 for m in sent)  # body rates + thrust, attitude ignored
    assert max(abs(m.body_roll_rate) for m in sent) > 0.01 and all(math.isfinite(m.body_pitch_rate) for m in sent)
    assert read_flight_log(result["logs"]["flight_log"]).header["setpoint"] == "rates"
