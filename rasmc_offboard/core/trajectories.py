"""Reference trajectories with analytic first and second derivatives.

Each trajectory is a callable ``t -> Reference`` in the paper frame (z up). The helix is the
paper's Section 4 reference; the circle is its prototype test (Sec. 4.2).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable

from rasmc_offboard.core.scenario import Trajectory
from rasmc_offboard.core.types import Reference

TrajectoryFn = Callable[[float], Reference]


def _helix(spec: Trajectory) -> TrajectoryFn:
    cx, cy, cz = spec.center_m
    r, w, climb, yaw = spec.radius_m, spec.omega_rad_s, spec.climb_mps, spec.yaw_rad

    def at(t: float) -> Reference:
        c, s = math.cos(w * t), math.sin(w * t)
        return Reference(cx + r * c, cy + r * s, cz + climb * t,
                         -r * w * s, r * w * c, climb,
                         -r * w * w * c, -r * w * w * s, 0.0, yaw)

    return at


def _figure_eight(spec: Trajectory) -> TrajectoryFn:
    cx, cy, cz = spec.center_m
    r, w, yaw = spec.radius_m, spec.omega_rad_s, spec.yaw_rad

    def at(t: float) -> Reference:
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        return Reference(cx + r * s1, cy + 0.5 * r * s2, cz,
                         r * w * c1, r * w * c2, 0.0,
                         -r * w * w * s1, -2.0 * r * w * w * s2, 0.0, yaw)

    return at


def _step(spec: Trajectory) -> TrajectoryFn:
    cx, cy, cz = spec.center_m
    dx, dy, dz = spec.step_m
    t_step, yaw = spec.step_time_s, spec.yaw_rad

    def at(t: float) -> Reference:
        if t < t_step:
            return Reference(cx, cy, cz, psi=yaw)
        return Reference(cx + dx, cy + dy, cz + dz, psi=yaw)

    return at


def _min_jerk(s: float) -> tuple[float, float, float]:
    """Quintic 10s^3 - 15s^4 + 6s^5 and its first two derivatives in s (zero rate, acceleration at ends)."""
    s2, s3 = s * s, s * s * s
    return (10 * s3 - 15 * s3 * s + 6 * s3 * s2, 30 * s2 - 60 * s3 + 30 * s2 * s2, 60 * s - 180 * s2 + 120 * s3)


def _waypoints(spec: Trajectory) -> TrajectoryFn:
    points = spec.waypoints
    times = [w.t_s for w in points]

    def at(t: float) -> Reference:
        if t <= times[0]:
            w = points[0]
            return Reference(*w.position_m, psi=w.yaw_rad)
        if t >= times[-1]:
            w = points[-1]
            return Reference(*w.position_m, psi=w.yaw_rad)
        i = bisect.bisect_right(times, t) - 1
        a, b = points[i], points[i + 1]
        span = b.t_s - a.t_s
        blend, rate, acc = _min_jerk((t - a.t_s) / span)
        pos = [pa + (pb - pa) * blend for pa, pb in zip(a.position_m, b.position_m)]
        vel = [(pb - pa) * rate / span for pa, pb in zip(a.position_m, b.position_m)]
        accel = [(pb - pa) * acc / span**2 for pa, pb in zip(a.position_m, b.position_m)]
        yaw = a.yaw_rad + (b.yaw_rad - a.yaw_rad) * blend
        yaw_rate = (b.yaw_rad - a.yaw_rad) * rate / span
        yaw_acc = (b.yaw_rad - a.yaw_rad) * acc / span**2
        return Reference(*pos, *vel, *accel, yaw, yaw_rate, yaw_acc)

    return at


def make_trajectory(spec: Trajectory) -> TrajectoryFn:
    if spec.kind == "helix":
        return _helix(spec)
    if spec.kind == "circle":
        return _helix(Trajectory(kind="circle", center_m=spec.center_m, radius_m=spec.radius_m,
                                 omega_rad_s=spec.omega_rad_s, yaw_rad=spec.yaw_rad))
    if spec.kind == "hover":
        return _helix(Trajectory(kind="hover", center_m=spec.center_m, radius_m=0.0, yaw_rad=spec.yaw_rad))
    if spec.kind == "step":
        return _step(spec)
    if spec.kind == "figure_eight":
        return _figure_eight(spec)
    return _waypoints(spec)
