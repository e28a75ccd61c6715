"""The bridge's attitude response against the real autopilots' (traces in ``tests/data/real_sitl/``).

Each personality flies the same attitude steps as the recorded real SITL flight
(``scripts/record_real_sitl.py``: 0 -> +0.2 -> 0 -> -0.2 -> 0 rad on roll, then pitch, at hover
thrust, in GUIDED_NOGPS or OFFBOARD), measured by the same ``segment_steps``; the mean lag (to 50 %
of the step) and 10-90 % rise time per axis must be within 20 % of the real autopilot's.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge import px4_takeoff
from sim_bridge.attitude_shaping import segment_steps
from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient, Tick

DATA = Path(__file__).parent / "data" / "real_sitl"
TRACES = {"ardupilot": DATA / "arducopter.json", "px4": DATA / "px4_sih.json"}
RATE_HZ = 100.0  # the real autopilots' ATTITUDE rate in the traces
TOLERANCE = 0.20
GUIDED, GUIDED_NOGPS = 4, 20
PX4_OFFBOARD = 393216


def mean_response(segment: dict) -> tuple[float, float]:
    steps = segment_steps(segment)
    assert len(steps) == 4, steps
    return statistics.fmean(r.lag_s for *_, r in steps), statistics.fmean(r.rise_s for *_, r in steps)


def trace(autopilot: str) -> dict:
    path = TRACES[autopilot]
    if not path.exists():
        pytest.fail(f"{path} missing: record it with scripts/record_real_sitl.py (docs/real-sitl.md)")
    return json.loads(path.read_text())


def fly_steps(c: LockstepClient, tick: Tick, axis: str, step_rad: float, hold_s: float, hover: float) -> dict:
    """The recorder's step sequence, answered every tick; a segment in the recorder's format."""
    yaw = tick.euler_ned[2]
    segment: dict = {"axis": axis, "commands": [], "attitude": []}
    for value in (0.0, step_rad, 0.0, -step_rad, 0.0):
        roll, pitch = (value, 0.0) if axis == "roll" else (0.0, value)
        for _ in range(round((hold_s if value else 0.8 * hold_s) * RATE_HZ)):
            t = tick.time_boot_ms / 1000.0
            segment["attitude"].append([t, tick.time_boot_ms, *tick.euler_ned])
            segment["commands"].append([t, roll, pitch, hover])
            c.answer_attitude(tick, roll, pitch, yaw, hover)
            tick = c.next_tick()
    return segment


def start_ardupilot(c: LockstepClient) -> tuple[Tick, float]:
    assert c.attach(RATE_HZ) == 0
    tick = c.next_tick()
    assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED) == 0
    assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.5) == 0
    tick = c.fly(tick, 6.0, c.answer_hold, RATE_HZ)
    assert c.set_param("GUID_OPTIONS", 8.0, mavlink.MAV_PARAM_TYPE_INT32) == 8.0
    hover = c.param("MOT_THST_HOVER")
    yaw = tick.euler_ned[2]
    tick = c.fly(tick, 0.5, lambda t: c.answer_attitude(t, 0.0, 0.0, yaw, hover), RATE_HZ)
    assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED_NOGPS) == 0
    tick = c.fly(tick, 1.0, lambda t: c.answer_attitude(t, 0.0, 0.0, yaw, hover), RATE_HZ)
    assert c.mode() == GUIDED_NOGPS
    return tick, hover


def start_px4(c: LockstepClient) -> tuple[Tick, float]:
    tick = c.takeoff(RATE_HZ)
    hover = c.param("MPC_THR_HOVER")
    yaw = tick.euler_ned[2]
    tick = c.fly(tick, 1.2, lambda t: c.answer_attitude(t, 0.0, 0.0, yaw, hover), RATE_HZ)
    assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == 0
    tick = c.fly_until_mode(tick, PX4_OFFBOARD, lambda t: c.answer_attitude(t, 0.0, 0.0, yaw, hover), RATE_HZ)
    tick = c.fly(tick, 1.0, lambda t: c.answer_attitude(t, 0.0, 0.0, yaw, hover), RATE_HZ)
    return tick, hover


@pytest.mark.parametrize(("autopilot", "instance"), [("ardupilot", 138), ("px4", 139)])
def test_attitude_steps_match_the_real_autopilot(autopilot: str, instance: int) -> None:
    real = trace(autopilot)
    args = ["--instance", str(instance), "--lockstep", "--lockstep-timeout", "5", "--no-gcs", "--plant", "f450",
            "--autopilot", autopilot]
    flown = {}
    with BridgeProcess(args):
        c = LockstepClient(instance)
        try:
            tick, hover = (start_ardupilot if autopilot == "ardupilot" else start_px4)(c)
            for axis in ("roll", "pitch"):
                flown[axis] = fly_steps(c, tick, axis, real["step_rad"], 1.0, hover)
                tick = c.fly(c.next_tick(), 1.0, lambda t: c.answer_attitude(t, 0.0, 0.0, t.euler_ned[2], hover),
                             RATE_HZ)
        finally:
            c.close()
    compared = {}
    for axis in ("roll", "pitch"):
        real_lag, real_rise = mean_response(real["segments"][f"{axis}_steps"])
        lag, rise = mean_response(flown[axis])
        compared[f"{axis} lag"] = (round(lag, 3), round(real_lag, 3))
        compared[f"{axis} rise"] = (round(rise, 3), round(real_rise, 3))
    print(f"{autopilot} bridge vs real (s): {compared}")
    off = {k: v for k, v in compared.items() if abs(v[0] - v[1]) > TOLERANCE * v[1]}
    assert not off, f"bridge vs real (s), beyond {TOLERANCE:.0%}: {off}; all: {compared}"


def test_ardupilot_shaping_and_boost_follow_their_parameters() -> None:
    """ATC_INPUT_TC sets the response (0.05 s: a much shorter rise; the lag is then mostly the acceleration
    limit's); ATC_ANGLE_BOOST keeps a tilted hover throttle level."""
    instance = 193
    args = ["--instance", str(instance), "--lockstep", "--lockstep-timeout", "5", "--no-gcs", "--plant", "f450",
            "--autopilot", "ardupilot"]
    with BridgeProcess(args):
        c = LockstepClient(instance)
        try:
            tick, hover = start_ardupilot(c)
            responses = {}
            for tc in (0.15, 0.05):
                assert c.set_param("ATC_INPUT_TC", tc) == pytest.approx(tc)
                segment = fly_steps(c, tick, "roll", 0.2, 1.0, hover)
                responses[tc] = mean_response(segment)
                tick = c.fly(c.next_tick(), 1.0, lambda t: c.answer_attitude(t, 0.0, 0.0, t.euler_ned[2], hover),
                             RATE_HZ)
            climb = {}
            for boost in (1.0, 0.0):
                assert c.set_param("ATC_ANGLE_BOOST", boost, mavlink.MAV_PARAM_TYPE_INT32) == boost
                yaw = tick.euler_ned[2]
                tick = c.fly(tick, 1.5, lambda t, yaw=yaw: c.answer_attitude(t, 0.3, 0.0, yaw, hover), RATE_HZ)
                climb[boost] = tick.velocity_ned[2]  # NED: > 0 descends
                tick = c.fly(tick, 1.5, lambda t, yaw=yaw: c.answer_attitude(t, -0.3, 0.0, yaw, hover), RATE_HZ)
                tick = c.fly(tick, 2.0, lambda t: c.answer_attitude(t, 0.0, 0.0, t.euler_ned[2], hover), RATE_HZ)
        finally:
            c.close()
    (lag_slow, rise_slow), (lag_fast, rise_fast) = responses[0.15], responses[0.05]
    assert rise_fast < 0.6 * rise_slow and lag_fast < lag_slow - 0.01, responses
    assert abs(climb[1.0]) < 0.15 and climb[0.0] > 0.4, climb


@pytest.mark.parametrize(("autopilot", "instance"), [("px4", 371), ("ardupilot", 372)])
def test_a_mode_change_shows_when_each_autopilot_sends_its_heartbeat_and_starts_the_scenario_clock(
        autopilot: str, instance: int, tmp_path: Path) -> None:
    """ArduCopter sends a HEARTBEAT at once on a mode change (Copter::set_mode), so GUIDED shows at the next
    tick; PX4's HEARTBEAT is a constant 1 Hz stream (streams/HEARTBEAT.hpp; SIH showed OFFBOARD 0.5-0.7 s
    after the ACK), so OFFBOARD shows up to a second later. The scenario clock starts on the HEARTBEAT
    that shows the companion's mode."""
    status = tmp_path / "status.json"
    args = ["--instance", str(instance), "--lockstep", "--lockstep-timeout", "5", "--no-gcs", "--plant", "f450",
            "--autopilot", autopilot, "--status-json", str(status)]
    with BridgeProcess(args):
        c = LockstepClient(instance)
        try:
            if autopilot == "px4":
                tick = c.takeoff(RATE_HZ)
                hover, target = c.param("MPC_THR_HOVER"), PX4_OFFBOARD
                tick = c.fly(tick, 1.2, lambda t: c.answer_attitude(t, 0.0, 0.0, t.euler_ned[2], hover), RATE_HZ)
                tick = c.next_tick()
                asked_ms = tick.time_boot_ms
                assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == 0
            else:
                tick, hover = start_ardupilot(c)
                tick, target = c.next_tick(), GUIDED
                asked_ms = tick.time_boot_ms
                assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED) == 0
            level = lambda t: c.answer_attitude(t, 0.0, 0.0, t.euler_ned[2], hover)  # noqa: E731
            shown = c.fly_until_mode(tick, target, level, RATE_HZ)
            level(shown)
        finally:
            c.close()
    delay_ms = shown.time_boot_ms - asked_ms
    if autopilot == "px4":
        assert 10 < delay_ms <= 1010, (asked_ms, shown.time_boot_ms)  # the next beat of the 1 Hz stream
    else:
        assert delay_ms <= 10, (asked_ms, shown.time_boot_ms)  # the next tick
    if autopilot == "px4":
        events = json.loads(status.read_text())["events"]
        (origin,) = [e for e in events if "scenario time 0" in e]
        assert "first HEARTBEAT in the companion's mode" in origin
        assert 0 <= shown.time_boot_ms - round(float(origin.split()[0]) * 1000) <= 10, (origin, shown)


