"""How each autopilot turns a companion's attitude target into rate setpoints, before its rate loop.

Calibrated against real SITL traces (``tests/data/real_sitl/``, ``docs/real-sitl.md``); the
bridge's rate loop (``PidAttitude.update_rates``) is shared by both personalities.

- ArduPilot (``AC_AttitudeControl::input_euler_angle_roll_pitch_euler_rate_yaw`` with rate
  feed-forward on): the target is shaped first. A square-root controller with gain
  ``1 / ATC_INPUT_TC`` and acceleration limit ``ATC_ACCEL_R_MAX`` / ``ATC_ACCEL_P_MAX`` gives the
  shaped target's rate, which moves toward it at most at that acceleration
  (``input_shaping_angle``); the rate setpoint is that rate (feed-forward) plus
  ``ATC_ANG_*_P`` times the error to the shaped target. The measured attitude follows the shaped
  target closely, so ``ATC_INPUT_TC`` sets the lag a companion sees; the bridge adds the shaped
  acceleration as a torque feed-forward to follow it as closely as ArduCopter does.
- PX4 (``AttitudeControl``): no shaping of an offboard target; the rate setpoint is
  ``MC_*_P`` times the attitude error (``PidAttitude.update``).

``step_response`` measures a step the same way on a real trace and on the bridge.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from rasmc_offboard.controllers.base import clamp, wrap_pi
from rasmc_offboard.types import AttitudeTarget, VehicleState


def sqrt_controller(error: float, p: float, accel_max: float, dt: float) -> float:
    """ArduPilot's ``sqrt_controller``: linear near zero, constant deceleration beyond; never overshoots in ``dt``."""
    if accel_max <= 0.0:
        out = error * p
    elif p <= 0.0:
        out = math.copysign(math.sqrt(2.0 * accel_max * abs(error)), error)
    else:
        linear = accel_max / (p * p)
        if abs(error) > linear:
            out = math.copysign(math.sqrt(2.0 * accel_max * (abs(error) - linear / 2.0)), error)
        else:
            out = error * p
    if dt > 0.0 and abs(out) > abs(error) / dt:
        out = error / dt
    return out


@dataclass(frozen=True)
class ArduPilotShapingParams:
    """ArduCopter's defaults (4.7-dev, read from its SITL); ``ATC_INPUT_TC`` comes with each call."""

    accel_max_rad_s2: tuple[float, float, float] = (math.radians(1100.0), math.radians(1100.0), math.radians(270.0))
    angle_p: tuple[float, float, float] = (4.5, 4.5, 4.5)  # ATC_ANG_RLL_P, ATC_ANG_PIT_P, ATC_ANG_YAW_P


class ArduPilotShaping:
    """Shaped roll/pitch/yaw target and its Euler rates; rate setpoints in the body frame (FLU)."""

    def __init__(self, rate_hz: float, params: ArduPilotShapingParams = ArduPilotShapingParams()) -> None:
        self.params = params
        self.dt = 1.0 / rate_hz
        self._angles = [0.0, 0.0, 0.0]
        self._rates = [0.0, 0.0, 0.0]
        self.accel = (0.0, 0.0, 0.0)  # the shaped target's angular acceleration at the last call, body frame
        self._last_t: float | None = None

    def reset(self, st: VehicleState) -> None:
        """Start from the vehicle's attitude and rates (ArduPilot's target follows the vehicle outside these modes)."""
        self._angles = [st.phi, st.theta, st.psi]
        self._rates = [st.p, st.q, st.r]

    def rates(self, t: float, st: VehicleState, target: AttitudeTarget,
              input_tc_s: float) -> tuple[float, float, float]:
        """Body rate setpoints for ``target``; the shaping restarts from the vehicle after a pause."""
        if self._last_t is None or t - self._last_t > 2.5 * self.dt:
            self.reset(st)
        self._last_t = t
        dt = self.dt
        p = self.params
        k = 1.0 / max(input_tc_s, 0.01)  # as ArduPilot: ATC_INPUT_TC 0 means 0.01 s
        commanded = (target.roll, target.pitch, target.yaw)
        measured = (st.phi, st.theta, st.psi)
        euler_rates = []
        accel = []
        for i in range(3):
            error = wrap_pi(commanded[i] - self._angles[i])
            desired = sqrt_controller(error, k, p.accel_max_rad_s2[i], dt)
            step = p.accel_max_rad_s2[i] * dt
            change = clamp(desired - self._rates[i], -step, step)
            accel.append(change / dt)
            self._rates[i] += change
            self._angles[i] = wrap_pi(self._angles[i] + self._rates[i] * dt)
            euler_rates.append(self._rates[i] + p.angle_p[i] * wrap_pi(self._angles[i] - measured[i]))
        self.accel = euler_to_body_rates(st.phi, st.theta, *accel)
        return euler_to_body_rates(st.phi, st.theta, *euler_rates)

    def torque_feedforward(self, inertia: tuple[float, float, float]) -> tuple[float, float, float]:
        """Inertia times the shaped target's acceleration (N m), added to the rate loop's torque.

        ArduCopter's rate loop follows its shaped target within a few milliseconds; the bridge's
        (PX4 gains on the simulated airframe) would add about 50 ms of lag and an overshoot of
        its own without this (``docs/real-sitl.md``).
        """
        return (inertia[0] * self.accel[0], inertia[1] * self.accel[1], inertia[2] * self.accel[2])


