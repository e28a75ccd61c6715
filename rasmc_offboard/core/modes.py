"""Flight-mode numbers on the wire, for both autopilots, by the names their users know.

PX4: ``custom_mode = main_mode << 16 | sub_mode << 24`` (PX4 ``px4_custom_mode.h``), named
as PX4 and QGroundControl name them (``"OFFBOARD"``, ``"AUTO.LOITER"`` is Hold).
ArduPilot Copter: ``custom_mode`` is the mode number (``ArduCopter/mode.h``).
"""

from __future__ import annotations


def _px4(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


PX4_MODES: dict[str, int] = {
    "MANUAL": _px4(1), "ALTCTL": _px4(2), "POSCTL": _px4(3),
    "AUTO.READY": _px4(4, 1), "AUTO.TAKEOFF": _px4(4, 2), "AUTO.LOITER": _px4(4, 3), "AUTO.MISSION": _px4(4, 4),
    "AUTO.RTL": _px4(4, 5), "AUTO.LAND": _px4(4, 6), "AUTO.PRECLAND": _px4(4, 9),
    "ACRO": _px4(5), "OFFBOARD": _px4(6), "STABILIZED": _px4(7),
}

ARDUPILOT_MODES: dict[str, int] = {  # ArduCopter mode.h, complete (4.7-dev)
    "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "CIRCLE": 7,
    "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14, "AUTOTUNE": 15, "POSHOLD": 16, "BRAKE": 17, "THROW": 18,
    "AVOID_ADSB": 19, "GUIDED_NOGPS": 20, "SMART_RTL": 21, "FLOWHOLD": 22, "FOLLOW": 23, "ZIGZAG": 24,
    "SYSTEMID": 25, "AUTOROTATE": 26, "AUTO_RTL": 27, "TURTLE": 28,
}

# The modes in which each autopilot flies SET_ATTITUDE_TARGET (measured on real SITL,
# ../shared/docs/real-sitl.md): PX4 only in OFFBOARD; ArduCopter in every guided mode, so a
# companion streaming while the pilot holds in GUIDED takes the vehicle over.
ATTITUDE_SETPOINT_MODES: dict[str, frozenset[str]] = {
    "px4": frozenset({"OFFBOARD"}),
    "ardupilot": frozenset({"GUIDED", "GUIDED_NOGPS"}),
}

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128


def table(autopilot: str) -> dict[str, int]:
    return PX4_MODES if autopilot == "px4" else ARDUPILOT_MODES


def mode_name(autopilot: str, base_mode: int, custom_mode: int) -> str:
    """The mode a HEARTBEAT announces, or ``UNKNOWN(n)`` (custom_mode is only valid with bit 1 set)."""
    if not base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return "UNKNOWN"
    for name, number in table(autopilot).items():
        if number == custom_mode:
            return name
    return f"UNKNOWN({custom_mode})"


def do_set_mode_params(autopilot: str, name: str) -> tuple[float, float, float]:
    """param1..3 of MAV_CMD_DO_SET_MODE for ``name``."""
    number = table(autopilot)[name]
    if autopilot == "px4":
        return (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float((number >> 16) & 0xFF), float((number >> 24) & 0xFF))
    return (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(number), 0.0)


def offboard_mode(autopilot: str) -> str:
    """The mode in which the autopilot follows our attitude setpoints."""
    return "OFFBOARD" if autopilot == "px4" else "GUIDED_NOGPS"


def obeys_attitude_setpoints(autopilot: str, mode: str) -> bool:
    """Whether the autopilot acts on SET_ATTITUDE_TARGET in ``mode`` (else it ignores the stream)."""
    return mode in ATTITUDE_SETPOINT_MODES[autopilot]


def takeoff_mode(autopilot: str) -> str | None:
    """The mode to select before NAV_TAKEOFF (ArduCopter takes off only in GUIDED); None: any."""
    return None if autopilot == "px4" else "GUIDED"


def takeoff_shows(autopilot: str) -> str:
    """The mode the HEARTBEAT shows while the autopilot's own takeoff (NAV_TAKEOFF) climbs."""
    return "AUTO.TAKEOFF" if autopilot == "px4" else "GUIDED"


def hold_mode(autopilot: str) -> str:
    return "AUTO.LOITER" if autopilot == "px4" else "LOITER"


def land_mode(autopilot: str) -> str:
    return "AUTO.LAND" if autopilot == "px4" else "LAND"


# What PX4 does when the offboard setpoints stop (commander/failsafe/failsafe.cpp, checkModeFallback):
# COM_OBL_RC_ACT picks the action, but its three manual fallbacks need an RC, and without one PX4 takes
# its RC-loss action NAV_RCL_ACT instead, whose 0 ("Disabled") is none at all: PX4 stays in OFFBOARD with
# no setpoint. Flown on real PX4 SIH with no RC, the node killed in OFFBOARD (docs/real-sitl-results.md):
# NAV_RCL_ACT 2 (PX4's default) took AUTO.RTL within 2 s; 0 stayed in OFFBOARD for the 25 s watched.
PX4_OFFBOARD_LOSS_ACTIONS = {0: "POSCTL", 1: "ALTCTL", 2: "STABILIZED", 3: "AUTO.RTL", 4: "AUTO.LAND",
                             5: "AUTO.LOITER", 6: "terminate", 7: "disarm"}
PX4_RC_LOSS_ACTIONS = {1: "AUTO.LOITER", 2: "AUTO.RTL", 3: "AUTO.LAND", 5: "terminate", 6: "disarm"}
PX4_MANUAL_FALLBACKS = frozenset({"POSCTL", "ALTCTL", "STABILIZED"})


def px4_offboard_loss_action(com_obl_rc_act: int, nav_rcl_act: int, rc: bool) -> str | None:
    """The mode PX4 takes when the offboard stream stops, ``"terminate"`` or ``"disarm"``; None: no action,
    the vehicle stays in OFFBOARD. ``rc``: a pilot's RC (or joystick) is connected."""
    action = PX4_OFFBOARD_LOSS_ACTIONS.get(com_obl_rc_act, "POSCTL")  # out of range: PX4's default case
    if action in PX4_MANUAL_FALLBACKS and not rc:
        return PX4_RC_LOSS_ACTIONS.get(nav_rcl_act)
    return action
