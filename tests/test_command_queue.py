"""Commands confirmed by ACK or by what the vehicle shows (``onboard/command_queue.py``), against a scripted
autopilot over real loopback MAVLink: ordering, retry, timeout, PX4's ACCEPTED-then-refused mode change."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator, Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import modes
from rasmc_offboard.onboard.autopilot_client import AutopilotClient
from rasmc_offboard.onboard.command_queue import CommandQueue, disarm, set_mode_confirmed, wait_for_touchdown
from rasmc_offboard.onboard.link import LinkClosed, MavlinkLink

INJECT = mavlink.MAV_CMD_INJECT_FAILURE
ARMED = modes.MAV_MODE_FLAG_SAFETY_ARMED
CUSTOM = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


class ScriptedAutopilot(asyncio.DatagramProtocol):
    """System 1 component 1 on a UDP socket: answers each COMMAND_LONG with what ``policy`` returns."""

    def __init__(self, policy: Callable[[Any, int], list[Any]]) -> None:
        self.policy = policy  # (the COMMAND_LONG, how many of its kind came before) -> replies
        self.mav = mavlink.MAVLink(None, 1, 1)
        self.parser = mavlink.MAVLink(None)
        self.received: list[tuple[float, Any]] = []  # (monotonic, COMMAND_LONG)
        self.sent: list[tuple[float, Any]] = []
        self.transport: Any = None
        self.peer: Any = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.peer = addr
        for msg in self.parser.parse_buffer(data) or []:
            if msg.get_type() != "COMMAND_LONG":
                continue
            seen = sum(1 for _, m in self.received if m.command == msg.command)
            self.received.append((time.monotonic(), msg))
            for reply in self.policy(msg, seen):
                self.send(reply)

    def send(self, msg: Any) -> None:
        assert self.transport is not None
        self.sent.append((time.monotonic(), msg))
        self.transport.sendto(msg.pack(self.mav), self.peer)

    def heartbeat(self, mode: str, armed: bool) -> Any:
        return mavlink.MAVLink_heartbeat_message(2, 12, CUSTOM | (ARMED if armed else 0), modes.PX4_MODES[mode], 4, 3)

    def commands(self, command: int) -> list[Any]:
        return [m for _, m in self.received if m.command == command]


def ack(msg: Any, result: int = mavlink.MAV_RESULT_ACCEPTED) -> Any:
    return mavlink.MAVLink_command_ack_message(msg.command, result, 0, 0, 255, 191)


@contextlib.asynccontextmanager
async def vehicle(policy: Callable[[Any, int], list[Any]]) -> AsyncIterator[tuple[AutopilotClient,
                                                                                  ScriptedAutopilot]]:
    """A client on a real link to the scripted autopilot, fed by a receive loop as the node's."""
    loop = asyncio.get_running_loop()
    transport, autopilot = await loop.create_datagram_endpoint(lambda: ScriptedAutopilot(policy),
                                                               local_addr=("127.0.0.1", 0))
    link = await MavlinkLink.open(f"udpout://127.0.0.1:{transport.get_extra_info('sockname')[1]}")
    client = AutopilotClient(link, "px4", 1, 1)

    async def receive() -> None:
        with contextlib.suppress(LinkClosed):
            while True:
                msg = await link.recv()
                if msg is not None:
                    client.handle(msg)

    receiver = asyncio.create_task(receive())
    link.send(link.mav.heartbeat_encode(18, 8, 0, 0, 4))  # so the autopilot learns where the node is
    for _ in range(100):
        if autopilot.peer is not None or autopilot.received:
            break
        await asyncio.sleep(0.01)
    try:
        yield client, autopilot
    finally:
        receiver.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await receiver
        await link.close()
        transport.close()


