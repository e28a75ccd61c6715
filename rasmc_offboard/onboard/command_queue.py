"""Commands to the autopilot that must be confirmed: by its COMMAND_ACK, or by what the vehicle shows.

Two kinds of confirmation, because an ACK is not always the truth:

- ``CommandQueue``: COMMAND_LONGs whose ACK is the answer (the fault plan's injections and
  clears). One in flight at a time, in order, each retried until its ACK: a COMMAND_ACK names
  only the command, so two of the same kind in flight could not be told apart, and a lost clear
  must not leave a motor off for Hold or the pilot.
- Mode and arming (the hand-back): only the HEARTBEAT counts. Real PX4 answered one DO_SET_MODE
  with ACCEPTED and then TEMPORARILY_REJECTED, so ``set_mode_confirmed`` asks again until the
  mode shows; ``disarm`` waits for the HEARTBEAT's armed flag; ``wait_for_touchdown`` for
  EXTENDED_SYS_STATE's landed state. ``HandBackCommands`` carries out the supervisor's
  hand-back decision with them and logs what the vehicle showed.

The ``--auto`` mission's requests are retried on telemetry ticks instead (``mission.py``), so that
in lockstep they land on the same tick run after run; the hand-back's waits move on a ``WaitClock``
(``wait_clock.py``) for the same reason: polled against a real-time autopilot, tick by tick in lockstep.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import modes
from rasmc_offboard.onboard.autopilot_client import CMD_TIMEOUT_S, MAV_RESULT_NAMES, AutopilotClient, CommandError
from rasmc_offboard.onboard.flight_log import FlightLog
from rasmc_offboard.onboard.supervisor import HandBack
from rasmc_offboard.onboard.wait_clock import WaitClock

LAND_TIMEOUT_S = 60.0
LAND_SILENCE_S = 3.0  # telemetry silent this long while landing: stop waiting for a touchdown it cannot see
DISARM_TIMEOUT_S = 5.0
HANDBACK_CONFIRM_S = 3.0  # a hand-back mode must show in the HEARTBEAT within this
GRACE_AFTER_OVERRIDE_S = 1.0


@dataclass(frozen=True)
class QueuedCommand:
    tag: Any  # what the answer is reported with
    command: int
    params: tuple[float, ...]


class CommandQueue:
    """Acknowledged commands, one at a time in the order put; ``on_answer(tag, result, text)`` per command
    (``result`` None: no ACK after the client's retries)."""

    def __init__(self, client: AutopilotClient, on_answer: Callable[[Any, int | None, str], None]) -> None:
        self.client = client
        self.on_answer = on_answer
        self._queue: asyncio.Queue[QueuedCommand] = asyncio.Queue()

    def put(self, tag: Any, command: int, *params: float) -> None:
        self._queue.put_nowait(QueuedCommand(tag, command, params))

    async def run(self) -> None:
        while True:
            item = await self._queue.get()
            try:
                result: int | None = await self.client.command(item.command, *item.params)
                answer = MAV_RESULT_NAMES.get(result, str(result))
            except CommandError as exc:
                result, answer = None, str(exc)
            self.on_answer(item.tag, result, answer)
            self._queue.task_done()

    async def drain(self, timeout_s: float) -> bool:
        """Wait until every command put so far is answered; False if that took longer than ``timeout_s``."""
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._queue.join(), timeout_s)
            return True
        return False


async def set_mode_confirmed(client: AutopilotClient, name: str, timeout_s: float = 3.0,
                             retry_s: float = CMD_TIMEOUT_S, *, yield_to_others: bool = False,
                             clock: WaitClock | None = None) -> bool:
    """Ask for ``name`` (again every ``retry_s``) until a HEARTBEAT received after the request shows it;
    False on timeout.

    Asked at least once, and only a later HEARTBEAT counts: PX4 sends one a second, so the last one may
    be up to a second old, and a vehicle it shows in Hold may have gone into AUTO.TAKEOFF since (the
    node once took that stale Hold for its hand-back and never asked). ``yield_to_others``: stop asking
    as soon as the vehicle shows a mode that is neither the one it was in nor ``name`` (the pilot, or
    the autopilot's own failsafe, chose another): the hand-back must never fight whoever took the vehicle.
    A mode the node itself asked for or set off earlier (its own takeoff) counts only in a HEARTBEAT sent
    after the autopilot answered the request (or the second one after it, where no answer comes): the
    first beat after the request can be one PX4 sent before it, still showing that mode. ``clock``: how
    the wait moves on and runs out (``wait_clock.py``; by default polled on the wall clock).
    """
    clock = clock or WaitClock()
    deadline = clock.deadline(timeout_s)
    status = client.status
    start, asked_at = status.mode, status.heartbeats
    cmd = mavlink.MAV_CMD_DO_SET_MODE
    acks_before = status.acks.get(cmd, 0)

    def beat_after_answer() -> bool:
        if status.acks.get(cmd, 0) > acks_before:
            return status.heartbeats > status.beats_at_ack[cmd]
        return status.heartbeats >= asked_at + 2

    def settled() -> bool:
        if status.heartbeats == asked_at:
            return False
        if status.mode == name:
            return True
        if not yield_to_others or status.mode == start:
            return False
        return status.mode not in client.set_off or beat_after_answer()

    while True:
        client.set_mode(name)
        retry = clock.deadline(retry_s)
        while not settled() and not retry.passed() and not deadline.passed():
            await clock.step()
        done = settled()
        if done or deadline.passed():
            return done and status.mode == name


