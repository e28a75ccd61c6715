"""What the node sends: controller output turned into MAVLink setpoints (the NED/FRD side).

``attitude``: SET_ATTITUDE_TARGET, quaternion (body FRD to NED) and normalised collective
thrust, body rates ignored (type_mask 7, as MAVSDK's set_attitude) — PX4 OFFBOARD,
ArduPilot GUIDED_NOGPS with GUID_OPTIONS bit 3. ``rates``: SET_ATTITUDE_TARGET with the attitude
ignored (type_mask 128): body rates (FRD) and thrust, for the autopilot's rate loop (both PX4 and
ArduCopter accept it; ``rate_command.py``). ``actuator``: SET_ACTUATOR_CONTROL_TARGET
group 0, ``controls = [roll, pitch, yaw torque (FRD, each / torque_max_nm), thrust 0..1]``, so
the paper's whole dual loop runs on the companion.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rasmc_offboard.core import frames

ATTITUDE_TYPE_MASK_IGNORE_RATES = 1 | 2 | 4
ATTITUDE_TYPE_MASK_IGNORE_ATTITUDE = 128
IDENTITY_QUATERNION = [1.0, 0.0, 0.0, 0.0]  # sent with the attitude ignored (ArduCopter checks nothing then)


@dataclass(frozen=True, slots=True)
class Setpoint:
    """One command in the paper frame: attitude (rad) or normalised torques (FLU), and thrust 0..1."""

    kind: str  # "attitude" | "rates" | "actuator"
    thrust: float
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)  # body p, q, r (FLU, rad/s)

    def values(self) -> tuple[float, ...]:
        return (self.thrust, self.roll, self.pitch, self.yaw, *self.torque, *self.rates)


def encode(mav: Any, sp: Setpoint, time_boot_ms: int, target: tuple[int, int]) -> Any:
    """The MAVLink message for ``sp``, stamped with the telemetry time it answers."""
    if sp.kind == "attitude":
        q = frames.quat_ned_from_enu_euler(sp.roll, sp.pitch, sp.yaw)
        return mav.set_attitude_target_encode(time_boot_ms, *target, ATTITUDE_TYPE_MASK_IGNORE_RATES, list(q),
                                              0.0, 0.0, 0.0, sp.thrust)
    if sp.kind == "rates":
        p, q, r = frames.flu_to_frd(sp.rates)
        return mav.set_attitude_target_encode(time_boot_ms, *target, ATTITUDE_TYPE_MASK_IGNORE_ATTITUDE,
                                              IDENTITY_QUATERNION, p, q, r, sp.thrust)
    roll, pitch, yaw = frames.flu_to_frd(sp.torque)
    return mav.set_actuator_control_target_encode(time_boot_ms * 1000, 0, *target,
                                                  [roll, pitch, yaw, sp.thrust, 0.0, 0.0, 0.0, 0.0])
