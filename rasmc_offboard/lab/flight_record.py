"""A flight as arrays: what every report, metric and figure is computed from.

Offline runs, SITL flights and flight logs all end up as one ``FlightRecord``, so that
metrics and figures have exactly one definition whichever way the flight was flown.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState


@dataclass
class FlightRecord:
    """Rows at the attitude-loop rate. Positions in the paper frame (z up)."""

    scenario: str
    controller: str
    plant: str
    t: list[float] = field(default_factory=list)
    state: list[tuple[float, ...]] = field(default_factory=list)  # x y z vx vy vz phi theta psi p q r
    reference: list[tuple[float, ...]] = field(default_factory=list)  # x y z vx vy vz psi
    attitude_cmd: list[tuple[float, ...]] = field(default_factory=list)  # roll pitch yaw (before filtering)
    thrust_n: list[float] = field(default_factory=list)
    torques_nm: list[tuple[float, ...]] = field(default_factory=list)
    estimates: dict[str, list[float]] = field(default_factory=dict)
    truth: dict[str, float] = field(default_factory=dict)

    def append(self, t: float, state: VehicleState, ref: Reference, target: AttitudeTarget,
               torques: BodyTorques, estimates: dict[str, float]) -> None:
        self.t.append(t)
        self.state.append(state.as_tuple())
        self.reference.append((ref.x, ref.y, ref.z, ref.vx, ref.vy, ref.vz, ref.psi))
        self.attitude_cmd.append((target.roll, target.pitch, target.yaw))
        self.thrust_n.append(target.thrust_n)
        self.torques_nm.append((torques.roll, torques.pitch, torques.yaw))
        for name, value in estimates.items():
            self.estimates.setdefault(name, []).append(value)

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "t": np.asarray(self.t, dtype=float),
            "state": np.asarray(self.state, dtype=float).reshape(-1, 12),
            "reference": np.asarray(self.reference, dtype=float).reshape(-1, 7),
            "attitude_cmd": np.asarray(self.attitude_cmd, dtype=float).reshape(-1, 3),
            "thrust_n": np.asarray(self.thrust_n, dtype=float),
            "torques_nm": np.asarray(self.torques_nm, dtype=float).reshape(-1, 3),
        }
