"""Why the simulated autopilot refused a command, in the words a ground station shows (STATUSTEXT).

A COMMAND_ACK carries only a result code; PX4 and ArduPilot also say why in a STATUSTEXT, and
a user at a ground station reads that. The reasons are read from the autopilot's state right
after the refusal (the same conditions ``autopilot.py`` checks); a refusal none of them explains
still gets a line naming the command, the result and the state, never silence.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.autopilot import Autopilot
from sim_bridge.modes import Behaviour, Mode

RESULT_NAMES = {1: "temporarily rejected", 2: "denied", 3: "unsupported", 4: "failed"}
COMMAND_NAMES = {value: name.removeprefix("MAV_CMD_") for name, value in vars(mavlink).items()
                 if name.startswith("MAV_CMD_") and isinstance(value, int)}


def command_name(command: int) -> str:
    return COMMAND_NAMES.get(command, f"command {command}")


def _state(ap: Autopilot) -> str:
    return f"mode {ap.mode.name}, {'armed' if ap.armed else 'disarmed'}, {'landed' if ap.on_ground else 'in air'}"


def mode_refusal(ap: Autopilot, mode: Mode | None, params: tuple[float, ...]) -> str:
    if mode is None:
        return f"Mode change denied: no such mode (base {params[0]:g}, main {params[1]:g}, sub {params[2]:g})"
    if ap.crashed:
        why = "vehicle crashed"
    elif mode.behaviour == Behaviour.OFFBOARD and ap.personality.is_px4:
        why = "no offboard setpoint stream (send setpoints first)"
    elif mode.behaviour == Behaviour.TAKEOFF and not ap.armed:
        why = "not armed"
    else:
        why = _state(ap)
    return f"Switching to {mode.name} is currently not available: {why}"


def arm_refusal(ap: Autopilot, arm: bool) -> str:
    if not arm:
        return "Disarming denied: not landed" if not ap.on_ground else f"Disarming denied ({_state(ap)})"
    if ap.crashed:
        why = "vehicle crashed"
    elif not ap.on_ground:
        why = "vehicle in air"
    elif ap.mode.behaviour in (Behaviour.LAND, Behaviour.RETURN, Behaviour.OFFBOARD) and ap.px4_user_mode_intention:
        why = "Resolve system health failures first"  # PX4's own words, for a mode that cannot arm (SIH)
    elif ap.mode.behaviour in (Behaviour.LAND, Behaviour.RETURN):
        why = f"cannot arm in {ap.mode.name}"
    elif ap.mode.behaviour == Behaviour.OFFBOARD:
        why = "no offboard setpoint stream"
    else:
        why = _state(ap)
    return f"Arming denied: {why}"


def takeoff_refusal(ap: Autopilot) -> str:
    if ap.crashed:
        return "Takeoff denied: vehicle crashed"
    if not ap.armed:
        return "Takeoff denied: not armed"
    if not ap.personality.is_px4:
        return "Takeoff denied: take off in GUIDED"
    return f"Takeoff denied ({_state(ap)})"


def failure_refusal(ap: Autopilot, result: int) -> str:
    if ap.personality.is_px4 and ap.params["SYS_FAILURE_EN"] < 0.5:
        return "Failure injection denied: SYS_FAILURE_EN is 0"
    return f"Failure injection {RESULT_NAMES.get(result, result)}: only motor (unit 101) off, stuck, wrong here"


def generic(ap: Autopilot, command: int, result: int) -> str:
    if result == 3:  # MAV_RESULT_UNSUPPORTED
        return f"Command {command_name(command)} ({command}) is not supported"
    return f"Command {command_name(command)} {RESULT_NAMES.get(result, result)} ({_state(ap)})"