def test_queued_commands_go_out_in_order_one_at_a_time() -> None:
    async def run() -> tuple[list[Any], list[tuple[Any, int | None, str]], ScriptedAutopilot]:
        answers: list[tuple[Any, int | None, str]] = []
        async with vehicle(lambda msg, seen: []) as (client, autopilot):
            def answer_later(msg: Any, seen: int) -> list[Any]:
                asyncio.get_running_loop().call_later(0.05, autopilot.send, ack(msg))
                return []
            autopilot.policy = answer_later
            queue = CommandQueue(client, lambda tag, result, text: answers.append((tag, result, text)))
            runner = asyncio.create_task(queue.run())
            for k in range(3):
                queue.put(f"fault {k}", INJECT, float(k), 0.0, 0.0)
            assert await queue.drain(2.0)
            runner.cancel()
            return autopilot.commands(INJECT), answers, autopilot

    sent, answers, autopilot = asyncio.run(run())
    assert [m.param1 for m in sent] == [0.0, 1.0, 2.0]
    assert answers == [("fault 0", 0, "ACCEPTED"), ("fault 1", 0, "ACCEPTED"), ("fault 2", 0, "ACCEPTED")]
    arrived = [t for t, m in autopilot.received if m.command == INJECT]
    acked = [t for t, m in autopilot.sent if m.get_type() == "COMMAND_ACK"]
    assert all(arrived[k + 1] >= acked[k] for k in range(2))  # the next only after the last one's ACK


def test_a_lost_command_is_sent_again_and_a_refusal_is_reported() -> None:
    async def run() -> tuple[list[tuple[Any, int | None, str]], int]:
        answers: list[tuple[Any, int | None, str]] = []

        def lose_the_first(msg: Any, seen: int) -> list[Any]:
            if seen == 0:
                return []
            return [ack(msg, mavlink.MAV_RESULT_DENIED if msg.param1 == 9.0 else mavlink.MAV_RESULT_ACCEPTED)]

        async with vehicle(lose_the_first) as (client, autopilot):
            queue = CommandQueue(client, lambda tag, result, text: answers.append((tag, result, text)))
            runner = asyncio.create_task(queue.run())
            queue.put("inject", INJECT, 1.0, 0.0, 0.0)
            queue.put("refused", INJECT, 9.0, 0.0, 0.0)
            assert await queue.drain(3.0)
            runner.cancel()
            return answers, len(autopilot.commands(INJECT))

    answers, copies = asyncio.run(run())
    assert answers == [("inject", 0, "ACCEPTED"), ("refused", 2, "DENIED")]
    assert copies == 3  # the first one twice (lost, then answered)


def test_a_command_never_answered_times_out_and_the_queue_moves_on() -> None:
    async def run() -> tuple[list[tuple[Any, int | None, str]], bool]:
        answers: list[tuple[Any, int | None, str]] = []
        async with vehicle(lambda msg, seen: [] if msg.param1 == 1.0 else [ack(msg)]) as (client, _):
            queue = CommandQueue(client, lambda tag, result, text: answers.append((tag, result, text)))
            runner = asyncio.create_task(queue.run())
            queue.put("silent", INJECT, 1.0, 0.0, 0.0)
            queue.put("next", INJECT, 2.0, 0.0, 0.0)
            early = await queue.drain(0.3)  # still waiting for the first: three tries of 0.5 s
            assert await queue.drain(3.0)
            runner.cancel()
            return answers, early

    answers, early = asyncio.run(run())
    assert not early
    (tag, result, text), following = answers
    assert (tag, result) == ("silent", None) and "no COMMAND_ACK after 3 tries" in text
    assert following == ("next", 0, "ACCEPTED")


def test_a_mode_accepted_then_refused_never_counts_until_the_heartbeat_shows_it() -> None:
    """Real PX4: ACCEPTED, then TEMPORARILY_REJECTED, and the mode never changes."""
    def accepted_then_refused(msg: Any, seen: int) -> list[Any]:
        return [ack(msg), ack(msg, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)]

    async def run() -> tuple[bool, int, str]:
        async with vehicle(accepted_then_refused) as (client, autopilot):
            confirmed = await set_mode_confirmed(client, "OFFBOARD", timeout_s=1.0, retry_s=0.25)
            return confirmed, len(autopilot.commands(mavlink.MAV_CMD_DO_SET_MODE)), \
                client.last_ack_name(mavlink.MAV_CMD_DO_SET_MODE)

    confirmed, asks, last = asyncio.run(run())
    assert not confirmed and last == "TEMPORARILY_REJECTED"
    assert asks == 4  # asked again every retry_s while the HEARTBEAT did not show it


