#!/usr/bin/env python3
"""Record calibration traces from a running real autopilot SITL (ArduCopter or PX4 SIH).

The bridge imitates the real autopilots; these traces are what it is calibrated against
(``tests/test_bridge_calibration.py``, ``tests/data/real_sitl/README.md``). The script drives an
already-running SITL through one scripted flight and writes one JSON file: parameters, version,
every mode change with its ACKs and the HEARTBEAT that confirmed it, and per test segment the
commanded setpoints and the measured ATTITUDE / LOCAL_POSITION_NED (MAVLink frames, NED/FRD),
all on the host's clock (seconds since the script started).

    record_real_sitl.py --autopilot ardupilot tcp:127.0.0.1:5760 tests/data/real_sitl/arducopter.json
    record_real_sitl.py --autopilot px4 udpin:127.0.0.1:14540 tests/data/real_sitl/px4_sih.json
    record_real_sitl.py summarise tests/data/real_sitl/*.json     # the numbers docs/real-sitl.md quotes
"""

from __future__ import annotations

import argparse
import json
import math
import struct
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout: sim_bridge for summarise

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

RATE_HZ = 50.0  # setpoint stream rate
STEP_RAD = 0.2
STEP_HOLD_S = 1.0
ONBOARD_COMPONENT = 191  # MAV_COMP_ID_ONBOARD_COMPUTER

# ArduCopter custom modes
STABILIZE, GUIDED, LOITER, LAND, GUIDED_NOGPS = 0, 4, 5, 9, 20


def px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


PX4_POSCTL, PX4_OFFBOARD = px4_mode(3), px4_mode(6)
PX4_TAKEOFF, PX4_HOLD, PX4_LAND = px4_mode(4, 2), px4_mode(4, 3), px4_mode(4, 6)

# A setpoint: ("attitude", roll, pitch, thrust) | ("actuator", roll_torque, thrust) | ("velocity", vn, ve, vd)
Setpoint = tuple  # a kind name, then its values (None as an attitude thrust: hold the height)


