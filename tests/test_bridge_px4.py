"""The PX4 personality against a real pymavlink client, in lockstep (deterministic, faster than real time).

Each test has its own ``--instance`` (its own ports), so the file runs in parallel with the others.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient, Tick

HOLD, OFFBOARD, POSCTL, LAND = 50593792, 393216, 196608, 100925440
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
RATE_HZ = 50.0
TICKS_PER_S = int(RATE_HZ)


@contextmanager
def lockstep_bridge(instance: int, tmp_path: Path, *extra: str) -> Iterator[tuple[LockstepClient, Path]]:
    status = tmp_path / f"status{instance}.json"
    # a generous lockstep timeout: on a loaded 2-core CI machine a 0.5 s stall must not advance time
    args = ["--instance", str(instance), "--lockstep", "--lockstep-timeout", "5", "--no-gcs", "--status-json",
            str(status), *extra]
    with BridgeProcess(args) as bridge:
        client = LockstepClient(instance)
        try:
            yield client, status
        finally:
            client.close()
    assert bridge.summary, bridge.output  # stopped cleanly and said so


def fly(c: LockstepClient, tick: Tick, seconds: float, answer) -> Tick:
    return c.fly(tick, seconds, answer, RATE_HZ)


def takeoff(c: LockstepClient) -> Tick:
    return c.takeoff(RATE_HZ)


def enter_offboard(c: LockstepClient, tick: Tick, answer) -> Tick:
    tick = fly(c, tick, 1.2, answer)  # a fresh setpoint is PX4's entry rule; a longer stream does no harm
    tick = c.next_tick()
    assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == ACCEPTED
    return c.fly_until_mode(tick, OFFBOARD, answer, RATE_HZ)  # PX4's next 1 Hz HEARTBEAT shows it


def test_signs_agree_with_px4(tmp_path: Path) -> None:
    with lockstep_bridge(1, tmp_path) as (c, _):
        tick = takeoff(c)
        hover = c.param("MPC_THR_HOVER")

        def level(t: Tick) -> None:
            c.answer_attitude(t, 0.0, 0.0, 0.0, hover)

        tick = enter_offboard(c, tick, level)
        start = tick
        tick = fly(c, tick, 3.0, level)  # hover at MPC_THR_HOVER holds altitude
        assert tick.position_ned[2] == pytest.approx(start.position_ned[2], abs=0.05)
        assert abs(tick.velocity_ned[2]) < 0.02
        assert abs(tick.euler_ned[2]) < 1e-3  # facing north: PX4 yaw 0

        before = tick
        tick = fly(c, tick, 1.0, lambda t: c.answer_attitude(t, 0.1, 0.0, 0.0, hover))
        assert tick.euler_ned[0] == pytest.approx(0.1, abs=0.01)
        assert tick.velocity_ned[1] - before.velocity_ned[1] > 0.5  # +roll accelerates east
        assert abs(tick.velocity_ned[0] - before.velocity_ned[0]) < 0.05

        tick = fly(c, tick, 2.0, level)
        before = tick
        tick = fly(c, tick, 1.0, lambda t: c.answer_attitude(t, 0.0, 0.1, 0.0, hover))
        assert tick.euler_ned[1] == pytest.approx(0.1, abs=0.01)
        assert tick.velocity_ned[0] - before.velocity_ned[0] < -0.5  # +pitch accelerates south
        assert abs(tick.velocity_ned[1] - before.velocity_ned[1]) < 0.1

        tick = fly(c, tick, 1.0, lambda t: c.answer_attitude(t, 0.0, 0.0, 0.3, hover))
        assert tick.euler_ned[2] > 0.2  # +yaw turns clockwise seen from above (towards east)


def mode_acks(c: LockstepClient, custom_mode: int) -> list[int]:
    """DO_SET_MODE to ``custom_mode`` (main and sub mode from it): both of PX4's ACKs, in order."""
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    c.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, main, sub, 0, 0, 0, 0)
    return [c.reply(lambda m: m.get_type() == "COMMAND_ACK").result for _ in range(2)]


def refused_twice(c: LockstepClient) -> None:
    """Ask for OFFBOARD; PX4 answers a refusal ACCEPTED then TEMPORARILY_REJECTED, and the mode stays."""
    assert mode_acks(c, OFFBOARD) == [ACCEPTED, TEMPORARILY_REJECTED]
    assert c.mode() != OFFBOARD  # a mode change would have sent a HEARTBEAT before the ACK


