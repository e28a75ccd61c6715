"""The offboard node: MAVLink telemetry in, the dual-loop RASMC, setpoints out, safely.

States (each transition logged): ``connecting`` -> ``waiting_healthy`` -> ``proof_of_life``
-> ``in_control`` -> ``handing_back`` -> ``done``.

Field use (the default): the node never arms or changes mode by itself. It streams
proof-of-life setpoints, takes over when the pilot switches to OFFBOARD, flies the scenario's
trajectory relative to where control began, and hands back (Hold) when it ends. With
``auto`` (bench and SITL) it arms, enters OFFBOARD itself, flies from the ground, lands and
disarms.

Timing: one receive loop handles every message. Each ATTITUDE sample is a control tick
(the bridge's lockstep tick, or the stream requested at the control rate): the tick's
setpoint is computed from the telemetry's own ``time_boot_ms`` and sent at once, stamped
with it (``docs/lockstep.md``). The position loop runs on the ticks that fall on its period.
Commands (arm, mode) are awaited by the mission coroutine and never block a tick.

Safety: telemetry timeout -> stop streaming and command Hold/Land; rejected telemetry
(stale, reordered, non-finite, out of envelope) is never used; geofence and a sustained
tracking-error guard -> Hold; a non-finite setpoint is never sent (the last good one goes
instead, and is counted); pilot override (the mode leaves OFFBOARD without us asking) -> stop,
log, never ask for OFFBOARD again in this flight; SIGTERM/SIGINT -> hand back, flush, exit 0.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import signal
import time
import traceback
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard import modes
from rasmc_offboard.autopilot_client import MAV_RESULT_ACCEPTED, MAV_RESULT_NAMES, AutopilotClient, CommandError
from rasmc_offboard.controllers.factory import make_controller
from rasmc_offboard.fault_plan import (
    Abort,
    ClearFailure,
    Derate,
    EndDerate,
    FaultPlan,
    FaultPlanRunner,
    InjectFailure,
    check_plan_allowed,
)
from rasmc_offboard.flight_log import FlightLog
from rasmc_offboard.hover_thrust import HoverThrustEstimator
from rasmc_offboard.link import LinkClosed
from rasmc_offboard.profile import Profile
from rasmc_offboard.safety import TelemetryWatchdog, TrackingGuard, all_finite, geofence_breach
from rasmc_offboard.scenario import Scenario
from rasmc_offboard.sd_notify import SystemdNotifier
from rasmc_offboard.setpoints import Setpoint, encode
from rasmc_offboard.telemetry import TelemetryFilter
from rasmc_offboard.trajectories import make_trajectory
from rasmc_offboard.types import AttitudeTarget, BodyTorques, Reference, VehicleState

LOCKSTEP_COMMAND = 31010  # MAV_CMD_USER_1, see docs/lockstep.md
PROOF_OF_LIFE_S = 1.2  # PX4 wants about 1 s of >= 2 Hz setpoints before OFFBOARD
OFFBOARD_CONFIRM_S = 1.0
LAND_TIMEOUT_S = 60.0
GRACE_AFTER_OVERRIDE_S = 1.0
LOCKSTEP_TELEMETRY_TIMEOUT_S = 2.0


class Phase(StrEnum):
    CONNECTING = "connecting"
    WAITING_HEALTHY = "waiting_healthy"
    PROOF_OF_LIFE = "proof_of_life"
    IN_CONTROL = "in_control"
    HANDING_BACK = "handing_back"
    DONE = "done"


@dataclass
class FlyOptions:
    url: str
    profile: Profile
    scenario: Scenario
    controller: str = "rasmc"
    autopilot: str = "px4"
    setpoint: str = "attitude"
    log_dir: Path = Path("logs")
    auto: bool = False
    fault_plan: FaultPlan | None = None
    allow_fault_injection: bool = False


@dataclass
class NodeStats:
    telemetry_received: int = 0
    setpoints_sent: int = 0
    nonfinite_setpoints_blocked: int = 0
    latency_s: list[float] = field(default_factory=list)
    tick_wall_s: list[float] = field(default_factory=list)


@dataclass
class Outcome:
    reason: str = "done"  # done | failsafe | override | signal | error
    detail: str = ""
    t_s: float | None = None  # scenario time of the event


class NodeError(RuntimeError):
    """The flight could not go ahead (no vehicle, refused command)."""


class NodeRefusal(NodeError):  # noqa: N818 - a refusal, not an error of the node
    """The flight must not go ahead as configured (exit 2: bad input, not worth a restart)."""


class OffboardNode:
    def __init__(self, opts: FlyOptions, link: Any, log: FlightLog, notifier: SystemdNotifier | None = None) -> None:
        self.opts = opts
        self.link = link
        self.log = log
        self.notifier = notifier or SystemdNotifier(None)
        self.faults = FaultPlanRunner(opts.fault_plan) if opts.fault_plan is not None else None
        # Injections go out one at a time with retries: a COMMAND_ACK names only the command, and a lost
        # ClearFailure must not leave a motor off for Hold or the pilot.
        self.fault_commands: asyncio.Queue[InjectFailure | ClearFailure] = asyncio.Queue()
        self.derate = 1.0  # fault plan: loss of effectiveness emulated on our own commands
        prof = opts.profile
        self.client = AutopilotClient(link, opts.autopilot, prof.node.target_system, prof.node.target_component)
        self.target = (prof.node.target_system, prof.node.target_component)
        self.ctrl = make_controller(opts.controller, prof)
        self.trajectory = make_trajectory(opts.scenario.trajectory)
        self.telemetry = TelemetryFilter()
        self.watchdog = TelemetryWatchdog(prof.safety.telemetry_timeout_s)
        self.guard = TrackingGuard(prof.safety.tracking_error_max_m, prof.safety.tracking_error_time_s,
                                   prof.safety.tracking_guard_after_s)
        self.hover = HoverThrustEstimator(prof.vehicle.hover_thrust_normalised, prof.vehicle.gravity_mps2)
        self.stats = NodeStats()
        self.phase = Phase.CONNECTING
        self.streaming = False
        self.lockstep = False
        self.control_hz = prof.loops.attitude_hz if opts.setpoint == "actuator" else prof.loops.position_hz
        self.position_period_ms = round(1000.0 / prof.loops.position_hz)
        self.t0_ms: int | None = None
        self.origin = (0.0, 0.0, 0.0)  # the trajectory is flown relative to where control began
        self.yaw_offset = 0.0  # and relative to the heading then
        self.target_cmd: AttitudeTarget | None = None
        self.last_position_ms: int | None = None
        self.last_setpoint: Setpoint | None = None
        self.last_thrust_norm = 0.0
        self.last_velocity: tuple[int, float] | None = None
        self.offboard_pending: asyncio.Future[int] | None = None
        self.arm_pending: asyncio.Future[int] | None = None
        self.proof_of_life_since_ms: int | None = None
        self.override_detected = False
        self.override_t_s: float | None = None
        self.offboard_requests_after_override = 0
        self.requested_mode: str | None = None
        self.error: str | None = None
        self.finished = asyncio.Event()
        self.outcome = Outcome()
        self.failsafe: dict[str, Any] = {"triggered": False, "reason": None, "t_s": None, "detection_latency_s": None}

    # --- the state machine ------------------------------------------------------------------

    def _set_phase(self, phase: Phase, why: str = "") -> None:
        if phase != self.phase:
            self.log.event("phase", self._scenario_time(), from_=self.phase.value, to=phase.value, why=why)
            self.notifier.status(f"{phase.value}: {why}" if why else phase.value)
            self.phase = phase

    def _finish(self, reason: str, detail: str = "") -> None:
        if self.finished.is_set():
            return
        if self.faults is not None:
            self._fault_actions(self.faults.stop(self._scenario_time() or 0.0, f"flight ended: {reason}"))
        self.outcome = Outcome(reason, detail, self._scenario_time())
        self.log.event("finish", self._scenario_time(), reason=reason, detail=detail)
        self.finished.set()

    def _scenario_time(self) -> float | None:
        t = self.telemetry.attitude_time_s
        if self.t0_ms is None or t is None:
            return None
        return t - self.t0_ms / 1000.0

    # --- receive loop -----------------------------------------------------------------------

    async def receive_loop(self) -> None:
        while True:
            try:
                msg = await self.link.recv()
            except LinkClosed as exc:
                self.trigger_failsafe(f"link lost: {exc}")
                return
            if msg is None:
                continue
            try:
                self._dispatch(msg, time.monotonic())
            except Exception as exc:  # a bug must hand the vehicle back, not silence the node
                self.log.event("internal_error", self._scenario_time(), error=repr(exc),
                               trace=traceback.format_exc(limit=8))
                self.trigger_failsafe(f"internal error: {exc!r}")
                return

    def _dispatch(self, msg: Any, received: float) -> None:
        kind = msg.get_type()
        if kind == "ATTITUDE":
            self._on_tick(msg, received)
        elif kind == "LOCAL_POSITION_NED":
            if self.telemetry.position_msg(msg.time_boot_ms, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz):
                self.stats.telemetry_received += 1
                self._update_hover_estimate(msg.time_boot_ms, msg.vz)
        else:
            new_mode = self.client.handle(msg)
            if new_mode is not None:
                self._on_mode_change(new_mode)

    def _on_mode_change(self, new_mode: str) -> None:
        offboard = modes.offboard_mode(self.opts.autopilot)
        previous = self.client.status.mode_changes[-1][0]
        self.log.event("mode", self._scenario_time(), from_=previous, to=new_mode)
        if previous == offboard and new_mode != offboard and new_mode != self.requested_mode \
                and not self.override_detected and self.phase in (Phase.IN_CONTROL, Phase.PROOF_OF_LIFE):
            self.override_detected, self.override_t_s = True, self._scenario_time()
            self.log.event("pilot_override", self._scenario_time(), mode=new_mode)
            self._stop_streaming("pilot override")
            self._finish("override", f"mode changed to {new_mode} without the node asking")
        elif new_mode == offboard and self.phase == Phase.PROOF_OF_LIFE and not self.opts.auto \
                and not self.override_detected:
            self._take_control("the pilot selected OFFBOARD")

    def _take_control(self, why: str) -> None:
        self.t0_ms = None  # set at the next tick, from its own timestamp
        self._set_phase(Phase.IN_CONTROL, why)

    def _update_hover_estimate(self, time_boot_ms: int, vz_ned: float) -> None:
        previous, self.last_velocity = self.last_velocity, (time_boot_ms, vz_ned)
        if previous is None or self.phase != Phase.IN_CONTROL:
            return
        dt = (time_boot_ms - previous[0]) / 1000.0
        att = self.telemetry.attitude
        if dt <= 0.0 or att is None:
            return
        accel_up = -(vz_ned - previous[1]) / dt
        self.hover.update(dt, self.last_thrust_norm, accel_up, att[0], att[1])

    # --- ticks ------------------------------------------------------------------------------

    def _on_tick(self, msg: Any, received: float) -> None:
        self.notifier.watchdog()  # fed from the control loop itself: a stalled loop stops the pings
        ok = self.telemetry.attitude_msg(msg.time_boot_ms, msg.roll, msg.pitch, msg.yaw, msg.rollspeed,
                                         msg.pitchspeed, msg.yawspeed)
        if ok:
            self.stats.telemetry_received += 1
            self.watchdog.feed(received)
        if not self.streaming:
            return
        state = self.telemetry.state() if ok else None
        if state is not None and self.phase in (Phase.WAITING_HEALTHY, Phase.PROOF_OF_LIFE):
            self._preflight(msg.time_boot_ms)
        if self.phase == Phase.IN_CONTROL and state is not None:
            sp = self._control_step(msg.time_boot_ms, state)
        elif state is None and self.last_setpoint is not None:
            sp = self.last_setpoint  # a rejected sample (any phase): hold the last command for one tick
        else:
            sp = self._proof_of_life(state)
        if self.streaming:
            self._send(sp, msg.time_boot_ms, received)

    def _preflight(self, time_boot_ms: int) -> None:
        """Healthy -> (auto: arm -> 1.2 s of setpoints -> OFFBOARD), decided on ticks.

        Driven by the telemetry's own time, not by a coroutine polling the wall clock, so in
        lockstep every command lands on the same tick run after run (the runs repeat exactly).
        """
        status = self.client.status
        if self.phase == Phase.WAITING_HEALTHY:
            if status.healthy:
                self._set_phase(Phase.PROOF_OF_LIFE, "vehicle healthy")
            return
        if not self.opts.auto:
            return  # field: the pilot arms and selects OFFBOARD
        if self.arm_pending is None:
            self.arm_pending = self.client.begin_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            return
        if not self.arm_pending.done():
            return
        if self.arm_pending.result() != MAV_RESULT_ACCEPTED:
            self.error = f"arming refused: {MAV_RESULT_NAMES.get(self.arm_pending.result())}"
            self._finish("error", self.error)
            return
        if self.proof_of_life_since_ms is None:
            self.proof_of_life_since_ms = time_boot_ms
            self.log.event("armed", None)
        if time_boot_ms - self.proof_of_life_since_ms >= PROOF_OF_LIFE_S * 1000.0 and self.offboard_pending is None:
            self._request_offboard_now()

    def _request_offboard_now(self) -> None:
        """Ask for OFFBOARD at this tick, before this tick's setpoint, and take control from it."""
        self.requested_mode = modes.offboard_mode(self.opts.autopilot)
        self.offboard_pending = self.client.begin_command(
            mavlink.MAV_CMD_DO_SET_MODE, *modes.do_set_mode_params(self.opts.autopilot, self.requested_mode))
        self.offboard_pending.add_done_callback(self._offboard_answered)
        self._take_control("OFFBOARD requested (--auto)")

    def _offboard_answered(self, future: asyncio.Future[int]) -> None:
        if not future.cancelled() and future.result() != MAV_RESULT_ACCEPTED:
            self.error = f"OFFBOARD refused: {MAV_RESULT_NAMES.get(future.result())}"
            self._stop_streaming(self.error)
            self._finish("error", self.error)

    def _proof_of_life(self, state: VehicleState | None) -> Setpoint:
        """Level at the current heading: idle on the ground, hover thrust in the air."""
        yaw = state.psi if state is not None else 0.0
        airborne = self.client.status.armed and not self.client.status.on_ground
        thrust = self.hover.hover if airborne else 0.0
        self.last_thrust_norm = thrust
        return Setpoint(self.opts.setpoint, thrust, 0.0, 0.0, yaw)

    def _control_step(self, time_boot_ms: int, state: VehicleState) -> Setpoint:
        prof, scn = self.opts.profile, self.opts.scenario
        if self.t0_ms is None:
            self.t0_ms = time_boot_ms
            init = scn.initial.position_m
            self.origin = (state.x - init[0], state.y - init[1], state.z - init[2])
            self.yaw_offset = state.psi - scn.initial.yaw_rad
            self.ctrl.reset()
            self.last_position_ms = None
            self.log.event("control_start", 0.0, position=[state.x, state.y, state.z], origin=list(self.origin))
        tau = (time_boot_ms - self.t0_ms) / 1000.0
        if tau >= scn.duration_s:
            self._finish("done", "trajectory complete")
        ref = self._reference(tau)
        due = self.last_position_ms is None or time_boot_ms - self.last_position_ms >= self.position_period_ms - 0.5
        if due or self.target_cmd is None:
            self.target_cmd = self.ctrl.position.update(tau, state, ref)
            self.last_position_ms = time_boot_ms
            self._safety_checks(tau, state, ref)
        target = self.target_cmd
        torques = BodyTorques()
        if self.opts.setpoint == "actuator":
            torques = self.ctrl.attitude.update(tau, state, target)
        thrust = self.hover.normalised(target.thrust_n, prof.vehicle.mass_kg)
        self.last_thrust_norm = thrust  # the estimators see the command as meant, derated or not
        tmax = prof.limits.torque_max_nm
        k = self.derate
        sp = Setpoint(self.opts.setpoint, thrust * k, target.roll, target.pitch, target.yaw,
                      (k * torques.roll / tmax[0], k * torques.pitch / tmax[1], k * torques.yaw / tmax[2]))
        self._log_step(tau, state, ref, target, torques, thrust)
        return sp

    def _reference(self, tau: float) -> Reference:
        ref = self.trajectory(min(tau, self.opts.scenario.duration_s))
        ox, oy, oz = self.origin
        ref.x += ox
        ref.y += oy
        ref.z += oz
        ref.psi += self.yaw_offset
        return ref

    def _safety_checks(self, tau: float, state: VehicleState, ref: Reference) -> None:
        safety = self.opts.profile.safety
        init = self.opts.scenario.initial.position_m
        start = (init[0] + self.origin[0], init[1] + self.origin[1], init[2] + self.origin[2])
        fence = geofence_breach(safety.geofence, state, start)
        error = math.dist((state.x, state.y, state.z), (ref.x, ref.y, ref.z))
        if self.faults is not None:
            in_offboard = self.client.status.mode == modes.offboard_mode(self.opts.autopilot)
            self._fault_actions(self.faults.step(tau, state.z, in_offboard, fence is None, error))
        reason = fence or self.guard.update(tau, error)
        if reason:
            self.trigger_failsafe(reason, hand_back="hold")

    def _fault_actions(self, actions: list[Any]) -> None:
        """Carry out what the fault plan decided (in the tick, before its setpoint), and log it."""
        assert self.faults is not None
        for action in actions:
            if isinstance(action, InjectFailure | ClearFailure):
                self.fault_commands.put_nowait(action)
            elif isinstance(action, Derate):
                self.derate = action.factor
            elif isinstance(action, EndDerate):
                self.derate = 1.0
            elif isinstance(action, Abort):
                self.trigger_failsafe(f"fault plan aborted: {action.reason}", hand_back="hold")
        for record in self.faults.pop_records():
            self.log.event("fault_plan", record.t_s, **record.fields())

    def _send(self, sp: Setpoint, time_boot_ms: int, received: float) -> None:
        if not all_finite(*sp.values()):
            self.stats.nonfinite_setpoints_blocked += 1
            self.log.event("nonfinite_setpoint_blocked", self._scenario_time())
            if self.last_setpoint is None:
                return
            sp = self.last_setpoint
        self.link.send(encode(self.link.mav, sp, time_boot_ms, self.target))
        self.last_setpoint = sp
        now = time.monotonic()
        self.stats.setpoints_sent += 1
        self.stats.latency_s.append(now - received)
        self.stats.tick_wall_s.append(now)

    def _log_step(self, tau: float, state: VehicleState, ref: Reference, target: AttitudeTarget,
                  torques: BodyTorques, thrust_norm: float) -> None:
        self.log.step({
            "t": tau, "state": list(state.as_tuple()),
            "ref": [ref.x, ref.y, ref.z, ref.vx, ref.vy, ref.vz, ref.psi],
            "cmd": [target.roll, target.pitch, target.yaw], "thrust_n": target.thrust_n, "thrust_norm": thrust_norm,
            "torques": [torques.roll, torques.pitch, torques.yaw], "estimates": self.ctrl.estimates(),
            "hover_thrust": self.hover.hover, "derate": self.derate,
            "link": {"telemetry": self.stats.telemetry_received, "setpoints": self.stats.setpoints_sent,
                     "rejected_frames": self.link.stats.rejected_frames},
        })

    # --- safety -----------------------------------------------------------------------------

    def _stop_streaming(self, why: str) -> None:
        if self.streaming:
            self.streaming = False
            self.log.event("streaming_stopped", self._scenario_time(), why=why)
            if self.lockstep:
                self.client.send_command(LOCKSTEP_COMMAND, 0.0)  # detach: the bridge runs on in real time

    def trigger_failsafe(self, reason: str, hand_back: str | None = None, latency_s: float | None = None) -> None:
        if self.failsafe["triggered"] or self.finished.is_set():
            return
        t = self._scenario_time()
        if t is not None and latency_s is not None:
            t += latency_s  # telemetry stopped: scenario time froze at the last sample
        action = hand_back or self.opts.profile.safety.failsafe_action
        self.failsafe = {"triggered": True, "reason": reason, "t_s": t, "detection_latency_s": latency_s,
                         "action": action}
        self.log.event("failsafe", self._scenario_time(), reason=reason, action=self.failsafe["action"])
        self._stop_streaming(reason)
        self._finish("failsafe", reason)

    async def fault_command_loop(self) -> None:
        """MAV_CMD_INJECT_FAILURE one at a time, retried; a refused injection stops the plan."""
        while True:
            action = await self.fault_commands.get()
            try:
                result: int | None = await self.client.command(mavlink.MAV_CMD_INJECT_FAILURE, float(action.unit),
                                                               float(action.type), float(action.instance))
                answer = MAV_RESULT_NAMES.get(result, str(result))
            except CommandError as exc:
                result, answer = None, str(exc)
            self.log.event("fault_ack", self._scenario_time(), command=type(action).__name__, unit=action.unit,
                           type=action.type, instance=action.instance, result=answer)
            if result != MAV_RESULT_ACCEPTED and isinstance(action, InjectFailure) and self.faults is not None:
                self._fault_actions(self.faults.stop(self._scenario_time() or 0.0, f"injection {answer}"))
            self.fault_commands.task_done()

    async def watchdog_loop(self) -> None:
        """The wall-clock side of safety: a silent link has no timestamps of its own."""
        while True:
            await asyncio.sleep(0.02)
            if self.streaming and self.phase == Phase.IN_CONTROL:
                now = time.monotonic()
                reason = self.watchdog.expired(now)
                if reason:
                    # from the last sample that arrived to now: how long the node flew blind
                    self.trigger_failsafe(reason, latency_s=now - self.watchdog.last)

    # --- the mission ------------------------------------------------------------------------

    async def connect(self) -> None:
        timeout = self.opts.profile.node.connect_timeout_s
        try:
            await asyncio.wait_for(self.client.first_heartbeat, timeout)
        except TimeoutError:
            raise NodeError(f"no HEARTBEAT from system {self.target[0]} component {self.target[1]} "
                            f"on {self.opts.url} within {timeout:g} s") from None
        self.log.event("connected", None, mode=self.client.status.mode)

    async def setup(self) -> None:
        """Parameters, stream rates, then lockstep (last: simulated time starts when we attach)."""
        prof = self.opts.profile
        if self.opts.autopilot == "px4":
            hover = await self.client.read_param("MPC_THR_HOVER")
            if hover is not None and 0.05 < hover < 0.95:
                self.hover.hover = hover
            self.log.event("hover_thrust_seed", None, value=self.hover.hover,
                           source="MPC_THR_HOVER" if hover is not None else "profile")
        elif self.opts.setpoint == "attitude":
            options = await self.client.read_param("GUID_OPTIONS")
            if options is None or not int(options) & 8:
                raise NodeRefusal("ArduPilot reads SET_ATTITUDE_TARGET thrust as a climb rate unless GUID_OPTIONS "
                                "bit 3 (value 8) is set; set GUID_OPTIONS to include 8 (then reboot) or use "
                                "--setpoint actuator")
        if self.opts.fault_plan is not None:
            enabled = await self.client.read_param("SYS_FAILURE_EN") if self.opts.autopilot == "px4" else None
            refusal = check_plan_allowed(self.opts.allow_fault_injection, enabled, self.opts.fault_plan)
            self.log.event("fault_plan_check", None, allowed=refusal is None, reason=refusal, sys_failure_en=enabled,
                           events=len(self.opts.fault_plan.events))
            if refusal:
                raise NodeRefusal(f"fault plan refused: {refusal}")
        for message_id, rate in ((mavlink.MAVLINK_MSG_ID_ATTITUDE, self.control_hz),
                                 (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, prof.loops.position_hz),
                                 (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 5.0),
                                 (mavlink.MAVLINK_MSG_ID_SYS_STATUS, 5.0)):
            result = await self.client.set_message_interval(message_id, rate)
            if result != MAV_RESULT_ACCEPTED:
                self.log.event("message_interval_refused", None, message=message_id, result=result)
        result = await self.client.command(LOCKSTEP_COMMAND, 1.0, self.control_hz, retries=2)
        self.lockstep = result == MAV_RESULT_ACCEPTED
        if self.lockstep:
            # In lockstep the simulator sets the pace: a pause of its own is not a lost link.
            self.watchdog.timeout_s = max(self.watchdog.timeout_s, LOCKSTEP_TELEMETRY_TIMEOUT_S)
        self.log.event("timing", None, lockstep=self.lockstep, control_hz=self.control_hz)
        self.streaming = True

    async def preflight_timeout(self) -> None:
        """An ACK that never comes (a lost command) must not leave the node waiting for ever."""
        await asyncio.sleep(self.opts.profile.node.connect_timeout_s)
        for name, future in (("arming", self.arm_pending), ("OFFBOARD", self.offboard_pending)):
            if future is not None and not future.done():
                self._finish("error", f"{name}: no COMMAND_ACK")

    async def hand_back(self) -> None:
        """After the trajectory, a failsafe or a signal: leave the vehicle in a safe mode."""
        self._set_phase(Phase.HANDING_BACK, self.outcome.reason)
        with contextlib.suppress(TimeoutError):  # the fault plan's clears are acknowledged before Hold / the pilot
            await asyncio.wait_for(self.fault_commands.join(), 5.0)
        reason = self.outcome.reason
        if reason == "override":
            await asyncio.sleep(GRACE_AFTER_OVERRIDE_S)  # the pilot has it; we only watch
            return
        if self.phase_was_in_control():
            action = self.failsafe.get("action") if reason == "failsafe" else None
            land = (self.opts.auto and reason == "done") or action == "land"
            mode = modes.land_mode(self.opts.autopilot) if land else modes.hold_mode(self.opts.autopilot)
            self.requested_mode = mode
            try:
                await self.client.command_ok(mavlink.MAV_CMD_DO_SET_MODE,
                                             *modes.do_set_mode_params(self.opts.autopilot, mode), what=f"mode {mode}")
                self.log.event("handed_back", self._scenario_time(), mode=mode)
            except CommandError as exc:
                self.log.event("hand_back_failed", self._scenario_time(), error=str(exc))
                return
            if land and self.opts.auto:
                await self._land_and_disarm()

    def phase_was_in_control(self) -> bool:
        return self.t0_ms is not None

    async def _land_and_disarm(self) -> None:
        deadline = time.monotonic() + LAND_TIMEOUT_S
        while not (self.client.status.on_ground or not self.client.status.armed) and time.monotonic() < deadline:
            await asyncio.sleep(0.01)
        if self.client.status.armed:
            with contextlib.suppress(CommandError):
                await self.client.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        self.log.event("landed", self._scenario_time(), armed=self.client.status.armed)

    async def run(self) -> Outcome:
        receiver = asyncio.create_task(self.receive_loop())
        watchdog = asyncio.create_task(self.watchdog_loop())
        fault_commands = asyncio.create_task(self.fault_command_loop())
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(sig, self._finish, "signal", signal.Signals(sig).name)
        try:
            await self.connect()
            self._set_phase(Phase.WAITING_HEALTHY)
            await self.setup()
            self.notifier.ready(f"link up on {self.opts.url}, lockstep={self.lockstep}")
            await self._until_finished(self.preflight_timeout())
            await self.finished.wait()
            self.notifier.stopping(f"handing back: {self.outcome.reason}")
            if self.outcome.reason == "error":
                raise NodeError(self.outcome.detail)
            await self.hand_back()
        except NodeRefusal as exc:
            self._finish("refused", str(exc))
            raise
        except (NodeError, CommandError) as exc:
            self._finish("error", str(exc))
            if self.t0_ms is not None:
                await self.hand_back()
            raise NodeError(str(exc)) from exc
        finally:
            self.notifier.stopping(f"stopping: {self.outcome.reason}")
            self._stop_streaming(self.outcome.reason)
            self._set_phase(Phase.DONE, self.outcome.reason)
            for sig in (signal.SIGTERM, signal.SIGINT):
                with contextlib.suppress(NotImplementedError, RuntimeError):
                    loop.remove_signal_handler(sig)
            for task in (receiver, watchdog, fault_commands):
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
        return self.outcome

    async def _until_finished(self, step: Any) -> None:
        """Run ``step`` unless the flight ends first (signal, failsafe, override)."""
        task = asyncio.ensure_future(step)
        stop = asyncio.ensure_future(self.finished.wait())
        done, _ = await asyncio.wait({task, stop}, return_when=asyncio.FIRST_COMPLETED)
        if task not in done:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        else:
            stop.cancel()
            task.result()
