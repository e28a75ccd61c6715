"""One control step: vehicle state -> reference -> controller -> setpoint, at telemetry time.

Owns everything a step carries over to the next: the controller, the trajectory clock and the
origin and heading it is flown relative to, the braking reference after the trajectory, the last
position-loop target, the hover-thrust learning, the in-flight fit of the autopilot's attitude
response and the prediction over part of it (``delay_predictor.py``). No sockets and no clock:
time is the telemetry's ``time_boot_ms``, and what a step decides goes back to the caller (the
setpoint, the log row), so a step can be run and checked without a vehicle. The node calls, per
tick in control: ``begin`` (the trajectory clock), ``brake`` after the end, ``position`` (its
safety checks run here), ``setpoint``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from rasmc_offboard.core.controllers.factory import make_controller
from rasmc_offboard.core.controllers.pid import PidAttitude
from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.scenario import Scenario
from rasmc_offboard.core.trajectories import make_trajectory
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState
from rasmc_offboard.onboard.attitude_response import MIN_EXPLAINED, believable, fit, slow_response_warning
from rasmc_offboard.onboard.delay_predictor import DelayPredictor
from rasmc_offboard.onboard.flight_log import FlightLog
from rasmc_offboard.onboard.hover_thrust import HoverThrustEstimator
from rasmc_offboard.onboard.rate_command import RateCommand
from rasmc_offboard.onboard.setpoints import Setpoint

STOP_TIME_CONSTANT_S = 1.0  # the braking reference's time constant
RESPONSE_FIT_S = 2.5  # fit the autopilot's attitude response on the first seconds in control
# The pure delay the attitude parameters do not show, identified on the real autopilots' SITL
# (docs/real-sitl-results.md): PX4 SIH 0.10 s, ArduCopter 0.02 s. The in-flight fit refines it.
UNSEEN_ATTITUDE_DELAY_S = {"px4": 0.10, "ardupilot": 0.02}
# With attitude setpoints and the prediction on (delay_predictor.py): the horizon, and the response the
# gains and the position observers are fitted to, as shares of the identified response (lag + delay).
# The fit's split between lag and delay is not reliable in flight (0.12 + 0.04 s and 0.18 + 0.06 s in
# two flights on one bridge, whose PX4 answers clean steps as 0.12 + 0.10 s: scripts/response_shape.py),
# but the sum is, and a lag acts as a delay of its time constant at low frequency. Flown on the bridge's
# PX4 (four benchmark scenarios, FT-RASMC and LQR; docs/behind-the-autopilot.md, "Predicting over the
# autopilot's response"):
# horizon 1.0 with gains fitted to 0.3 rang until the guard, 0.5 with 1.0 was slow, 0.75 with 0.5 in
# between, 0.5 with 0.6 the best for both; the whole delay of each autopilot (0.10 / 0.02 s) with the
# gains fitted to the rest was worse.
PREDICTED_SHARE = 0.5
FITTED_SHARE = 0.6
# With unshaped rate setpoints (PX4) the node's own attitude P loop closes around the autopilot's delay and is
# less damped than a lag behind that delay, which is all the fit describes: the position loop is fitted to this
# many times the response (a phase budget of 0.8 rad instead of 1). At 1 FT-RASMC flew SIH's 20 s circles but
# ended a 10-minute circle on the bridge (its PX4 rate path calibrated to SIH) in the oscillation guard at
# 235 s (0.51 rad peak to peak at 0.8 Hz); at 1.25 it flew the 10 minutes (docs/long-flight.md).
UNSHAPED_RATES_RESPONSE_FACTOR = 1.25
# The led feed-forward (``_led``) where ``node.feedforward_lead`` is "auto". PX4: over the bridge's PX4 it took
# FT-RASMC's circle tracking from 0.065 / 0.035 to 0.046 / 0.021 m (max / RMS) and every controller's helix
# closer; on SIH it was within that simulator's spread. ArduPilot: on real ArduCopter it cost FT-RASMC's circle
# 5 mm of max and 1-2 mm of RMS in both of two alternated pairs (0.041 / 0.026 against 0.036 / 0.022 m), the
# vehicle then 1.5 cm behind its reference where it had been 0.7 cm ahead: ArduCopter needs less lead than the
# response identified in flight (docs/real-sitl-results.md, "The feed-forward, led, flown").
FEEDFORWARD_LEAD_AUTO = {"px4": True, "ardupilot": False}


def control_rate_hz(profile: Profile, setpoint: str) -> float:
    """The node's tick rate: the attitude loop's where the companion runs it (all of it, or its outer part:
    actuator and rate setpoints), the position loop's otherwise."""
    return profile.loops.attitude_hz if setpoint in ("actuator", "rates") else profile.loops.position_hz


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