def test_offboard_needs_a_fresh_setpoint_and_fails_safe(tmp_path: Path) -> None:
    with lockstep_bridge(2, tmp_path) as (c, status):
        c.wait_heartbeat()
        assert c.set_param("COM_OF_LOSS_T", 0.5) == pytest.approx(0.5)
        land = struct.unpack("<f", struct.pack("<i", 4))[0]  # PX4 sends INT32 bytewise
        assert c.set_param("COM_OBL_RC_ACT", land, mavlink.MAV_PARAM_TYPE_INT32) == land
        tick = takeoff(c)
        nan = math.nan

        def level(t: Tick) -> None:
            c.answer_attitude(t, 0.0, 0.0, 0.0, 0.39)

        # PX4's entry rule is freshness (the last valid setpoint younger than COM_OF_LOSS_T), not a
        # stream's length: invalid setpoints for longer than that leave nothing fresh, one valid one is enough.
        tick = fly(c, tick, 0.6, lambda t: c.answer_attitude(t, nan, 0.0, 0.0, nan))
        refused_twice(c)
        tick = c.next_tick()
        level(tick)
        tick = c.next_tick()
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == ACCEPTED
        tick = c.fly_until_mode(tick, OFFBOARD, level, RATE_HZ)
        tick = fly(c, tick, 0.2, level)
        last_valid = tick.time_boot_ms
        # Non-finite setpoints still answer the lockstep ticks but are no proof of life: the loss
        # failsafe fires COM_OF_LOSS_T after the last valid one, into COM_OBL_RC_ACT (4: Land).
        while c.mode() == OFFBOARD:
            c.answer_attitude(tick, nan, 0.0, 0.0, nan)
            tick = c.next_tick()
        assert c.mode() == LAND
        seen_after_s = (tick.time_boot_ms - last_valid) / 1000.0
        assert 0.5 <= seen_after_s <= 0.5 + 1.0 + 3.0 / RATE_HZ  # shown by PX4's next 1 Hz HEARTBEAT
    data = json.loads(status.read_text())
    assert data["setpoints_rejected"] >= 25 and data["vehicle"]["failsafes"] == 1
    (loss,) = [e for e in data["events"] if "offboard loss" in e]
    loss_after_s = float(loss.split()[0]) - last_valid / 1000.0
    assert 0.5 <= loss_after_s <= 0.5 + 3.0 / RATE_HZ, loss  # the failsafe itself: COM_OF_LOSS_T after it


def test_pilot_switch_and_offboard_requests_after_override(tmp_path: Path) -> None:
    scenario = tmp_path / "pilot.yaml"
    scenario.write_text("name: pilot\nduration_s: 30\ntrajectory: {kind: hover}\n"
                        "initial: {yaw_rad: 1.5707963}\npilot_switch: {t_s: 1.0, mode: POSCTL}\n")
    with lockstep_bridge(3, tmp_path, "--scenario", str(scenario)) as (c, status):
        tick = takeoff(c)
        tick = enter_offboard(c, tick, c.answer_hold)
        entered = tick.time_boot_ms
        while c.mode() == OFFBOARD:
            c.answer_hold(tick)
            tick = c.next_tick()
        assert c.mode() == POSCTL
        assert (tick.time_boot_ms - entered) / 1000.0 == pytest.approx(1.0, abs=0.1)
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == ACCEPTED  # PX4 lets it; the bridge counts it
        c.answer_hold(tick)
    vehicle = json.loads(status.read_text())["vehicle"]
    assert vehicle["pilot_override"] and vehicle["offboard_requests_after_override"] == 1