def euler_to_body_rates(phi: float, theta: float, dphi: float, dtheta: float, dpsi: float) -> tuple[float, float,
                                                                                                      float]:
    sph, cph = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    return dphi - sth * dpsi, cph * dtheta + sph * cth * dpsi, -sph * dtheta + cph * cth * dpsi


def angle_boost(thrust: float, roll: float, pitch: float) -> float:
    """ArduCopter's ``ATC_ANGLE_BOOST``: throttle divided by the cosine of the target tilt (at most x10)."""
    return thrust / clamp(math.cos(roll) * math.cos(pitch), 0.1, 1.0)


@dataclass(frozen=True)
class StepResponse:
    lag_s: float  # command step to 50 % of the step
    rise_s: float  # 10 % to 90 %


def step_response(t: Sequence[float], angle: Sequence[float], t_step: float, before: float,
                  after: float) -> StepResponse:
    """Lag and 10-90 % rise time of ``angle`` (sampled at ``t``) for a command step at ``t_step``.

    The crossing times are interpolated linearly between samples; the baseline is the command
    before the step (the vehicles track a held attitude to within a few mrad).
    """
    amplitude = after - before
    if amplitude == 0.0:
        raise ValueError("a step of zero size")

    def crossing(level: float) -> float:
        prev_t, prev_y = None, None
        for ti, ai in zip(t, angle):
            if ti < t_step:
                continue
            y = (ai - before) / amplitude
            if y >= level:
                if prev_t is None:
                    return ti
                return prev_t + (level - prev_y) / (y - prev_y) * (ti - prev_t)
            prev_t, prev_y = ti, y
        raise ValueError(f"the response never reached {level:.0%} of the step")

    t10, t50, t90 = crossing(0.1), crossing(0.5), crossing(0.9)
    return StepResponse(t50 - t_step, t90 - t10)


def segment_steps(segment: dict) -> list[tuple[float, float, StepResponse]]:
    """Every command step in a recorded step segment (``scripts/record_real_sitl.py``'s format).

    ``segment["axis"]`` is ``roll`` or ``pitch``; ``commands`` rows are ``[t, roll, pitch, thrust]``,
    ``attitude`` rows ``[t, time_boot_ms, roll, pitch, yaw, ...]`` (MAVLink's NED/FRD, seconds on one
    clock). Returns ``(before, after, response)`` per step.
    """
    column = {"roll": 1, "pitch": 2}[segment["axis"]]
    t = [row[0] for row in segment["attitude"]]
    angle = [row[column + 1] for row in segment["attitude"]]
    commands = segment["commands"]
    out = []
    for prev, row in itertools.pairwise(commands):
        if row[column] != prev[column]:
            out.append((prev[column], row[column], step_response(t, angle, row[0], prev[column], row[column])))
    return out
