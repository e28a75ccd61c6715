"""The offboard node: MAVLink telemetry in, the dual-loop RASMC, setpoints out, safely.

This module is the asyncio orchestrator; the decisions live in their own units:
``mission_state.py`` (phases and what moves between them), ``control_tick.py`` (one control
step), ``supervisor.py`` (every safety rule and the hand-back that fits), ``command_queue.py``
(commands confirmed by ACK or by what the vehicle shows), ``autopilot_setup.py`` (the handshake
before the flight) and ``mission.py`` (the ``--auto`` takeoff).

The node's mode is OFFBOARD (PX4) or GUIDED_NOGPS (ArduPilot); a mode counts only when the
HEARTBEAT shows it, and control (the trajectory clock) starts then. Field use (the default): the
node never arms or changes mode by itself; it takes over when the pilot selects its mode on an
armed vehicle, flies the scenario relative to where and how it was pointing then, brings the
vehicle to rest and hands back (Hold). With ``auto`` (bench and SITL) it arms, takes off with the
autopilot's own takeoff, enters its mode, flies, lands and disarms.

Timing: one receive loop handles every message. Each ATTITUDE sample is a control tick (the
bridge's lockstep tick, or the stream requested at the control rate): its setpoint is computed
from the telemetry's own ``time_boot_ms`` and sent at once, stamped with it (``docs/lockstep.md``).
Commands are awaited by coroutines and never block a tick; the wall clock only drives the
telemetry watchdog (a silent link has no timestamps of its own).
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import modes
from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.scenario import Scenario
from rasmc_offboard.core.types import VehicleState
from rasmc_offboard.onboard.autopilot_client import (
    MAV_RESULT_ACCEPTED,
    SEVERITY_NAMES,
    AutopilotClient,
    CommandError,
)
from rasmc_offboard.onboard.autopilot_setup import (
    NodeError,
    NodeRefusal,
    check_fault_plan,
    read_autopilot_params,
    refuse_ignored_setpoints,
    request_streams,
)
from rasmc_offboard.onboard.command_queue import CommandQueue, HandBackCommands
from rasmc_offboard.onboard.control_tick import ControlTick, control_rate_hz
from rasmc_offboard.onboard.fault_plan import (
    Abort,
    ClearFailure,
    Derate,
    EndDerate,
    FaultPlan,
    FaultPlanRunner,
    InjectFailure,
)
from rasmc_offboard.onboard.flight_log import FlightLog
from rasmc_offboard.onboard.hover_thrust import HoverThrustEstimator
from rasmc_offboard.onboard.link import LinkClosed, MavlinkLink
from rasmc_offboard.onboard.mission import FIRST_STEP_TIMEOUT_S, AutoTakeoff
from rasmc_offboard.onboard.mission_state import (
    REST_SPEED_MPS,
    Answer,
    Event,
    Phase,
    Takeover,
    field_takeover,
    next_phase,
    rest_verdict,
    tick_answer,
)
from rasmc_offboard.onboard.sd_notify import SystemdNotifier
from rasmc_offboard.onboard.setpoints import Setpoint, encode
from rasmc_offboard.onboard.supervisor import SafetySupervisor, hand_back_action, may_stream, sendable
from rasmc_offboard.onboard.telemetry import TelemetryFilter
from rasmc_offboard.onboard.wait_clock import WaitClock

LOCKSTEP_COMMAND = 31010  # MAV_CMD_USER_1, see docs/lockstep.md
LOCKSTEP_IDLE = 2.0  # its param1 for "tick answered, no setpoint" (docs/lockstep.md)
LOCKSTEP_MONITOR_HZ = 10.0  # the tick rate while the autopilot flies itself: the --auto takeoff, the landing
LOCKSTEP_TELEMETRY_TIMEOUT_S = 2.0
HEARTBEAT_PERIOD_S = 1.0
TELEMETRY_READS = frozenset({"ATTITUDE", "LOCAL_POSITION_NED"})  # what ``_dispatch`` reads itself
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
AUTO_READY_TIMEOUT_S = FIRST_STEP_TIMEOUT_S  # --auto: SYS_STATUS healthy by then (PX4's EKF: 10-40 s)
MISSION_WALL_TIMEOUT_S = 120.0  # takeoff and mode changes in real time, on top of the connect timeout
FAULT_DRAIN_S = 5.0  # the fault plan's clears are acknowledged before Hold / the pilot get the vehicle
# Each ends the flight with a hand-back. SIGHUP: the terminal it was started from closed (an SSH session over
# the vehicle's Wi-Fi dropped), which by default would kill the node mid-flight with nothing handed back.
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)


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
    backend: str = "pymavlink"  # or "mavsdk" (PX4 only; ``mavsdk_link.py``)


@dataclass
class NodeStats:
    telemetry_received: int = 0
    setpoints_sent: int = 0
    nonfinite_setpoints_blocked: int = 0
    latency_s: list[float] = field(default_factory=list)
    tick_wall_s: list[float] = field(default_factory=list)


@dataclass
class Outcome:
    reason: str = "done"  # done | failsafe | override | signal | error | refused
    detail: str = ""
    t_s: float | None = None  # scenario time of the event


class OffboardNode:
    def __init__(self, opts: FlyOptions, link: Any, log: FlightLog, notifier: SystemdNotifier | None = None) -> None:
        self.opts, self.link, self.log = opts, link, log
        self.notifier = notifier or SystemdNotifier(None)
        prof = opts.profile
        self.faults = FaultPlanRunner(opts.fault_plan) if opts.fault_plan is not None else None
        self.derate = 1.0  # fault plan: loss of effectiveness emulated on our own commands
        self.client = AutopilotClient(link, opts.autopilot, prof.node.target_system, prof.node.target_component)
        if isinstance(link, MavlinkLink):  # MAVSDK's link decodes in C++ and posts only what is read
            link.read_only(self.client.reads | TELEMETRY_READS)
        self.client.on_text = self._on_autopilot_text
        self.fault_commands = CommandQueue(self.client, self._fault_answer)
        self.target = (prof.node.target_system, prof.node.target_component)
        self.node_mode = modes.offboard_mode(opts.autopilot)
        self.supervisor = SafetySupervisor(prof.safety, self.node_mode)
        self.telemetry = TelemetryFilter()
        self.waits = WaitClock(lambda: self.telemetry.attitude_time_s)  # the hand-back's: on ticks in lockstep
        self.hover = HoverThrustEstimator(prof.vehicle.hover_thrust_normalised, prof.vehicle.gravity_mps2)
        self.control = ControlTick(prof, opts.scenario, opts.controller, opts.setpoint, self.hover, log, opts.autopilot)
        self.stats = NodeStats()
        self.phase = Phase.CONNECTING
        self.streaming = False
        self.lockstep = False
        self.lockstep_asked = False  # the attach is out, its answer not yet in
        self.tick_hz: float | None = None  # the lockstep tick rate attached at (``_match_tick_rate``)
        self.control_hz = control_rate_hz(prof, opts.setpoint)
        self.last_setpoint: Setpoint | None = None
        self.stream_since_ms: int | None = None  # the setpoint stream has run without a gap since
        # --auto: (time_boot_ms, the autopilot's STATUSTEXT count) at the first tick that found it not ready
        self.unready_since: tuple[int, int] | None = None
        self.takeoff = AutoTakeoff(self.client, opts.autopilot, opts.scenario.initial.position_m[2], self.telemetry,
                                   self._streamed_s, log)
        self.error: str | None = None
        self.warnings: list[str] = []  # for the operator: what the autopilot's settings mean for this flight
        self.on_warning: Callable[[str], None] | None = None  # ``fly`` prints each one as it comes
        self.finished = asyncio.Event()
        self.outcome = Outcome()

    # --- phases and the end of the flight ---------------------------------------------------

    def _advance(self, event: Event, why: str = "") -> None:
        phase = next_phase(self.phase, event)
        if phase is not None:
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
        if reason not in ("refused", "error") and self.phase != Phase.CONNECTING:
            # the hand-back follows (none before there is a vehicle): it answers the ticks from here on
            self._advance(Event.HAND_BACK, reason)
            self.waits.hold_answers()  # lockstep: each until the hand-back has seen its tick (wait_clock.py)
        self.finished.set()

    def _scenario_time(self) -> float | None:
        return self.control.scenario_time(self.telemetry.attitude_time_s)

    def _stop_streaming(self, why: str) -> None:
        if self.streaming:
            self.streaming = False
            self.log.event("streaming_stopped", self._scenario_time(), why=why)
            self.waits.stop_holding()  # a held answer goes out before the detach
            if self.lockstep:
                self.client.send_command(LOCKSTEP_COMMAND, 0.0)  # detach: the bridge runs on in real time

    def trigger_failsafe(self, reason: str, hand_back: str | None = None, latency_s: float | None = None) -> None:
        if self.finished.is_set() or not self.supervisor.trip(reason, self._scenario_time(), hand_back, latency_s):
            return
        self.log.event("failsafe", self._scenario_time(), reason=reason, action=self.supervisor.failsafe["action"])
        self._stop_streaming(reason)
        self._finish("failsafe", reason)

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
            self.waits.ticked()
        elif kind == "LOCAL_POSITION_NED":
            if self.telemetry.position_msg(msg.time_boot_ms, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz):
                self.stats.telemetry_received += 1
                status = self.client.status
                self.control.learn_hover(msg.time_boot_ms, msg.vz, self.telemetry.attitude,
                                         in_control=self.phase == Phase.IN_CONTROL, airborne=status.airborne,
                                         in_node_mode=status.mode == self.node_mode)
        else:
            new_mode = self.client.handle(msg)
            if new_mode is not None:
                self._on_mode_change(new_mode)

    def _on_autopilot_text(self, severity: int, text: str) -> None:
        """What the autopilot tells a ground station (why it refused, what it is doing), in the flight
        log beside what the node did."""
        name = SEVERITY_NAMES[severity] if 0 <= severity < len(SEVERITY_NAMES) else str(severity)
        self.log.event("autopilot_text", self._scenario_time(), severity=name, text=text)

    def _on_mode_change(self, new_mode: str) -> None:
        """Mode changes as the HEARTBEAT shows them: pilot override, and field-mode takeover."""
        status = self.client.status
        self.log.event("mode", self._scenario_time(), from_=status.mode_changes[-1][0], to=new_mode,
                       armed=status.armed)
        if self.supervisor.pilot_override(self.phase == Phase.IN_CONTROL, new_mode, self._scenario_time()):
            self.log.event("pilot_override", self._scenario_time(), mode=new_mode)
            self._stop_streaming("pilot override")
            self._finish("override", f"mode changed to {new_mode} without the node asking")
            return
        takeover = field_takeover(self.phase, new_mode, self.node_mode, status.armed, self.opts.auto)
        if takeover == Takeover.TAKE:
            self._advance(Event.TAKE_CONTROL, f"the pilot selected {new_mode}")
        elif takeover == Takeover.DISARMED:
            self.log.event("not_taking_control", self._scenario_time(), mode=new_mode,
                           why="vehicle disarmed (PX4 returns to the last selected mode on disarm)")

    # --- ticks ------------------------------------------------------------------------------

    def _on_tick(self, msg: Any, received: float) -> None:
        self.notifier.watchdog()  # fed from the control loop itself: a stalled loop stops the pings
        ok = self.telemetry.attitude_msg(msg.time_boot_ms, msg.roll, msg.pitch, msg.yaw, msg.rollspeed,
                                         msg.pitchspeed, msg.yawspeed)
        if ok:
            self.stats.telemetry_received += 1
            self.supervisor.watchdog.feed(received)
        if not self.streaming:
            return
        state = self.telemetry.state() if ok else None
        if state is not None and self.phase in (Phase.WAITING_HEALTHY, Phase.PROOF_OF_LIFE):
            self._preflight(msg.time_boot_ms, state)
        if self.lockstep:
            self._match_tick_rate(msg.time_boot_ms)
        status = self.client.status
        answer = tick_answer(self.phase, state is not None, self.last_setpoint is not None,
                             status.mode == self.node_mode, self.opts.setpoint)
        if answer == Answer.CONTROL:
            assert state is not None
            sp = self._control_step(msg.time_boot_ms, state)
        elif answer == Answer.LAST:
            assert self.last_setpoint is not None
            sp = self.last_setpoint
        else:
            sp = self.control.proof_of_life(msg.time_boot_ms / 1000.0, state, status.armed and not status.on_ground)
        if not self.streaming:
            return
        ready = self.phase not in (Phase.CONNECTING, Phase.WAITING_HEALTHY)
        if may_stream(self.opts.autopilot, self.client.status.mode, self.node_mode, ready):
            if self.stream_since_ms is None:
                self.stream_since_ms = msg.time_boot_ms
            self.waits.answer(self._send, sp, msg.time_boot_ms, received)
        else:
            self.stream_since_ms = None
            if self.lockstep or self.lockstep_asked:  # the bridge waits for an answer to every tick
                self.waits.answer(self.client.send_command, LOCKSTEP_COMMAND, LOCKSTEP_IDLE, float(msg.time_boot_ms))

    def _only_watching(self) -> str | None:
        """Why no tick needs the control rate now, if none does: the autopilot flies itself, before the
        node asks for its mode in an ``--auto`` mission, and once the node has handed back."""
        if self.phase in (Phase.HANDING_BACK, Phase.DONE):
            return "handing back: the node only watches"
        if self.opts.auto and self.phase in (Phase.WAITING_HEALTHY, Phase.PROOF_OF_LIFE) \
                and self.takeoff.autopilot_flies:
            return "--auto: the autopilot flies itself until the node asks for its mode"
        return None

    def _match_tick_rate(self, time_boot_ms: int) -> None:
        """Re-attach at ``LOCKSTEP_MONITOR_HZ`` while the node only watches, at the control rate from the
        tick it asks for its mode (docs/lockstep.md): a control-rate tick costs the same wall time whether
        or not anything is computed in it.

        Sent before this tick's answer, so it takes effect from the next tick on. The first attach was at
        the control rate, so both rates are known to divide the bridge's physics step; a DENIED answer
        would leave the rate before, which the node's ticks do not depend on."""
        why = self._only_watching()
        hz = LOCKSTEP_MONITOR_HZ if why is not None else self.control_hz
        if hz == self.tick_hz:
            return
        self.tick_hz = hz
        self.client.send_command(LOCKSTEP_COMMAND, 1.0, hz)
        self.log.event("timing", self._scenario_time(), lockstep=True, control_hz=hz,
                       why=why or "the node asks for its mode and flies", time_boot_ms=time_boot_ms)

    def _preflight(self, time_boot_ms: int, state: VehicleState) -> None:
        """Healthy -> (auto: the mission's steps, see ``mission.py``), decided on ticks.

        Driven by the telemetry's own time, not by a coroutine polling the wall clock, so in
        lockstep every command lands on the same tick run after run (the runs repeat exactly).
        """
        status = self.client.status
        if self.phase == Phase.WAITING_HEALTHY:
            if status.healthy:
                self._advance(Event.HEALTHY, "vehicle healthy")
            elif self.opts.auto:  # field mode waits for its pilot; --auto reports a vehicle that never gets ready
                if self.unready_since is None:
                    self.unready_since = (time_boot_ms, status.texts_seen)
                elif time_boot_ms - self.unready_since[0] >= AUTO_READY_TIMEOUT_S * 1000.0:
                    self.error = (f"vehicle not ready to arm within {AUTO_READY_TIMEOUT_S:g} s: "
                                  f"{status.not_ready(self.opts.autopilot)}{status.said_since(self.unready_since[1])}")
                    self._finish("error", self.error)
            return
        if not self.opts.auto:
            return  # field: the pilot arms and selects the node's mode
        error = self.takeoff.tick(time_boot_ms, state)
        if error is not None:
            self.error = error
            self._finish("error", error)
        elif self.takeoff.done:
            self._advance(Event.TAKE_CONTROL, f"{self.node_mode} confirmed in HEARTBEAT (--auto)")

    def _streamed_s(self) -> float:
        t = self.telemetry.attitude_time_s
        return 0.0 if self.stream_since_ms is None or t is None else t - self.stream_since_ms / 1000.0

    def _control_step(self, time_boot_ms: int, state: VehicleState) -> Setpoint:
        """One tick in control: the trajectory clock, braking after its end, the position loop and its
        safety checks, the fault plan, then the setpoint (``control_tick.py``)."""
        scn = self.opts.scenario
        tau = self.control.begin(time_boot_ms, state, self.takeoff.ground_z if self.opts.auto else None)
        if tau >= scn.duration_s:
            self._bring_to_rest(tau - scn.duration_s, state)
        step = self.control.position(tau, state)
        if step.due:
            fence, error = self.supervisor.measure(state, step.ref, self.control.start_position())
            if self.faults is not None:
                in_offboard = self.client.status.mode == self.node_mode
                self._fault_actions(self.faults.step(tau, state.z, in_offboard, fence is None, error))
            reason = self.supervisor.flight_guards(tau, state, fence, error)
            if reason:
                self.trigger_failsafe(reason, hand_back="hold")
        sp, row = self.control.setpoint(step, state, self.derate)
        row["link"] = {"telemetry": self.stats.telemetry_received, "setpoints": self.stats.setpoints_sent,
                       "rejected_frames": self.link.stats.rejected_frames}
        self.log.step(row)
        return sp

    def _bring_to_rest(self, since_end_s: float, state: VehicleState) -> None:
        """After the trajectory: brake to rest before handing back (PX4's Hold brakes over metres)."""
        speed = self.control.brake(state)
        verdict = rest_verdict(since_end_s, speed)
        if verdict and not self.finished.is_set():
            self.log.event("at_rest", self._scenario_time(), speed_mps=speed, at_rest=speed < REST_SPEED_MPS)
            self._finish("done", verdict)

    def _send(self, sp: Setpoint, time_boot_ms: int, received: float) -> None:
        good = sendable(sp, self.last_setpoint)
        if good is not sp:
            self.stats.nonfinite_setpoints_blocked += 1
            self.log.event("nonfinite_setpoint_blocked", self._scenario_time())
        if good is None:
            return
        self.link.send(encode(self.link.mav, good, time_boot_ms, self.target))
        self.last_setpoint = good
        now = time.monotonic()
        self.stats.setpoints_sent += 1
        self.stats.latency_s.append(now - received)
        self.stats.tick_wall_s.append(now)

    # --- the fault plan ---------------------------------------------------------------------

    def _fault_actions(self, actions: list[Any]) -> None:
        """Carry out what the fault plan decided (in the tick, before its setpoint), and log it."""
        assert self.faults is not None
        for action in actions:
            if isinstance(action, InjectFailure | ClearFailure):
                self.fault_commands.put(action, mavlink.MAV_CMD_INJECT_FAILURE, float(action.unit),
                                        float(action.type), float(action.instance))
            elif isinstance(action, Derate):
                self.derate = action.factor
            elif isinstance(action, EndDerate):
                self.derate = 1.0
            elif isinstance(action, Abort):
                self.trigger_failsafe(f"fault plan aborted: {action.reason}", hand_back="hold")
        for record in self.faults.pop_records():
            self.log.event("fault_plan", record.t_s, **record.fields())

    def _fault_answer(self, action: InjectFailure | ClearFailure, result: int | None, answer: str) -> None:
        """A refused injection stops the plan (its clears still go out)."""
        self.log.event("fault_ack", self._scenario_time(), command=type(action).__name__, unit=action.unit,
                       type=action.type, instance=action.instance, result=answer)
        if result != MAV_RESULT_ACCEPTED and isinstance(action, InjectFailure) and self.faults is not None:
            self._fault_actions(self.faults.stop(self._scenario_time() or 0.0, f"injection {answer}"))

    # --- coroutines -------------------------------------------------------------------------

    async def watchdog_loop(self) -> None:
        """The wall-clock side of safety: a silent link has no timestamps of its own."""
        while True:
            await asyncio.sleep(0.02)
            in_mission = self.opts.auto and self.takeoff.mission is not None and self.phase == Phase.PROOF_OF_LIFE
            if self.streaming and (self.phase == Phase.IN_CONTROL or in_mission):
                lost = self.supervisor.telemetry_lost(time.monotonic())
                if lost:  # in the --auto takeoff too: the node armed the vehicle, it must not wait blind
                    why = lost[0] if not in_mission else f"{lost[0]} during the --auto mission"
                    self.trigger_failsafe(why, latency_s=lost[1])

    async def heartbeat_loop(self) -> None:
        """1 Hz HEARTBEAT as an onboard controller, so the autopilot and ground stations see the node."""
        while True:
            self.link.send(self.link.mav.heartbeat_encode(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                                          MAV_STATE_ACTIVE))
            await asyncio.sleep(HEARTBEAT_PERIOD_S)

    async def connect(self) -> None:
        timeout = self.opts.profile.node.connect_timeout_s
        try:
            await asyncio.wait_for(self.client.first_heartbeat, timeout)
        except TimeoutError:
            raise NodeError(f"no HEARTBEAT from system {self.target[0]} component {self.target[1]} "
                            f"on {self.opts.url} within {timeout:g} s") from None
        self.log.event("connected", None, mode=self.client.status.mode)

    def warn(self, text: str) -> None:
        """A warning for the operator: logged, shown at once (not on the status line's next refresh: a node
        may not live that long) and kept for the summary."""
        self.warnings.append(text)
        self.log.event("warning", None, what=text)
        if self.on_warning is not None:
            self.on_warning(text)

    async def hold_if_orphaned(self) -> None:
        """A vehicle armed in the node's mode when the node starts is flown by nothing of this node: its
        controller died (this node, restarted by systemd, or another companion), and PX4 with no RC and
        ``NAV_RCL_ACT 0`` or ArduCopter stays so. Streaming a proof of life into it would have the autopilot
        fly a level-at-hover setpoint nothing watches: hand it to the autopilot's hold first (README, "A
        node that dies"). In field mode the pilot may select the node's mode again afterwards."""
        status = self.client.status
        if not (status.armed and status.mode == self.node_mode):
            return
        hold = modes.hold_mode(self.opts.autopilot)
        self.log.event("found_in_node_mode", None, mode=status.mode, on_ground=status.on_ground, asked=hold)
        self.warn(f"the vehicle was armed in {status.mode} when the node started, with nothing of this node flying "
                  f"it (its controller died, or another companion flies it): {hold} requested before anything is "
                  "streamed")
        await self._hand_back_commands().request_mode(hold)

    async def setup(self) -> None:
        """Parameters, stream rates, then lockstep (last: simulated time starts when we attach)."""
        opts, client, loops = self.opts, self.client, self.opts.profile.loops
        await refuse_ignored_setpoints(client, opts.autopilot, opts.setpoint, self.log)
        params = await read_autopilot_params(client, opts.autopilot, self.hover, self.log)
        for warning in params.warnings:
            self.warn(warning)
        self.control.angle_boost = params.angle_boost
        if opts.setpoint == "rates" and params.shaping is not None:  # before the fit, which depends on it
            self.control.rate_command.shape(params.shaping)
            self.log.event("rate_target_shaping", None, input_tc_s=params.shaping.input_tc_s,
                           accel_max_rad_s2=list(params.shaping.accel_max))
        if params.attitude_time_constant_s is not None:
            self.control.fit_to_parameters(params.attitude_time_constant_s)
        if opts.fault_plan is not None:
            await check_fault_plan(client, opts.autopilot, opts.fault_plan, opts.allow_fault_injection, self.log)
        await request_streams(client, {mavlink.MAVLINK_MSG_ID_ATTITUDE: self.control_hz,
                                       mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: loops.position_hz,
                                       mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
                                       mavlink.MAVLINK_MSG_ID_SYS_STATUS: 5.0}, self.log)
        self.streaming = True  # before the attach: its first tick may be read before the ACK's waiter resumes
        self.lockstep_asked = True  # ... and must then be answered too, even with no setpoint
        result = await client.command(LOCKSTEP_COMMAND, 1.0, self.control_hz, retries=2)
        self.lockstep, self.lockstep_asked = result == MAV_RESULT_ACCEPTED, False
        if self.lockstep:
            self.tick_hz = self.control_hz
            self.waits.follow_ticks()
            # In lockstep the simulator sets the pace: a pause of its own is not a lost link.
            watchdog = self.supervisor.watchdog
            watchdog.timeout_s = max(watchdog.timeout_s, LOCKSTEP_TELEMETRY_TIMEOUT_S)
        self.log.event("timing", None, lockstep=self.lockstep, control_hz=self.control_hz)

    async def preflight_timeout(self) -> None:
        """``--auto``: a mission whose ticks stopped (no telemetry) must not leave the node waiting for ever."""
        if not self.opts.auto:
            return
        await asyncio.sleep(self.opts.profile.node.connect_timeout_s + MISSION_WALL_TIMEOUT_S)
        if self.phase != Phase.IN_CONTROL and not self.finished.is_set():
            mission = self.takeoff.mission
            step = mission.current if mission is not None else "waiting for a healthy vehicle"
            self._finish("error", f"--auto mission did not complete: {step}")

    # --- the hand-back ----------------------------------------------------------------------

    async def hand_back(self) -> None:
        """After the trajectory, a failsafe or a signal: ``supervisor.hand_back_action``, carried out."""
        self._advance(Event.HAND_BACK, self.outcome.reason)
        await self.fault_commands.drain(FAULT_DRAIN_S)
        if self.waits.follows_ticks:  # decide on what a tick showed, as every wait after it does
            await self.waits.step()
        status = self.client.status
        taking_off = status.mode == "AUTO.TAKEOFF" or self.takeoff.taking_off
        action = hand_back_action(self.outcome.reason, self.supervisor.failsafe.get("action"),
                                  had_control=self.control.started, auto=self.opts.auto,
                                  autopilot=self.opts.autopilot, armed=status.armed, mode=status.mode,
                                  node_mode=self.node_mode, on_ground=status.on_ground, taking_off=taking_off)
        try:
            await self._hand_back_commands().carry_out(action)
        finally:
            self.waits.stop_holding()

    def _hand_back_commands(self) -> HandBackCommands:
        return HandBackCommands(self.client, self.log, self._scenario_time, lambda: self.supervisor.watchdog.last,
                                clock=self.waits)

    # --- run --------------------------------------------------------------------------------

    def _loop_ended(self, task: asyncio.Task[None]) -> None:
        """A loop that ends mid-flight is a bug: it ends the flight (a failsafe, so the node hands back)
        rather than leave a node that looks alive but no longer answers its ticks or its signals."""
        if task.cancelled() or self.finished.is_set():
            return
        why = f"internal error: {task.get_coro().__qualname__} ended"  # type: ignore[union-attr]
        if task.exception() is not None:
            why += f" with {task.exception()!r}"
        try:
            self.trigger_failsafe(why)
        finally:
            if not self.finished.is_set():  # the failsafe itself broke: end the flight all the same
                self.outcome = Outcome("error", why, None)
                self.finished.set()

    async def run(self) -> Outcome:
        tasks = [asyncio.create_task(loop()) for loop in (self.receive_loop, self.watchdog_loop,
                                                           self.fault_commands.run, self.heartbeat_loop)]
        for task in tasks:
            task.add_done_callback(self._loop_ended)
        loop = asyncio.get_running_loop()
        for sig in STOP_SIGNALS:
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(sig, self._finish, "signal", signal.Signals(sig).name)
        try:
            await self.connect()
            self._advance(Event.CONNECTED)
            await self.hold_if_orphaned()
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
            if self.control.started or (self.opts.auto and self.client.status.armed):
                await self.hand_back()  # ours: it flew, or --auto armed it
            raise NodeError(str(exc)) from exc
        finally:
            self.notifier.stopping(f"stopping: {self.outcome.reason}")
            self._stop_streaming(self.outcome.reason)
            self._advance(Event.STOPPED, self.outcome.reason)
            for sig in STOP_SIGNALS:
                with contextlib.suppress(NotImplementedError, RuntimeError):
                    loop.remove_signal_handler(sig)
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)  # a loop's own error ended the flight already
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
