"""What the node knows about the autopilot, and how it asks it for things.

Tracks the vehicle's announced mode, armed and landed state and sensor health from
HEARTBEAT, SYS_STATUS and EXTENDED_SYS_STATE, and what it says (STATUSTEXT: why it refused to
arm or to change mode, in its own words); sends COMMAND_LONG and parameter requests
and resolves them when the matching COMMAND_ACK / PARAM_VALUE arrives. Every message is
fed in by the node's single receive loop (``handle``); callers ``await`` the futures, so a
command in flight never blocks the control loop that answers telemetry.
"""

from __future__ import annotations

import asyncio
import math
import struct
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import modes
from rasmc_offboard.core.statustext import TextJoiner

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
                    5: "IN_PROGRESS", 6: "CANCELLED"}
LANDED_ON_GROUND = 1
LANDED_IN_AIR = 2
# SYS_STATUS sensor bits a flight needs: gyro, accel, mag, GPS (MAV_SYS_STATUS_SENSOR_*)
REQUIRED_SENSORS = 0x1 | 0x2 | 0x4 | 0x20
PREARM_CHECK = 0x10000000
CMD_RETRIES = 3
CMD_TIMEOUT_S = 0.5  # per try, as MAVSDK does
SEVERITY_NAMES = ("EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING", "NOTICE", "INFO", "DEBUG")  # MAV_SEVERITY
MAV_SEVERITY_WARNING = 4
TEXTS_KEPT = 100
# PX4 >= 1.14 takes these modes disarmed but refuses to arm in them (mode_requirements.cpp; real SIH)
PX4_MODES_THAT_CANNOT_ARM = ("AUTO.LAND", "AUTO.RTL", "OFFBOARD")


class CommandError(RuntimeError):
    """The autopilot refused a command or never answered; the message says which and how."""


@dataclass
class VehicleStatus:
    mode: str = "UNKNOWN"
    armed: bool = False
    landed_state: int = 0
    sensors_healthy: bool = False
    prearm_ok: bool = False
    heartbeats: int = 0
    mode_changes: list[tuple[str, str]] = field(default_factory=list)
    home_altitude_m: float | None = None  # HOME_POSITION altitude, AMSL (PX4's NAV_TAKEOFF param7 is AMSL)
    flight_sw_version: int | None = None  # AUTOPILOT_VERSION: major << 24 | minor << 16 | patch << 8 | type
    last_ack: dict[int, int] = field(default_factory=dict)  # command -> the latest MAV_RESULT seen
    acks: dict[int, int] = field(default_factory=dict)  # command -> how many ACKs came
    beats_at_ack: dict[int, int] = field(default_factory=dict)  # command -> ``heartbeats`` when its last ACK came
    texts: deque[tuple[int, str]] = field(default_factory=lambda: deque(maxlen=TEXTS_KEPT))  # (severity, text)
    texts_seen: int = 0  # STATUSTEXTs since the start, whole (``texts`` keeps the last TEXTS_KEPT)

    def warning_since(self, seen: int) -> str | None:
        """The latest text of WARNING severity or worse among those after the first ``seen``."""
        newer = min(self.texts_seen - seen, len(self.texts))
        recent = list(self.texts)[len(self.texts) - newer:] if newer > 0 else []
        return next((text for severity, text in reversed(recent) if severity <= MAV_SEVERITY_WARNING), None)

    def said_since(self, seen: int) -> str:
        """``warning_since`` as the end of an error message ("; the autopilot said: '...'"), or ""."""
        said = self.warning_since(seen)
        return f"; the autopilot said: {said!r}" if said is not None else ""

    @property
    def version(self) -> tuple[int, int, int] | None:
        v = self.flight_sw_version
        return None if v is None else ((v >> 24) & 0xFF, (v >> 16) & 0xFF, (v >> 8) & 0xFF)

    @property
    def healthy(self) -> bool:
        return self.sensors_healthy and self.prearm_ok

    def not_ready(self, autopilot: str) -> str:
        """Why ``healthy`` is False, for a user: which SYS_STATUS check fails, the mode, and PX4's rule
        that a vehicle disarmed in a mode that cannot arm reports its pre-arm checks failing."""
        parts = [] if self.sensors_healthy else ["sensors unhealthy in SYS_STATUS (gyro, accelerometer, "
                                                  "magnetometer or GPS)"]
        if not self.prearm_ok:
            parts.append("pre-arm checks failing in SYS_STATUS")
        parts.append(f"mode {self.mode}")
        if autopilot == "px4" and not self.prearm_ok and self.mode in PX4_MODES_THAT_CANNOT_ARM:
            parts.append(f"PX4 does not arm in {self.mode}: select Hold (AUTO.LOITER) or Position first")
        return "; ".join(parts)

    @property
    def on_ground(self) -> bool:
        return self.landed_state == LANDED_ON_GROUND

    @property
    def airborne(self) -> bool:
        """Armed and reported in the air (EXTENDED_SYS_STATE), not taking off or landing."""
        return self.armed and self.landed_state == LANDED_IN_AIR


