"""Online hover-thrust estimate: how to turn the controller's newtons into PX4's 0..1 thrust.

PX4's attitude setpoint takes a normalised collective thrust; the controller computes
newtons. With ``h`` the normalised thrust that hovers, ``thrust_norm = h * U1 / (m g)``
(thrust roughly linear in the normalised command, as PX4's own hover-thrust estimator
assumes). ``h`` is seeded from ``MPC_THR_HOVER`` (or the profile) and refined in flight by a
one-state Kalman filter, the same model as PX4's ``mc_hover_thrust_estimator``: the measured
vertical specific force ``a_z + g`` equals ``g * thrust_norm * cos(tilt) / h``.

The update is gated: only with the thrust away from its limits, the vehicle near level and
the vertical acceleration moderate, and with innovations inside a chi-square gate, so an
aggressive manoeuvre, a landing bump or a gust does not drag the estimate away. The seed is
trusted (PX4 has been estimating it in flight), so the initial variance is small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class HoverThrustEstimator:
    hover: float  # current estimate (normalised 0..1)
    gravity: float = 9.81
    variance: float = 0.01**2  # of the estimate
    process_noise: float = 0.0036**2  # per second (PX4 HTE_HT_NOISE 0.0036)
    # Vertical acceleration here is differenced 50 Hz velocity: noisy, and it carries every vertical
    # disturbance; a wide measurement noise makes the estimate average those out over seconds.
    accel_noise: float = 2.0**2  # (m/s^2)^2
    gate: float = 3.0  # innovation gate in standard deviations
    min_hover: float = 0.1
    max_hover: float = 0.9
    max_tilt_rad: float = 0.35
    max_accel_mps2: float = 3.0
    thrust_band: tuple[float, float] = (0.1, 0.9)
    updates: int = 0
    rejected: int = 0

    def normalised(self, thrust_n: float, mass_kg: float) -> float:
        """Newtons to PX4's normalised collective thrust with the current estimate, clipped to 0..1."""
        value = self.hover * thrust_n / (mass_kg * self.gravity)
        return 0.0 if value < 0.0 else 1.0 if value > 1.0 else value

    def update(self, dt: float, thrust_norm: float, accel_up: float, roll: float, pitch: float) -> None:
        """One step with the thrust that was applied and the measured vertical acceleration (z up)."""
        self.variance += self.process_noise * dt
        tilt_cos = math.cos(roll) * math.cos(pitch)
        low, high = self.thrust_band
        if not (low < thrust_norm < high) or tilt_cos < math.cos(self.max_tilt_rad) or not math.isfinite(accel_up) \
                or abs(accel_up) > self.max_accel_mps2:
            return
        predicted = self.gravity * thrust_norm * tilt_cos / self.hover - self.gravity
        h_jacobian = -self.gravity * thrust_norm * tilt_cos / (self.hover * self.hover)
        innovation = accel_up - predicted
        s = h_jacobian * self.variance * h_jacobian + self.accel_noise
        if innovation * innovation > self.gate * self.gate * s:
            self.rejected += 1
            return
        gain = self.variance * h_jacobian / s
        self.hover = min(self.max_hover, max(self.min_hover, self.hover + gain * innovation))
        self.variance = max((1.0 - gain * h_jacobian) * self.variance, 1e-8)
        self.updates += 1