def test_failure_injection_is_gated_and_a_motor_off_crashes(tmp_path: Path) -> None:
    with lockstep_bridge(4, tmp_path) as (c, status):
        tick = takeoff(c)
        assert c.command(mavlink.MAV_CMD_INJECT_FAILURE, 101, 1, 1) == DENIED  # SYS_FAILURE_EN = 0
        one = struct.unpack("<f", struct.pack("<i", 1))[0]
        c.set_param("SYS_FAILURE_EN", one, mavlink.MAV_PARAM_TYPE_INT32)
        assert c.command(mavlink.MAV_CMD_INJECT_FAILURE, 0, 1, 0) == UNSUPPORTED  # gyro: not simulated
        assert c.command(mavlink.MAV_CMD_INJECT_FAILURE, 101, 5, 1) == UNSUPPORTED  # motor SLOW
        assert c.command(mavlink.MAV_CMD_INJECT_FAILURE, 101, 1, 1) == ACCEPTED
        for _ in range(5 * TICKS_PER_S):
            c.answer_hold(tick)
            tick = c.next_tick()
            if not c.armed():
                break
        assert not c.armed()  # a quad with a motor off loses attitude: PX4's failure detector ends it
    vehicle = json.loads(status.read_text())["vehicle"]
    assert vehicle["crashed"] and vehicle["motor_faults"] == {"1": "off"}


def test_protocol_details(tmp_path: Path) -> None:
    with lockstep_bridge(5, tmp_path) as (c, _):
        c.wait_heartbeat()
        hb = c.heartbeat
        assert (hb.type, hb.autopilot, hb.base_mode, hb.custom_mode) == (2, 12, 1, HOLD)
        assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
        assert c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 148) == ACCEPTED
        version = c.reply(lambda m: m.get_type() == "AUTOPILOT_VERSION")
        assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        assert c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 242) == ACCEPTED
        c.reply(lambda m: m.get_type() == "HOME_POSITION")
        assert c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000) == FAILED
        assert c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 105, 5000) == ACCEPTED  # HIGHRES_IMU at 200 Hz
        assert c.command(12345) == UNSUPPORTED
        c.mav.command_long_send(7, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        assert c.reply(lambda m: m.get_type() == "COMMAND_ACK").result == FAILED  # another system's command
        assert c.param("SYS_FAILURE_EN") == 0.0  # bytewise int 0
        c.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
        assert c.reply(lambda m: m.get_type() == "PARAM_ERROR").error == mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
        c.mav.param_request_list_send(1, 1)
        first = c.reply(lambda m: m.get_type() == "PARAM_VALUE")
        names = {first.param_id}
        while len(names) < first.param_count:
            names.add(c.reply(lambda m: m.get_type() == "PARAM_VALUE").param_id)
        assert {"COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER", "SYS_FAILURE_EN", "MIS_TAKEOFF_ALT"} <= names
        assert c.set_param("MPC_THR_HOVER", math.inf) == c.param("MPC_THR_HOVER")  # refused, value unchanged
        c.mav.timesync_send(0, 123456789)
        sync = c.reply(lambda m: m.get_type() == "TIMESYNC")
        assert sync.ts1 == 123456789 and sync.tc1 == 0  # sim time still 0: lockstep waits for an attach
        c.mav.ping_send(42, 7, 0, 0)
        ping = c.reply(lambda m: m.get_type() == "PING")
        assert (ping.time_usec, ping.seq, ping.target_system) == (42, 7, 255)

        assert c.attach(RATE_HZ) == ACCEPTED
        tick = c.next_tick()
        counts: dict[str, int] = {}
        for _ in range(TICKS_PER_S):  # one simulated second
            c.answer_hold(tick)
            while True:
                msg = c.recv()
                counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
                if msg.get_type() == "ATTITUDE":
                    break
            tick = c.tick_from(msg)
        assert counts["HIGHRES_IMU"] == pytest.approx(200, abs=2)
        assert counts["ATTITUDE_QUATERNION"] == pytest.approx(50, abs=2)
        assert counts["ATTITUDE"] == TICKS_PER_S  # only as lockstep ticks while attached
        assert counts.get("SYSTEM_TIME", 0) in (1, 2)
        assert c.command(mavlink.MAV_CMD_USER_1, 1, 333) == DENIED  # not a whole number of ms
        c.answer_hold(tick)


def test_hold_at_speed_brakes_to_where_px4_projects_the_stop(tmp_path: Path) -> None:
    """PX4's Hold loiters at the stop point ``Navigator::preproject_stop_point`` projects from the
    velocity (``v (v / (2 MPC_ACC_HOR) + 0.6 s)``), not where Hold was engaged, and flies there along a
    jerk-limited trajectory (``sim_bridge/px4_hold.py``): it brakes ahead and does not fly back. Real SIH
    from 2.53 m/s: 2.91 m (``docs/real-sitl.md``)."""
    with lockstep_bridge(373, tmp_path) as (c, _):
        tick = takeoff(c)
        ahead = lambda t: c.answer_position(t, t.position_ned[0] + 2.6, 0.0, -2.5)  # noqa: E731 - about 2.5 m/s north
        tick = enter_offboard(c, tick, ahead)
        tick = fly(c, tick, 5.0, ahead)  # as on SIH: 5 s of stream, then Hold
        tick = c.next_tick()
        engaged, speed = tick.position_ned[:2], math.hypot(*tick.velocity_ned[:2])
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 3) == ACCEPTED  # AUTO.LOITER
        north = []
        for _ in range(round(12 * RATE_HZ)):
            c.answer_hold(tick)
            tick = c.next_tick()
            north.append(tick.position_ned[0] - engaged[0])
        assert c.mode() == HOLD
    projected = speed * (speed / (2.0 * 3.0) + 0.6)
    travelled = north[-1]
    print(f"Hold from {speed:.2f} m/s: projected {projected:.2f} m, travelled {travelled:.2f} m, "
          f"max {max(north):.2f} m")
    assert 0.9 * projected <= travelled <= 1.3 * projected, (speed, projected, travelled)
    assert max(north) - travelled < 0.1, "it flew past the stop point and back"  # a step to it: 0.35 m
    assert math.hypot(*tick.velocity_ned[:2]) < 0.1


