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
that PX4's own attitude loop would (``controllers.pid.attitude.attitude_p``). Euler rates become
body rates through the ZYX kinematics, limited to ``rate_max_rad_s``. ``att_d'`` is the position
loop's command differentiated and low-passed (it changes only at the position rate).
"""

from __future__ import annotations

import math

from rasmc_offboard.core.frames import euler_to_body_rates, wrap_pi
from rasmc_offboard.core.types import AttitudeTarget, VehicleState

Vec3 = tuple[float, float, float]
DERIVATIVE_CUTOFF_HZ = 10.0


class RateCommand:
    def __init__(self, gains: Vec3, rate_max: Vec3, position_period_s: float) -> None:
        self.gains = gains
        self.rate_max = rate_max
        self.period = position_period_s
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * DERIVATIVE_CUTOFF_HZ * position_period_s)
        self._last: Vec3 | None = None
        self._rate: Vec3 = (0.0, 0.0, 0.0)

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
        """(p, q, r) in the body frame (FLU, rad/s): Euler-rate command ``att_d' + c e`` through ZYX kinematics."""
        kr, kp, ky = self.gains
        dphi = self._rate[0] + kr * (target.roll - state.phi)
        dtheta = self._rate[1] + kp * (target.pitch - state.theta)
        dpsi = self._rate[2] + ky * wrap_pi(target.yaw - state.psi)
        rates = euler_to_body_rates(state.phi, state.theta, dphi, dtheta, dpsi)
        return tuple(max(-m, min(m, v)) for v, m in zip(rates, self.rate_max, strict=True))  # type: ignore[return-value]
