"""Body-rate setpoints: the attitude loop's outer part on the companion, the autopilot's rate loop inside.

PX4 and ArduCopter accept nothing lower than body rates + thrust today (SET_ATTITUDE_TARGET with
the attitude ignored), so this is how more than the position loop runs on the companion.

The reduction from the paper's torque law (Eqs. 22-40): per axis the surface is
``s = e' + c e`` with ``e = att_d - att``. The torque law drives ``s`` to zero; with a rate loop
that tracks its command (the autopilot's, much faster than the surface), the companion can
instead command the attitude rate at which ``s = 0`` holds: ``att' = att_d' + c e``, so
``e' = -c e`` and the error decays at the surface's own rate. The adaptive drag and bound terms
of the torque law act on torques and have no place here: the rate loop rejects torque
disturbances. ``c`` is RASMC's attitude surface; the other controllers use the attitude P gain
that PX4's own attitude loop would (``controllers.pid.attitude.attitude_p``) and, unshaped, no
``att_d'``: PX4's attitude loop is ``P e`` alone (``feed_forward``). Euler rates become
body rates through the ZYX kinematics, limited to ``rate_max_rad_s``. ``att_d'`` is the position
loop's command differentiated and low-passed (it changes only at the position rate).

**On ArduCopter the target is shaped first** (``shape``), as ArduCopter shapes its own attitude
targets (``AC_AttitudeControl::input_shaping_angle``, ``core/shaping.py``): a square-root controller of gain
``1 / ATC_INPUT_TC`` and acceleration limit ``ATC_ACCEL_*_MAX`` moves a shaped target toward the
command, its rate slewed at most at that acceleration; the rate command is the shaped target's rate
plus ``c`` times the error to it. ArduCopter slews every rate setpoint at ``ATC_ACCEL_*_MAX`` itself
(``input_rate_bf_roll_pitch_yaw_rads``), and the unshaped law asked it for +-3.8 rad/s, flipping every
0.4-0.6 s: the raw ``att_d'`` of a target that jumps, and ``c e`` on the 0.4-0.6 rad errors that
followed. Real ArduCopter took its rate 0.2-0.4 s late and every circle rang into the oscillation
guard within 4.4 s (docs/real-sitl-results.md). PX4 hands a rate setpoint to its rate loop as it is,
and gets the law above unshaped. On real PX4 SIH the feed-forward made the attitude answer faster than
a lag behind a delay describes (fit RMS 0.03-0.05 rad against 0.004-0.016 without it); the position
loop, fitted to that, rang into the oscillation guard. Without it the response is PX4's own attitude
loop's (0.04-0.16 s lag + 0.10-0.12 s delay) and the fitted loop flies (``control_tick.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rasmc_offboard.core.frames import euler_to_body_rates, wrap_pi
from rasmc_offboard.core.shaping import input_tc_gain, shape_axis
from rasmc_offboard.core.types import AttitudeTarget, VehicleState

Vec3 = tuple[float, float, float]
DERIVATIVE_CUTOFF_HZ = 10.0


@dataclass(frozen=True)
class TargetShaping:
    """ArduCopter's shaping of an attitude target: ``ATC_INPUT_TC`` (s) and ``ATC_ACCEL_R/P/Y_MAX`` (rad/s^2)."""

    input_tc_s: float
    accel_max: Vec3


class RateCommand:
    def __init__(self, gains: Vec3, rate_max: Vec3, position_period_s: float, tick_s: float,
                 feed_forward: bool = True) -> None:
        self.gains = gains
        self.rate_max = rate_max
        self.period = position_period_s
        self.tick_s = tick_s  # body_rates runs once per control tick
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * DERIVATIVE_CUTOFF_HZ * position_period_s)
        self._last: Vec3 | None = None
        self._rate: Vec3 = (0.0, 0.0, 0.0)
        self.shaping: TargetShaping | None = None
        self.feed_forward = feed_forward  # att_d' in the unshaped law; off: PX4's own attitude P loop (``P e`` only)
        self._shaped: tuple[list[float], list[float]] | None = None  # Euler angles and rates of the shaped target

    def shape(self, shaping: TargetShaping) -> None:
        """Shape targets from now on, as the autopilot would (ArduCopter's parameters)."""
        self.shaping = shaping
        self._shaped = None

    @property
    def time_constant_s(self) -> float:
        """The attitude's time constant under the unshaped law, ``1 / c`` on the slower of roll and pitch
        (with a rate loop that tracks its command; the autopilot's delay comes on top)."""
        return 1.0 / min(self.gains[0], self.gains[1])

    def restart(self) -> None:
        """The shaped target starts afresh from the vehicle at the next tick (control begins)."""
        self._shaped = None

    def new_target(self, target: AttitudeTarget) -> None:
        """Each position-loop command: update the filtered derivative of the attitude command."""
        now = (target.roll, target.pitch, target.yaw)
        if self._last is not None:
            raw = ((now[0] - self._last[0]) / self.period, (now[1] - self._last[1]) / self.period,
                   wrap_pi(now[2] - self._last[2]) / self.period)
            a = self._alpha
            self._rate = (self._rate[0] + a * (raw[0] - self._rate[0]), self._rate[1] + a * (raw[1] - self._rate[1]),
                          self._rate[2] + a * (raw[2] - self._rate[2]))
        self._last = now

    def body_rates(self, state: VehicleState, target: AttitudeTarget) -> Vec3:
        """(p, q, r) in the body frame (FLU, rad/s): Euler-rate command ``att_d' + c e`` (or, shaped, the
        shaped target's rate ``+ c e`` to it) through ZYX kinematics."""
        kr, kp, ky = self.gains
        if self.shaping is None:
            ff = self._rate if self.feed_forward else (0.0, 0.0, 0.0)
            dphi = ff[0] + kr * (target.roll - state.phi)
            dtheta = ff[1] + kp * (target.pitch - state.theta)
            dpsi = ff[2] + ky * wrap_pi(target.yaw - state.psi)
        else:
            dphi, dtheta, dpsi = self._shaped_rates(state, target)
        rates = euler_to_body_rates(state.phi, state.theta, dphi, dtheta, dpsi)
        return tuple(max(-m, min(m, v)) for v, m in zip(rates, self.rate_max, strict=True))  # type: ignore[return-value]

    def _shaped_rates(self, state: VehicleState, target: AttitudeTarget) -> Vec3:
        shaping, dt = self.shaping, self.tick_s
        assert shaping is not None
        measured = (state.phi, state.theta, state.psi)
        if self._shaped is None:
            self._shaped = (list(measured), [0.0, 0.0, 0.0])
        angles, rates = self._shaped
        k = input_tc_gain(shaping.input_tc_s)
        out = []
        for i, commanded in enumerate((target.roll, target.pitch, target.yaw)):
            angles[i], rates[i], _ = shape_axis(angles[i], rates[i], commanded, k, shaping.accel_max[i], dt)
            out.append(rates[i] + self.gains[i] * wrap_pi(angles[i] - measured[i]))
        return out[0], out[1], out[2]