def test_a_torque_setpoint_acts_when_it_arrives_not_at_the_next_attitude_tick(tmp_path: Path) -> None:
    """PX4 1.13 mixes SET_ACTUATOR_CONTROL_TARGET as it arrives (``actuator_controls_0`` drives the mixer).
    Ticks of 5 ms against the bridge's 4 ms attitude loop: a thrust step answered at a tick 3 ms before
    that loop's next run changes the climb over the first tick as much as over the second (applied at
    the loop's next run instead, the first would get 2 of its 5 ms)."""
    rate_hz = 200.0
    with lockstep_bridge(375, tmp_path, "--px4-version", "1.13") as (c, _):
        tick = c.takeoff(rate_hz)
        hover = c.param("MPC_THR_HOVER")

        def thrust(value: float):
            return lambda t: c.mav.set_actuator_control_target_send(t.time_boot_ms * 1000, 0, 1, 1,
                                                                    [0.0, 0.0, 0.0, value, 0.0, 0.0, 0.0, 0.0])

        tick = c.fly(tick, 1.2, thrust(hover), rate_hz)
        tick = c.next_tick()
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == ACCEPTED
        tick = c.fly_until_mode(tick, OFFBOARD, thrust(hover), rate_hz)
        tick = c.fly(tick, 0.3, thrust(hover), rate_hz)  # answered
        tick = c.next_tick()
        while tick.time_boot_ms % 4 != 1:
            thrust(hover)(tick)
            tick = c.next_tick()
        climb = [tick.velocity_ned[2]]
        for _ in range(2):
            thrust(hover + 0.2)(tick)
            tick = c.next_tick()
            climb.append(tick.velocity_ned[2])
        thrust(hover)(tick)
    first, second = climb[1] - climb[0], climb[2] - climb[1]
    assert second < -1e-3 and first == pytest.approx(second, rel=0.05), climb


TAKEOFF = 33816576  # AUTO.TAKEOFF


def _select(c: LockstepClient, tick: Tick, custom_mode: int, answer) -> tuple[list[int], Tick]:
    """``mode_acks``, and the tick whose HEARTBEAT shows the mode."""
    acks = mode_acks(c, custom_mode)
    return acks, c.fly_until_mode(tick, custom_mode, answer, RATE_HZ)


def _arm_and_climb_into_hold(c: LockstepClient, tick: Tick) -> Tick:
    """Arm in AUTO.TAKEOFF and answer with holds until PX4 has switched to Hold near the top of its takeoff
    and come to rest there: short of the takeoff's altitude, as real PX4 stops (``sim_bridge/px4_takeoff.py``)."""
    assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    return c.until_at_rest_in_hold(tick, RATE_HZ, timeout_s=15.0)


def stopped_short_of(tick: Tick, alt_m: float) -> bool:
    """Real SIH held 0.2-0.35 m below a 2.5 m takeoff; the bridge's PX4 0.15 m."""
    return 0.05 < alt_m + tick.position_ned[2] < 0.45


