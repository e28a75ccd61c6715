"""The pilot (a ground-station script) of the real-SITL suite: takes off, holds, selects modes, lands.

It talks to the autopilot on its own link (ArduCopter SERIAL0, PX4's GCS port) as system 255, the
id both autopilots treat as their ground station (ArduCopter takes RC_CHANNELS_OVERRIDE from it
only). A receiver thread keeps the latest HEARTBEAT, LOCAL_POSITION_NED and STATUSTEXT; a mode
change counts when the HEARTBEAT shows it.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from collections.abc import Callable

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

ARDUPILOT_MODES = {"STABILIZE": 0, "ALT_HOLD": 2, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "BRAKE": 17,
                   "GUIDED_NOGPS": 20}


def _px4(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


PX4_MODES = {"POSCTL": _px4(3), "OFFBOARD": _px4(6), "AUTO.TAKEOFF": _px4(4, 2), "AUTO.LOITER": _px4(4, 3),
             "AUTO.RTL": _px4(4, 5), "AUTO.LAND": _px4(4, 6)}


class Pilot:
    def __init__(self, url: str, autopilot: str, connect_timeout_s: float = 60.0) -> None:
        self.autopilot = autopilot
        self.modes = ARDUPILOT_MODES if autopilot == "ardupilot" else PX4_MODES
        deadline = time.monotonic() + connect_timeout_s
        while True:  # ArduCopter's TCP port opens a moment after the process starts
            try:
                self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190,
                                                       dialect="common", autoreconnect=True)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        self.lock = threading.Lock()
        self.heartbeat: mavlink.MAVLink_heartbeat_message | None = None
        self.position: mavlink.MAVLink_message | None = None
        self.sys_status: mavlink.MAVLink_message | None = None
        self.statustext: list[str] = []
        self.acks: list[tuple[int, int]] = []
        self.modes_seen: list[tuple[float, str]] = []
        self.rc_mid = autopilot == "ardupilot"  # sticks centred, as a pilot's transmitter would hold them
        self.joystick = False  # PX4: MANUAL_CONTROL at 10 Hz, sticks centred (an RC as PX4 sees one; COM_RC_IN_MODE 1)
        self.ground = math.nan  # altitude where the vehicle stood before its last takeoff
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._receive, daemon=True)
        self._thread.start()
        self.wait("the autopilot's HEARTBEAT", lambda: self.heartbeat is not None, connect_timeout_s)
        self.conn.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_ALL, 10, 1)
        self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 1e5)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.conn.close()

    def _receive(self) -> None:
        next_beat = next_stick = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.joystick and now >= next_stick:  # within PX4's COM_RC_LOSS_T (0.5 s)
                next_stick = now + 0.1
                self.conn.mav.manual_control_send(1, 0, 0, 500, 0, 0)
            if now >= next_beat:  # PX4 answers on its GCS port only once a ground station has spoken
                next_beat = now + 0.5
                self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                if self.rc_mid:  # no RC on the bench: LOITER would read a low throttle stick and descend
                    self.conn.mav.rc_channels_override_send(1, 1, 1500, 1500, 1500, 1500, 0, 0, 0, 0)
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.1)
            except OSError:
                time.sleep(0.1)
                continue
            if msg is None:
                continue
            kind = msg.get_type()
            with self.lock:
                if kind == "HEARTBEAT" and msg.get_srcSystem() == 1 and msg.get_srcComponent() == 1:
                    if self.heartbeat is None or self.heartbeat.custom_mode != msg.custom_mode:
                        self.modes_seen.append((time.monotonic(), self.mode_name(msg.custom_mode)))
                    self.heartbeat = msg
                elif kind == "LOCAL_POSITION_NED":
                    self.position = msg
                elif kind == "SYS_STATUS" and msg.get_srcComponent() == 1:
                    self.sys_status = msg
                elif kind == "STATUSTEXT":
                    self.statustext.append(msg.text)
                elif kind == "COMMAND_ACK":
                    self.acks.append((msg.command, msg.result))

    # --- state --------------------------------------------------------------------------

    def mode_name(self, custom_mode: int | None) -> str:
        for name, number in self.modes.items():
            if number == custom_mode:
                return name
        return str(custom_mode)

    @property
    def prearm_ok(self) -> bool | None:
        """SYS_STATUS's pre-arm check bit (PX4 sets it when it would arm now); None before one came."""
        status = self.sys_status
        return None if status is None else bool(status.onboard_control_sensors_health
                                                 & mavlink.MAV_SYS_STATUS_PREARM_CHECK)

    @property
    def mode(self) -> str:
        hb = self.heartbeat
        return "none" if hb is None else self.mode_name(hb.custom_mode)

    @property
    def armed(self) -> bool:
        hb = self.heartbeat
        return hb is not None and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def altitude(self) -> float:
        """Height above the EKF origin, m (up)."""
        return -self.position.z if self.position is not None else math.nan

    @property
    def xy(self) -> tuple[float, float]:
        p = self.position
        return (p.x, p.y) if p is not None else (math.nan, math.nan)

    @property
    def speed(self) -> float:
        p = self.position
        return math.sqrt(p.vx**2 + p.vy**2 + p.vz**2) if p is not None else math.nan

    def motion(self, seconds: float) -> tuple[float, float]:
        """Watched for ``seconds``: the largest height change and the largest distance across (m) from where
        the vehicle was at the start."""
        z0, (x0, y0) = self.altitude, self.xy
        end = time.monotonic() + seconds
        worst_z = worst_xy = 0.0
        while time.monotonic() < end:
            x, y = self.xy
            worst_z = max(worst_z, abs(self.altitude - z0))
            worst_xy = max(worst_xy, math.hypot(x - x0, y - y0))
            time.sleep(0.1)
        return worst_z, worst_xy

    def wait(self, what: str, cond: Callable[[], bool], timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not cond():
            if time.monotonic() > deadline:
                raise TimeoutError(f"{what}: not within {timeout_s} s (mode {self.mode}, armed {self.armed}, "
                                   f"altitude {self.altitude:.2f}; last STATUSTEXT {self.statustext[-3:]})")
            time.sleep(0.05)

    # --- actions ------------------------------------------------------------------------

    def command(self, command: int, *params: float, timeout_s: float = 3.0) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        with self.lock:
            start = len(self.acks)
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                for cmd, result in self.acks[start:]:
                    if cmd == command:
                        return result
            time.sleep(0.02)
        return None

    def set_mode(self, name: str, timeout_s: float = 5.0) -> None:
        """Select ``name``, repeating the request until the HEARTBEAT shows it."""
        number = self.modes[name]
        params = ((mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, (number >> 16) & 0xFF, (number >> 24) & 0xFF)
                  if self.autopilot == "px4" else (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number))
        deadline = time.monotonic() + timeout_s
        while self.mode != name:
            if time.monotonic() > deadline:
                raise TimeoutError(f"mode {name} not shown within {timeout_s} s (mode {self.mode}; "
                                   f"STATUSTEXT {self.statustext[-3:]})")
            self.command(mavlink.MAV_CMD_DO_SET_MODE, *params, timeout_s=1.0)
            self.wait(f"mode {name}", lambda: self.mode == name, 1.0) if self.mode == name else time.sleep(0.5)

    def set_param(self, name: str, value: float) -> None:
        self.conn.mav.param_set_send(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)

    def set_int_param(self, name: str, value: int) -> None:
        """An INT32 parameter, sent bytewise in the float field as PX4 expects."""
        raw = struct.unpack("<f", struct.pack("<i", value))[0]
        self.conn.mav.param_set_send(1, 1, name.encode(), raw, mavlink.MAV_PARAM_TYPE_INT32)

    def arm(self, timeout_s: float = 90.0) -> None:
        """Arm, retrying until the HEARTBEAT shows it (ArduCopter's EKF needs about 40 s after boot)."""
        deadline = time.monotonic() + timeout_s
        while not self.armed:
            if time.monotonic() > deadline:
                raise TimeoutError(f"not armed within {timeout_s} s: {self.statustext[-3:]}")
            self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            time.sleep(1.0)

    def take_off(self, altitude_m: float = 2.5) -> None:
        """ArduCopter: GUIDED, arm, NAV_TAKEOFF; PX4: arm, AUTO.TAKEOFF into Hold. Returns holding.

        Heights are measured from where the vehicle stood: PX4's local height drifts about 1 m in 30 s.
        """
        self.wait("local position", lambda: self.position is not None, 120.0)
        if self.autopilot == "ardupilot":
            # ArduCopter takes GUIDED before it has a position (and falls back to STABILIZE at the end of its
            # boot), but arms in GUIDED only once the EKF uses GPS (about 40 s after boot)
            self.wait("EKF using GPS", lambda: any("using GPS" in t for t in self.statustext), 120.0)
            self.set_mode("GUIDED")
            self.ground = self.altitude
            self.arm()
            assert self.mode == "GUIDED", f"armed in {self.mode}"
            assert self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude_m) == 0, self.statustext[-3:]
        else:
            self.ground = self.altitude
            self.arm()
            self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
        if self.autopilot == "px4":  # PX4 switches to Hold by itself at MIS_TAKEOFF_ALT
            self.wait("takeoff into Hold", lambda: self.mode == "AUTO.LOITER" and self.altitude - self.ground > 1.0,
                      40.0)
        else:
            self.wait("takeoff", lambda: self.altitude - self.ground > altitude_m - 0.3, 40.0)
        self.wait("settled", lambda: self.speed < 0.2, 15.0)

    def land(self) -> None:
        self.set_mode("LAND" if self.autopilot == "ardupilot" else "AUTO.LAND")
        self.wait("disarmed after landing", lambda: not self.armed, 90.0)
