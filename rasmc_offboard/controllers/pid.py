"""PX4-style cascaded PID. Being written: gains only so far."""

from __future__ import annotations

from dataclasses import dataclass, field

from rasmc_offboard.config import bounds

Vec3 = tuple[float, float, float]
NONNEG = bounds(ge=0.0)


@dataclass(frozen=True)
class PidGains:
    position_p: Vec3 = field(default=(0.95, 0.95, 1.0), metadata=NONNEG)
    velocity_p: Vec3 = field(default=(1.8, 1.8, 4.0), metadata=NONNEG)
    velocity_i: Vec3 = field(default=(0.4, 0.4, 2.0), metadata=NONNEG)
    velocity_d: Vec3 = field(default=(0.2, 0.2, 0.0), metadata=NONNEG)
    attitude_p: Vec3 = field(default=(6.5, 6.5, 2.8), metadata=NONNEG)
    rate_p: Vec3 = field(default=(0.15, 0.15, 0.2), metadata=NONNEG)
    rate_i: Vec3 = field(default=(0.2, 0.2, 0.1), metadata=NONNEG)
    rate_d: Vec3 = field(default=(0.003, 0.003, 0.0), metadata=NONNEG)