def decode_param(autopilot: str, value: float, param_type: int) -> float:
    """PX4 packs INT32 parameters byte-wise into the float field; ArduPilot casts them."""
    if autopilot == "px4" and param_type in (mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_UINT32,
                                             mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_INT8,
                                             mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_UINT16):
        return float(struct.unpack("<i", struct.pack("<f", value))[0])
    return float(value)


class AutopilotClient:
    def __init__(self, link: Any, autopilot: str, target_system: int, target_component: int) -> None:
        self.link = link
        self.autopilot = autopilot
        self.target = (target_system, target_component)
        self.status = VehicleStatus()
        self._acks: dict[int, asyncio.Future[int]] = {}
        self._params: dict[str, asyncio.Future[float]] = {}
        self.first_heartbeat: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self.set_off: set[str] = set()  # modes the node asked for or set off (its takeoff) in this flight
        self.on_text: Callable[[int, str], None] | None = None  # called with each whole STATUSTEXT
        self._texts = TextJoiner()
        self._readers: dict[str, Callable[[Any], str | None]] = {
            "HEARTBEAT": self._heartbeat, "COMMAND_ACK": self._ack, "PARAM_VALUE": self._param,
            "STATUSTEXT": self._statustext,
            "SYS_STATUS": self._sys_status, "EXTENDED_SYS_STATE": self._extended_sys_state,
            "HOME_POSITION": self._home_position, "AUTOPILOT_VERSION": self._autopilot_version}

    # --- incoming ---------------------------------------------------------------------------

    def handle(self, msg: Any) -> str | None:
        """Update state from one message; returns the new mode name when the mode just changed."""
        read = self._readers.get(msg.get_type())
        return read(msg) if read is not None else None

    @property
    def reads(self) -> frozenset[str]:
        """The message types ``handle`` reads: all a link need decode for it."""
        return frozenset(self._readers)

    def _ack(self, msg: Any) -> None:
        status = self.status
        status.last_ack[msg.command] = msg.result
        status.acks[msg.command] = status.acks.get(msg.command, 0) + 1
        status.beats_at_ack[msg.command] = status.heartbeats
        future = self._acks.get(msg.command)
        if future is not None and not future.done() and msg.result != 5:  # IN_PROGRESS: keep waiting
            future.set_result(msg.result)

    def _param(self, msg: Any) -> None:
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id
        future = self._params.get(name)
        if future is not None and not future.done():
            future.set_result(decode_param(self.autopilot, msg.param_value, msg.param_type))

    def _statustext(self, msg: Any) -> None:
        """A text, or a chunk of one (``core/statustext.py``)."""
        text = self._texts.add(msg.id, msg.text if isinstance(msg.text, str) else str(msg.text))
        if text is None:
            return
        self.status.texts.append((msg.severity, text))
        self.status.texts_seen += 1
        if self.on_text is not None:
            self.on_text(msg.severity, text)

    def _sys_status(self, msg: Any) -> None:
        present, healthy = msg.onboard_control_sensors_present, msg.onboard_control_sensors_health
        self.status.sensors_healthy = (present & REQUIRED_SENSORS) == REQUIRED_SENSORS and \
            (healthy & REQUIRED_SENSORS) == REQUIRED_SENSORS
        self.status.prearm_ok = bool(healthy & PREARM_CHECK) or self.autopilot == "ardupilot"

    def _extended_sys_state(self, msg: Any) -> None:
        self.status.landed_state = msg.landed_state

    def _home_position(self, msg: Any) -> None:
        self.status.home_altitude_m = msg.altitude / 1000.0

    def _autopilot_version(self, msg: Any) -> None:
        self.status.flight_sw_version = msg.flight_sw_version

    def _heartbeat(self, msg: Any) -> str | None:
        st = self.status
        st.heartbeats += 1
        st.armed = bool(msg.base_mode & modes.MAV_MODE_FLAG_SAFETY_ARMED)
        new = modes.mode_name(self.autopilot, msg.base_mode, msg.custom_mode)
        if not self.first_heartbeat.done():
            self.first_heartbeat.set_result(None)
        if new != st.mode:
            st.mode_changes.append((st.mode, new))
            st.mode = new
            return new
        return None

    # --- outgoing ---------------------------------------------------------------------------

    def send_command(self, command: int, *params: float) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.link.send(self.link.mav.command_long_encode(*self.target, command, 0, *p))

    def begin_command(self, command: int, *params: float) -> asyncio.Future[int]:
        """Send now (so it goes out before whatever is sent next) and return the ACK's future."""
        future: asyncio.Future[int] = asyncio.get_running_loop().create_future()
        self._acks[command] = future
        self.send_command(command, *params)
        return future

    async def command(self, command: int, *params: float, retries: int = CMD_RETRIES,
                      timeout_s: float = CMD_TIMEOUT_S) -> int:
        """Send a COMMAND_LONG and wait for its ACK (retrying like MAVSDK); the MAV_RESULT."""
        loop = asyncio.get_running_loop()
        for _ in range(retries):
            future: asyncio.Future[int] = loop.create_future()
            self._acks[command] = future
            self.send_command(command, *params)
            try:
                return await asyncio.wait_for(future, timeout_s)
            except TimeoutError:
                continue
            finally:
                self._acks.pop(command, None)
        raise CommandError(f"command {command}: no COMMAND_ACK after {retries} tries of {timeout_s:g} s")

    async def command_ok(self, command: int, *params: float, what: str) -> None:
        result = await self.command(command, *params)
        if result != MAV_RESULT_ACCEPTED:
            raise CommandError(f"{what}: autopilot answered {MAV_RESULT_NAMES.get(result, result)}")

    def request_message(self, message_id: int) -> None:
        """MAV_CMD_REQUEST_MESSAGE, not awaited: the message itself is the answer (see ``handle``)."""
        self.send_command(mavlink.MAV_CMD_REQUEST_MESSAGE, float(message_id))

    def set_mode(self, name: str) -> None:
        """Ask for a mode. Only the HEARTBEAT confirms it: PX4 can ACK ACCEPTED and then refuse."""
        self.set_off.add(name)
        self.send_command(mavlink.MAV_CMD_DO_SET_MODE, *modes.do_set_mode_params(self.autopilot, name))

    def last_ack_name(self, command: int) -> str:
        result = self.status.last_ack.get(command)
        return "none" if result is None else MAV_RESULT_NAMES.get(result, str(result))

    async def set_message_interval(self, message_id: int, rate_hz: float) -> int:
        return await self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, float(message_id), 1e6 / rate_hz)

    async def read_param(self, name: str, timeout_s: float = 1.0, retries: int = 3) -> float | None:
        """A parameter's value, or None if the autopilot does not have it."""
        loop = asyncio.get_running_loop()
        for _ in range(retries):
            future: asyncio.Future[float] = loop.create_future()
            self._params[name] = future
            self.link.send(self.link.mav.param_request_read_encode(*self.target, name.encode(), -1))
            try:
                value = await asyncio.wait_for(future, timeout_s)
                return value if math.isfinite(value) else None
            except TimeoutError:
                continue
            finally:
                self._params.pop(name, None)
        return None