def test_a_mode_counts_once_the_heartbeat_shows_it() -> None:
    async def run() -> tuple[bool, int]:
        async with vehicle(lambda msg, seen: []) as (client, autopilot):
            autopilot.policy = lambda msg, seen: [ack(msg)] + ([autopilot.heartbeat("AUTO.LOITER", True)]
                                                                if seen == 1 else [])
            confirmed = await set_mode_confirmed(client, "AUTO.LOITER", timeout_s=2.0, retry_s=0.25)
            return confirmed, len(autopilot.commands(mavlink.MAV_CMD_DO_SET_MODE))

    assert asyncio.run(run()) == (True, 2)


@pytest.mark.parametrize("disarms_itself", [True, False])
def test_disarm_leaves_the_autopilot_its_own_landed_disarm_first(disarms_itself: bool) -> None:
    async def run() -> tuple[bool, bool, float]:
        async with vehicle(lambda msg, seen: []) as (client, autopilot):
            autopilot.send(autopilot.heartbeat("AUTO.LAND", True))
            autopilot.policy = lambda msg, seen: [ack(msg), autopilot.heartbeat("AUTO.LAND", False)]
            await asyncio.sleep(0.1)
            assert client.status.armed
            if disarms_itself:
                asyncio.get_running_loop().call_later(0.2, autopilot.send, autopilot.heartbeat("AUTO.LAND", False))
            started = time.monotonic()
            asked = await disarm(client, timeout_s=1.0)
            return asked, client.status.armed, time.monotonic() - started

    asked, armed, took = asyncio.run(run())
    assert not armed
    assert asked == (not disarms_itself)  # asked only after half the timeout without the autopilot's own
    assert took < 0.45 if disarms_itself else 0.5 <= took < 0.9


def test_a_touchdown_is_never_guessed_when_the_telemetry_fell_silent() -> None:
    async def run() -> tuple[bool, bool]:
        async with vehicle(lambda msg, seen: []) as (client, autopilot):
            autopilot.send(autopilot.heartbeat("AUTO.LAND", True))
            await asyncio.sleep(0.1)
            silent = await wait_for_touchdown(client, lambda: time.monotonic() - 5.0, timeout_s=2.0, silence_s=3.0)
            client.status.landed_state = 1  # EXTENDED_SYS_STATE: on the ground
            landed = await wait_for_touchdown(client, time.monotonic, timeout_s=2.0, silence_s=3.0)
            return silent, landed

    assert asyncio.run(run()) == (False, True)


def test_the_hand_back_stops_asking_when_someone_else_picks_a_mode() -> None:
    """The pilot selects POSCTL while the node's request for Hold is still unanswered: the node must not
    keep asking for Hold (it would take the vehicle back from the pilot)."""
    async def run() -> tuple[bool, int, str, int]:
        async with vehicle(lambda msg, seen: []) as (client, autopilot):
            autopilot.send(autopilot.heartbeat("OFFBOARD", True))
            await asyncio.sleep(0.1)
            asking = asyncio.ensure_future(set_mode_confirmed(client, "AUTO.LOITER", timeout_s=2.0, retry_s=0.25,
                                                              yield_to_others=True))
            await asyncio.sleep(0.3)
            autopilot.send(autopilot.heartbeat("POSCTL", True))  # the pilot
            confirmed = await asking
            asked = len(autopilot.commands(mavlink.MAV_CMD_DO_SET_MODE))
            await asyncio.sleep(0.6)  # and nothing more afterwards
            return confirmed, asked, client.status.mode, len(autopilot.commands(mavlink.MAV_CMD_DO_SET_MODE))

    confirmed, asked, mode, later = asyncio.run(run())
    assert (confirmed, mode) == (False, "POSCTL")
    assert asked >= 1 and later == asked  # it asked, then yielded: not one request after the pilot's choice