class Session:
    """One MAVLink connection to the autopilot, with everything it heard kept on one clock."""

    def __init__(self, url: str, autopilot: str) -> None:
        self.autopilot = autopilot
        # system 255: ArduCopter takes RC_CHANNELS_OVERRIDE from its GCS id only (LOITER needs mid throttle)
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=ONBOARD_COMPONENT,
                                               dialect="ardupilotmega" if autopilot == "ardupilot" else "common")
        self.t0 = time.monotonic()
        self.heartbeat: mavlink.MAVLink_heartbeat_message | None = None
        self.attitude: mavlink.MAVLink_message | None = None
        self.position: mavlink.MAVLink_message | None = None
        self.acks: list[tuple[float, int, int]] = []  # (t, command, result)
        self.statustext: list[tuple[float, str]] = []
        self.heartbeats: list[tuple[float, int, bool]] = []  # (t, custom_mode, armed), on change
        self.segment: dict | None = None
        self.segments: dict[str, dict] = {}
        self.mode_changes: list[dict] = []
        self.checks: dict[str, dict] = {}
        self.messages_seen: set[str] = set()
        self.heartbeat_times: list[float] = []
        self.throttle: list[tuple[float, float]] = []  # VFR_HUD.throttle (ArduCopter: the output throttle)
        self.autopilot_version: mavlink.MAVLink_message | None = None
        self.stream_kind = "none"  # what ``hold_stream`` keeps sending
        self._stream: Setpoint | None = None
        self._next_send = 0.0
        self.rc_mid = False  # keep sending RC_CHANNELS_OVERRIDE with every stick centred (ArduCopter LOITER)
        self._next_rc = 0.0
        self.yaw_hold = 0.0  # heading of every setpoint
        self.z_hold = 0.0  # height (NED z) the altitude hold keeps
        self.trim = 0.5  # the altitude hold's hover thrust

    def now(self) -> float:
        return time.monotonic() - self.t0

    # --- receiving ----------------------------------------------------------------------

    def pump(self, seconds: float) -> None:
        """Receive and record everything for ``seconds`` (and keep the RC override alive)."""
        end = self.now() + seconds
        while (left := end - self.now()) > 0:
            if self.rc_mid:
                self._send_stream()
            msg = self.conn.recv_match(blocking=True, timeout=min(left, 0.005))
            if msg is not None:
                self._handle(msg)

    def _handle(self, msg: mavlink.MAVLink_message) -> None:
        kind = msg.get_type()
        t = round(self.now(), 4)
        self.messages_seen.add(kind)
        if kind == "AUTOPILOT_VERSION":
            self.autopilot_version = msg
        elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            self.heartbeat_times.append(t)
            armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if self.heartbeat is None or (msg.custom_mode, armed) != (self.heartbeat.custom_mode, self.armed):
                self.heartbeats.append((t, msg.custom_mode, armed))
            self.heartbeat = msg
        elif kind == "ATTITUDE":
            self.attitude = msg
            if self.segment is not None:
                self.segment["attitude"].append([t, msg.time_boot_ms, *(round(v, 5) for v in (
                    msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed))])
        elif kind == "LOCAL_POSITION_NED":
            self.position = msg
            if self.segment is not None:
                self.segment["position"].append([t, *(round(v, 4) for v in (
                    msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz))])
        elif kind == "VFR_HUD":
            self.throttle.append((t, msg.throttle / 100.0))
        elif kind == "COMMAND_ACK":
            self.acks.append((t, msg.command, msg.result))
        elif kind == "STATUSTEXT":
            self.statustext.append((t, msg.text))
            print(f"  [{t:7.2f}] {msg.text}", file=sys.stderr)

    @property
    def armed(self) -> bool:
        hb = self.heartbeat
        return hb is not None and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> int | None:
        return None if self.heartbeat is None else self.heartbeat.custom_mode

    def wait(self, what: str, cond: Callable[[], bool], timeout_s: float) -> float:
        start = self.now()
        while not cond():
            if self.now() - start > timeout_s:
                raise TimeoutError(f"{what}: not after {timeout_s} s")
            self.pump(0.02)
        return self.now() - start

    # --- sending ------------------------------------------------------------------------

    def command(self, command: int, *params: float, timeout_s: float = 3.0) -> int | None:
        """COMMAND_LONG; the first ACK's result (None: no ACK). Later ACKs stay in ``self.acks``."""
        p = list(params) + [0.0] * (7 - len(params))
        start = len(self.acks)
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        end = self.now() + timeout_s
        while self.now() < end:
            self.pump(0.01)
            for _, cmd, result in self.acks[start:]:
                if cmd == command:
                    return result
        return None

    def param(self, name: str, timeout_s: float = 3.0) -> float | None:
        for _ in range(3):
            self.conn.mav.param_request_read_send(1, 1, name.encode(), -1)
            end = self.now() + timeout_s / 3
            while self.now() < end:
                msg = self.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.05)
                if msg is not None and msg.param_id == name:
                    if msg.param_type == mavlink.MAV_PARAM_TYPE_INT32 and self.autopilot == "px4":
                        return float(struct.unpack("<i", struct.pack("<f", msg.param_value))[0])
                    return round(float(msg.param_value), 6)
        return None

    def set_param(self, name: str, value: float, param_type: int = mavlink.MAV_PARAM_TYPE_REAL32) -> float | None:
        self.conn.mav.param_set_send(1, 1, name.encode(), value, param_type)
        return self.param(name)

    def interval(self, message_id: int, hz: float) -> None:
        self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, 1e6 / hz)

    def set_mode(self, custom_mode: int, name: str, watch_s: float = 3.0) -> dict:
        """DO_SET_MODE; records every ACK within ``watch_s`` and when the HEARTBEAT first showed the mode."""
        if self.autopilot == "px4":
            main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
            params = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)
        else:
            params = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)
        t_req = self.now()
        start = len(self.acks)
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, *p)
        shown: float | None = None
        while self.now() - t_req < watch_s or (shown is None and self.now() - t_req < watch_s + 3.0):
            self._send_stream()
            self.pump(1.0 / RATE_HZ)
            if shown is None and self.mode == custom_mode:
                shown = self.now() - t_req
        acks = [(round(t - t_req, 3), res) for t, cmd, res in self.acks[start:] if cmd == mavlink.MAV_CMD_DO_SET_MODE]
        record = {"mode": name, "custom_mode": custom_mode, "from": self.mode_name(self._mode_before(t_req)),
                  "t": round(t_req, 3), "acks": acks, "heartbeat_shows_s": None if shown is None else round(shown, 3),
                  "mode_after": self.mode_name(self.mode), "stream": self.stream_kind}
        self.mode_changes.append(record)
        print(f"set_mode {name}: {record}", file=sys.stderr)
        return record

    def _mode_before(self, t: float) -> int | None:
        before = [m for ht, m, _ in self.heartbeats if ht <= t]
        return before[-1] if before else None

    def mode_name(self, custom_mode: int | None) -> str:
        if custom_mode is None:
            return "none"
        if self.autopilot == "ardupilot":
            return {0: "STABILIZE", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND",
                    20: "GUIDED_NOGPS"}.get(custom_mode, str(custom_mode))
        return {PX4_POSCTL: "POSCTL", PX4_OFFBOARD: "OFFBOARD", PX4_TAKEOFF: "AUTO.TAKEOFF", PX4_HOLD: "AUTO.LOITER",
                PX4_LAND: "AUTO.LAND", px4_mode(4, 4): "AUTO.MISSION", px4_mode(4, 5): "AUTO.RTL",
                px4_mode(2): "ALTCTL", px4_mode(1): "MANUAL"}.get(custom_mode, str(custom_mode))

    # --- setpoint streams ---------------------------------------------------------------


    def hold_stream(self, sp: Setpoint | None) -> None:
        """Keep sending ``sp`` at RATE_HZ whenever the session pumps (None: stop)."""
        self._stream = sp
        self.stream_kind = "none" if sp is None else sp[0]


    def _send_stream(self) -> None:
        sp = self._stream
        now = self.now()
        if self.rc_mid and now >= self._next_rc:
            self._next_rc = now + 0.1
            self.conn.mav.rc_channels_override_send(1, 1, 1500, 1500, 1500, 1500, 0, 0, 0, 0)
        if sp is None or now < self._next_send:
            return
        self._next_send = max(self._next_send + 1.0 / RATE_HZ, now)
        self._send(sp)

    # Altitude hold for attitude setpoints whose thrust is None: a PI-D loop on thrust around ``trim`` keeps the
    # vehicle at ``z_hold`` (NED) while the attitude steps run; ``trim`` ends as the measured hover thrust.
    HOLD_P, HOLD_I, HOLD_D = 0.05, 0.02, 0.08  # thrust per m, per m s, per m/s

    def held_thrust(self) -> float:
        pos = self.position
        if pos is None:
            return self.trim
        error = pos.z - self.z_hold  # > 0: below the hold height
        self.trim = min(max(self.trim + self.HOLD_I * error / RATE_HZ, 0.1), 0.9)
        return min(max(self.trim + self.HOLD_P * error + self.HOLD_D * pos.vz, 0.05), 0.95)

    def _send(self, sp: Setpoint) -> None:
        ms = int(self.now() * 1000) & 0xFFFFFFFF
        if sp[0] == "attitude":
            _, roll, pitch, thrust = sp
            if thrust is None:
                thrust = self.held_thrust()
                sp = (sp[0], roll, pitch, thrust)
            yaw = self.yaw_hold
            q = euler_to_quat(roll, pitch, yaw)
            self.conn.mav.set_attitude_target_send(ms, 1, 1, 0b111, q, 0.0, 0.0, 0.0, thrust)
        elif sp[0] == "actuator":
            _, torque, thrust = sp
            controls = [torque, 0.0, 0.0, thrust, 0.0, 0.0, 0.0, 0.0]
            self.conn.mav.set_actuator_control_target_send(int(self.now() * 1e6), 0, 1, 1, controls)
        elif sp[0] == "position":
            _, north, east, down = sp
            mask = 0b100111111000  # position + yaw
            self.conn.mav.set_position_target_local_ned_send(ms, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, north,
                                                            east, down, 0, 0, 0, 0, 0, 0, self.yaw_hold, 0)
        elif sp[0] == "velocity":
            _, vn, ve, vd = sp
            mask = 0b100111000111  # velocity + yaw
            self.conn.mav.set_position_target_local_ned_send(ms, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask,
                                                            0, 0, 0, vn, ve, vd, 0, 0, 0, self.yaw_hold, 0)
        if self.segment is not None:
            self.segment["commands"].append([round(self.now(), 4), *(round(float(v), 4) for v in sp[1:])])


    def fly(self, seconds: float, sp: Setpoint | None) -> None:
        """Stream ``sp`` for ``seconds`` (None: stream whatever is held), receiving meanwhile."""
        if sp is not None:
            self.hold_stream(sp)
        end = self.now() + seconds
        while self.now() < end:
            self._send_stream()
            self.pump(min(1.0 / RATE_HZ, max(0.0, self._next_send - self.now())) or 0.002)

    def begin(self, name: str, **meta: object) -> None:
        self.segment = {"t": round(self.now(), 4), "mode": self.mode_name(self.mode), "attitude": [],
                        "commands": [], "position": [], **meta}
        self.segments[name] = self.segment
        print(f"segment {name} in {self.segment['mode']}", file=sys.stderr)

    def end(self) -> None:
        self.segment = None

    def steps(self, name: str, axis: str, **meta: object) -> None:
        """0 -> +STEP -> 0 -> -STEP -> 0 on ``axis`` (roll or pitch), STEP_HOLD_S each, height held by thrust."""
        self.begin(name, axis=axis, command_columns=["t", "roll", "pitch", "thrust"], **meta)
        for value in (0.0, STEP_RAD, 0.0, -STEP_RAD, 0.0):
            roll, pitch = (value, 0.0) if axis == "roll" else (0.0, value)
            self.fly(STEP_HOLD_S if value else STEP_HOLD_S * 0.8, ("attitude", roll, pitch, None))
        self.end()

    def thrust_step(self, name: str, delta: float, **meta: object) -> None:
        """Open loop from the trimmed hover: trim -> trim + delta (1 s) -> trim (1 s) -> trim - delta (1 s) -> trim."""
        hover = round(self.trim, 4)
        self.begin(name, command_columns=["t", "roll", "pitch", "thrust"], delta=delta, trim=hover, **meta)
        for thrust, seconds in ((hover, 0.8), (hover + delta, 1.0), (hover, 1.0), (hover - delta, 1.0), (hover, 1.0)):
            self.fly(seconds, ("attitude", 0.0, 0.0, thrust))
        self.end()

    def obeyed(self, name: str, sp: Setpoint, seconds: float = 1.5) -> dict:
        """Stream ``sp`` (a roll command of 0.2 rad) and report the roll it produced."""
        self.begin(name, command_columns=["t", *(["roll", "pitch", "thrust"] if sp[0] == "attitude"
                                                  else ["roll_torque", "thrust"])])
        z0 = self.position.z if self.position else math.nan
        self.fly(seconds, sp)
        rolls = [abs(row[2]) for row in self.segment["attitude"]]
        z1 = self.position.z if self.position else math.nan
        self.end()
        result = {"setpoint": sp[0], "mode": self.mode_name(self.mode), "max_abs_roll": round(max(rolls), 4),
                  "climb_m": round(z0 - z1, 3), "obeyed": max(rolls) > 0.1}
        self.checks[name] = result
        print(f"check {name}: {result}", file=sys.stderr)
        return result

    def arm(self, timeout_s: float) -> None:
        """Arm, retrying every 2 s until the HEARTBEAT shows it (the EKF may not be ready yet)."""
        start = self.now()
        while not self.armed:
            if self.now() - start > timeout_s:
                raise TimeoutError(f"not armed after {timeout_s} s")
            self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            self.pump(2.0)

    def version(self) -> dict:
        self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 148)
        self.pump(1.0)
        msg = self.autopilot_version
        if msg is None:
            return {}
        v = msg.flight_sw_version
        return {"flight_sw_version": f"{v >> 24 & 0xFF}.{v >> 16 & 0xFF}.{v >> 8 & 0xFF} type {v & 0xFF}",
                "flight_custom_version": bytes(msg.flight_custom_version).hex()}

    def hold_position(self) -> None:
        """Hold the present heading (and height, for altitude-held attitude setpoints)."""
        self.yaw_hold = self.attitude.yaw if self.attitude else 0.0
        if self.position is not None:
            self.z_hold = self.position.z

    def here(self) -> Setpoint:
        pos = self.position
        return ("position", pos.x, pos.y, pos.z)

    def result(self, **extra: object) -> dict:
        return {"autopilot": self.autopilot, "rate_hz": RATE_HZ, "step_rad": STEP_RAD, **extra,
                "mode_changes": self.mode_changes, "checks": self.checks,
                "heartbeats": [[t, self.mode_name(m), a] for t, m, a in self.heartbeats],
                "heartbeat_period_s": round((self.heartbeat_times[-1] - self.heartbeat_times[0])
                                            / max(1, len(self.heartbeat_times) - 1), 3),
                "acks": [list(a) for a in self.acks], "statustext": [[t, s] for t, s in self.statustext],
                "messages_seen": sorted(self.messages_seen), "segments": self.segments}


