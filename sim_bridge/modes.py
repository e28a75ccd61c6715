"""Flight-mode numbering of the two autopilot personalities, and what each mode does here.

Internally a mode is a PX4-style name (``"OFFBOARD"``, ``"AUTO.LAND"``) for PX4, or an
ArduPilot Copter mode name (``"GUIDED"``) for ArduPilot; each maps to one ``Behaviour`` the
simulated autopilot knows how to fly. The numbers are what goes on the wire:

PX4 ``custom_mode = main << 16 | sub << 24`` (``px4_custom_mode.h``); ArduPilot Copter
``custom_mode`` is the mode number (``ArduCopter/mode.h``).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from rasmc_offboard.core import modes as wire


class Behaviour(Enum):
    """What the vehicle does in a mode (no RC sticks exist in the bridge: sticks are centred)."""

    MANUAL = "manual"  # level attitude, hover thrust (a pilot holding the sticks centred)
    ALTITUDE = "altitude"  # level attitude, hold altitude
    POSITION = "position"  # hold position (PX4 POSCTL and Hold, ArduPilot LOITER / BRAKE)
    TAKEOFF = "takeoff"
    LAND = "land"
    RETURN = "return"  # back to home at the current altitude, then land
    OFFBOARD = "offboard"  # PX4 OFFBOARD, ArduPilot GUIDED / GUIDED_NOGPS: the companion's setpoints


@dataclass(frozen=True)
class Mode:
    name: str
    custom_mode: int
    behaviour: Behaviour


def _modes(numbers: dict[str, int], behaviours: dict[str, Behaviour]) -> tuple[Mode, ...]:
    """The wire numbers come from ``rasmc_offboard.core.modes`` (one table for node and bridge)."""
    return tuple(Mode(name, numbers[name], behaviour) for name, behaviour in behaviours.items())


PX4_MODES: tuple[Mode, ...] = _modes(wire.PX4_MODES, {
    "MANUAL": Behaviour.MANUAL, "ALTCTL": Behaviour.ALTITUDE, "POSCTL": Behaviour.POSITION,
    "AUTO.TAKEOFF": Behaviour.TAKEOFF, "AUTO.LOITER": Behaviour.POSITION, "AUTO.RTL": Behaviour.RETURN,
    "AUTO.LAND": Behaviour.LAND, "ACRO": Behaviour.MANUAL, "OFFBOARD": Behaviour.OFFBOARD,
    "STABILIZED": Behaviour.MANUAL,
})

ARDUPILOT_MODES: tuple[Mode, ...] = _modes(wire.ARDUPILOT_MODES, {
    "STABILIZE": Behaviour.MANUAL, "ALT_HOLD": Behaviour.ALTITUDE, "GUIDED": Behaviour.OFFBOARD,
    "LOITER": Behaviour.POSITION, "RTL": Behaviour.RETURN, "LAND": Behaviour.LAND, "BRAKE": Behaviour.POSITION,
    "GUIDED_NOGPS": Behaviour.OFFBOARD, "POSHOLD": Behaviour.POSITION, "SMART_RTL": Behaviour.RETURN,
})


@dataclass(frozen=True)
class Personality:
    """What differs between the PX4 and ArduPilot faces of the bridge."""

    name: str
    mav_autopilot: int  # HEARTBEAT.autopilot: MAV_AUTOPILOT_PX4 12, MAV_AUTOPILOT_ARDUPILOTMEGA 3
    modes: tuple[Mode, ...]
    initial_mode: str
    land_mode: str
    return_mode: str
    companion_mode: str  # the mode in which an attitude-setpoint companion flies (scenario time 0)

    def by_name(self, name: str) -> Mode:
        for mode in self.modes:
            if mode.name == name:
                return mode
        raise KeyError(name)

    def by_custom_mode(self, custom_mode: int) -> Mode | None:
        for mode in self.modes:
            if mode.custom_mode == custom_mode:
                return mode
        return None

    def from_set_mode(self, base_mode: float, main: float, sub: float) -> Mode | None:
        """The mode a DO_SET_MODE (param1..3) or SET_MODE asks for; None when there is no such mode."""
        if self.name == "px4":
            if not (base_mode >= 0 and main >= 0 and sub >= 0):
                return None
            custom = (int(main) << 16) | (int(sub) << 24)  # px4_custom_mode.h
            mode = self.by_custom_mode(custom)
            if mode is None and int(main) == 4 and int(sub) == 0:  # AUTO without sub mode: PX4 takes Hold
                return self.by_name("AUTO.LOITER")
            return mode
        return self.by_custom_mode(int(main)) if main >= 0 else None

    @property
    def is_px4(self) -> bool:
        return self.name == "px4"


PX4 = Personality("px4", 12, PX4_MODES, "AUTO.LOITER", "AUTO.LAND", "AUTO.RTL", "OFFBOARD")
ARDUPILOT = Personality("ardupilot", 3, ARDUPILOT_MODES, "STABILIZE", "LAND", "RTL", "GUIDED_NOGPS")
PERSONALITIES = {"px4": PX4, "ardupilot": ARDUPILOT}
