"""The ArduPilot personality: Copter mode numbers, GUIDED, and SET_ATTITUDE_TARGET thrust read as a
climb rate unless GUID_OPTIONS bit 3 is set; GUID_TIMEOUT levels the vehicle."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import frames
from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient, Tick

RATE_HZ = 50.0
GUIDED = 4


def test_ardupilot_guided_thrust_semantics(tmp_path: Path) -> None:
    instance = 9
    status = tmp_path / "status.json"
    args = ["--instance", str(instance), "--lockstep", "--no-gcs", "--autopilot", "ardupilot",
            "--status-json", str(status)]
    with BridgeProcess(args):
        c = LockstepClient(instance)
        try:
            hb = c.wait_heartbeat()
            assert (hb.autopilot, hb.custom_mode) == (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0)  # STABILIZE
            assert c.attach(RATE_HZ) == 0
            tick = c.next_tick()
            assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED) == 0
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
            assert c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0) == 0  # relative altitude
            yaw = tick.euler_ned[2]

            def attitude(t: Tick, thrust: float, roll: float = 0.0) -> None:
                c.answer_attitude(t, roll, 0.0, yaw, thrust)

            tick = c.fly(tick, 6.0, lambda t: c.answer_position(t, 0.0, 0.0, -3.0, yaw), RATE_HZ)
            assert c.mode() == GUIDED
            assert tick.position_ned[2] == pytest.approx(-3.0, abs=0.1)

            tick = c.fly(tick, 2.0, lambda t: attitude(t, 0.5), RATE_HZ)  # 0.5: hold altitude
            assert abs(tick.velocity_ned[2]) < 0.05
            tick = c.fly(tick, 2.0, lambda t: attitude(t, 0.75), RATE_HZ)  # climb at 0.5 * WPNAV_SPEED_UP
            assert tick.velocity_ned[2] == pytest.approx(-1.25, abs=0.1)
            tick = c.fly(tick, 2.0, lambda t: attitude(t, 0.25), RATE_HZ)  # descend at 0.5 * WPNAV_SPEED_DN
            assert tick.velocity_ned[2] == pytest.approx(0.75, abs=0.1)

            hover = c.param("MOT_THST_HOVER")
            assert c.set_param("GUID_OPTIONS", 8.0, mavlink.MAV_PARAM_TYPE_INT32) == 8.0  # cast, not bytewise
            tick = c.fly(tick, 1.0, lambda t: attitude(t, 0.5), RATE_HZ)
            before = tick.velocity_ned[2]
            tick = c.fly(tick, 1.0, lambda t: attitude(t, 0.5), RATE_HZ)  # real throttle above hover: accelerates
            assert tick.velocity_ned[2] < before - 0.5
            tick = c.fly(tick, 1.0, lambda t: attitude(t, hover), RATE_HZ)
            before = tick.velocity_ned[2]
            tick = c.fly(tick, 1.0, lambda t: attitude(t, hover), RATE_HZ)  # hover throttle: speed holds
            assert tick.velocity_ned[2] == pytest.approx(before, abs=0.15)  # only drag acts

            # Rejected: a non-unit quaternion, some-but-not-all rate bits.
            q = [2.0, 0.0, 0.0, 0.0]
            c.mav.set_attitude_target_send(tick.time_boot_ms, 1, 1, 7, q, 0, 0, 0, 0.5)
            tick = c.next_tick()
            c.mav.set_attitude_target_send(tick.time_boot_ms, 1, 1, 1, list(frames.quat_from_euler(0, 0, yaw)),
                                           0, 0, 0, 0.5)
            tick = c.next_tick()

            # GUID_TIMEOUT (3 s): without a valid setpoint the vehicle levels out and holds.
            assert c.set_param("GUID_OPTIONS", 0.0, mavlink.MAV_PARAM_TYPE_INT32) == 0.0
            tick = c.fly(tick, 3.0, lambda t: attitude(t, 0.5), RATE_HZ)
            tick = c.fly(tick, 1.0, lambda t: attitude(t, 0.5, roll=0.15), RATE_HZ)
            assert tick.euler_ned[0] == pytest.approx(0.15, abs=0.02)
            tick = c.fly(tick, 2.0, lambda t: attitude(t, math.nan), RATE_HZ)
            assert tick.euler_ned[0] == pytest.approx(0.15, abs=0.02)  # still within the timeout
            tick = c.fly(tick, 2.0, lambda t: attitude(t, math.nan), RATE_HZ)
            assert abs(tick.euler_ned[0]) < 0.03 and abs(tick.velocity_ned[2]) < 0.3  # levelled, holding
            assert c.mode() == GUIDED
        finally:
            c.close()
    data = json.loads(status.read_text())
    assert data["setpoints_rejected"] >= 4 * RATE_HZ


def test_ardupilot_slews_rate_setpoints_at_its_acceleration_limits() -> None:
    """Real ArduCopter slews each body-rate setpoint at ATC_ACCEL_R/P/Y_MAX before its rate loop
    (``AC_AttitudeControl::input_rate_bf_roll_pitch_yaw_rads``); so does the bridge's ArduPilot."""
    from rasmc_offboard.core.types import BodyTorques, VehicleState
    from sim_bridge.attitude_shaping import ArduPilotShaping

    given: list[tuple[float, float, float]] = []

    class RateLoop:  # records the rate setpoints the shaping hands the bridge's rate loop
        def update_rates(self, t: float, st: VehicleState, p: float, q: float, r: float) -> BodyTorques:
            given.append((p, q, r))
            return BodyTorques()

    hz, accel = 250.0, (math.radians(1100.0), math.radians(1100.0), math.radians(270.0))  # ArduCopter's defaults
    shaping = ArduPilotShaping(hz)
    for i in range(100):
        shaping.rate_torques(i / hz, VehicleState(), (3.0, -3.0, 1.0), RateLoop(), (0.03, 0.03, 0.05), accel)
    roll, pitch, yaw = zip(*given, strict=True)
    assert roll[0] == pytest.approx(accel[0] / hz) and pitch[0] == pytest.approx(-accel[1] / hz)
    assert roll.index(3.0) == math.ceil(3.0 / (accel[0] / hz)) - 1  # at the limit, then held there
    assert yaw.index(1.0) == math.ceil(1.0 / (accel[2] / hz)) - 1
    assert shaping.accel[0] == 0.0  # the torque feed-forward ends with the slew


