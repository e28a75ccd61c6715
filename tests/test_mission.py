"""The --auto mission's steps, the braking reference and the link's unknown-id count (pure logic)."""

from __future__ import annotations

import asyncio
import math
import socket
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core.types import Reference, VehicleState
from rasmc_offboard.onboard.autopilot_client import AutopilotClient
from rasmc_offboard.onboard.control_tick import stopping_reference
from rasmc_offboard.onboard.flight_log import FlightLog
from rasmc_offboard.onboard.link import MavlinkLink
from rasmc_offboard.onboard.mission import AutoTakeoff, auto_mission
from rasmc_offboard.onboard.telemetry import TelemetryFilter


class Sent:
    """Stands in for the link under AutopilotClient: records the COMMAND_LONGs it is asked to send."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None, 255, 191)
        self.commands: list[tuple[int, float, float, float]] = []

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.commands.append((msg.command, msg.param1, msg.param2, msg.param7))


def steps(autopilot: str, height: float) -> list[str]:
    async def build() -> list[str]:
        client = AutopilotClient(Sent(), autopilot, 1, 1)
        return [s.name for s in auto_mission(client, autopilot, height, lambda: 0.0, lambda: 0.0, lambda: 0.0).steps]
    return asyncio.run(build())


def test_mission_steps_per_autopilot_and_start_height() -> None:
    assert steps("px4", 0.0) == ["arm", "proof of life", "mode OFFBOARD"]
    assert steps("px4", 2.5) == ["arm", "home position", "takeoff to 2.5 m", "proof of life", "mode OFFBOARD"]
    assert steps("ardupilot", 0.0) == ["mode GUIDED_NOGPS", "arm"]
    assert steps("ardupilot", 2.5) == ["mode GUIDED", "arm", "takeoff to 2.5 m", "mode GUIDED_NOGPS"]


def test_a_mode_step_is_done_only_when_the_heartbeat_shows_it_and_fails_quoting_the_ack() -> None:
    async def run() -> tuple[list[str], str | None, int]:
        link = Sent()
        client = AutopilotClient(link, "px4", 1, 1)
        client.status.armed = True
        mission = auto_mission(client, "px4", 0.0, lambda: 0.0, lambda: 0.0, lambda: 1.0)
        done = [mission.tick(t / 50, client) for t in range(0, 50)]  # arm + proof of life confirm at once
        ack = mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_DO_SET_MODE, 0, 0, 0, 255, 191)
        client.handle(ack)  # ACCEPTED ... and the HEARTBEAT never shows OFFBOARD
        client.handle(mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_DO_SET_MODE, 1, 0, 0, 255, 191))
        for t in range(50, 400):
            mission.tick(t / 50, client)
        asks = sum(1 for c in link.commands if c[0] == mavlink.MAV_CMD_DO_SET_MODE)
        return [d for d in done if d], mission.failure, asks
    confirmed, failure, asks = asyncio.run(run())
    assert confirmed == ["arm", "proof of life"]
    assert failure == "mode OFFBOARD: not confirmed within 5 s (last COMMAND_ACK: TEMPORARILY_REJECTED)"
    assert asks == 5  # asked again every second while unconfirmed


def test_stopping_reference_is_continuous_and_comes_to_rest() -> None:
    end = Reference(1.0, 2.0, 3.0, 3.0, -1.0, 0.5, -2.0, 1.0, 0.0, psi=0.5)
    start = stopping_reference(end, 0.0, 1.0)
    assert (start.x, start.y, start.z, start.vx, start.vy, start.vz) == pytest.approx((1, 2, 3, 3, -1, 0.5))
    assert (start.ax, start.ay, start.az) == pytest.approx((-2.0, 1.0, 0.0))  # no step in acceleration
    later = stopping_reference(end, 12.0, 1.0)
    assert math.hypot(later.vx, later.vy, later.vz) < 1e-3 and later.psi == 0.5
    ds = 1e-4  # velocity is the derivative of position, acceleration of velocity
    a, b = stopping_reference(end, 1.0, 1.0), stopping_reference(end, 1.0 + ds, 1.0)
    assert (b.x - a.x) / ds == pytest.approx(a.vx, abs=1e-3) and (b.vx - a.vx) / ds == pytest.approx(a.ax, abs=1e-3)


def test_message_ids_outside_the_dialect_are_counted_apart_from_garbage() -> None:
    async def run():
        link = await MavlinkLink.open("udpin://127.0.0.1:14797")
        px4 = mavlink.MAVLink(None, 1, 1)
        beat = px4.heartbeat_encode(2, 12, 1, 0, 3).pack(px4)
        unknown = bytearray(beat)
        unknown[7:10] = (380).to_bytes(3, "little")  # an id pymavlink's common set lacks (PX4 sends 8, 380, 411)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            for frame in (bytes(unknown), b"\x00garbage\xfd\x01", beat):
                sock.sendto(frame, ("127.0.0.1", 14797))
        msg = await link.recv(2.0)
        await asyncio.sleep(0.05)
        await link.close()
        return msg, link.stats
    msg, stats = asyncio.run(run())
    assert msg.get_type() == "HEARTBEAT"
    assert stats.unknown_messages == 1 and stats.unknown_ids == {380: 1}
    assert stats.rejected_frames >= 1 and stats.frames_in == 1


@pytest.mark.parametrize(("autopilot", "height", "watched"), [
    ("px4", 2.5, ["arm", "home position", "takeoff to 2.5 m", "proof of life"]),
    ("px4", 0.0, ["arm", "proof of life"]),
    ("ardupilot", 2.5, ["mode GUIDED", "arm", "takeoff to 2.5 m"]),
    ("ardupilot", 0.0, []),  # GUIDED_NOGPS first, then armed in it: the node flies from the start
])
def test_the_autopilot_flies_itself_until_the_step_that_asks_for_the_nodes_mode(
        tmp_path: Path, autopilot: str, height: float, watched: list[str]) -> None:
    """What the node only watches in lockstep at the monitor rate (node.py: ``_match_tick_rate``)."""
    async def run() -> tuple[bool, list[str]]:
        log = FlightLog(tmp_path / "log.jsonl", {"scenario": "t"})
        client = AutopilotClient(Sent(), autopilot, 1, 1)
        takeoff = AutoTakeoff(client, autopilot, height, TelemetryFilter(), lambda: 0.0, log)
        before = takeoff.autopilot_flies  # waiting to be healthy: no mission yet
        takeoff.mission = auto_mission(client, autopilot, height, lambda: 0.0, lambda: 0.0, lambda: 0.0)
        flies = []
        while not takeoff.mission.finished:
            if takeoff.autopilot_flies:
                flies.append(takeoff.mission.current or "")
            takeoff.mission.index += 1
        assert not takeoff.autopilot_flies  # the mission is done: the node is in control
        log.close()
        return before, flies

    before, flies = asyncio.run(run())
    assert before and flies == watched


def test_auto_takeoff_refuses_a_vehicle_in_the_air_and_measures_the_ground_before_arming(tmp_path: Path) -> None:
    async def run() -> tuple[str | None, str | None, float | None, bool, list[tuple[int, float, float]]]:
        log = FlightLog(tmp_path / "log.jsonl", {"scenario": "t"})
        airborne = AutopilotClient(Sent(), "px4", 1, 1)
        airborne.status.armed, airborne.status.landed_state = True, 2  # armed, EXTENDED_SYS_STATE: in the air
        refused = AutoTakeoff(airborne, "px4", 2.5, TelemetryFilter(), lambda: 0.0, log).tick(0, VehicleState(z=7.0))
        link = Sent()
        ground = AutoTakeoff(AutopilotClient(link, "px4", 1, 1), "px4", 2.5, TelemetryFilter(), lambda: 0.0, log)
        started = ground.tick(0, VehicleState(z=0.3))
        log.close()
        return refused, started, ground.ground_z, ground.done or ground.taking_off, link.commands

    refused, started, ground_z, moving, sent = asyncio.run(run())
    assert refused is not None and refused.startswith("--auto starts on the ground") and "OFFBOARD" in refused
    assert started is None and ground_z == 0.3 and not moving
    assert sent == [(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0)]  # the first step asked


def statustext(severity: int, text: str, text_id: int = 0, seq: int = 0) -> mavlink.MAVLink_statustext_message:
    return mavlink.MAVLink_statustext_message(severity, text.encode(), text_id, seq)


def test_the_autopilots_texts_are_joined_from_chunks_and_told_to_the_node() -> None:
    async def run() -> tuple[list[tuple[int, str]], list[tuple[int, str]]]:
        client = AutopilotClient(Sent(), "px4", 1, 1)
        told: list[tuple[int, str]] = []
        client.on_text = lambda severity, text: told.append((severity, text))
        long = "Preflight Fail: " + "x" * 70  # 86 characters: two chunks of one id
        client.handle(statustext(2, long[:50], 7, 0))
        assert told == []  # a first chunk of 50: more to come
        client.handle(statustext(6, "Takeoff detected\t"))  # PX4's tab: also sent as an EVENT
        client.handle(statustext(2, long[50:], 7, 1))
        return told, list(client.status.texts)
    told, kept = asyncio.run(run())
    assert told == kept == [(6, "Takeoff detected"), (2, "Preflight Fail: " + "x" * 70)]


def test_a_step_that_fails_quotes_the_autopilots_latest_warning_since_it_was_sent() -> None:
    async def run() -> str | None:
        client = AutopilotClient(Sent(), "px4", 1, 1)
        client.handle(statustext(2, "Arming denied: an old refusal, before the mission"))
        mission = auto_mission(client, "px4", 0.0, lambda: 0.0, lambda: 0.0, lambda: 1.0)
        mission.tick(0.0, client)  # the arm step is sent
        client.handle(statustext(2, "Arming denied: Resolve system health failures first"))
        client.handle(statustext(6, "Home position set"))  # INFO: not a reason
        for t in range(1, 200):
            mission.tick(float(t), client)  # the armed state never comes
        return mission.failure
    failure = asyncio.run(run())
    assert failure is not None and failure.startswith("arm: not confirmed within 90 s")
    assert failure.endswith("; the autopilot said: 'Arming denied: Resolve system health failures first'")


@pytest.mark.parametrize("answered", [True, False])
def test_an_accepted_takeoff_is_not_sent_again_and_a_retry_asks_for_the_first_altitude(answered: bool) -> None:
    """Real PX4 SIH: the takeoff, sent again 5 s into its climb, went to a home that had moved 0.8 m
    down meanwhile. Accepted, it is sent once; unanswered, it is sent again at the same altitude."""
    async def run() -> list[float]:
        link = Sent()
        client = AutopilotClient(link, "px4", 1, 1)
        client.status.armed, client.status.home_altitude_m = True, 100.0
        mission = auto_mission(client, "px4", 2.5, lambda: 0.5, lambda: 0.4, lambda: 0.0)
        for t in range(0, 5):  # arm and home position confirm; the takeoff is sent
            mission.tick(t / 50, client)
        assert mission.current == "takeoff to 2.5 m"
        if answered:
            client.handle(mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 255, 191))
        client.status.home_altitude_m = 99.2  # PX4 moved its home mid-climb
        for t in range(5, 50 * 12):
            mission.tick(t / 50, client)
        return [c[3] for c in link.commands if c[0] == mavlink.MAV_CMD_NAV_TAKEOFF]
    asked = asyncio.run(run())
    assert asked == ([102.5] if answered else [102.5, 102.5, 102.5]), asked