def test_disarmed_px4_takes_any_mode_and_checks_it_when_arming(tmp_path: Path) -> None:
    """PX4 >= 1.14 (``UserModeIntention.cpp``), as real SIH did: disarmed, OFFBOARD with no stream and LAND are
    taken (each DO_SET_MODE acknowledged twice, ACCEPTED both times) but arming in them is refused in PX4's
    words; armed in AUTO.TAKEOFF the vehicle takes off towards MIS_TAKEOFF_ALT and holds just short of it;
    landed by AUTO.LAND and disarmed, it is back in Hold."""
    nan = math.nan
    with lockstep_bridge(380, tmp_path) as (c, _):
        assert c.attach(RATE_HZ) == ACCEPTED
        tick = c.next_tick()
        no_stream = lambda t: c.answer_attitude(t, nan, 0.0, 0.0, nan)  # noqa: E731 - answers, proves nothing
        tick = fly(c, tick, 0.5, no_stream)
        assert c.prearm_ok() is True  # in Hold, as booted
        for mode in (OFFBOARD, LAND):
            acks, tick = _select(c, tick, mode, no_stream)
            assert acks == [ACCEPTED, ACCEPTED] and c.mode() == mode
            tick = fly(c, tick, 0.5, no_stream)  # SYS_STATUS at 5 Hz
            assert c.prearm_ok() is False  # real SIH cleared it in AUTO.LAND (tests_real_sitl/test_px4.py)
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == TEMPORARILY_REJECTED
            tick = fly(c, tick, 0.1, no_stream)  # the STATUSTEXT goes out with the next tick's telemetry
            assert c.statustext[-1] == "Arming denied: Resolve system health failures first"
            assert not c.armed()
        acks, tick = _select(c, tick, TAKEOFF, no_stream)
        assert acks == [ACCEPTED, ACCEPTED] and not c.armed()
        tick = fly(c, tick, 0.5, no_stream)
        assert c.prearm_ok() is True
        tick = _arm_and_climb_into_hold(c, tick)
        assert c.mode() == HOLD and c.armed()
        assert stopped_short_of(tick, c.param("MIS_TAKEOFF_ALT")), tick.position_ned
        assert "Using default takeoff altitude: 2.5 m" in c.statustext
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 6) == ACCEPTED  # AUTO.LAND, then disarmed on the ground
        for _ in range(round(20 * RATE_HZ)):
            c.answer_hold(tick)
            tick = c.next_tick()
            if not c.armed():
                break
        tick = fly(c, tick, 1.1, c.answer_hold)  # the next 1 Hz HEARTBEAT
        assert not c.armed() and c.mode() == HOLD  # not LAND, which prevents arming: the last mode that can arm


def test_px4_1_13_refuses_offboard_with_no_stream_even_disarmed(tmp_path: Path) -> None:
    """Before UserModeIntention (PX4 <= 1.13) the OFFBOARD check ran whatever the arming state."""
    with lockstep_bridge(386, tmp_path, "--px4-version", "1.13") as (c, _):
        c.wait_heartbeat()
        refused_twice(c)


def test_a_nav_takeoff_while_disarmed_waits_for_arming(tmp_path: Path) -> None:
    """PX4 >= 1.14 takes NAV_TAKEOFF disarmed (one ACK, Commander's; mode AUTO.TAKEOFF) and climbs once armed,
    saying "Using default takeoff altitude" then, not at the command, as real SIH did
    (``tests_real_sitl/test_px4.py``, NAV_TAKEOFF)."""
    nan = math.nan
    with lockstep_bridge(387, tmp_path) as (c, _):
        assert c.attach(RATE_HZ) == ACCEPTED
        tick = c.next_tick()
        assert c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan) == ACCEPTED
        tick = c.fly_until_mode(tick, TAKEOFF, c.answer_hold, RATE_HZ)
        tick = fly(c, tick, 2.0, c.answer_hold)
        assert not c.armed() and tick.position_ned[2] == pytest.approx(0.0, abs=0.01)  # nothing until armed
        assert not any("takeoff altitude" in text for text in c.statustext), c.statustext  # real SIH: said at arming
        tick = _arm_and_climb_into_hold(c, tick)
        assert c.mode() == HOLD and stopped_short_of(tick, 2.5), tick.position_ned
        assert "Using default takeoff altitude: 2.5 m" in c.statustext
