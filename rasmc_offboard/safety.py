"""Safety rules the node enforces, each a small object that says *why* it fired.

The controllers already limit tilt, thrust and torque; what lives here is what only the
node can know: that telemetry stopped, that the vehicle left its fence, that tracking has
been bad for too long, and that a setpoint about to be sent is not finite. Every check
returns ``None`` when all is well or a short reason string, which the node logs and acts on
(stop streaming, hand back to Hold or Land).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from rasmc_offboard.config import bounds
from rasmc_offboard.types import VehicleState


@dataclass(frozen=True)
class Geofence:
    """A cylinder around where control began (paper frame, z up), plus an altitude band."""

    radius_m: float = field(default=30.0, metadata=bounds(gt=0.0))
    max_altitude_m: float = field(default=20.0, metadata=bounds(gt=0.0))
    min_altitude_m: float = field(default=-1.0, metadata=bounds(le=0.0))


@dataclass(frozen=True)
class SafetyConfig:
    telemetry_timeout_s: float = field(default=0.3, metadata=bounds(gt=0.0))
    failsafe_action: Literal["hold", "land"] = "hold"
    geofence: Geofence = field(default_factory=Geofence)
    tracking_error_max_m: float = field(default=1.5, metadata=bounds(gt=0.0))
    tracking_error_time_s: float = field(default=1.0, metadata=bounds(ge=0.0))
    tracking_guard_after_s: float = field(default=5.0, metadata=bounds(ge=0.0))  # skip the start transient


def geofence_breach(fence: Geofence, state: VehicleState, origin: tuple[float, float, float]) -> str | None:
    dx, dy, dz = state.x - origin[0], state.y - origin[1], state.z - origin[2]
    if math.hypot(dx, dy) > fence.radius_m:
        return f"geofence: {math.hypot(dx, dy):.1f} m from the start, limit {fence.radius_m:g} m"
    if dz > fence.max_altitude_m:
        return f"geofence: {dz:.1f} m above the start, limit {fence.max_altitude_m:g} m"
    if dz < fence.min_altitude_m:
        return f"geofence: {-dz:.1f} m below the start, limit {-fence.min_altitude_m:g} m"
    return None


class TrackingGuard:
    """Fires when the position error stays above a bound for a while (after the initial transient)."""

    def __init__(self, max_error_m: float, hold_s: float, armed_after_s: float) -> None:
        self.max_error_m = max_error_m
        self.hold_s = hold_s
        self.armed_after_s = armed_after_s
        self._since: float | None = None

    def update(self, t: float, error_m: float) -> str | None:
        if t < self.armed_after_s or error_m <= self.max_error_m:
            self._since = None
            return None
        if self._since is None:
            self._since = t
        if t - self._since >= self.hold_s:
            return f"tracking error {error_m:.2f} m above {self.max_error_m:g} m for {t - self._since:.2f} s"
        return None


class TelemetryWatchdog:
    """Fires when no accepted telemetry arrived for ``timeout_s`` of the companion's monotonic clock.

    The one place the node reads its own clock: a link that went silent has no timestamps.
    """

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.last: float | None = None

    def feed(self, now: float) -> None:
        self.last = now

    def expired(self, now: float) -> str | None:
        if self.last is not None and now - self.last > self.timeout_s:
            return f"no telemetry for {now - self.last:.2f} s (timeout {self.timeout_s:g} s)"
        return None


def all_finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)
