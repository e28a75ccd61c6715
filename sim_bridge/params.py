"""The simulated autopilot's parameters, and their encoding in PARAM_VALUE.

Only the parameters the bridge acts on exist (plus the ones MAVSDK reads on connect). Values
are checked on PARAM_SET against the same ranges the real autopilots declare; an out-of-range
or non-finite value is refused (the reply carries the unchanged value, as PX4 and ArduPilot do).

Wire encoding of INT32 parameters: PX4 puts the integer's bytes into the float field
(``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``); ArduPilot sends the value cast to float
(``PARAM_ENCODE_C_CAST``). Clients pick the decoding from HEARTBEAT.autopilot.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float
    is_int: bool
    low: float
    high: float
    doc: str


def _px4_specs(hover_thrust: float) -> tuple[ParamSpec, ...]:
    return (
        ParamSpec("COM_OF_LOSS_T", 1.0, False, 0.0, 60.0, "offboard loss timeout, s"),
        ParamSpec("COM_OBC_LOSS_T", 5.0, False, 0.0, 60.0, "onboard computer's HEARTBEAT lost after, s (a message)"),
        # 4, as real PX4 SIH reports (PX4's generic default is 6.5): the bridge's attitude response is
        # calibrated against SIH's (tests/data/real_sitl), so the parameter the node reads matches it too.
        ParamSpec("MC_ROLL_P", 4.0, False, 0.0, 12.0, "attitude P, 1/s (read-only: the profile sets the inner loop)"),
        ParamSpec("MC_PITCH_P", 4.0, False, 0.0, 12.0, "attitude P, 1/s (read-only here)"),
        ParamSpec("COM_OBL_RC_ACT", 0, True, 0, 7, "offboard loss action: 0 Position 1 Altitude 2 Stabilized "
                                                   "3 Return 4 Land 5 Hold 6 Terminate 7 Disarm (0-2 need an RC)"),
        ParamSpec("NAV_RCL_ACT", 2, True, 0, 6, "RC loss action, also offboard loss's without an RC: 0 none "
                                                "1 Hold 2 Return 3 Land 5 Terminate 6 Disarm"),
        ParamSpec("MPC_THR_HOVER", hover_thrust, False, 0.1, 0.8, "hover thrust (the plant's true value)"),
        ParamSpec("SYS_FAILURE_EN", 0, True, 0, 1, "enable MAV_CMD_INJECT_FAILURE"),
        ParamSpec("MIS_TAKEOFF_ALT", 2.5, False, 0.0, 80.0, "takeoff altitude above home, m"),
        ParamSpec("MPC_TKO_SPEED", 1.5, False, 0.1, 5.0, "takeoff climb rate, m/s"),
        ParamSpec("MPC_TKO_RAMP_T", 3.0, False, 0.1, 5.0, "takeoff ramp time, s (also sets its acceleration)"),
        ParamSpec("MPC_JERK_AUTO", 4.0, False, 1.0, 80.0, "auto jerk limit, m/s^3"),
        ParamSpec("MPC_ACC_UP_MAX", 4.0, False, 1.0, 15.0, "auto upward acceleration limit, m/s^2"),
        ParamSpec("MPC_Z_V_AUTO_UP", 3.0, False, 0.5, 8.0, "auto climb rate, m/s"),
        ParamSpec("COM_SPOOLUP_TIME", 1.0, False, 0.0, 5.0, "no thrust for this long after arming, s"),
        ParamSpec("NAV_MC_ALT_RAD", 0.8, False, 0.05, 200.0, "altitude acceptance radius, m (takeoff reached)"),
        ParamSpec("MPC_LAND_SPEED", 0.7, False, 0.1, 5.0, "landing descent rate, m/s"),
        ParamSpec("MPC_ACC_HOR", 3.0, False, 2.0, 15.0, "auto horizontal acceleration, m/s^2 (Hold's stop point)"),
        ParamSpec("MPC_XY_CRUISE", 5.0, False, 0.5, 20.0, "auto horizontal cruise speed, m/s (Hold's approach)"),
        ParamSpec("RTL_RETURN_ALT", 60.0, False, 0.0, 1000.0, "Return: altitude above home, m (cone-limited)"),
        ParamSpec("RTL_DESCEND_ALT", 30.0, False, 0.0, 1000.0, "Return: loiter altitude above home before landing, m"),
        ParamSpec("RTL_LAND_DELAY", 0.0, False, -1.0, 300.0, "Return: wait before landing, s (-1: loiter, no landing)"),
        ParamSpec("RTL_MIN_DIST", 10.0, False, 0.5, 100.0, "Return: within this of home the cone sets the altitude, m"),
        ParamSpec("RTL_CONE_ANG", 45, True, 0, 90, "Return: half-angle of the altitude cone, deg (0: none)"),
        ParamSpec("NAV_ACC_RAD", 10.0, False, 0.05, 200.0, "acceptance radius, m (Return: within it, 2x distance)"),
        ParamSpec("COM_DISARM_LAND", 2.0, False, -1.0, 20.0, "auto-disarm after landing, s (<0: off)"),
        ParamSpec("COM_DISARM_PRFLT", 10.0, False, -1.0, 20.0, "auto-disarm if no takeoff, s (<0: off)"),
        ParamSpec("FD_FAIL_R", 60.0, True, 0, 180, "roll beyond which the failure detector trips, deg"),
        ParamSpec("FD_FAIL_P", 60.0, True, 0, 180, "pitch beyond which the failure detector trips, deg"),
        ParamSpec("MAV_SYS_ID", 1, True, 1, 250, "MAVLink system id (read-only here)"),
        ParamSpec("SYS_AUTOSTART", 4001, True, 0, 9999999, "airframe: generic quadrotor X"),
    )


def _ardupilot_specs(hover_thrust: float) -> tuple[ParamSpec, ...]:
    return (
        ParamSpec("GUID_OPTIONS", 0, True, 0, 65535, "bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust, "
                                                     "not climb rate"),
        ParamSpec("GUID_TIMEOUT", 3.0, False, 0.1, 5.0, "guided attitude/velocity timeout, s"),
        ParamSpec("MOT_THST_HOVER", hover_thrust, False, 0.125, 0.6875, "hover throttle (the plant's true value)"),
        ParamSpec("ATC_INPUT_TC", 0.15, False, 0.0, 1.0, "attitude target shaping time constant, s "
                                                        "(sim_bridge/attitude_shaping.py)"),
        ParamSpec("ATC_ANGLE_BOOST", 1, True, 0, 1, "divide a guided throttle by the cosine of the lean angle"),
        ParamSpec("ATC_ACCEL_R_MAX", 110000.0, False, 0.0, 180000.0,
                  "roll acceleration limit of shaped attitude targets and rate setpoints, cdeg/s^2 (0: none)"),
        ParamSpec("ATC_ACCEL_P_MAX", 110000.0, False, 0.0, 180000.0, "the same for pitch, cdeg/s^2 (0: none)"),
        ParamSpec("ATC_ACCEL_Y_MAX", 27000.0, False, 0.0, 72000.0, "the same for yaw, cdeg/s^2 (0: none)"),
        ParamSpec("WPNAV_SPEED_UP", 250.0, False, 10.0, 1000.0, "climb rate for thrust 1.0, cm/s"),
        ParamSpec("WPNAV_SPEED_DN", 150.0, False, 10.0, 500.0, "descent rate for thrust 0.0, cm/s"),
        ParamSpec("LAND_SPEED", 50.0, False, 30.0, 200.0, "final landing descent rate, cm/s"),
        ParamSpec("PILOT_TKOFF_ALT", 0.0, False, 0.0, 1000.0, "default takeoff altitude, cm"),
        ParamSpec("DISARM_DELAY", 10, True, 0, 127, "auto-disarm after landing, s"),
        ParamSpec("SYSID_THISMAV", 1, True, 1, 255, "MAVLink system id (read-only here)"),
    )


READ_ONLY = frozenset({"MAV_SYS_ID", "SYS_AUTOSTART", "SYSID_THISMAV", "MC_ROLL_P", "MC_PITCH_P"})


class ParamError(ValueError):
    """A PARAM_SET that cannot be applied; the message says why."""


class Params:
    """Name -> value, in a fixed order (PARAM_VALUE carries the index and the count)."""

    def __init__(self, personality: str, hover_thrust: float) -> None:
        specs = _px4_specs(hover_thrust) if personality == "px4" else _ardupilot_specs(hover_thrust)
        self.bytewise = personality == "px4"
        self.specs = specs
        self._index = {s.name: i for i, s in enumerate(specs)}
        self._values = [float(s.default) for s in specs]

    def __len__(self) -> int:
        return len(self.specs)

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def __getitem__(self, name: str) -> float:
        return self._values[self._index[name]]

    def index(self, name: str) -> int:
        return self._index[name]

    def name_at(self, index: int) -> str | None:
        return self.specs[index].name if 0 <= index < len(self.specs) else None

    def set(self, name: str, value: float) -> float:
        """Apply a PARAM_SET; returns the stored value. Raises ``ParamError`` (nothing changes)."""
        i = self._index.get(name)
        if i is None:
            raise ParamError(f"unknown parameter {name!r}")
        spec = self.specs[i]
        if name in READ_ONLY:
            raise ParamError(f"{name} is read-only in the bridge")
        if not math.isfinite(value):
            raise ParamError(f"{name}: non-finite value")
        if spec.is_int:
            value = float(round(value))
        if not spec.low <= value <= spec.high:
            raise ParamError(f"{name}: {value:g} outside [{spec.low:g}, {spec.high:g}]")
        self._values[i] = value
        return value

    def wire(self, name: str) -> tuple[float, int]:
        """``(param_value, param_type)`` for PARAM_VALUE, in this personality's encoding."""
        i = self._index[name]
        value = self._values[i]
        if not self.specs[i].is_int:
            return value, MAV_PARAM_TYPE_REAL32
        if self.bytewise:
            return struct.unpack("<f", struct.pack("<i", int(value)))[0], MAV_PARAM_TYPE_INT32
        return float(int(value)), MAV_PARAM_TYPE_INT32

    def from_wire(self, name: str, value: float, param_type: int) -> float:
        """A PARAM_SET's float field decoded the way this personality encodes (see ``wire``)."""
        i = self._index.get(name)
        if i is None:
            raise ParamError(f"unknown parameter {name!r}")
        if self.specs[i].is_int and self.bytewise and param_type in (1, 2, 3, 4, 5, 6):
            return float(struct.unpack("<i", struct.pack("<f", value))[0])
        return value
