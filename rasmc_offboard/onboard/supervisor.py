"""The safety supervisor: every rule that stops, withholds or hands back, and what it then does.

Read a rule here; the node only calls it and carries out the decision. The rules:

- **What may go out**: nothing before the vehicle is healthy; then setpoints only in the node's mode,
  and as PX4's proof of life where they are ignored (``may_stream``); never a non-finite one
  (``sendable``: the last good one instead).
- **Telemetry loss**: no accepted sample for ``safety.telemetry_timeout_s`` while in control
  (``telemetry_lost``) -> failsafe with the profile's action (Hold or LAND). Rejected telemetry
  (non-finite, reordered, stale, out of the envelope: ``telemetry.py``) is never used and feeds
  no watchdog, so telemetry that turns bad ends the same way.
- **In flight, on each position-loop tick** (``flight_guards``): geofence, then sustained tracking
  error, then a sustained roll/pitch oscillation -> failsafe, Hold.
- **Pilot override**: the mode leaves the node's mode without the node asking, once it had
  control (``pilot_override``) -> stop streaming, never ask for the node's mode again, outcome
  ``override`` (exit 4).
- **Failsafe** (``trip``): the first one counts; its action is the rule's (Hold) or the profile's
  ``safety.failsafe_action``; outcome ``failsafe`` (exit 3). The node also trips it on a lost
  link, an exception in the control path (a bug hands the vehicle back rather than silencing the
  node) and an aborted fault plan.
- **Hand-back** (``hand_back_action``): what fits the vehicle's state once the flight ended.

Crashes are not detected onboard (the bridge reports them to ``sitl``: exit 5). Exit codes:
``exit_codes.for_outcome``.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Any

from rasmc_offboard.core import modes
from rasmc_offboard.core.safety import (
    OscillationGuard,
    SafetyConfig,
    TelemetryWatchdog,
    TrackingGuard,
    all_finite,
    geofence_breach,
)
from rasmc_offboard.core.types import Reference, VehicleState
from rasmc_offboard.onboard.setpoints import Setpoint


class HandBack(StrEnum):
    WATCH = "watch"  # the pilot has it: send nothing, only watch a moment
    NOTHING = "nothing"  # never had the vehicle, and did not arm it
    LEAVE = "leave"  # disarmed in a mode that is harmless: log where it was left
    HOLD = "hold"
    DISARM = "disarm"  # --auto, on the ground
    LAND = "land"  # field, failsafe_action: land
    LAND_AND_DISARM = "land_and_disarm"  # --auto: LAND, wait for the touchdown, then the disarm


def may_stream(autopilot: str, mode: str, node_mode: str, ready: bool) -> bool:
    """Setpoints go out in the node's own mode, and as proof of life only where they are ignored;
    nothing at all before the vehicle is healthy (``ready``).

    PX4 needs the proof of life (it enters OFFBOARD only with a fresh stream) and ignores it
    elsewhere; ArduCopter needs none and obeys it in GUIDED, so it gets nothing outside GUIDED_NOGPS.
    Before the vehicle is healthy the node would not take over: a stream then would let a pilot hand
    the vehicle to a level-at-hover setpoint that nothing watches (without it PX4 refuses OFFBOARD). A
    vehicle the node finds already armed in its mode is handed to the autopilot's hold before any stream
    (``OffboardNode.hold_if_orphaned``): PX4 with no RC and NAV_RCL_ACT 0 does not leave OFFBOARD itself.
    """
    if not ready:
        return False
    if mode == node_mode:
        return True
    return autopilot == "px4" and not modes.obeys_attitude_setpoints(autopilot, mode)


def sendable(sp: Setpoint, last: Setpoint | None) -> Setpoint | None:
    """``sp`` if all of it is finite, else the last good setpoint (None: there is none yet)."""
    if not all_finite(*sp.values()):
        return last
    return sp


def hand_back_action(reason: str, failsafe_action: str | None, *, had_control: bool, auto: bool, autopilot: str,
                     armed: bool, mode: str, node_mode: str, on_ground: bool, taking_off: bool) -> HandBack:
    """After the trajectory, a failsafe or a signal: the hand-back that fits the vehicle's state.

    Airborne: Hold, or LAND (``--auto`` done, or ``failsafe_action: land``). On the ground and armed:
    disarm (``--auto``) or Hold, but a takeoff under way leaves the ground any moment: Hold it.
    Disarmed: never LAND (PX4 then refuses to arm until the mode changes); PX4 left in OFFBOARD after
    a disarm is put in Hold so the next arming does not start there.
    """
    if reason == "override":
        return HandBack.WATCH
    if not (had_control or (auto and armed)):
        return HandBack.NOTHING
    if not armed:
        return HandBack.HOLD if autopilot == "px4" and mode == node_mode else HandBack.LEAVE
    if on_ground and not taking_off:
        return HandBack.DISARM if auto else HandBack.HOLD
    if (auto and reason == "done") or (reason == "failsafe" and failsafe_action == "land"):
        return HandBack.LAND_AND_DISARM if auto else HandBack.LAND
    return HandBack.HOLD


class SafetySupervisor:
    """The rules with memory: watchdog, guards, the first failsafe and the pilot override."""

    def __init__(self, safety: SafetyConfig, node_mode: str) -> None:
        self.safety = safety
        self.node_mode = node_mode
        self.watchdog = TelemetryWatchdog(safety.telemetry_timeout_s)
        self.guard = TrackingGuard(safety.tracking_error_max_m, safety.tracking_error_time_s,
                                   safety.tracking_guard_after_s)
        self.oscillation = OscillationGuard(safety.oscillation_max_rad, safety.oscillation_min_hz,
                                            safety.oscillation_window_s)
        self.failsafe: dict[str, Any] = {"triggered": False, "reason": None, "t_s": None, "detection_latency_s": None}
        self.override_detected = False
        self.override_t_s: float | None = None

    def telemetry_lost(self, now: float) -> tuple[str, float] | None:
        """(why, how long the node flew blind: from the last sample that arrived to ``now``), or None."""
        reason = self.watchdog.expired(now)
        if not reason:
            return None
        assert self.watchdog.last is not None
        return reason, now - self.watchdog.last

    def measure(self, state: VehicleState, ref: Reference,
                start: tuple[float, float, float]) -> tuple[str | None, float]:
        """(the geofence breach or None, the tracking error): what the guards and the fault plan look at."""
        fence = geofence_breach(self.safety.geofence, state, start)
        return fence, math.dist((state.x, state.y, state.z), (ref.x, ref.y, ref.z))

    def flight_guards(self, tau: float, state: VehicleState, fence: str | None, error: float) -> str | None:
        """Why the flight must stop now (each -> Hold), or None. Evaluated in order; the first reason wins."""
        return fence or self.guard.update(tau, error) or self.oscillation.update(tau, state.phi, state.theta)

    def pilot_override(self, in_control: bool, new_mode: str, t_s: float | None) -> bool:
        """The HEARTBEAT shows another mode while the node flies: the pilot took it back. The node itself
        asks for modes only before (the ``--auto`` mission) and after (the hand-back) being in control."""
        if in_control and new_mode != self.node_mode and not self.override_detected:
            self.override_detected, self.override_t_s = True, t_s
            return True
        return False

    def trip(self, reason: str, t_s: float | None, hand_back: str | None, latency_s: float | None) -> bool:
        """Record the failsafe (only the first counts); False when one already tripped.

        ``hand_back``: the rule's own action (Hold), else the profile's. ``latency_s``: telemetry stopped,
        so scenario time froze at the last sample; the event happened that much later.
        """
        if self.failsafe["triggered"]:
            return False
        if t_s is not None and latency_s is not None:
            t_s += latency_s
        action = hand_back or self.safety.failsafe_action
        self.failsafe = {"triggered": True, "reason": reason, "t_s": t_s, "detection_latency_s": latency_s,
                         "action": action}
        return True
