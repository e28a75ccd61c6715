"""How each autopilot answers a companion's attitude target, calibrated against real SITL.

The traces (``tests/data/real_sitl/``, recorded by ``scripts/record_real_sitl.py``) give the lag
(command to 50 % of an attitude step) and 10-90 % rise time of each real autopilot;
``tests/test_bridge_calibration.py`` holds the bridge within 20 % of both. The bridge's rate loop
(``PidAttitude``, PX4's structure and gains on the simulated airframe) is shared; what differs is
the path from the target to it:

- ArduPilot (``AC_AttitudeControl::input_quaternion`` with rate feed-forward): the target is
  shaped first. A square-root controller with gain ``1 / ATC_INPUT_TC`` and acceleration limit
  ``ATC_ACCEL_R_MAX`` / ``ATC_ACCEL_P_MAX`` gives the shaped target's rate, which moves toward it at
  most at that acceleration (``input_shaping_angle``); the rate setpoint is that rate plus
  ``ATC_ANG_*_P`` times the error to the shaped target. ArduCopter's rate loop follows the shaped
  target within milliseconds; the bridge's would add about 50 ms and an overshoot, so the shaped
  acceleration is added as a torque feed-forward. ``ATC_INPUT_TC`` is a bridge parameter.
- PX4 (``AttitudeControl``): an offboard target is not shaped; the rate setpoint is ``MC_*_P``
  times the attitude error. Real PX4 SIH still answers about 50 ms later and 50 % slower than the
  bridge's loop alone, from the rate loop and motor dynamics of its airframe; a first-order lag
  of ``PX4_RESPONSE_LAG_S`` on the target stands for them. A companion's rate setpoint reaches
  SIH's rate loop later than the bridge's too: ``PX4_RATE_DELAY_S`` of pure delay on it. Both are
  calibrations, not PX4 algorithms.

``step_response`` and ``segment_steps`` measure a step the same way on a real trace and on the bridge.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from rasmc_offboard.core.controllers.base import clamp, wrap_pi
from rasmc_offboard.core.controllers.pid import PidAttitude
from rasmc_offboard.core.frames import euler_to_body_rates
from rasmc_offboard.core.shaping import input_tc_gain, shape_axis, slew
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, VehicleState

PX4_RESPONSE_LAG_S = 0.07  # fitted to PX4 SIH (docs/real-sitl.md): lag 0.20 / rise 0.26 s against 0.19 / 0.30 s
# With the node's rate command (P 6.5 on the error, no feed-forward) the response the node identifies in flight
# on real PX4 SIH is a 0.04 s lag behind a 0.12 s delay; on the bridge without this delay 0.08-0.10 + 0.04-0.06 s,
# with it 0.04 + 0.12 s. The node's earlier law (the target's rate fed forward, no fit) rang into the oscillation
# guard on SIH and, with it, on the bridge; without it, the bridge flew it (docs/real-sitl-results.md).
PX4_RATE_DELAY_S = 0.04
RESTART_TICKS = 2.5  # a pause longer than this many inner-loop periods restarts the shaping from the vehicle


def resumed_after_pause(last_t: float | None, t: float, dt: float) -> bool:
    """The first call, or the first after more than ``RESTART_TICKS`` periods without one (the vehicle was out
    of the companion's hands): state carried from before must start afresh."""
    return last_t is None or t - last_t > RESTART_TICKS * dt


@dataclass(frozen=True)
class ArduPilotShapingParams:
    """ArduCopter's defaults (4.7-dev, read from its SITL); ``ATC_INPUT_TC`` and the acceleration limits
    ``ATC_ACCEL_R/P/Y_MAX`` (bridge parameters) come with each call."""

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

    def torques(self, t: float, st: VehicleState, target: AttitudeTarget, inner: PidAttitude,
                inertia: tuple[float, float, float], input_tc_s: float,
                accel_max: tuple[float, float, float]) -> BodyTorques:
        tq = inner.update_rates(t, st, *self.rates(t, st, target, input_tc_s, accel_max))
        ff = self.torque_feedforward(inertia)
        return BodyTorques(tq.roll + ff[0], tq.pitch + ff[1], tq.yaw + ff[2])

    def rate_torques(self, t: float, st: VehicleState, rates: tuple[float, float, float], inner: PidAttitude,
                     inertia: tuple[float, float, float], accel_max: tuple[float, float, float]) -> BodyTorques:
        """Body-rate setpoints (FLU) slewed toward at most at ``accel_max``, as ArduCopter's
        ``input_rate_bf_roll_pitch_yaw_rads`` does (``input_shaping_ang_vel``), into the rate loop with the
        slew's torque feed-forward. ArduCopter also integrates the slewed rates into an attitude target
        that its angle loop holds; the bridge flies the slewed rates alone."""
        self._restart_after_pause(t, st)
        accel = []
        for i in range(3):
            change = slew(self._rates[i], rates[i], accel_max[i], self.dt)
            accel.append(change / self.dt)
            self._rates[i] += change
        self.accel = (accel[0], accel[1], accel[2])
        tq = inner.update_rates(t, st, *self._rates)
        ff = self.torque_feedforward(inertia)
        return BodyTorques(tq.roll + ff[0], tq.pitch + ff[1], tq.yaw + ff[2])

    def _restart_after_pause(self, t: float, st: VehicleState) -> None:
        if resumed_after_pause(self._last_t, t, self.dt):
            self.reset(st)
        self._last_t = t

    def rates(self, t: float, st: VehicleState, target: AttitudeTarget, input_tc_s: float,
              accel_max: tuple[float, float, float]) -> tuple[float, float, float]:
        """Body rate setpoints for ``target``; the shaping restarts from the vehicle after a pause."""
        self._restart_after_pause(t, st)
        dt = self.dt
        p = self.params
        k = input_tc_gain(input_tc_s)
        commanded = (target.roll, target.pitch, target.yaw)
        measured = (st.phi, st.theta, st.psi)
        euler_rates = []
        accel = []
        for i in range(3):
            self._angles[i], self._rates[i], change = shape_axis(self._angles[i], self._rates[i], commanded[i], k,
                                                                 accel_max[i], dt)
            accel.append(change / dt)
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


class Px4Response:
    """PX4: the target, lagged by ``PX4_RESPONSE_LAG_S`` (roll and pitch), into PX4's attitude P and rate loop;
    a rate setpoint, delayed by ``PX4_RATE_DELAY_S``, into the rate loop."""

    def __init__(self, rate_hz: float, lag_s: float = PX4_RESPONSE_LAG_S,
                 rate_delay_s: float = PX4_RATE_DELAY_S) -> None:
        self.dt = 1.0 / rate_hz
        self.alpha = 1.0 - math.exp(-self.dt / lag_s)
        self._roll = self._pitch = 0.0
        self._last_t: float | None = None
        self.rate_delay_s = rate_delay_s
        self._rates: deque[tuple[float, tuple[float, float, float]]] = deque()  # (time, rates) not yet due
        self._rates_t: float | None = None

    def delayed_rates(self, t: float, rates: tuple[float, float, float]) -> tuple[float, float, float]:
        """The rate setpoint of ``rate_delay_s`` ago (the oldest one, until that long has passed). After a
        pause of more than ``RESTART_TICKS`` periods (the vehicle out of the companion's hands) it starts afresh."""
        if resumed_after_pause(self._rates_t, t, self.dt):
            self._rates.clear()
        self._rates_t = t
        self._rates.append((t, rates))
        while len(self._rates) > 1 and self._rates[1][0] <= t - self.rate_delay_s + 1e-9:
            self._rates.popleft()
        return self._rates[0][1]

    def torques(self, t: float, st: VehicleState, target: AttitudeTarget, inner: PidAttitude) -> BodyTorques:
        if resumed_after_pause(self._last_t, t, self.dt):
            self._roll, self._pitch = st.phi, st.theta
        self._last_t = t
        self._roll += self.alpha * (target.roll - self._roll)
        self._pitch += self.alpha * (target.pitch - self._pitch)
        return inner.update(t, st, AttitudeTarget(target.thrust_n, self._roll, self._pitch, target.yaw))


def angle_boost(thrust: float, roll: float, pitch: float) -> float:
    """ArduCopter's ``ATC_ANGLE_BOOST``: throttle divided by the cosine of the lean angle (at most x10).

    The lean is the vehicle's own (``AC_AttitudeControl::thrust_vector_rotation_angles``: the body
    thrust vector against the vertical), so callers pass the measured roll and pitch."""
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
    ``attitude`` rows ``[t, time_boot_ms, roll, pitch, yaw, ...]`` (MAVLink's NED/FRD; ``t`` in
    seconds on the commands' clock). A sample is placed at its ``time_boot_ms`` on that clock (the
    offset of the least-delayed sample), so a late delivery on a loaded host does not count as
    vehicle lag. Returns ``(before, after, response)`` per step.
    """
    column = {"roll": 1, "pitch": 2}[segment["axis"]]
    rows = segment["attitude"]
    offset = min(row[0] - row[1] / 1000.0 for row in rows)
    t = [row[1] / 1000.0 + offset for row in rows]
    angle = [row[column + 1] for row in rows]
    commands = segment["commands"]
    out = []
    for prev, row in itertools.pairwise(commands):
        if row[column] != prev[column]:
            out.append((prev[column], row[column], step_response(t, angle, row[0], prev[column], row[column])))
    return out
