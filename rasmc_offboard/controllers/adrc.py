"""ADRC baseline (linear ESO, bandwidth parameterisation). Being written: gains only so far."""

from __future__ import annotations

from dataclasses import dataclass, field

from rasmc_offboard.config import bounds

Vec3 = tuple[float, float, float]
POSITIVE = bounds(gt=0.0)


@dataclass(frozen=True)
class AdrcGains:
    position_bandwidth_rad_s: Vec3 = field(default=(1.5, 1.5, 1.5), metadata=POSITIVE)
    position_observer_bandwidth_rad_s: Vec3 = field(default=(6.0, 6.0, 6.0), metadata=POSITIVE)
    attitude_bandwidth_rad_s: Vec3 = field(default=(8.0, 8.0, 8.0), metadata=POSITIVE)
    attitude_observer_bandwidth_rad_s: Vec3 = field(default=(32.0, 32.0, 32.0), metadata=POSITIVE)
