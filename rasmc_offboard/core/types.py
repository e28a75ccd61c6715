"""The few value types that cross the seams between trajectory, controller and plant.

Everything here is in the paper's frame (see ``frames.py``): inertial ENU, z up (x east,
y north), body FLU (x forward, y left, z up), ZYX Euler angles (roll ``phi``, pitch
``theta``, yaw ``psi``). Forces in newtons, torques in newton-metres, angles in radians.

The classes are slotted and hold plain floats: the control loop runs in pure Python, and
attribute access on a slotted object is the cheapest readable thing there is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(slots=True)
class VehicleState:
    """State estimate handed to a controller.

    ``p, q, r`` are body rates. The paper's controller takes them as the Euler-angle rates
    (its small-angle step, paper Sec. 2); the plants keep the two apart where they model it.
    """

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    phi: float = 0.0
    theta: float = 0.0
    psi: float = 0.0
    p: float = 0.0
    q: float = 0.0
    r: float = 0.0

    def as_tuple(self) -> tuple[float, ...]:
        return (self.x, self.y, self.z, self.vx, self.vy, self.vz,
                self.phi, self.theta, self.psi, self.p, self.q, self.r)

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for v in self.as_tuple())


@dataclass(slots=True)
class Reference:
    """Desired position and its first two derivatives, and the desired yaw (paper Sec. 4)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    ax: float = 0.0
    ay: float = 0.0
    az: float = 0.0
    psi: float = 0.0
    psi_rate: float = 0.0
    psi_acc: float = 0.0


@dataclass(slots=True)
class AttitudeTarget:
    """What a position loop commands: collective thrust and the attitude that points it.

    ``roll, pitch, yaw`` are the raw commands (before any command filter); the attitude
    error metric is taken against them.
    """

    thrust_n: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0


@dataclass(slots=True)
class BodyTorques:
    """What an attitude loop commands: the paper's U2, U3, U4 (N m, body axes)."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0


@dataclass(slots=True)
class ControlInput:
    """The paper's U = [U1, U2, U3, U4]: collective thrust (N) and body torques (N m)."""

    thrust_n: float = 0.0
    roll_nm: float = 0.0
    pitch_nm: float = 0.0
    yaw_nm: float = 0.0

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.thrust_n, self.roll_nm, self.pitch_nm, self.yaw_nm)
