"""Lockstep: simulated time advances only when the node has answered the latest telemetry.

The protocol, over ordinary MAVLink packets on the API link (``docs/lockstep.md`` says the
same with an example):

1. Attach. The client sends ``COMMAND_LONG`` ``MAV_CMD_USER_1`` (31010) to system 1,
   component 1, with ``param1 = 1`` (attach) and ``param2 = R``, its control rate in Hz
   (0: ``DEFAULT_RATE_HZ``). The bridge answers ``COMMAND_ACK``: ACCEPTED; DENIED when the
   rate is not a whole number of physics steps and milliseconds, or when another client is
   attached; UNSUPPORTED when the bridge runs in real time (so does a real PX4, so a node
   that always tries to attach falls back to real time by itself). ``param1 = 0`` detaches.
   The attached client may attach again with another rate (the node does, to watch a takeoff
   or a landing at ``LOCKSTEP_MONITOR_HZ``): the tick pending then is still answered as usual, and the next
   tick is the next multiple of the new period.
2. Ticks. From then on simulated time moves in ticks of ``1/R`` s. At each tick ``T`` (ms
   since boot) the bridge sends, to that client's link, ``LOCAL_POSITION_NED`` and then
   ``ATTITUDE``, both stamped ``time_boot_ms = T``; ``ATTITUDE`` is the tick marker. While a
   client is attached these two go out only as ticks (their free-running streams pause);
   every other stream keeps its rate in simulated time.
3. Answer. The client computes its command from that state and sends one setpoint whose
   ``time_boot_ms`` echoes ``T``: ``SET_ATTITUDE_TARGET`` or ``SET_POSITION_TARGET_LOCAL_NED``
   (``time_boot_ms``), or ``SET_ACTUATOR_CONTROL_TARGET`` (``time_usec = T * 1000``). Anything
   else it wants done at ``T`` (mode changes, arming, parameters) it sends *before* that
   setpoint: the bridge processes the link in arrival order while it waits, and a UDP socket
   on loopback keeps the order. A client that has nothing to command still answers, with a
   setpoint that says so (e.g. ``SET_POSITION_TARGET_LOCAL_NED`` holding position) — the
   answer is also PX4's offboard proof of life.
4. Advance. On the answer the bridge applies the setpoint and runs physics to ``T + 1/R``.
   Setpoints from the attached client that echo anything else are counted and ignored (the
   bridge reads the link only between ticks, so the run does not depend on wall-clock
   timing). If no answer comes within ``timeout_s`` of wall time, the bridge advances anyway
   with the last setpoint held and counts a timeout; after ``DETACH_AFTER_TIMEOUTS`` in a
   row it detaches the client and runs on in real time, so a dead node meets PX4's offboard
   loss failsafe as it would in the air.

Before the first client attaches, simulated time stands still at 0 (heartbeats go out once
a wall-clock second and commands and parameters are answered, so a client can connect,
read parameters and attach); a run is therefore repeatable from boot. Link faults act in
simulated time: a tick the fault model drops is not waited for, a delayed one is waited for
when it is delivered.
"""

from __future__ import annotations

from dataclasses import dataclass

USER_1 = 31010  # MAV_CMD_USER_1: lockstep attach/detach
LOCKSTEP_IDLE = 2.0  # its param1 for "this tick answered, no setpoint" (param2: the tick's time_boot_ms)
DEFAULT_RATE_HZ = 50.0
DEFAULT_TIMEOUT_S = 0.5
DETACH_AFTER_TIMEOUTS = 4
TICK_MSG_IDS = (32, 30)  # LOCAL_POSITION_NED, then ATTITUDE (the marker)


@dataclass
class LockstepStats:
    ticks: int = 0
    answered: int = 0
    timeouts: int = 0
    stale_answers: int = 0
    detaches: int = 0


class Lockstep:
    """Server side of the protocol: who is attached, which tick is pending, the counters."""

    def __init__(self, enabled: bool, dt: float, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        self.enabled = enabled
        self.dt = dt
        self.timeout_s = timeout_s
        self.client: tuple[int, int] | None = None  # (sysid, compid)
        self.period_steps = 0
        self.pending_ms: int | None = None
        self.ever_attached = False
        self.consecutive_timeouts = 0
        self.stats = LockstepStats()

    @property
    def attached(self) -> bool:
        return self.client is not None

    @property
    def paused(self) -> bool:
        """Simulated time stands still until the first client attaches."""
        return self.enabled and not self.ever_attached

    def attach(self, sysid: int, compid: int, rate_hz: float) -> int:
        """MAV_RESULT for an attach request."""
        if not self.enabled:
            return 3  # UNSUPPORTED
        if self.client is not None and self.client != (sysid, compid):
            return 2  # DENIED: one lockstep client at a time
        rate = DEFAULT_RATE_HZ if rate_hz == 0 else rate_hz
        if not rate > 0.0:
            return 2
        steps = 1.0 / (rate * self.dt)
        period_ms = 1000.0 / rate
        if abs(steps - round(steps)) > 1e-6 or abs(period_ms - round(period_ms)) > 1e-6 or round(steps) < 1:
            return 2
        if self.client != (sysid, compid):
            self.pending_ms = None  # a re-attach only changes the rate: its pending tick still waits
        self.client = (sysid, compid)
        self.period_steps = round(steps)
        self.ever_attached = True
        self.consecutive_timeouts = 0
        return 0

    def detach(self) -> None:
        if self.client is not None:
            self.stats.detaches += 1
        self.client = None
        self.pending_ms = None

    def is_tick(self, step: int) -> bool:
        return self.client is not None and step % self.period_steps == 0

    def next_tick(self, step: int) -> int | None:
        if self.client is None:
            return None
        p = self.period_steps
        return (step // p + 1) * p

    def from_client(self, sysid: int, compid: int) -> bool:
        return self.client == (sysid, compid)

    def answer(self, echoed_ms: int) -> bool:
        """True when ``echoed_ms`` answers the pending tick (which is then cleared)."""
        if self.pending_ms is not None and echoed_ms == self.pending_ms:
            self.pending_ms = None
            self.stats.answered += 1
            self.consecutive_timeouts = 0
            return True
        self.stats.stale_answers += 1
        return False

    def timed_out(self) -> None:
        self.pending_ms = None
        self.stats.timeouts += 1
        self.consecutive_timeouts += 1
        if self.consecutive_timeouts >= DETACH_AFTER_TIMEOUTS:
            self.detach()
