"""LQR baseline (Riccati gains on the linearised hover model). Being written: gains only so far."""

from __future__ import annotations

from dataclasses import dataclass, field

from rasmc_offboard.config import bounds

Vec3 = tuple[float, float, float]
NONNEG = bounds(ge=0.0)
POSITIVE = bounds(gt=0.0)


@dataclass(frozen=True)
class LqrGains:
    position_q: Vec3 = field(default=(1.0, 1.0, 0.0), metadata=NONNEG)
    position_r: float = field(default=1.0, metadata=POSITIVE)
    attitude_q: Vec3 = field(default=(1.0, 1.0, 0.0), metadata=NONNEG)
    attitude_r: float = field(default=1.0, metadata=POSITIVE)
