"""PX4's jerk-limited trajectory along one axis, as its auto modes fly it (``lib/motion_planning``).

PX4 does not hand a takeoff's target to its position controller as a step: ``FlightTaskAuto`` asks
for the fastest speed from which it can still stop at the target (``computeMaxSpeedFromDistance``)
and ``VelocitySmoothing`` reaches that speed with bounded jerk and acceleration (a T1-T2-T3 profile:
jerk on, constant acceleration, jerk off). The bridge's PX4 takeoff runs the same two rules, so its
climb has SIH's shape: a slow start, no overshoot (``scripts/takeoff_profile.py``).
"""

from __future__ import annotations

import math


def max_speed_from_distance(jerk: float, accel: float, distance: float, final_speed: float = 0.0) -> float:
    """The speed from which a jerk- and acceleration-limited stop ends at ``final_speed`` within
    ``distance`` (``math::trajectory::computeMaxSpeedFromDistance``, TrajMath.hpp)."""
    b = 4.0 * accel * accel / jerk
    c = -2.0 * accel * distance - final_speed * final_speed
    return max(0.5 * (-b + math.sqrt(b * b - 4.0 * c)), final_speed)


class JerkLimitedAxis:
    """``VelocitySmoothing``: position, velocity and acceleration that reach a velocity setpoint in
    minimum time with ``|jerk| <= max_jerk``, ``|a| <= max_accel``, ``|v| <= max_vel``.

    Call ``update(dt)`` to advance, then ``set_velocity(v)`` with the next setpoint, as PX4's
    ``PositionSmoothing`` does each cycle.
    """

    def __init__(self, max_jerk: float, max_accel: float, max_vel: float,
                 accel: float = 0.0, vel: float = 0.0, pos: float = 0.0) -> None:
        self.max_jerk, self.max_accel, self.max_vel = max_jerk, max_accel, max_vel
        self.a, self.v, self.x = accel, vel, pos
        self._init = (accel, vel, pos)
        self._t = 0.0
        self._durations = (0.0, 0.0, 0.0)
        self._direction = 0

    def set_velocity(self, vel_setpoint: float) -> None:
        """Plan from the present state to ``vel_setpoint`` (``updateDurations``)."""
        target = max(-self.max_vel, min(self.max_vel, vel_setpoint))
        self._t = 0.0
        self._init = (self.a, self.v, self.x)
        self._direction = self._direction_to(target)
        j = self._direction * self.max_jerk
        if j == 0.0:
            self._durations = (0.0, 0.0, 0.0)
            return
        dv, a0 = target - self.v, self.a
        t1 = self._t1(a0, dv, j)
        t3 = max(a0 / j + t1, 0.0)
        den = a0 + j * t1
        t2 = 0.0
        if abs(den) > 1e-9:
            t2 = (-0.5 * t1 * t1 * j - t1 * t3 * j - t1 * a0 + 0.5 * t3 * t3 * j - t3 * a0 + dv) / den
        self._durations = (t1, max(t2, 0.0), t3)

    def head_for(self, distance: float) -> None:
        """Aim at a point ``distance`` ahead (signed): the fastest velocity from which the axis can still
        stop there (``PositionSmoothing::_generateVelocitySetpoint``)."""
        speed = min(self.max_vel, max_speed_from_distance(self.max_jerk, self.max_accel, abs(distance)))
        self.set_velocity(math.copysign(speed, distance))

    def update(self, dt: float) -> None:
        """Advance ``dt`` along the planned profile (``updateTraj``)."""
        self._t += dt
        remain = self._t
        (a, v, x), d = self._init, self._direction
        for duration, jerk in zip(self._durations, (d * self.max_jerk, 0.0, -d * self.max_jerk)):
            step = min(remain, duration)
            a, v, x = a + jerk * step, v + a * step + 0.5 * jerk * step * step, \
                x + v * step + 0.5 * a * step * step + jerk * step ** 3 / 6.0
            remain -= step
        if remain > 0.0:
            a, v, x = 0.0, v, x + v * remain
        self.a, self.v, self.x = a, v, x

    def _direction_to(self, target: float) -> int:
        """Accelerate towards ``target`` from the velocity reached once the acceleration is cancelled."""
        v_zero_a = self.v
        if abs(self.a) > 1e-9:
            j = -math.copysign(self.max_jerk, self.a)
            t = -self.a / j
            v_zero_a = self.v + self.a * t + 0.5 * j * t * t
        diff = target - v_zero_a
        if diff != 0.0:
            return 1 if diff > 0.0 else -1
        return 0 if self.a == 0.0 else (1 if self.a > 0.0 else -1)

    def _t1(self, a0: float, dv: float, j: float) -> float:
        """Time of rising acceleration, cut where the acceleration limit is reached (``computeT1``)."""
        delta = 2.0 * a0 * a0 + 4.0 * j * dv
        if delta < 0.0:
            return 0.0
        root = math.sqrt(delta)
        t1 = 0.0
        for candidate in ((-a0 + 0.5 * root) / j, (-a0 - 0.5 * root) / j):
            if candidate >= 0.0 and a0 / j + candidate >= 0.0:
                t1 = candidate
                break
        peak = a0 + j * t1
        if peak > self.max_accel:
            t1 = (self.max_accel - a0) / j
        elif peak < -self.max_accel:
            t1 = (-self.max_accel - a0) / j
        return max(t1, 0.0)
