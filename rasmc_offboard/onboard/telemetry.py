"""Telemetry in, a checked state estimate out (paper frame).

The node fuses ATTITUDE (attitude, body rates) and LOCAL_POSITION_NED (position, velocity)
into one ``VehicleState``. Every sample is checked before a controller may see it:
non-finite values, timestamps going backwards (reordered or replayed UDP), samples
outside the flight envelope, and a position too old against the attitude are rejected
and counted by reason, never silently used. Control time is the autopilot's own
``time_boot_ms``, never the companion's clock.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from rasmc_offboard.core import frames
from rasmc_offboard.core.types import VehicleState


@dataclass(frozen=True)
class Envelope:
    """What a sane estimate of a flying F450 looks like; anything outside is a broken estimate."""

    max_tilt_rad: float = 1.4
    max_rate_rad_s: float = 20.0
    max_speed_mps: float = 40.0
    max_distance_m: float = 5000.0
    max_position_age_s: float = 0.2


@dataclass
class TelemetryFilter:
    envelope: Envelope = field(default_factory=Envelope)
    attitude: tuple[float, ...] | None = None  # roll, pitch, yaw (NED), p, q, r (FRD)
    position: tuple[float, ...] | None = None  # x, y, z, vx, vy, vz (NED)
    attitude_time_s: float | None = None
    position_time_s: float | None = None
    rejected: Counter = field(default_factory=Counter)

    def _reject(self, reason: str) -> bool:
        self.rejected[reason] += 1
        return False

    def attitude_msg(self, time_boot_ms: int, roll: float, pitch: float, yaw: float, p: float, q: float,
                     r: float) -> bool:
        """Take an ATTITUDE sample; False (and counted) when rejected."""
        values = (roll, pitch, yaw, p, q, r)
        t = time_boot_ms / 1000.0
        if not all(math.isfinite(v) for v in values):
            return self._reject("non_finite")
        if self.attitude_time_s is not None and t <= self.attitude_time_s:
            return self._reject("out_of_order")
        env = self.envelope
        if abs(roll) > env.max_tilt_rad or abs(pitch) > env.max_tilt_rad:
            return self._reject("envelope")
        if max(abs(p), abs(q), abs(r)) > env.max_rate_rad_s:
            return self._reject("envelope")
        self.attitude, self.attitude_time_s = values, t
        return True

    def position_msg(self, time_boot_ms: int, x: float, y: float, z: float, vx: float, vy: float,
                     vz: float) -> bool:
        """Take a LOCAL_POSITION_NED sample; False (and counted) when rejected."""
        values = (x, y, z, vx, vy, vz)
        t = time_boot_ms / 1000.0
        if not all(math.isfinite(v) for v in values):
            return self._reject("non_finite")
        if self.position_time_s is not None and t <= self.position_time_s:
            return self._reject("out_of_order")
        env = self.envelope
        if math.sqrt(x * x + y * y + z * z) > env.max_distance_m or math.sqrt(vx * vx + vy * vy + vz * vz) > \
                env.max_speed_mps:
            return self._reject("envelope")
        self.position, self.position_time_s = values, t
        return True

    def state(self) -> VehicleState | None:
        """The latest fused estimate in the paper frame, or None while incomplete or stale."""
        if self.attitude is None or self.position is None:
            return None
        assert self.attitude_time_s is not None and self.position_time_s is not None
        if abs(self.attitude_time_s - self.position_time_s) > self.envelope.max_position_age_s:
            return None
        roll, pitch, yaw, p, q, r = self.attitude
        x, y, z, vx, vy, vz = self.position
        return frames.state_from_ned((x, y, z), (vx, vy, vz), (roll, pitch, yaw), (p, q, r))