GUIDED_NOGPS = 20
WINDY = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "prototype_circle.yaml"  # 3 m/s + gusts


def test_after_its_guided_takeoff_ardupilot_holds_in_the_wind_until_a_setpoint_comes() -> None:
    """ArduCopter keeps its takeoff controller running in GUIDED once the climb is done (ModeGuided::takeoff_run:
    the altitude and no horizontal velocity) until a target arrives; GUIDED_NOGPS before one holds level only.
    The bridge used to level out in both, so an --auto flight began 8.4 m downwind at 2.3 m/s (transient max
    1.26 m on prototype_circle, 0.32 m now)."""
    instance = 349
    args = ["--instance", str(instance), "--lockstep", "--no-gcs", "--autopilot", "ardupilot", "--plant", "f450",
            "--scenario", str(WINDY), "--config", "f450"]
    with BridgeProcess(args):
        c = LockstepClient(instance)
        try:
            c.wait_heartbeat()
            assert c.attach(RATE_HZ) == 0

            def idle(t: Tick) -> None:  # the tick answered, no setpoint (docs/lockstep.md)
                c.mav.command_long_send(1, 1, mavlink.MAV_CMD_USER_1, 0, 2.0, t.time_boot_ms, 0, 0, 0, 0, 0)

            tick = c.next_tick()
            assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED) == 0
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
            assert c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.5) == 0
            start = tick.position_ned
            tick = c.fly(tick, 10.0, idle, RATE_HZ)  # the climb (about 2 s), then 8 s of hold in the wind
            assert c.mode() == GUIDED and tick.position_ned[2] == pytest.approx(start[2] - 2.5, abs=0.2)
            assert math.dist(tick.position_ned[:2], start[:2]) < 0.5, (start, tick.position_ned)
            assert math.hypot(*tick.velocity_ned[:2]) < 0.3
            held = tick.position_ned
            assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED_NOGPS) == 0
            tick = c.fly(tick, 3.0, idle, RATE_HZ)  # level: the wind carries it off
            assert c.mode() == GUIDED_NOGPS and math.dist(tick.position_ned[:2], held[:2]) > 1.0
        finally:
            c.close()