@dataclass
class PositionStep:
    tau: float  # trajectory time
    ref: Reference  # relative to where control began
    due: bool  # the position loop ran on this tick


class ControlTick:
    def __init__(self, profile: Profile, scenario: Scenario, controller: str, setpoint: str,
                 hover: HoverThrustEstimator, log: FlightLog, autopilot: str = "px4") -> None:
        self.profile, self.scenario, self.setpoint_kind = profile, scenario, setpoint
        self.autopilot = autopilot
        self.hover = hover
        self.log = log
        # With attitude or rate setpoints the autopilot's attitude loop is inside the position loop.
        self.ctrl = make_controller(controller, profile, "own" if setpoint == "actuator" else "autopilot")
        self.trajectory = make_trajectory(scenario.trajectory)
        attitude = profile.controllers.pid.attitude
        # The paper's attitude surface gives RASMC's rate command (att_d' + c e). Unshaped (PX4), the others' is
        # PX4's own attitude loop, P times the error: with the command's rate fed forward as well, real PX4 SIH
        # answered too fast for the response fit to describe (fit RMS 0.03-0.05 rad), the fit restored full gains
        # and the circle rang (docs/real-sitl-results.md).
        surface_rates = controller == "rasmc"
        self.rate_command = RateCommand(profile.controllers.rasmc.attitude.c if surface_rates else
                                        attitude.attitude_p, attitude.rate_max_rad_s, 1.0 / profile.loops.position_hz,
                                        1.0 / profile.loops.attitude_hz, feed_forward=surface_rates)
        # With torque setpoints the autopilot flies the proof of life as soon as it takes OFFBOARD, and PX4
        # shows OFFBOARD in its next 1 Hz HEARTBEAT only: zero torque would leave the attitude open loop for
        # up to a second. So it is held level in the air by the profile's PX4-style attitude loop, without
        # its rate integral: the node cannot tell when that second begins (a pilot selects OFFBOARD), and an
        # integral would wind up meanwhile on the tilt the autopilot itself flies.
        pid = profile.controllers.pid
        self.level_hold = (PidAttitude(replace(pid, attitude=replace(pid.attitude, rate_i=(0.0, 0.0, 0.0))),
                                       profile.vehicle.inertia_kgm2, profile.limits.torque_max_nm,
                                       profile.loops.attitude_hz)
                           if setpoint == "actuator" else None)
        # A tick at least this long after the last position step is the next one: the period less half a tick,
        # since against a real-time autopilot the ticks jitter (on PX4 SIH with attitude setpoints, whose ticks
        # are the position loop's, 5-35 % came a little early and the step fell to the tick after: the loop ran
        # at 39-47 Hz of its 50); in lockstep every tick is on time and the steps are the same as with no margin.
        self.position_due_ms = 1000.0 / profile.loops.position_hz - 500.0 / control_rate_hz(profile, setpoint)
        self.angle_boost = False  # ArduPilot ATC_ANGLE_BOOST: it divides our throttle by cos(tilt) itself
        self.t0_ms: int | None = None  # the trajectory clock's zero: the first tick in control
        self.now_ms = 0
        self.origin = (0.0, 0.0, 0.0)  # the trajectory is flown relative to where control began
        self.yaw_offset = 0.0  # and relative to the heading then
        self.target_cmd: AttitudeTarget | None = None
        self.last_position_ms: int | None = None
        self.stop_from: Reference | None = None  # the trajectory's end, once the node brakes to rest
        self.response_samples: list[tuple[float, ...]] | None = []  # until the response is fitted
        # With attitude setpoints: the state predicted over part of the autopilot's response, once it is known
        self.predictor = (DelayPredictor(profile.vehicle.mass_kg)
                          if setpoint == "attitude" and profile.node.attitude_prediction else None)
        self.predicted: VehicleState | None = None  # what the position loop last flew on, if predicted
        self.feedforward_lead_s = 0.0  # set with the fit: how far ahead the feed-forward acceleration is taken
        self.last_thrust_norm = 0.0
        self.last_velocity: tuple[int, float] | None = None
        self.hover_at_start: float | None = None  # the hover-thrust estimate when control began

    @property
    def started(self) -> bool:
        return self.t0_ms is not None

    def motor_effectiveness(self) -> list[float] | None:
        """The controller's motor-effectiveness estimate (FT-RASMC), read against the thrust calibration
        at the start of control: the hover-thrust estimate takes up part of a collective loss in flight,
        which would otherwise read as the healthy motors gaining (``lab/fault_estimate_report.py``)."""
        est = self.ctrl.estimates()
        if "eff_m1" not in est or self.hover_at_start is None or self.hover.hover <= 0.0:
            return None
        scale = self.hover_at_start / self.hover.hover
        return [est[f"eff_m{i}"] * scale for i in (1, 2, 3, 4)]

    def scenario_time(self, time_s: float | None) -> float | None:
        """Telemetry time ``time_s`` on the trajectory clock; None before control began."""
        if self.t0_ms is None or time_s is None:
            return None
        return time_s - self.t0_ms / 1000.0

    def begin(self, time_boot_ms: int, state: VehicleState, ground_z: float | None) -> float:
        """The trajectory time of this tick; the first one starts the clock where the vehicle is.

        Field: relative to where control began. ``ground_z`` (--auto): the start height is above
        the ground the vehicle took off from (the autopilot's takeoff ends within a few tens of cm of it).
        """
        self.now_ms = time_boot_ms
        scn = self.scenario
        if self.t0_ms is None:
            self.t0_ms = time_boot_ms
            init = scn.initial.position_m
            oz = ground_z if ground_z is not None else state.z - init[2]
            self.origin = (state.x - init[0], state.y - init[1], oz)
            self.yaw_offset = state.psi - scn.initial.yaw_rad
            self.ctrl.reset()
            if self.predictor is not None:
                self.predictor.reset()
                self.predicted = None
            self.last_position_ms = None
            self.hover_at_start = self.hover.hover
            self.rate_command.restart()
            self.log.event("control_start", 0.0, position=[state.x, state.y, state.z], origin=list(self.origin))
        return (time_boot_ms - self.t0_ms) / 1000.0

    def brake(self, state: VehicleState) -> float:
        """After the trajectory: from now on the reference brakes to rest; the vehicle's speed."""
        speed = math.hypot(state.vx, state.vy, state.vz)
        if self.stop_from is None:
            self.stop_from = self.trajectory(self.scenario.duration_s)
            self.log.event("stopping", self.scenario_time(self.now_ms / 1000.0), speed_mps=speed)
        return speed

    def start_position(self) -> tuple[float, float, float]:
        """The scenario's start, where control began (the geofence's centre)."""
        init = self.scenario.initial.position_m
        return init[0] + self.origin[0], init[1] + self.origin[1], init[2] + self.origin[2]

    def reference(self, tau: float) -> Reference:
        end = self.scenario.duration_s
        ref = self.trajectory(tau) if tau < end or self.stop_from is None else \
            stopping_reference(self.stop_from, tau - end, STOP_TIME_CONSTANT_S)
        ox, oy, oz = self.origin
        ref.x += ox
        ref.y += oy
        ref.z += oz
        ref.psi += self.yaw_offset
        return ref

    def position(self, tau: float, state: VehicleState) -> PositionStep:
        """The reference, and the position loop on the ticks that fall on its period: with a delay to
        predict over, on the state and the reference that far ahead (``delay_predictor.py``)."""
        ref = self.reference(tau)
        due = self.last_position_ms is None or self.now_ms - self.last_position_ms >= self.position_due_ms
        if due or self.target_cmd is None:
            predictor = self.predictor
            if predictor is None or predictor.horizon_s <= 0.0:
                self.target_cmd = self.ctrl.position.update(tau, state, self._led(ref, tau))
            else:
                predictor.observe(tau, state)
                self.ctrl.measure(tau, state)
                ahead = self.reference(tau + predictor.horizon_s)
                self.predicted = predictor.predict(tau, state)
                self.target_cmd = self.ctrl.position.update(tau, self.predicted,
                                                            self._led(ahead, tau + predictor.horizon_s))
            if predictor is not None:
                predictor.commanded(tau, self.target_cmd)
            self.last_position_ms = self.now_ms
            due = True
        return PositionStep(tau, ref, due)

    def _led(self, ref: Reference, at: float) -> Reference:
        """``ref`` (the reference at ``at``) with its horizontal acceleration from ``feedforward_lead_s`` later.

        Behind the autopilot's attitude response a tilt commanded now accelerates the vehicle about that
        much later, so a feed-forward of the acceleration due now arrives late: on a circle of radius r
        at w, an error of about r w^3 lead / (the loop's position gain), 3-4 cm on the 1 m/s circles. The
        acceleration the reference will need then cancels it (a preview feed-forward, as in Tomizuka's
        zero-phase-error tracking, 1987). It is outside every loop, so no loop's stability changes;
        position, velocity and the vertical axis (thrust is not behind the attitude loop) stay at ``at``.
        Only a response identified in flight sets it: the guess from the parameters is made slow on
        purpose (safe for the gains' fit) and led the start of the circles 0.15 s too far."""
        if self.feedforward_lead_s <= 0.0:
            return ref
        ahead = self.reference(at + self.feedforward_lead_s)
        return replace(ref, ax=ahead.ax, ay=ahead.ay)

    def setpoint(self, step: PositionStep, state: VehicleState, derate: float) -> tuple[Setpoint, dict[str, Any]]:
        """The attitude loop (``actuator``) or rate command (``rates``) on the position loop's target;
        the setpoint (``derate``: the fault plan's loss of effectiveness) and the step's log row."""
        tau, target = step.tau, self.target_cmd
        assert target is not None
        if step.due and self._position_loop_sees_a_lagging_attitude():
            self._identify_attitude_response(tau, state)
        if step.due and self.setpoint_kind == "rates":
            self.rate_command.new_target(target)
        torques = BodyTorques()
        if self.setpoint_kind == "actuator":
            torques = self.ctrl.attitude.update(tau, state, target)
        thrust = self.hover.normalised(target.thrust_n, self.profile.vehicle.mass_kg)
        self.last_thrust_norm = thrust  # the estimators see the command as meant, derated or not
        sent = thrust * math.cos(state.phi) * math.cos(state.theta) if self.angle_boost else thrust
        k = derate
        rates = self.rate_command.body_rates(state, target) if self.setpoint_kind == "rates" else (0.0, 0.0, 0.0)
        sp = Setpoint(self.setpoint_kind, sent * k, target.roll, target.pitch, target.yaw,
                      self._normalised(torques, k), rates)
        ref = step.ref
        row = {
            "t": tau, "stopping": self.stop_from is not None, "state": list(state.as_tuple()),
            "ref": [ref.x, ref.y, ref.z, ref.vx, ref.vy, ref.vz, ref.psi],
            "cmd": [target.roll, target.pitch, target.yaw],
            "thrust_n": target.thrust_n, "thrust_norm": thrust,
            "torques": [torques.roll, torques.pitch, torques.yaw], "estimates": self.ctrl.estimates(),
            "hover_thrust": self.hover.hover, "derate": derate,
        }
        if self.predicted is not None and self.predictor is not None:  # x, y, vx, vy ahead; the unexplained accel
            p = self.predicted
            row["predicted"] = [p.x, p.y, p.vx, p.vy, *self.predictor.disturbance]
        return sp, row

    def proof_of_life(self, time_s: float, state: VehicleState | None, airborne: bool) -> Setpoint:
        """Level at the current heading: idle on the ground, hover thrust in the air; with torque setpoints,
        in the air, the torques that hold it level (``level_hold``), and none on the ground."""
        yaw = state.psi if state is not None else 0.0
        thrust = self.hover.hover if airborne else 0.0
        self.last_thrust_norm = thrust
        level = AttitudeTarget(0.0, 0.0, 0.0, yaw)
        rates = self.rate_command.body_rates(state, level) if state is not None and self.setpoint_kind == "rates" \
            else (0.0, 0.0, 0.0)
        torque = (0.0, 0.0, 0.0)
        if self.level_hold is not None:
            if state is not None and airborne:
                torque = self._normalised(self.level_hold.update(time_s, state, level))
            else:
                self.level_hold.reset()  # the rate filter starts afresh after the ground or a telemetry gap
        return Setpoint(self.setpoint_kind, thrust, 0.0, 0.0, yaw, torque=torque, rates=rates)

    def _normalised(self, torques: BodyTorques, scale: float = 1.0) -> tuple[float, float, float]:
        """Torques as the actuator setpoint carries them: a share of the profile's limit per axis, times ``scale``."""
        tmax = self.profile.limits.torque_max_nm
        return (scale * torques.roll / tmax[0], scale * torques.pitch / tmax[1], scale * torques.yaw / tmax[2])

    def learn_hover(self, time_boot_ms: int, vz_ned: float, attitude: tuple[float, ...] | None, *,
                    in_control: bool, airborne: bool, in_node_mode: bool) -> None:
        """Learn only airborne and while the autopilot flies our thrust (not on the ground, not ignored)."""
        previous, self.last_velocity = self.last_velocity, (time_boot_ms, vz_ned)
        if previous is None or not in_control or not airborne or not in_node_mode:
            return
        dt = (time_boot_ms - previous[0]) / 1000.0
        if dt <= 0.0 or attitude is None:
            return
        accel_up = -(vz_ned - previous[1]) / dt
        self.hover.update(dt, self.last_thrust_norm, accel_up, attitude[0], attitude[1])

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
        if fitted is None:
            self.log.event("attitude_response", tau, fitted=False, why="too few samples, or nothing commanded")
            return
        found = {"lag_s": fitted.lag_s, "delay_s": fitted.delay_s, "fit_rms_rad": fitted.fit_rms_rad,
                 "explained": fitted.explained}
        if not believable(fitted):
            self.log.event("attitude_response", tau, fitted=False, **found,
                           why=f"the fit explains {fitted.explained:.0%} of the measured tilt's variation "
                               f"(at least {MIN_EXPLAINED:.0%} wanted): noise, not the response")
            return
        self.log.event("attitude_response", tau, **found)
        warning = slow_response_warning(fitted)
        if warning:
            self.log.event("warning", None, what=warning)
        self.fit_position_loop(tau, fitted.effective_s, "identified in flight")

    def _leads(self) -> bool:
        """Whether ``_led`` leads: ``node.feedforward_lead``, its "auto" by autopilot (``FEEDFORWARD_LEAD_AUTO``)."""
        setting = self.profile.node.feedforward_lead
        return setting is True or (setting == "auto" and FEEDFORWARD_LEAD_AUTO[self.autopilot])

    def _position_loop_sees_a_lagging_attitude(self) -> bool:
        """Attitude or rate setpoints: an attitude loop outside the controller (the autopilot's, or with rate
        setpoints the node's rate command over the autopilot's rate loop) answers the position loop's tilt
        command late, so the position loop is fitted to that response. With rate setpoints on real PX4 SIH
        the unfitted loop rang at 0.5 Hz into the oscillation guard (docs/real-sitl-results.md)."""
        return self.setpoint_kind in ("attitude", "rates")

    def _unshaped_rates(self) -> bool:
        """Rate setpoints whose targets the node does not shape (PX4): its own P loop is the attitude loop."""
        return self.setpoint_kind == "rates" and self.rate_command.shaping is None

    def fit_to_parameters(self, time_constant_s: float | None) -> None:
        """Before the flight: the attitude time constant the parameters give (with unshaped rate setpoints,
        the node's own rate command's), plus the delay they do not show."""
        source = "autopilot parameters"
        if self._unshaped_rates():
            time_constant_s, source = self.rate_command.time_constant_s, "the rate command's attitude gain"
        if time_constant_s is None:
            return
        delay = UNSEEN_ATTITUDE_DELAY_S[self.autopilot]
        self.fit_position_loop(None, time_constant_s + delay, f"{source} + {delay:.2f} s delay")

    def fit_position_loop(self, tau: float | None, response_s: float, source: str) -> None:
        """Fit the horizontal position loop to the autopilot's attitude response (lag plus delay), never
        faster than the profile's (``DualLoop.fit_inner_loop``). With the prediction on, it predicts over
        ``PREDICTED_SHARE`` of the response, and gains and position observers are fitted to
        ``FITTED_SHARE`` of it. Only where the attitude answers late (``_position_loop_sees_a_lagging_attitude``)."""
        if not self._position_loop_sees_a_lagging_attitude():
            return
        fitted_s, predicted_s = response_s, 0.0
        if self.predictor is not None and response_s > 0.0:
            predicted_s = PREDICTED_SHARE * response_s
            self.predictor.horizon_s = predicted_s
            fitted_s = FITTED_SHARE * response_s
            self.ctrl.limit_horizontal_observers(1.0 / fitted_s)
        if self._unshaped_rates():
            fitted_s *= UNSHAPED_RATES_RESPONSE_FACTOR
        r = self.ctrl.fit_inner_loop(fitted_s)
        self.ctrl.lump_attitude_loop(response_s)
        if self._leads() and tau is not None:  # measured only: see ``_led``
            self.feedforward_lead_s = max(0.0, response_s - predicted_s)
        self.log.event("position_loop_fit", tau, response_s=response_s, source=source, scale=r,
                       predicted_s=predicted_s, fitted_s=fitted_s, feedforward_lead_s=self.feedforward_lead_s)