def euler_to_quat(roll: float, pitch: float, yaw: float) -> list[float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy]


# --- the flights ------------------------------------------------------------------------------


def record_ardupilot(s: Session) -> dict:
    s.wait("heartbeat", lambda: s.heartbeat is not None, 60)
    s.interval(mavlink.MAVLINK_MSG_ID_ATTITUDE, 100)
    s.interval(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 25)
    s.interval(mavlink.MAVLINK_MSG_ID_VFR_HUD, 10)
    names = ("MOT_THST_HOVER", "ATC_ANGLE_BOOST", "ATC_INPUT_TC", "GUID_OPTIONS", "GUID_TIMEOUT", "MOT_HOVER_LEARN",
             "MOT_THST_EXPO", "ATC_ANG_RLL_P", "ATC_ANG_PIT_P", "ATC_RAT_RLL_P", "ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX",
             "ATC_RATE_FF_ENAB", "ANGLE_MAX", "WPNAV_SPEED_UP")
    params = {n: s.param(n) for n in names}
    version = s.version()
    print(f"params {params} version {version}", file=sys.stderr)
    # GUIDED needs a position estimate (the EKF uses GPS about 40 s after boot): retry until the mode shows
    start = s.now()
    while s.mode != GUIDED:
        if s.now() - start > 150:
            raise TimeoutError("GUIDED never accepted (no position estimate?)")
        s.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
        s.pump(2.0)
    s.set_mode(STABILIZE, "STABILIZE")
    s.set_mode(GUIDED, "GUIDED")
    s.arm(60)
    s.begin("takeoff")
    s.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.5)
    s.wait("takeoff", lambda: s.position is not None and s.position.z < -2.4, 30)
    s.pump(6.0)
    s.end()
    s.hold_position()
    home = s.here()
    params["MOT_THST_HOVER_airborne"] = s.param("MOT_THST_HOVER")
    # the throttle GUIDED holds the hover with (VFR_HUD, 1 % steps): the altitude hold starts from it
    held = [thr for t, thr in s.throttle if t > s.now() - 3.0]
    s.trim = params["hover_throttle_vfr_hud"] = round(sum(held) / len(held), 3)
    roll = ("attitude", STEP_RAD, 0.0, None)
    s.obeyed("attitude_in_GUIDED", roll)
    s.fly(1.5, ("attitude", 0.0, 0.0, None))
    s.fly(5.0, home)  # a position target puts GUIDED back into position control
    s.hold_stream(None)
    s.obeyed("actuator_in_GUIDED", ("actuator", 0.5, s.trim))
    s.hold_stream(None)
    s.rc_mid = True  # no RC on the bench: LOITER would read the throttle stick as low and descend
    s.set_mode(LOITER, "LOITER")
    s.obeyed("attitude_in_LOITER", roll)
    s.hold_stream(None)
    s.pump(2.0)
    s.rc_mid = False
    s.conn.mav.rc_channels_override_send(1, 1, 0, 0, 0, 0, 0, 0, 0, 0)  # release
    s.hold_position()
    s.hold_stream(("attitude", 0.0, 0.0, None))
    s.set_mode(GUIDED_NOGPS, "GUIDED_NOGPS")
    s.fly(3.0, None)
    s.steps("roll_steps", "roll")
    s.fly(2.0, ("attitude", 0.0, 0.0, None))
    s.steps("pitch_steps", "pitch")
    s.fly(3.0, ("attitude", 0.0, 0.0, None))
    params["hover_throttle_trimmed"] = round(s.trim, 4)
    s.thrust_step("thrust_step", 0.05)
    s.fly(2.0, ("attitude", 0.0, 0.0, None))
    s.obeyed("actuator_in_GUIDED_NOGPS", ("actuator", 0.5, s.trim))
    s.hold_stream(("attitude", 0.0, 0.0, None))
    s.set_mode(GUIDED, "GUIDED")
    s.fly(4.0, s.here())
    s.hold_stream(None)
    params["MOT_THST_HOVER_end"] = s.param("MOT_THST_HOVER")
    s.set_mode(LAND, "LAND", watch_s=2.0)
    s.wait("disarm after landing", lambda: not s.armed, 60)
    s.pump(2.0)
    return s.result(params=params, version=version)