def test_px4_takeoff_climbs_as_sih_did_and_holds_short_of_its_altitude() -> None:
    """PX4's takeoff (``sim_bridge/px4_takeoff.py``) against SIH's recorded one: peak climb rate and
    lift-off to 90 % of the climb within 20 %, the climb within 10 %, no overshoot; Hold settles short of
    the 2.5 m as SIH's did (0.20-0.24 m), not at it. Before: 1.80 m/s, 1.24 s, 0.20 m of overshoot."""
    real = px4_takeoff.ClimbProfile.of([(r[0], -r[3], -r[6]) for r in trace("px4")["segments"]["takeoff"]["position"]])
    instance = 266
    with BridgeProcess(["--instance", str(instance), "--lockstep", "--lockstep-timeout", "5", "--no-gcs",
                        "--plant", "f450", "--autopilot", "px4"]):
        c = LockstepClient(instance)
        try:
            flown = c.climb_trace(50.0, 12.0)
            mode = c.mode()
        finally:
            c.close()
    bridge = px4_takeoff.ClimbProfile.of(flown)
    print(f"bridge {bridge}\nreal {real}")
    assert mode == 50593792  # AUTO.LOITER
    assert bridge.peak_rate_mps == pytest.approx(real.peak_rate_mps, rel=TOLERANCE)
    assert bridge.liftoff_to_90_s == pytest.approx(real.liftoff_to_90_s, rel=TOLERANCE)
    assert bridge.climb_m == pytest.approx(real.climb_m, rel=0.10)
    assert bridge.above_end_m < 0.05
    assert 0.1 < 2.5 - bridge.climb_m < 0.35