def test_the_hand_back_does_not_yield_to_a_stale_beat_of_the_nodes_own_takeoff() -> None:
    """PX4's HEARTBEAT is a 1 Hz stream: the node asks for Hold during its own takeoff, and the first beat
    after the request was sent before PX4 saw it, still showing AUTO.TAKEOFF (the node's status still
    said Hold). That is not someone else's choice: the node waits for a beat after the ACK."""
    async def run() -> tuple[bool, str]:
        async with vehicle(lambda msg, seen: []) as (client, autopilot):
            autopilot.policy = lambda msg, seen: ([autopilot.heartbeat("AUTO.TAKEOFF", True)] if seen == 0 else []) \
                + [ack(msg)]
            autopilot.send(autopilot.heartbeat("AUTO.LOITER", True))
            await asyncio.sleep(0.1)
            client.set_off.add("AUTO.TAKEOFF")  # the mission's NAV_TAKEOFF
            asking = asyncio.ensure_future(set_mode_confirmed(client, "AUTO.LOITER", timeout_s=2.0, retry_s=0.25,
                                                              yield_to_others=True))
            await asyncio.sleep(0.4)
            autopilot.send(autopilot.heartbeat("AUTO.LOITER", True))  # the next beat: PX4 took the request
            return await asking, client.status.mode

    assert asyncio.run(run()) == (True, "AUTO.LOITER")


def test_without_yielding_a_mission_step_rides_through_the_autopilots_own_mode_changes() -> None:
    async def run() -> bool:
        async with vehicle(lambda msg, seen: []) as (client, autopilot):
            autopilot.send(autopilot.heartbeat("AUTO.TAKEOFF", True))
            await asyncio.sleep(0.1)
            asking = asyncio.ensure_future(set_mode_confirmed(client, "OFFBOARD", timeout_s=2.0, retry_s=0.25))
            await asyncio.sleep(0.3)
            autopilot.send(autopilot.heartbeat("AUTO.LOITER", True))  # PX4 after its takeover
            await asyncio.sleep(0.3)
            autopilot.send(autopilot.heartbeat("OFFBOARD", True))
            return await asking

    assert asyncio.run(run()) is True


def _land_that_never_touches_down(tmp_path, vehicle_clock, land_timeout_s: float) -> tuple[list[str], int, float]:
    """A LAND the vehicle reports in the air throughout: the events logged, the disarm commands sent and
    the wall time the hand-back took. ``vehicle_clock(t0)`` is the telemetry's clock, ``t0`` the start."""
    from rasmc_offboard.onboard.command_queue import HandBackCommands
    from rasmc_offboard.onboard.flight_log import FlightLog, read_flight_log

    path = tmp_path / "log.jsonl"

    async def run() -> tuple[int, float]:
        async with vehicle(lambda msg, seen: [ack(msg)]) as (client, autopilot):
            autopilot.send(autopilot.heartbeat("AUTO.LAND", True))
            autopilot.send(mavlink.MAVLink_extended_sys_state_message(0, mavlink.MAV_LANDED_STATE_IN_AIR))
            await asyncio.sleep(0.1)
            log = FlightLog(path, {"scenario": "t"})
            t0 = time.monotonic()
            await HandBackCommands(client, log, lambda: vehicle_clock(t0), time.monotonic,
                                   land_timeout_s=land_timeout_s).land_and_disarm()
            log.close()
            return len(autopilot.commands(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)), time.monotonic() - t0

    disarms, took = asyncio.run(run())
    return [e["event"] for e in read_flight_log(path).events], disarms, took


def test_a_land_that_times_out_in_the_air_is_logged_as_such_and_never_disarmed(tmp_path) -> None:
    """The LAND never reaches the ground within the wait: no "landed" event, no disarm, the autopilot's
    LAND goes on (it used to log "landed" with on_ground false)."""
    events, disarms, _ = _land_that_never_touches_down(tmp_path, lambda t0: 1.0, 0.3)
    assert disarms == 0
    assert "landing_timed_out" in events and "landed" not in events and "disarmed" not in events


def test_the_wait_for_a_touchdown_runs_out_on_the_vehicles_clock_too(tmp_path) -> None:
    """In lockstep the vehicle's clock runs ahead of the wall: a LAND that never touches down is given up
    after ``land_timeout_s`` of vehicle time, not of wall time (it used to fly on for a wall minute)."""
    def fast_vehicle_clock(t0: float) -> float:  # 20x real time, as a fast lockstep flight
        return 100.0 + 20.0 * (time.monotonic() - t0)

    events, _, took = _land_that_never_touches_down(tmp_path, fast_vehicle_clock, 10.0)
    assert 0.4 < took < 1.5  # 10 s of vehicle time; the wall clock alone would have taken 10 s
    assert "landing_timed_out" in events and "landed" not in events
