"""The F450's X mixer: paper input ``U`` (collective N, body torques N m) to four rotor thrusts and back.

Geometry in the body FLU frame (x forward, y left, z up), PX4 numbering (PX4 ``quad_x``
geometry, airframe 4001): M1 front-right CCW, M2 rear-left CCW, M3 front-left CW, M4 rear-right
CW, seen from above. A rotor at ``(x_i, y_i)`` pushing ``F_i`` along body +z gives roll torque
``y_i F_i`` and pitch torque ``-x_i F_i``; its drag reacts on the body against its spin, so a
CCW rotor gives yaw ``-k F_i`` and a CW rotor ``+k F_i`` (z up), with ``k`` the torque/thrust
ratio in metres. Each arm sits at 45 degrees, so ``|x_i| = |y_i| = arm / sqrt(2)``.
"""

from __future__ import annotations

import math

import numpy as np

from rasmc_offboard.core.plant_params import F450Params
from rasmc_offboard.core.types import ControlInput

Quad = tuple[float, float, float, float]

# Rounding slack on the per-motor limits when one is met exactly (a motor at 0 N or at full thrust), in
# newtons: as a slack on the yaw share it would scale with 1 / yaw, and a request with almost no yaw
# (2e-9 N m, found by the property test) then read 1e-14 N of rounding as a limit it could not meet.
THRUST_TOL_N = 1e-12  # about 100 x the rounding of a 10 N sum

# (x sign, y sign, spin) per motor, PX4 order; spin +1 = CCW seen from above.
X_LAYOUT: tuple[tuple[int, int, int], ...] = ((1, -1, 1), (-1, 1, 1), (1, 1, -1), (-1, -1, -1))


class Mixer:
    """Allocation matrix ``U = M F`` for the X layout, its least-squares inverse, and saturation.

    ``allocate`` returns the exact inverse whenever it lies within the per-motor range
    ``[thrust_min, thrust_max]``. A request the rotors cannot meet is given up in this order,
    close to PX4's mixer without airmode: yaw first, then collective thrust, then roll and pitch.
    (1) Keep roll, pitch and collective exact and scale the yaw differential by the largest
    factor in ``[0, 1]`` that fits. (2) If roll/pitch do not fit around the requested collective
    at any yaw, move the collective only as far as the roll/pitch differential needs (or, when
    that differential spans more than the whole range, scale roll and pitch down together,
    keeping the torque's direction, and centre them in the range), then give yaw what is left.
    Yaw is never used to help roll/pitch fit.
    """

    __slots__ = ("inverse", "matrix", "thrust_max_n", "thrust_min_n")

    def __init__(self, arm_length_m: float, torque_ratio_m: float, thrust_min_n: float,
                 thrust_max_n: float) -> None:
        arm = arm_length_m / math.sqrt(2.0)
        rows = [[1.0] * 4,
                [sy * arm for _, sy, _ in X_LAYOUT],
                [-sx * arm for sx, _, _ in X_LAYOUT],
                [-spin * torque_ratio_m for _, _, spin in X_LAYOUT]]
        self.matrix: tuple[Quad, ...] = tuple(tuple(r) for r in rows)  # type: ignore[assignment]
        pinv = np.linalg.pinv(np.asarray(rows))
        self.inverse: tuple[Quad, ...] = tuple(tuple(float(v) for v in row) for row in pinv)  # type: ignore[assignment]
        self.thrust_min_n = thrust_min_n
        self.thrust_max_n = thrust_max_n

    @classmethod
    def from_params(cls, p: F450Params) -> Mixer:
        """Per-motor limits from the rotor speed range through ``F = b w^2``."""
        b = p.rotor_thrust_coeff_n_per_rad2_s2
        return cls(p.arm_length_m, p.rotor_torque_coeff_nm_per_rad2_s2 / b,
                   b * p.rotor_speed_min_rad_s**2, b * p.rotor_speed_max_rad_s**2)

    def wrench(self, thrusts: Quad) -> ControlInput:
        """``U`` produced by four rotor thrusts (N)."""
        f1, f2, f3, f4 = thrusts
        return ControlInput(*(m1 * f1 + m2 * f2 + m3 * f3 + m4 * f4 for m1, m2, m3, m4 in self.matrix))

    def allocate(self, u: ControlInput) -> Quad:
        """Rotor thrusts for ``U``: the exact inverse when it fits, saturated as the class says when not."""
        lo, hi = self.thrust_min_n, self.thrust_max_n
        (c1, r1, p1, y1), (_, r2, p2, y2), (_, r3, p3, y3), (_, r4, p4, y4) = self.inverse
        roll, pitch, yaw = u.roll_nm, u.pitch_nm, u.yaw_nm
        d = (r1 * roll + p1 * pitch, r2 * roll + p2 * pitch, r3 * roll + p3 * pitch, r4 * roll + p4 * pitch)
        e = (y1 * yaw, y2 * yaw, y3 * yaw, y4 * yaw)
        share = c1 * u.thrust_n  # c_i = 1/4 for every motor
        alpha = self._yaw_share(share, d, e)
        if alpha is None:  # roll/pitch does not fit around the requested collective
            low, high = min(d), max(d)
            if high - low > hi - lo:
                scale = (hi - lo) / (high - low)
                d = (d[0] * scale, d[1] * scale, d[2] * scale, d[3] * scale)
                share = lo - low * scale
            else:
                share = min(max(share, lo - low), hi - high)
            alpha = self._yaw_share(share, d, e) or 0.0
        # Within the limits exactly: THRUST_TOL_N's slack could leave one a piconewton outside.
        return (min(max(share + d[0] + alpha * e[0], lo), hi), min(max(share + d[1] + alpha * e[1], lo), hi),
                min(max(share + d[2] + alpha * e[2], lo), hi), min(max(share + d[3] + alpha * e[3], lo), hi))

    def _yaw_share(self, share: float, d: Quad, e: Quad) -> float | None:
        """The largest ``alpha`` in [0, 1] with every ``share + d_i + alpha e_i`` within the limits, or None."""
        lo, hi = self.thrust_min_n - THRUST_TOL_N, self.thrust_max_n + THRUST_TOL_N
        a_lo, a_hi = 0.0, 1.0
        for di, ei in zip(d, e, strict=True):
            f = share + di
            if ei > 0.0:
                a_lo, a_hi = max(a_lo, (lo - f) / ei), min(a_hi, (hi - f) / ei)
            elif ei < 0.0:
                a_lo, a_hi = max(a_lo, (hi - f) / ei), min(a_hi, (lo - f) / ei)
            elif not lo <= f <= hi:
                return None
        return a_hi if a_lo <= a_hi else None
