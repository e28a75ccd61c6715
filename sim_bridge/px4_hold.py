"""PX4's Hold entered at speed: a jerk-limited approach to the stop point, not a step to it.

The navigator puts Hold's loiter point where a multicopter's braking ends
(``Navigator::preproject_stop_point``, ``Autopilot._px4_stop_point``); ``FlightTaskAuto`` then flies
there along its smoothed trajectory (``PositionSmoothing``: the fastest speed from which it can still
stop at the point, reached with ``MPC_JERK_AUTO`` and ``MPC_ACC_HOR``, at most ``MPC_XY_CRUISE``). The
bridge flies the same trajectory along the line to the point. Stepping the position target to it
instead overshot the point by 0.35 m and came back; real SIH did not come back.
"""

from __future__ import annotations

import math

from rasmc_offboard.core.types import Reference
from sim_bridge.smoothing import JerkLimitedAxis

ARRIVED_M = 0.005  # within this of the stop point and ...
ARRIVED_MPS = 0.005  # ... slower than this: the approach is over


class HoldApproach:
    """From ``(x, y)`` moving at ``(vx, vy)`` to the stop ``target``, at height ``target.z``."""

    def __init__(self, x: float, y: float, vx: float, vy: float, target: Reference,
                 jerk: float, accel: float, cruise: float) -> None:
        self.x0, self.y0, self.target = x, y, target
        self.distance = math.hypot(target.x - x, target.y - y)
        self.ux, self.uy = ((target.x - x) / self.distance, (target.y - y) / self.distance) \
            if self.distance > 1e-9 else (0.0, 0.0)
        along = vx * self.ux + vy * self.uy
        self.axis = JerkLimitedAxis(jerk, accel, cruise, vel=along)

    def step(self, dt: float) -> tuple[Reference, bool]:
        """The reference now, and whether the vehicle's reference has arrived."""
        axis = self.axis
        axis.update(dt)
        remaining = self.distance - axis.x
        axis.head_for(remaining)
        arrived = abs(remaining) < ARRIVED_M and abs(axis.v) < ARRIVED_MPS
        if arrived:
            return self.target, True
        t = self.target
        return Reference(self.x0 + self.ux * axis.x, self.y0 + self.uy * axis.x, t.z,
                         vx=self.ux * axis.v, vy=self.uy * axis.v, ax=self.ux * axis.a, ay=self.uy * axis.a,
                         psi=t.psi), False
