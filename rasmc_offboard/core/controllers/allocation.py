"""The quad-X allocation the companion needs for fault estimation: wrench <-> four rotor thrusts.

The onboard side may not import ``sim_bridge``; this is the same geometry as
``sim_bridge/mixer.py`` (a test checks the two agree): body FLU, PX4 numbering, M1 front-right
CCW, M2 rear-left CCW, M3 front-left CW, M4 rear-right CW. A rotor at ``(x_i, y_i)`` pushing
``F_i`` along body +z gives roll ``y_i F_i``, pitch ``-x_i F_i`` and yaw ``-spin_i k F_i``.
"""

from __future__ import annotations

import math

import numpy as np

Quad = tuple[float, float, float, float]

# (x sign, y sign, spin) per motor, PX4 order; spin +1 = CCW seen from above.
QUAD_X: tuple[tuple[int, int, int], ...] = ((1, -1, 1), (-1, 1, 1), (1, 1, -1), (-1, -1, -1))


def quad_x_matrix(arm_length_m: float, torque_ratio_m: float) -> np.ndarray:
    """``M`` with ``(T, tau_roll, tau_pitch, tau_yaw) = M (F1, F2, F3, F4)``."""
    arm = arm_length_m / math.sqrt(2.0)
    return np.array([[1.0] * 4,
                     [sy * arm for _, sy, _ in QUAD_X],
                     [-sx * arm for sx, _, _ in QUAD_X],
                     [-spin * torque_ratio_m for _, _, spin in QUAD_X]])


class QuadXAllocation:
    """The exact inverse of the X layout's allocation (square and invertible for any arm and ratio > 0)."""

    __slots__ = ("inverse",)

    def __init__(self, arm_length_m: float, torque_ratio_m: float) -> None:
        inv = np.linalg.inv(quad_x_matrix(arm_length_m, torque_ratio_m))
        self.inverse: tuple[Quad, ...] = tuple(tuple(float(v) for v in row) for row in inv)  # type: ignore[assignment]

    def thrusts(self, thrust: float, roll: float, pitch: float, yaw: float) -> Quad:
        """Rotor thrusts (N) that produce the wrench; unlimited (this is a model, not the mixer)."""
        return tuple(c * thrust + r * roll + p * pitch + y * yaw  # type: ignore[return-value]
                     for c, r, p, y in self.inverse)
