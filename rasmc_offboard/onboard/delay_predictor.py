"""The horizontal state a little ahead, for a position loop flying attitude setpoints.

With attitude setpoints a tilt command reaches the vehicle through the autopilot's attitude loop,
identified in flight as a first-order lag behind a pure delay (``attitude_response.py``; about
0.2 s in all on PX4 SIH, ArduCopter and the bridge). Slowing the position loop until that
response costs it no more than a radian of phase (``base.inner_loop_scale``) gives up tracking;
predicting gives back part of it (a Smith predictor in state form, Manitius & Olbrot 1979): the
commands of the last ``D`` seconds are already on their way, so the position and velocity at
``t + D`` follow from the measured ones at ``t`` and those commands, modelled as acting ``D``
late. The position loop is handed that predicted state and the reference at ``t + D``; the node
predicts over half the identified response and fits gains and observers to the rest
(``control_tick.PREDICTED_SHARE``, where the shares are measured; a lag acts as a delay only at
low frequency, so predicting over all of it rings).

Per horizontal axis, with ``a_k`` the specific thrust of the command issued at ``t_k``, acting
from ``t_k + D`` until the next one acts, and ``d`` the acceleration the commands do not explain
(drag, wind, a fault; a low-pass of measured acceleration less the command then acting):

    v(t + D) = v(t) + int_t^{t+D} (a(s) + d) ds
    x(t + D) = x(t) + v(t) D + int_t^{t+D} (a(s) + d) (t + D - s) ds

Without ``d`` a loop holding off a constant disturbance would predict the vehicle drifting with
its command alone and settle ``d D^2 / 2`` off. The predicted attitude is the command that acts
at ``t + D``, so a loop that observes its own applied thrust along the measured attitude
(FT-RASMC, ADRC) sees the predicted vehicle consistently. Vertical axis and rates: measured
(thrust is not behind the attitude loop).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace

from rasmc_offboard.core.controllers.pid import specific_thrust
from rasmc_offboard.core.types import AttitudeTarget, VehicleState

DISTURBANCE_TIME_CONSTANT_S = 0.5  # low-pass of the unexplained acceleration: velocity noise / 50 Hz


class DelayPredictor:
    """Commands in flight and the unexplained acceleration; ``predict`` the state ``horizon_s`` ahead."""

    def __init__(self, mass_kg: float, disturbance_time_constant_s: float = DISTURBANCE_TIME_CONSTANT_S) -> None:
        self.mass = mass_kg
        self.time_constant = disturbance_time_constant_s
        self.horizon_s = 0.0  # 0: no prediction
        self.reset()

    def reset(self) -> None:
        self._commands: deque[tuple[float, AttitudeTarget]] = deque()
        self._last_velocity: tuple[float, float, float] | None = None
        self.disturbance = [0.0, 0.0]  # m/s^2, x and y

    def commanded(self, t: float, target: AttitudeTarget) -> None:
        """A command issued at ``t``; those that no longer act within the horizon are dropped.

        A non-finite one is not kept: the node sends the last good one instead (``setpoints.py``), which
        is what the vehicle then gets, and one NaN here would poison every prediction for ``D``.
        """
        if not all(math.isfinite(v) for v in (target.thrust_n, target.roll, target.pitch, target.yaw)):
            return
        self._commands.append((t, target))
        while len(self._commands) > 1 and self._commands[1][0] + self.horizon_s < t:
            self._commands.popleft()

    def observe(self, t: float, st: VehicleState) -> None:
        """Learn the acceleration the commands do not explain from the measured velocity's change."""
        last, self._last_velocity = self._last_velocity, (t, st.vx, st.vy)
        if last is None or not t > last[0]:
            return
        dt = t - last[0]
        acting = self._acting(t - 0.5 * dt)
        if acting is None:
            return
        ax, ay, _ = specific_thrust(acting, self.mass)
        alpha = 1.0 - math.exp(-dt / self.time_constant)
        d = self.disturbance
        d[0] += alpha * ((st.vx - last[1]) / dt - ax - d[0])
        d[1] += alpha * ((st.vy - last[2]) / dt - ay - d[1])

    def predict(self, t: float, st: VehicleState) -> VehicleState:
        """``st`` carried ``horizon_s`` ahead horizontally, the attitude the command that will then act."""
        h = self.horizon_s
        if h <= 0.0 or not self._commands:
            return st
        end = t + h
        dx = dy = dvx = dvy = 0.0
        commands = list(self._commands)
        first_acts = commands[0][0] + h
        segments: list[tuple[float, float, AttitudeTarget]] = []
        if first_acts > t:  # before the oldest command known acts: the measured tilt
            segments.append((t, first_acts, AttitudeTarget(commands[0][1].thrust_n, st.phi, st.theta, st.psi)))
        for k, (issued, target) in enumerate(commands):
            until = commands[k + 1][0] + h if k + 1 < len(commands) else end
            segments.append((max(issued + h, t), min(until, end), target))
        for lo, hi, target in segments:
            if hi <= lo:
                continue
            ax, ay, _ = specific_thrust(target, self.mass)
            ax, ay = ax + self.disturbance[0], ay + self.disturbance[1]
            span, ahead = hi - lo, end - 0.5 * (lo + hi)
            dvx, dvy = dvx + ax * span, dvy + ay * span
            dx, dy = dx + ax * span * ahead, dy + ay * span * ahead
        last = commands[-1][1]
        return replace(st, x=st.x + st.vx * h + dx, y=st.y + st.vy * h + dy, vx=st.vx + dvx, vy=st.vy + dvy,
                       phi=last.roll, theta=last.pitch)

    def _acting(self, t: float) -> AttitudeTarget | None:
        acting = None
        for issued, target in self._commands:
            if issued + self.horizon_s > t:
                break
            acting = target
        return acting