def record_px4(s: Session) -> dict:
    s.wait("heartbeat", lambda: s.heartbeat is not None, 60)
    names = ("MPC_THR_HOVER", "COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MIS_TAKEOFF_ALT", "MPC_TKO_SPEED", "MC_ROLL_P",
             "MC_PITCH_P", "MC_ROLLRATE_P", "MPC_XY_VEL_MAX", "MPC_ACC_HOR", "MPC_JERK_AUTO", "MPC_DEC_HOR_SLOW",
             "MPC_USE_HTE", "COM_DISARM_LAND")
    params = {n: s.param(n) for n in names}
    version = s.version()
    print(f"params {params} version {version}", file=sys.stderr)
    s.wait("local position", lambda: s.position is not None, 60)
    s.pump(2.0)
    hover = params["MPC_THR_HOVER"] or 0.5
    s.hold_position()
    # OFFBOARD entry rules, on the ground and disarmed: no stream; only an actuator stream; one setpoint
    s.set_mode(PX4_OFFBOARD, "OFFBOARD (no stream)")
    s.hold_stream(("actuator", 0.0, 0.0))
    s.fly(1.5, None)
    s.set_mode(PX4_OFFBOARD, "OFFBOARD (actuator stream)")
    s.hold_stream(None)
    s.pump(1.0)
    s._send(("attitude", 0.0, 0.0, 0.0))
    s.set_mode(PX4_OFFBOARD, "OFFBOARD (one attitude setpoint)")
    s.pump(2.0)
    s.set_mode(PX4_HOLD, "AUTO.LOITER")
    # takeoff
    s.set_mode(PX4_TAKEOFF, "AUTO.TAKEOFF (disarmed)")
    s.arm(60)
    s.begin("takeoff")
    s.wait("takeoff into Hold", lambda: s.mode == PX4_HOLD, 40)
    s.pump(4.0)
    s.end()
    s.hold_position()
    s.trim = hover
    roll = ("attitude", STEP_RAD, 0.0, hover)
    s.obeyed("attitude_in_HOLD", roll)
    s.hold_stream(None)
    s.pump(2.0)
    # OFFBOARD after a short stream (0.1 s), then the attitude steps with the height held by thrust
    s.hold_position()
    s.fly(0.1, ("attitude", 0.0, 0.0, None))
    s.set_mode(PX4_OFFBOARD, "OFFBOARD (attitude, after 0.1 s of stream)", watch_s=1.5)
    s.fly(3.0, None)
    s.steps("roll_steps", "roll")
    s.fly(2.0, ("attitude", 0.0, 0.0, None))
    s.steps("pitch_steps", "pitch")
    s.fly(3.0, ("attitude", 0.0, 0.0, None))
    params["hover_thrust_trimmed"] = round(s.trim, 4)
    s.thrust_step("thrust_step", 0.05)
    s.fly(2.0, ("attitude", 0.0, 0.0, None))
    s.set_mode(PX4_HOLD, "AUTO.LOITER", watch_s=1.0)
    s.hold_stream(None)
    s.pump(5.0)
    s.hold_position()
    s.obeyed("actuator_in_OFFBOARD_attempt", ("actuator", 0.5, hover), seconds=1.0)
    s.set_mode(PX4_OFFBOARD, "OFFBOARD (actuator stream, in air)", watch_s=1.5)
    s.hold_stream(None)
    s.set_mode(PX4_HOLD, "AUTO.LOITER", watch_s=1.0)
    s.pump(3.0)
    # Hold braking after a hand-over at speed: 3 m/s north in OFFBOARD, then Hold
    s.hold_position()
    s.fly(0.2, ("velocity", 0.0, 0.0, 0.0))
    s.set_mode(PX4_OFFBOARD, "OFFBOARD (velocity)", watch_s=1.0)
    s.begin("hold_braking", command_columns=["t", "vn", "ve", "vd"], speed_mps=3.0)
    s.fly(5.0, ("velocity", 3.0, 0.0, 0.0))
    s.hold_stream(None)
    s.set_mode(PX4_HOLD, "AUTO.LOITER (at 3 m/s)", watch_s=8.0)
    s.end()
    # land; the mode after disarm; LAND commanded while disarmed; arming after it
    s.set_mode(PX4_LAND, "AUTO.LAND", watch_s=1.0)
    s.wait("disarm after landing", lambda: not s.armed, 60)
    t_disarm = s.now()
    s.pump(5.0)
    params["mode_5s_after_disarm"] = s.mode_name(s.mode)
    checks = s.checks
    result = s.command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
    s.pump(2.0)
    mode_after_land = s.mode_name(s.mode)
    texts = len(s.statustext)
    arm = s.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    s.pump(1.5)
    checks["land_while_disarmed"] = {"land_ack": result, "mode_after": mode_after_land, "arm_ack": arm,
                                     "armed": s.armed, "statustext": [t for _, t in s.statustext[texts:]],
                                     "t_disarm": round(t_disarm, 3)}
    if s.armed:
        s.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    s.set_mode(PX4_HOLD, "AUTO.LOITER (disarmed, after LAND)")
    texts = len(s.statustext)
    arm = s.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    s.pump(1.5)
    checks["arm_after_mode_change"] = {"arm_ack": arm, "armed": s.armed,
                                       "statustext": [t for _, t in s.statustext[texts:]]}
    if s.armed:
        s.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
    s.pump(1.0)
    return s.result(params=params, version=version)


