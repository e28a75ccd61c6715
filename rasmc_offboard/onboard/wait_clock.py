"""How the hand-back's waits move on and run out: polled on the wall clock, or tick by tick in lockstep.

A wait for what the vehicle shows (a mode in the HEARTBEAT, the disarm, the touchdown) looks again
every 10 ms against a real-time autopilot. In lockstep (docs/lockstep.md) simulated time moves only
when the node answers a tick, many times faster than the wall: a 10 ms poll saw a varying number of
ticks go by, so the tick the hand-back asked for LAND on, and the end of the flight, changed from run
to run. So in lockstep the hand-back runs inside the ticks: from the end of the flight on, each tick's
answer is held (``answer``) until the hand-back has looked at that tick and sent what it decided
(``step``, which then sends the answer and waits for the next tick). The bridge reads what comes
before an answer first and applies it at that tick, so the hand-back repeats run after run, as the
flight before it does.

A wait runs out when either clock has moved on by its timeout: the telemetry's (simulated time in
lockstep, the vehicle's on a real one) or the wall's, the backstop if the ticks stop coming.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any

POLL_S = 0.01  # how often a wait looks again when it does not follow ticks
TICK_BACKSTOP_S = 0.25  # following ticks, look again after this much wall time without one (a lockstep tick
# takes about 0.4 ms of wall time, scripts/sitl_timeline.py: only a starved or stopped bridge leaves a wait this long)
HOLD_MAX_S = 0.4  # an answer held longer goes out anyway: under a bridge's default --lockstep-timeout (0.5 s)


class Deadline:
    """Passed once ``timeout_s`` has gone by on the wall clock or on the vehicle's."""

    def __init__(self, timeout_s: float, vehicle_time: Callable[[], float | None]) -> None:
        self._wall = time.monotonic() + timeout_s
        self._timeout_s = timeout_s
        self._vehicle_time = vehicle_time
        self._vehicle_start = vehicle_time()

    def passed(self) -> bool:
        if time.monotonic() >= self._wall:
            return True
        now = self._vehicle_time()
        return self._vehicle_start is not None and now is not None and now - self._vehicle_start >= self._timeout_s


class WaitClock:
    """``vehicle_time``: the telemetry's clock in seconds (None before any). Polls until ``follow_ticks``
    (the node calls it once the bridge has accepted it as its lockstep client)."""

    def __init__(self, vehicle_time: Callable[[], float | None] = lambda: None) -> None:
        self.vehicle_time = vehicle_time
        self.follows_ticks = False
        self.holding = False
        self._waiting: list[asyncio.Future[None]] = []
        self._held: tuple[Callable[..., object], tuple[Any, ...]] | None = None
        self._held_timer: asyncio.TimerHandle | None = None

    def follow_ticks(self) -> None:
        self.follows_ticks = True

    def hold_answers(self) -> None:
        """From the next ``answer`` on, each tick's answer waits for the hand-back's ``step`` (lockstep only)."""
        self.holding = self.follows_ticks

    def stop_holding(self) -> None:
        self._release()
        self.holding = False

    def answer(self, send: Callable[..., object], *args: Any) -> None:
        """Answer a tick with ``send(*args)``: now, or while holding, once the hand-back has looked at the tick."""
        if not self.holding:
            send(*args)
            return
        self._release()  # one still held (its wait never came back): it goes first
        self._held = (send, args)
        self._held_timer = asyncio.get_running_loop().call_later(HOLD_MAX_S, self._release)

    def ticked(self) -> None:
        """A tick has been read (and its answer sent or held): every wait looks again."""
        for waiter in self._waiting:
            if not waiter.done():
                waiter.set_result(None)
        self._waiting.clear()

    async def step(self) -> None:
        """Send the held answer (what this tick needed has been sent before it), then wait for the next
        tick (at most ``TICK_BACKSTOP_S``); ``POLL_S`` when not following ticks. A plain future woken straight
        from ``ticked``, so the waiting task runs in the event loop's next round."""
        if not self.follows_ticks:
            await asyncio.sleep(POLL_S)
            return
        loop = asyncio.get_running_loop()
        waiter: asyncio.Future[None] = loop.create_future()
        self._waiting.append(waiter)
        backstop = loop.call_later(TICK_BACKSTOP_S, lambda: waiter.done() or waiter.set_result(None))
        self._release()
        try:
            await waiter
        finally:
            backstop.cancel()

    def deadline(self, timeout_s: float) -> Deadline:
        return Deadline(timeout_s, self.vehicle_time)

    async def sleep(self, seconds: float) -> None:
        deadline = self.deadline(seconds)
        while not deadline.passed():
            await self.step()

    def _release(self) -> None:
        held, self._held = self._held, None
        if self._held_timer is not None:
            self._held_timer.cancel()
            self._held_timer = None
        if held is not None:
            send, args = held
            send(*args)
