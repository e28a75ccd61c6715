"""The offboard node: MAVLink telemetry in, the dual-loop RASMC, setpoints out, safely.

States (each transition logged): ``connecting`` -> ``waiting_healthy`` -> ``proof_of_life``
-> ``in_control`` -> ``handing_back`` -> ``done``.

The node's mode is OFFBOARD (PX4) or GUIDED_NOGPS (ArduPilot). It never sends a setpoint the
autopilot would obey outside that mode: PX4 ignores SET_ATTITUDE_TARGET outside OFFBOARD, so the
node streams proof of life there (PX4 wants a fresh stream before it enters OFFBOARD); ArduCopter
obeys it in GUIDED too, so towards ArduPilot nothing is sent until GUIDED_NOGPS shows. A mode
counts only when the HEARTBEAT shows it, and control (the trajectory clock) starts then.

Field use (the default): the node never arms or changes mode by itself. It takes over when
the pilot selects the node's mode on an armed vehicle, flies the scenario's trajectory relative
to where and how it was pointing when control began, brings the vehicle to rest and hands back
(Hold). With ``auto`` (bench and SITL; ``mission.py``) it arms, takes off with the autopilot's
own takeoff to the scenario's start height, enters its mode, flies, lands and disarms.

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

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import modes
from rasmc_offboard.core.controllers.factory import make_controller
from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.safety import OscillationGuard, TelemetryWatchdog, TrackingGuard, all_finite, geofence_breach
from rasmc_offboard.core.scenario import Scenario
from rasmc_offboard.core.trajectories import make_trajectory
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState
from rasmc_offboard.onboard.attitude_response import AttitudeResponse, fit
from rasmc_offboard.onboard.autopilot_client import MAV_RESULT_ACCEPTED, MAV_RESULT_NAMES, AutopilotClient, CommandError
from rasmc_offboard.onboard.fault_plan import (
    Abort,
    ClearFailure,
    Derate,
    EndDerate,
    FaultPlan,
    FaultPlanRunner,
    InjectFailure,
    check_plan_allowed,
)
from rasmc_offboard.onboard.flight_log import FlightLog
from rasmc_offboard.onboard.hover_thrust import HoverThrustEstimator
from rasmc_offboard.onboard.link import LinkClosed
from rasmc_offboard.onboard.mission import Mission, auto_mission
from rasmc_offboard.onboard.rate_command import RateCommand
from rasmc_offboard.onboard.sd_notify import SystemdNotifier
from rasmc_offboard.onboard.setpoints import Setpoint, encode
from rasmc_offboard.onboard.telemetry import TelemetryFilter

LOCKSTEP_COMMAND = 31010  # MAV_CMD_USER_1, see docs/lockstep.md
LOCKSTEP_IDLE = 2.0  # its param1 for "tick answered, no setpoint" (docs/lockstep.md)
HANDBACK_CONFIRM_S = 3.0  # a hand-back mode must show in the HEARTBEAT within this
LAND_TIMEOUT_S = 60.0
DISARM_TIMEOUT_S = 5.0
LAND_SILENCE_S = 3.0  # telemetry silent this long while landing: stop waiting for a touchdown it cannot see
HEARTBEAT_PERIOD_S = 1.0
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
PX4_ACTUATOR_LAST = (1, 13)  # PX4 acts on SET_ACTUATOR_CONTROL_TARGET up to v1.13 only
# The end of the scenario: the reference brakes from the trajectory's last velocity with this
# time constant, and the node hands back once the vehicle is at rest (or after STOP_MAX_S).
STOP_TIME_CONSTANT_S = 1.0
STOP_MIN_S = 3.0
STOP_MAX_S = 10.0
REST_SPEED_MPS = 0.2
RESPONSE_FIT_S = 2.5  # fit the autopilot's attitude response on the first seconds in control
# The pure delay the attitude parameters do not show, identified on the real autopilots' SITL
# (docs/real-sitl-results.md): PX4 SIH 0.10 s, ArduCopter 0.02 s. The in-flight fit refines it.
UNSEEN_ATTITUDE_DELAY_S = {"px4": 0.10, "ardupilot": 0.02}
MISSION_WALL_TIMEOUT_S = 120.0  # takeoff and mode changes in real time, on top of the connect timeout
ATTITUDE_TC_WARN_S = 0.1  # an attitude response slower than this lags the position loop noticeably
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


def stopping_reference(end: Reference, s: float, time_constant_s: float) -> Reference:
    """From the trajectory's last point, brake to rest with velocity and acceleration continuous.

    Per axis, critically damped: ``v(s) = (v0 + B s) e^(-s/T)`` with ``B = a0 + v0 / T``, so
    ``v(0) = v0`` and ``v'(0) = a0`` (no step in acceleration, hence none in the tilt command);
    ``p`` is its integral from ``p0``. Heading held.
    """
    T = time_constant_s
    decay = math.exp(-s / T)

    def axis(p0: float, v0: float, a0: float) -> tuple[float, float, float]:
        b = a0 + v0 / T
        p = p0 + v0 * T * (1.0 - decay) + b * T * T * (1.0 - decay * (1.0 + s / T))
        return p, (v0 + b * s) * decay, (a0 - b * s / T) * decay

    (x, vx, ax), (y, vy, ay), (z, vz, az) = (axis(end.x, end.vx, end.ax), axis(end.y, end.vy, end.ay),
                                             axis(end.z, end.vz, end.az))
    return Reference(x, y, z, vx, vy, vz, ax, ay, az, end.psi)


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
        self.ctrl = make_controller(opts.controller, prof, "own" if opts.setpoint == "actuator" else "autopilot")
        self.trajectory = make_trajectory(opts.scenario.trajectory)
        self.telemetry = TelemetryFilter()
        self.watchdog = TelemetryWatchdog(prof.safety.telemetry_timeout_s)
        self.guard = TrackingGuard(prof.safety.tracking_error_max_m, prof.safety.tracking_error_time_s,
                                   prof.safety.tracking_guard_after_s)
        self.oscillation = OscillationGuard(prof.safety.oscillation_max_rad, prof.safety.oscillation_min_hz,
                                            prof.safety.oscillation_window_s)
        self.hover = HoverThrustEstimator(prof.vehicle.hover_thrust_normalised, prof.vehicle.gravity_mps2)
        self.stats = NodeStats()
        self.phase = Phase.CONNECTING
        self.streaming = False
        self.lockstep = False
        # The companion runs the attitude loop (all of it, or its outer part) in actuator and rates modes.
        self.control_hz = prof.loops.attitude_hz if opts.setpoint in ("actuator", "rates") else prof.loops.position_hz
        self.rate_command = RateCommand(prof.controllers.rasmc.attitude.c if opts.controller == "rasmc" else
                                        prof.controllers.pid.attitude.attitude_p,
                                        prof.controllers.pid.attitude.rate_max_rad_s, 1.0 / prof.loops.position_hz)
        self.position_period_ms = round(1000.0 / prof.loops.position_hz)
        self.t0_ms: int | None = None
        self.origin = (0.0, 0.0, 0.0)  # the trajectory is flown relative to where control began
        self.yaw_offset = 0.0  # and relative to the heading then
        self.target_cmd: AttitudeTarget | None = None
        self.last_position_ms: int | None = None
        self.last_setpoint: Setpoint | None = None
        self.last_thrust_norm = 0.0
        self.last_velocity: tuple[int, float] | None = None
        self.node_mode = modes.offboard_mode(opts.autopilot)
        self.mission: Mission | None = None  # --auto: built when the vehicle is healthy
        self.stream_since_ms: int | None = None  # the setpoint stream has run without a gap since
        self.ground_z: float | None = None  # local z on the ground before arming (--auto)
        self.angle_boost = False  # ArduPilot ATC_ANGLE_BOOST: it divides our throttle by cos(tilt) itself
        self.stop_from: Reference | None = None  # the trajectory's end, once the node brakes to rest
        self.response_samples: list[tuple[float, ...]] | None = []  # until the response is fitted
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
        """Mode changes as the HEARTBEAT shows them: pilot override, and field-mode takeover."""
        previous = self.client.status.mode_changes[-1][0]
        self.log.event("mode", self._scenario_time(), from_=previous, to=new_mode, armed=self.client.status.armed)
        if self.phase == Phase.IN_CONTROL and new_mode != self.node_mode and new_mode != self.requested_mode \
                and not self.override_detected:
            self.override_detected, self.override_t_s = True, self._scenario_time()
            self.log.event("pilot_override", self._scenario_time(), mode=new_mode)
            self._stop_streaming("pilot override")
            self._finish("override", f"mode changed to {new_mode} without the node asking")
        elif new_mode == self.node_mode and self.phase == Phase.PROOF_OF_LIFE and not self.opts.auto:
            if self.client.status.armed:
                self._take_control(f"the pilot selected {new_mode}")
            else:
                self.log.event("not_taking_control", self._scenario_time(), mode=new_mode,
                               why="vehicle disarmed (PX4 returns to the last selected mode on disarm)")

    def _take_control(self, why: str) -> None:
        self.t0_ms = None  # set at the next tick, from its own timestamp
        self._set_phase(Phase.IN_CONTROL, why)

    def _update_hover_estimate(self, time_boot_ms: int, vz_ned: float) -> None:
        """Learn only airborne and while the autopilot flies our thrust (not on the ground, not ignored)."""
        previous, self.last_velocity = self.last_velocity, (time_boot_ms, vz_ned)
        status = self.client.status
        if previous is None or self.phase != Phase.IN_CONTROL or not status.airborne or status.mode != self.node_mode:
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
            self._preflight(msg.time_boot_ms, state)
        if self.phase == Phase.IN_CONTROL and state is not None:
            sp = self._control_step(msg.time_boot_ms, state)
        elif self.last_setpoint is not None and (state is None or (
                self.phase == Phase.HANDING_BACK and self.client.status.mode == self.node_mode
                and self.opts.setpoint != "rates")):
            # a rejected sample (any phase: never a heading-0 proof of life), or the hand-back's
            # mode change still pending: hold the last command
            sp = self.last_setpoint
        else:
            sp = self._proof_of_life(state)
        if not self.streaming:
            return
        if self._may_send():
            if self.stream_since_ms is None:
                self.stream_since_ms = msg.time_boot_ms
            self._send(sp, msg.time_boot_ms, received)
        else:
            self.stream_since_ms = None
            if self.lockstep:  # the bridge waits for an answer to every tick
                self.client.send_command(LOCKSTEP_COMMAND, LOCKSTEP_IDLE, float(msg.time_boot_ms))

    def _may_send(self) -> bool:
        """Setpoints go out in the node's own mode, and as proof of life only where they are ignored.

        PX4 needs the proof of life (it enters OFFBOARD only with a fresh stream) and ignores it
        elsewhere; ArduCopter needs none and obeys it in GUIDED, so it gets nothing outside GUIDED_NOGPS.
        """
        mode = self.client.status.mode
        if mode == self.node_mode:
            return True
        return self.opts.autopilot == "px4" and not modes.obeys_attitude_setpoints(self.opts.autopilot, mode)

    def _preflight(self, time_boot_ms: int, state: VehicleState) -> None:
        """Healthy -> (auto: the mission's steps, see ``mission.py``), decided on ticks.

        Driven by the telemetry's own time, not by a coroutine polling the wall clock, so in
        lockstep every command lands on the same tick run after run (the runs repeat exactly).
        """
        status = self.client.status
        if self.phase == Phase.WAITING_HEALTHY:
            if status.healthy:
                self._set_phase(Phase.PROOF_OF_LIFE, "vehicle healthy")
            return
        if not self.opts.auto:
            return  # field: the pilot arms and selects the node's mode
        if self.mission is None:
            if status.airborne:
                self.error = (f"--auto starts on the ground, but the vehicle is armed and in the air (mode "
                              f"{status.mode}); land it first, or fly without --auto and select {self.node_mode}")
                self._finish("error", self.error)
                return
            self.mission = self._build_mission()
        if not status.armed:
            self.ground_z = state.z  # where "the ground" is for the takeoff height
        now_s = time_boot_ms / 1000.0
        confirmed = self.mission.tick(now_s, self.client)
        if confirmed is not None:
            self.log.event("mission_step", None, step=confirmed, mode=status.mode, armed=status.armed,
                           z=state.z)
        if self.mission.failure is not None:
            self.error = self.mission.failure
            self._finish("error", self.error)
        elif self.mission.finished:
            self.requested_mode = self.node_mode
            self._take_control(f"{self.node_mode} confirmed in HEARTBEAT (--auto)")

    def _build_mission(self) -> Mission:
        start_height = self.opts.scenario.initial.position_m[2]

        def height() -> float | None:
            st = self.telemetry.state()
            return None if st is None or self.ground_z is None else st.z - self.ground_z

        def climb() -> float | None:
            st = self.telemetry.state()
            return None if st is None else st.vz

        def streamed() -> float:
            t = self.telemetry.attitude_time_s
            return 0.0 if self.stream_since_ms is None or t is None else t - self.stream_since_ms / 1000.0

        mission = auto_mission(self.client, self.opts.autopilot, start_height, height, climb, streamed)
        self.log.event("mission", None, steps=[step.name for step in mission.steps], start_height_m=start_height)
        return mission

    def _proof_of_life(self, state: VehicleState | None) -> Setpoint:
        """Level at the current heading: idle on the ground, hover thrust in the air."""
        yaw = state.psi if state is not None else 0.0
        airborne = self.client.status.armed and not self.client.status.on_ground
        thrust = self.hover.hover if airborne else 0.0
        self.last_thrust_norm = thrust
        level = AttitudeTarget(0.0, 0.0, 0.0, yaw)
        rates = self.rate_command.body_rates(state, level) if state is not None and self.opts.setpoint == "rates" \
            else (0.0, 0.0, 0.0)
        return Setpoint(self.opts.setpoint, thrust, 0.0, 0.0, yaw, rates=rates)

    def _control_step(self, time_boot_ms: int, state: VehicleState) -> Setpoint:
        prof, scn = self.opts.profile, self.opts.scenario
        if self.t0_ms is None:
            self.t0_ms = time_boot_ms
            init = scn.initial.position_m
            # Field: relative to where control began. --auto: the start height is above the ground the
            # vehicle took off from (the autopilot's takeoff ends within a few tens of cm of it).
            oz = self.ground_z if self.opts.auto and self.ground_z is not None else state.z - init[2]
            self.origin = (state.x - init[0], state.y - init[1], oz)
            self.yaw_offset = state.psi - scn.initial.yaw_rad
            self.ctrl.reset()
            self.last_position_ms = None
            self.log.event("control_start", 0.0, position=[state.x, state.y, state.z], origin=list(self.origin))
        tau = (time_boot_ms - self.t0_ms) / 1000.0
        if tau >= scn.duration_s:
            self._bring_to_rest(tau - scn.duration_s, state)
        ref = self._reference(tau)
        due = self.last_position_ms is None or time_boot_ms - self.last_position_ms >= self.position_period_ms - 0.5
        if due or self.target_cmd is None:
            self.target_cmd = self.ctrl.position.update(tau, state, ref)
            self.last_position_ms = time_boot_ms
            self._safety_checks(tau, state, ref)
            if self.opts.setpoint == "attitude":
                self._identify_attitude_response(tau, state)
            if self.opts.setpoint == "rates":
                self.rate_command.new_target(self.target_cmd)
        target = self.target_cmd
        torques = BodyTorques()
        if self.opts.setpoint == "actuator":
            torques = self.ctrl.attitude.update(tau, state, target)
        thrust = self.hover.normalised(target.thrust_n, prof.vehicle.mass_kg)
        self.last_thrust_norm = thrust  # the estimators see the command as meant, derated or not
        sent = thrust * math.cos(state.phi) * math.cos(state.theta) if self.angle_boost else thrust
        tmax = prof.limits.torque_max_nm
        k = self.derate
        rates = self.rate_command.body_rates(state, target) if self.opts.setpoint == "rates" else (0.0, 0.0, 0.0)
        sp = Setpoint(self.opts.setpoint, sent * k, target.roll, target.pitch, target.yaw,
                      (k * torques.roll / tmax[0], k * torques.pitch / tmax[1], k * torques.yaw / tmax[2]), rates)
        self._log_step(tau, state, ref, target, torques, thrust)
        return sp

    def _identify_attitude_response(self, tau: float, state: VehicleState) -> None:
        """Commanded against measured tilt over the first seconds, fitted once (``attitude_response.py``)."""
        target = self.target_cmd
        if self.response_samples is None or target is None:
            return
        self.response_samples.append((tau, target.roll, target.pitch, state.phi, state.theta))
        if tau < RESPONSE_FIT_S:
            return
        data = np.array(self.response_samples)
        self.response_samples = None
        fitted = fit(data[:, 0], data[:, 1:3], data[:, 3:5])
        self.log.event("attitude_response", tau, **({"lag_s": fitted.lag_s, "delay_s": fitted.delay_s,
                                                     "fit_rms_rad": fitted.fit_rms_rad} if fitted else
                                                    {"fitted": False, "why": "too little excitation"}))
        if fitted is not None:
            self._warn_if_slow(fitted)
            self._fit_position_loop(tau, fitted.lag_s + fitted.delay_s, "identified in flight")

    def _fit_position_loop(self, tau: float | None, response_s: float, source: str) -> None:
        """Slow the horizontal position loop to the autopilot's attitude response (never speeds it up)."""
        r = self.ctrl.fit_inner_loop(response_s)
        self.log.event("position_loop_fit", tau, response_s=response_s, source=source, scale=r)

    def _warn_if_slow(self, response: AttitudeResponse) -> None:
        if response.effective_s > ATTITUDE_TC_WARN_S:
            self.log.event("warning", None, what=f"the autopilot's attitude response lags {response.effective_s:.2f} s "
                           f"({response.source}: {response.lag_s:.2f} s lag + {response.delay_s:.2f} s delay); the "
                           "position loop sees it, and gains tuned for a faster inner loop can ring")

    def _bring_to_rest(self, since_end_s: float, state: VehicleState) -> None:
        """After the trajectory: brake to rest before handing back (PX4's Hold brakes over metres)."""
        speed = math.hypot(state.vx, state.vy, state.vz)
        if self.stop_from is None:
            self.stop_from = self.trajectory(self.opts.scenario.duration_s)
            self.log.event("stopping", self._scenario_time(), speed_mps=speed)
        if self.finished.is_set():
            return
        if since_end_s >= STOP_MAX_S or (since_end_s >= STOP_MIN_S and speed < REST_SPEED_MPS):
            self.log.event("at_rest", self._scenario_time(), speed_mps=speed, at_rest=speed < REST_SPEED_MPS)
            self._finish("done", "trajectory complete, vehicle at rest" if speed < REST_SPEED_MPS
                         else f"trajectory complete, still at {speed:.2f} m/s after {STOP_MAX_S:g} s")

    def _reference(self, tau: float) -> Reference:
        end = self.opts.scenario.duration_s
        ref = self.trajectory(tau) if tau < end or self.stop_from is None else \
            stopping_reference(self.stop_from, tau - end, STOP_TIME_CONSTANT_S)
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
        reason = fence or self.guard.update(tau, error) or self.oscillation.update(tau, state.phi, state.theta)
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
            "t": tau, "stopping": self.stop_from is not None, "state": list(state.as_tuple()),
            "ref": [ref.x, ref.y, ref.z, ref.vx, ref.vy, ref.vz, ref.psi],
            "cmd": [target.roll, target.pitch, target.yaw],
            "thrust_n": target.thrust_n, "thrust_norm": thrust_norm,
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
        await self._check_setpoint_mode()
        await self._read_autopilot_params()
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
        self.streaming = True  # before the attach: its first tick may be read before the ACK's waiter resumes
        result = await self.client.command(LOCKSTEP_COMMAND, 1.0, self.control_hz, retries=2)
        self.lockstep = result == MAV_RESULT_ACCEPTED
        if self.lockstep:
            # In lockstep the simulator sets the pace: a pause of its own is not a lost link.
            self.watchdog.timeout_s = max(self.watchdog.timeout_s, LOCKSTEP_TELEMETRY_TIMEOUT_S)
        self.log.event("timing", None, lockstep=self.lockstep, control_hz=self.control_hz)

    async def _check_setpoint_mode(self) -> None:
        """Refuse a setpoint kind the autopilot ignores, naming one it accepts."""
        if self.opts.setpoint != "actuator":
            return
        if self.opts.autopilot == "ardupilot":
            raise NodeRefusal("ArduPilot has no handler for SET_ACTUATOR_CONTROL_TARGET (torque setpoints would be "
                              "ignored); use --setpoint attitude")
        self.client.request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        for _ in range(150):
            if self.client.status.version is not None:
                break
            await asyncio.sleep(0.01)
        version = self.client.status.version
        self.log.event("autopilot_version", None, version=list(version) if version else None)
        if version is None or version[:2] > PX4_ACTUATOR_LAST:
            shown = "unknown (no AUTOPILOT_VERSION)" if version is None else ".".join(map(str, version))
            raise NodeRefusal(f"PX4 {shown} ignores SET_ACTUATOR_CONTROL_TARGET (only PX4 <= 1.13 acts on it, "
                              "and OFFBOARD is refused with only that stream); use --setpoint attitude")

    async def _read_autopilot_params(self) -> None:
        """What the autopilot does to our setpoints: hover throttle, angle boost, attitude shaping."""
        read = self.client.read_param
        if self.opts.autopilot == "px4":
            names = ("MPC_THR_HOVER", "MC_ROLL_P", "MC_PITCH_P", "COM_OF_LOSS_T")
        else:
            names = ("MOT_THST_HOVER", "ATC_ANGLE_BOOST", "ATC_INPUT_TC", "GUID_OPTIONS", "GUID_TIMEOUT")
        values = dict(zip(names, await asyncio.gather(*(read(name) for name in names)), strict=True))
        hover_name = names[0]
        hover = values[hover_name]
        if hover is not None and 0.05 < hover < 0.95:
            self.hover.hover = hover
        self.log.event("hover_thrust_seed", None, value=self.hover.hover,
                       source=hover_name if hover is not None and 0.05 < hover < 0.95 else "profile")
        if self.opts.autopilot == "px4":
            p = values["MC_ROLL_P"]
            attitude_tc = 1.0 / p if p else None  # PX4's attitude P loop: first order, tau = 1 / P
        else:
            options = values["GUID_OPTIONS"]
            if options is None or not int(options) & 8:
                raise NodeRefusal("ArduPilot reads SET_ATTITUDE_TARGET thrust as a climb rate unless GUID_OPTIONS "
                                  "bit 3 (value 8) is set; set GUID_OPTIONS to include 8 (then reboot)")
            boost = values["ATC_ANGLE_BOOST"]
            self.angle_boost = boost is None or bool(boost)  # absent means its default: on
            attitude_tc = values["ATC_INPUT_TC"]
        self.log.event("autopilot_params", None, angle_boost_compensated=self.angle_boost,
                       attitude_time_constant_s=attitude_tc, **values)
        if attitude_tc is not None:
            self._warn_if_slow(AttitudeResponse(attitude_tc, 0.0))
            if self.opts.setpoint == "attitude":
                delay = UNSEEN_ATTITUDE_DELAY_S[self.opts.autopilot]
                self._fit_position_loop(None, attitude_tc + delay, f"autopilot parameters + {delay:.2f} s delay")

    async def preflight_timeout(self) -> None:
        """``--auto``: a mission whose ticks stopped (no telemetry) must not leave the node waiting for ever."""
        if not self.opts.auto:
            return
        await asyncio.sleep(self.opts.profile.node.connect_timeout_s + MISSION_WALL_TIMEOUT_S)
        if self.phase != Phase.IN_CONTROL and not self.finished.is_set():
            step = self.mission.current if self.mission is not None else "waiting for a healthy vehicle"
            self._finish("error", f"--auto mission did not complete: {step}")

    async def heartbeat_loop(self) -> None:
        """1 Hz HEARTBEAT as an onboard controller, so the autopilot and ground stations see the node."""
        while True:
            self.link.send(self.link.mav.heartbeat_encode(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                                          MAV_STATE_ACTIVE))
            await asyncio.sleep(HEARTBEAT_PERIOD_S)

    async def hand_back(self) -> None:
        """After the trajectory, a failsafe or a signal: leave the vehicle in a mode that fits its state.

        Airborne: Hold, or LAND (``--auto`` done, or ``failsafe_action: land``), confirmed by the
        HEARTBEAT; then (``--auto``) wait for touchdown and the disarm. On the ground and armed
        (``--auto``): disarm. Disarmed: never LAND (PX4 then refuses to arm until the mode changes);
        PX4 left in OFFBOARD after a disarm is put in Hold so the next arming does not start there.
        """
        self._set_phase(Phase.HANDING_BACK, self.outcome.reason)
        with contextlib.suppress(TimeoutError):  # the fault plan's clears are acknowledged before Hold / the pilot
            await asyncio.wait_for(self.fault_commands.join(), 5.0)
        reason = self.outcome.reason
        if reason == "override":
            await asyncio.sleep(GRACE_AFTER_OVERRIDE_S)  # the pilot has it; we only watch
            return
        status = self.client.status
        if not (self.phase_was_in_control() or (self.opts.auto and status.armed)):
            return  # never had the vehicle, and did not arm it
        hold = modes.hold_mode(self.opts.autopilot)
        if not status.armed:
            if self.opts.autopilot == "px4" and status.mode == self.node_mode:
                await self._request_mode(hold)
            else:
                self.log.event("handed_back", self._scenario_time(), mode=status.mode, armed=False)
            return
        taking_off = status.mode == "AUTO.TAKEOFF" or (self.mission is not None and not self.mission.finished
                                                        and (self.mission.current or "").startswith("takeoff"))
        if status.on_ground and not taking_off:  # a takeoff under way leaves the ground any moment: Hold it
            if self.opts.auto:
                await self._disarm()
            else:
                await self._request_mode(hold)
            return
        action = self.failsafe.get("action") if reason == "failsafe" else None
        land = (self.opts.auto and reason == "done") or action == "land"
        if await self._request_mode(modes.land_mode(self.opts.autopilot) if land else hold) and land and self.opts.auto:
            await self._land_and_disarm()

    async def _request_mode(self, mode: str) -> bool:
        self.requested_mode = mode
        confirmed = await self.client.set_mode_confirmed(mode, HANDBACK_CONFIRM_S)
        if confirmed:
            self.log.event("handed_back", self._scenario_time(), mode=mode, armed=self.client.status.armed)
        else:
            self.log.event("hand_back_failed", self._scenario_time(), mode=mode, shown=self.client.status.mode,
                           last_ack=self.client.last_ack_name(mavlink.MAV_CMD_DO_SET_MODE))
        return confirmed

    def phase_was_in_control(self) -> bool:
        return self.t0_ms is not None

    async def _land_and_disarm(self) -> None:
        """Wait for the touchdown the autopilot reports, then the disarm; never disarm blind."""
        status = self.client.status
        deadline = time.monotonic() + LAND_TIMEOUT_S
        while status.armed and not status.on_ground and time.monotonic() < deadline:
            last = self.watchdog.last
            if last is not None and time.monotonic() - last > LAND_SILENCE_S:
                self.log.event("landing_unseen", self._scenario_time(),
                               why=f"no telemetry for {LAND_SILENCE_S:g} s: the autopilot's LAND goes on unwatched")
                return
            await asyncio.sleep(0.01)
        self.log.event("landed", self._scenario_time(), on_ground=status.on_ground, armed=status.armed)
        if status.on_ground:
            await self._disarm()

    async def _disarm(self) -> None:
        """The autopilot's own landed disarm first; then ask, confirmed by the HEARTBEAT."""
        status = self.client.status
        deadline = time.monotonic() + DISARM_TIMEOUT_S
        asked = False
        while status.armed and time.monotonic() < deadline:
            if not asked and time.monotonic() > deadline - DISARM_TIMEOUT_S / 2:
                self.client.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
                asked = True
            await asyncio.sleep(0.01)
        self.log.event("disarmed" if not status.armed else "disarm_failed", self._scenario_time(),
                       asked=asked, last_ack=self.client.last_ack_name(mavlink.MAV_CMD_COMPONENT_ARM_DISARM))

    async def run(self) -> Outcome:
        receiver = asyncio.create_task(self.receive_loop())
        watchdog = asyncio.create_task(self.watchdog_loop())
        fault_commands = asyncio.create_task(self.fault_command_loop())
        heartbeat = asyncio.create_task(self.heartbeat_loop())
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
            if self.t0_ms is not None or (self.opts.auto and self.client.status.armed):
                await self.hand_back()  # ours: it flew, or --auto armed it
            raise NodeError(str(exc)) from exc
        finally:
            self.notifier.stopping(f"stopping: {self.outcome.reason}")
            self._stop_streaming(self.outcome.reason)
            self._set_phase(Phase.DONE, self.outcome.reason)
            for sig in (signal.SIGTERM, signal.SIGINT):
                with contextlib.suppress(NotImplementedError, RuntimeError):
                    loop.remove_signal_handler(sig)
            for task in (receiver, watchdog, fault_commands, heartbeat):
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
