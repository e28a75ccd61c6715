"""Safety rules the node enforces, each a small object that says *why* it fired.

The controllers already limit tilt, thrust and torque; what lives here is what only the
node can know: that telemetry stopped, that the vehicle left its fence, that tracking has
been bad for too long, and that a setpoint about to be sent is not finite. Every check
returns ``None`` when all is well or a short reason string, which the node logs and acts on
(stop streaming, hand back to Hold or Land).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

from rasmc_offboard.core.config import bounds
from rasmc_offboard.core.types import VehicleState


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
    # A sustained attitude oscillation (a limit cycle: the autopilot's attitude lag against the
    # position loop, or a ratcheting adaptive gain) ends the flight: peak to peak above this, ...
    oscillation_max_rad: float = field(default=0.5, metadata=bounds(gt=0.0))
    oscillation_min_hz: float = field(default=0.4, metadata=bounds(gt=0.0))  # ... faster than this ...
    oscillation_window_s: float = field(default=4.0, metadata=bounds(gt=0.0))  # ... over this window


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


class OscillationGuard:
    """Fires on a sustained roll or pitch oscillation: large peak to peak, and fast.

    Over the last ``window_s`` of measured roll and pitch: peak to peak above ``max_rad`` and
    at least ``2 * min_hz * window_s`` crossings of the window's mean. A circle's tilt turns
    slowly (one period of the circle); a limit cycle (measured on real PX4 and ArduCopter:
    0.8-1 Hz, +-0.3-0.6 rad) crosses its mean several times a window.

    Called on every position-loop tick, so the peak to peak comes from a running maximum and
    minimum per axis (``_Extremes``), and the window is scanned for crossings only once the swing is
    large: 2-3 against 27-90 µs an update with 200-800 samples in the window.
    """

    def __init__(self, max_rad: float, min_hz: float, window_s: float) -> None:
        self.max_rad = max_rad
        self.min_crossings = math.ceil(2.0 * min_hz * window_s)
        self.window_s = window_s
        self._samples: deque[tuple[float, float, float]] = deque()
        self._extremes = (_Extremes(), _Extremes())  # roll, pitch
        self._count = 0  # samples ever taken: the newest one's index

    def update(self, t: float, roll: float, pitch: float) -> str | None:
        samples = self._samples
        samples.append((t, roll, pitch))
        self._count += 1
        for extremes, value in zip(self._extremes, (roll, pitch), strict=True):
            extremes.push(self._count, value)
        while samples[0][0] < t - self.window_s:
            samples.popleft()
        oldest = self._count - len(samples) + 1
        for extremes in self._extremes:
            extremes.drop_before(oldest)
        if t - samples[0][0] < 0.95 * self.window_s:
            return None
        for axis, name, extremes in ((1, "roll", self._extremes[0]), (2, "pitch", self._extremes[1])):
            swing = extremes.swing()
            if swing <= self.max_rad:
                continue
            values = [s[axis] for s in samples]
            crossings = _crossings(values, sum(values) / len(values), swing / 4.0)
            if crossings >= self.min_crossings:
                hz = crossings / (2.0 * self.window_s)
                return (f"{name} oscillation {swing:.2f} rad peak to peak at {hz:.1f} Hz over {self.window_s:g} s "
                        f"(limit {self.max_rad:g} rad)")
        return None


class _Extremes:
    """Maximum and minimum of a sliding window in amortised O(1): each deque keeps, oldest first, the
    (index, value) samples that can still become the extreme (a newer, larger value makes older,
    smaller ones useless)."""

    def __init__(self) -> None:
        self._high: deque[tuple[int, float]] = deque()
        self._low: deque[tuple[int, float]] = deque()

    def push(self, index: int, value: float) -> None:
        while self._high and self._high[-1][1] <= value:
            self._high.pop()
        self._high.append((index, value))
        while self._low and self._low[-1][1] >= value:
            self._low.pop()
        self._low.append((index, value))

    def drop_before(self, index: int) -> None:
        """Forget the samples older than ``index`` (they left the window)."""
        while self._high[0][0] < index:
            self._high.popleft()
        while self._low[0][0] < index:
            self._low.popleft()

    def swing(self) -> float:
        return self._high[0][1] - self._low[0][1]


def _crossings(values: list[float], mean: float, band: float) -> int:
    """Crossings of ``mean`` that go from below ``mean - band`` to above ``mean + band`` or back
    (the band keeps sensor noise on a slow pass through the mean from counting many times)."""
    side = 0
    count = 0
    for v in values:
        now = 1 if v > mean + band else -1 if v < mean - band else 0
        if now and now != side:
            count += side != 0
            side = now
    return count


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