async def disarm(client: AutopilotClient, timeout_s: float = DISARM_TIMEOUT_S, clock: WaitClock | None = None) -> bool:
    """The autopilot's own landed disarm first (half the time); then ask. Whether it was asked;
    ``client.status.armed`` tells if it worked."""
    status = client.status
    clock = clock or WaitClock()
    deadline, own_disarm = clock.deadline(timeout_s), clock.deadline(timeout_s / 2)
    asked = False
    while status.armed and not deadline.passed():
        if not asked and own_disarm.passed():
            client.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
            asked = True
        await clock.step()
    return asked


async def wait_for_touchdown(client: AutopilotClient, last_sample: Callable[[], float | None],
                             timeout_s: float = LAND_TIMEOUT_S, silence_s: float = LAND_SILENCE_S,
                             clock: WaitClock | None = None) -> bool:
    """Until the vehicle reports it is on the ground (or disarmed, or ``timeout_s``); False when the
    telemetry fell silent for ``silence_s`` (``last_sample``: monotonic time of the last one), so the
    touchdown cannot be seen and must never be guessed.

    ``timeout_s`` runs out on the wall clock or on the telemetry's (``clock``), whichever first: on a
    vehicle they agree, but in lockstep the simulation runs several times faster than the wall, and a
    wall-clock wait alone let a LAND that never touched down fly on for minutes.
    """
    status = client.status
    clock = clock or WaitClock()
    deadline = clock.deadline(timeout_s)
    while status.armed and not status.on_ground and not deadline.passed():
        last = last_sample()
        if last is not None and time.monotonic() - last > silence_s:
            return False
        await clock.step()
    return True


class HandBackCommands:
    """Carries out a ``supervisor.HandBack``, logging what the vehicle showed (``handed_back``, ``landed``...).

    ``scenario_time``: the time events are logged at; ``last_sample``: monotonic time of the last accepted
    telemetry (a LAND that can no longer be watched is left to the autopilot); ``clock``: how the waits
    move on and run out (by default polled, and timed on the wall and on ``scenario_time``).
    """

    def __init__(self, client: AutopilotClient, log: FlightLog, scenario_time: Callable[[], float | None],
                 last_sample: Callable[[], float | None], land_timeout_s: float = LAND_TIMEOUT_S,
                 clock: WaitClock | None = None) -> None:
        self.client, self.log = client, log
        self.scenario_time, self.last_sample = scenario_time, last_sample
        self.land_timeout_s = land_timeout_s
        self.clock = clock or WaitClock(scenario_time)

    async def carry_out(self, action: HandBack) -> None:
        autopilot, status = self.client.autopilot, self.client.status
        if action == HandBack.WATCH:
            await self.clock.sleep(GRACE_AFTER_OVERRIDE_S)  # the pilot has it; we only watch
        elif action == HandBack.LEAVE:
            self.log.event("handed_back", self.scenario_time(), mode=status.mode, armed=False)
        elif action == HandBack.HOLD:
            await self.request_mode(modes.hold_mode(autopilot))
        elif action == HandBack.DISARM:
            await self.disarm()
        elif action in (HandBack.LAND, HandBack.LAND_AND_DISARM):
            landing = await self.request_mode(modes.land_mode(autopilot))
            if landing and action == HandBack.LAND_AND_DISARM:
                await self.land_and_disarm()

    async def request_mode(self, mode: str) -> bool:
        asked_in = self.client.status.mode
        confirmed = await set_mode_confirmed(self.client, mode, HANDBACK_CONFIRM_S, yield_to_others=True,
                                             clock=self.clock)
        shown = self.client.status.mode
        if confirmed:
            self.log.event("handed_back", self.scenario_time(), mode=mode, armed=self.client.status.armed)
        elif shown != asked_in:
            self.log.event("handed_back", self.scenario_time(), mode=shown, armed=self.client.status.armed,
                           asked=mode, why=f"{shown} was chosen while the node asked for {mode}: it stopped asking")
        else:
            self.log.event("hand_back_failed", self.scenario_time(), mode=mode, shown=self.client.status.mode,
                           last_ack=self.client.last_ack_name(mavlink.MAV_CMD_DO_SET_MODE))
        return confirmed

    async def land_and_disarm(self) -> None:
        """Wait for the touchdown the autopilot reports, then the disarm; never disarm blind."""
        status = self.client.status
        if not await wait_for_touchdown(self.client, self.last_sample, self.land_timeout_s, clock=self.clock):
            self.log.event("landing_unseen", self.scenario_time(),
                           why=f"no telemetry for {LAND_SILENCE_S:g} s: the autopilot's LAND goes on unwatched")
            return
        if status.armed and not status.on_ground:  # the wait ran out with the vehicle still in the air
            self.log.event("landing_timed_out", self.scenario_time(), armed=True, mode=status.mode,
                           why=f"not on the ground after {self.land_timeout_s:g} s: the autopilot's LAND goes on")
            return
        self.log.event("landed", self.scenario_time(), on_ground=status.on_ground, armed=status.armed)
        if status.on_ground:
            await self.disarm()

    async def disarm(self) -> None:
        asked = await disarm(self.client, clock=self.clock)
        self.log.event("disarmed" if not self.client.status.armed else "disarm_failed", self.scenario_time(),
                       asked=asked, last_ack=self.client.last_ack_name(mavlink.MAV_CMD_COMPONENT_ARM_DISARM))