# --- the numbers a trace gives ----------------------------------------------------------------


def _slope(rows: list[list[float]], t0: float, t1: float, column: int) -> float:
    """Least-squares slope of ``column`` over rows with t0 <= t < t1."""
    pts = [(r[0], r[column]) for r in rows if t0 <= r[0] < t1]
    n = len(pts)
    mt = sum(t for t, _ in pts) / n
    mv = sum(v for _, v in pts) / n
    return sum((t - mt) * (v - mv) for t, v in pts) / sum((t - mt) ** 2 for t, _ in pts)


def summarise(data: dict) -> dict:
    """Step lag and rise per axis, thrust to climb acceleration, mode confirmation delays, Hold braking."""
    from sim_bridge.attitude_shaping import segment_steps

    out: dict = {"autopilot": data["autopilot"], "version": data.get("version")}
    for axis in ("roll", "pitch"):
        steps = segment_steps(data["segments"][f"{axis}_steps"])
        lags = [r.lag_s for *_, r in steps]
        rises = [r.rise_s for *_, r in steps]
        out[f"{axis}_lag_s"] = [round(sum(lags) / len(lags), 4), round(min(lags), 4), round(max(lags), 4)]
        out[f"{axis}_rise_s"] = [round(sum(rises) / len(rises), 4), round(min(rises), 4), round(max(rises), 4)]
    seg = data["segments"]["thrust_step"]
    trim, delta = seg["trim"], seg["delta"]
    changes = [c[0] for prev, c in zip(seg["commands"], seg["commands"][1:]) if c[3] != prev[3]]
    up = -_slope(seg["position"], changes[0] + 0.2, changes[1], 6)  # NED vz: up is negative
    down = -_slope(seg["position"], changes[2] + 0.2, changes[3], 6)
    g = 9.80665
    out["thrust_step"] = {"trim": trim, "delta": delta, "accel_up_mps2": round(up, 3),
                          "accel_down_mps2": round(down, 3), "g_delta_over_trim_mps2": round(g * delta / trim, 3)}
    out["mode_changes"] = [{k: m[k] for k in ("mode", "from", "acks", "heartbeat_shows_s", "mode_after")}
                           for m in data["mode_changes"]]
    out["checks"] = data["checks"]
    if "hold_braking" in data["segments"]:
        seg = data["segments"]["hold_braking"]
        hold = next(m for m in data["mode_changes"] if m["mode"].startswith("AUTO.LOITER (at"))
        rows = [r for r in seg["position"] if r[0] >= hold["t"]]
        x0, y0 = rows[0][1], rows[0][2]
        stop = next((r for r in rows if math.hypot(r[4], r[5]) < 0.1), rows[-1])
        out["hold_braking"] = {"speed_at_hold_mps": round(math.hypot(rows[0][4], rows[0][5]), 2),
                               "distance_m": round(math.hypot(stop[1] - x0, stop[2] - y0), 2),
                               "time_to_0.1mps_s": round(stop[0] - hold["t"], 2)}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("url", help="the SITL's MAVLink URL, e.g. tcp:127.0.0.1:5760 or udpin:127.0.0.1:14540")
    p.add_argument("out", type=Path, help="output JSON")
    p.add_argument("--autopilot", choices=("ardupilot", "px4"), required=True)
    p.add_argument("--note", default="", help="free text kept in the file (build commit, parameters)")
    if argv is None and sys.argv[1:2] == ["summarise"]:
        for path in sys.argv[2:]:
            print(json.dumps(summarise(json.loads(Path(path).read_text())), indent=1))
        return 0
    args = p.parse_args(argv)
    s = Session(args.url, args.autopilot)
    data = (record_ardupilot if args.autopilot == "ardupilot" else record_px4)(s)
    data["note"] = args.note
    data["command"] = " ".join(["scripts/record_real_sitl.py", *(argv or sys.argv[1:])])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, separators=(",", ":")) + "\n")
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
