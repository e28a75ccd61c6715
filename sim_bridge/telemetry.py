"""What the simulated autopilot tells its clients: message builders and per-link stream rates.

Builders turn the autopilot's paper-frame state into MAVLink messages through
``rasmc_offboard.core.frames`` (NED positions and velocities, FRD rates, quaternions FRD -> NED).
Rates are PX4's defaults for the link's mode (``onboard`` on the API port, ``normal`` on the
GCS port) and change with SET_MESSAGE_INTERVAL. Geodetic positions are a flat-earth offset
from PX4 SITL's default home (Zurich), which is exact enough over a test field.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import frames, statustext
from rasmc_offboard.core.types import VehicleState
from sim_bridge.autopilot import Autopilot
from sim_bridge.home import HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG

EARTH_RADIUS_M = 6378137.0

# msg id -> rate in Hz (PX4 mavlink_main.cpp "onboard" and "normal" modes, as in mavlink.md)
ONBOARD_RATES: dict[int, float] = {
    0: 1.0,  # HEARTBEAT
    1: 5.0,  # SYS_STATUS
    2: 1.0,  # SYSTEM_TIME
    24: 5.0,  # GPS_RAW_INT
    30: 100.0,  # ATTITUDE
    31: 50.0,  # ATTITUDE_QUATERNION
    32: 30.0,  # LOCAL_POSITION_NED
    33: 50.0,  # GLOBAL_POSITION_INT
    105: 50.0,  # HIGHRES_IMU
    147: 0.5,  # BATTERY_STATUS
    242: 0.5,  # HOME_POSITION
    245: 5.0,  # EXTENDED_SYS_STATE
    331: 30.0,  # ODOMETRY
}
GCS_RATES: dict[int, float] = {
    0: 1.0, 1: 1.0, 2: 1.0, 24: 1.0, 30: 20.0, 31: 10.0, 32: 5.0, 33: 5.0, 74: 4.0, 147: 0.5, 242: 0.5,
    245: 1.0,
}

SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
           | mavlink.MAV_SYS_STATUS_AHRS | mavlink.MAV_SYS_STATUS_PREARM_CHECK)


def geodetic(x_east: float, y_north: float, z_up: float) -> tuple[int, int, int]:
    """(lat 1e7 deg, lon 1e7 deg, alt mm AMSL) of a paper-frame position relative to home."""
    lat = HOME_LAT_DEG + math.degrees(y_north / EARTH_RADIUS_M)
    lon = HOME_LON_DEG + math.degrees(x_east / (EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT_DEG))))
    return round(lat * 1e7), round(lon * 1e7), round((HOME_ALT_M + z_up) * 1000.0)


class Telemetry:
    """Builds each message the bridge can stream; ``BUILDERS`` is also the set SET_MESSAGE_INTERVAL accepts."""

    def __init__(self, ap: Autopilot) -> None:
        self.ap = ap
        self.builders: dict[int, Callable[[VehicleState], mavlink.MAVLink_message]] = {
            0: self.heartbeat, 1: self.sys_status, 2: self.system_time, 24: self.gps_raw_int,
            30: self.attitude, 31: self.attitude_quaternion, 32: self.local_position_ned,
            33: self.global_position_int, 74: self.vfr_hud, 105: self.highres_imu, 147: self.battery_status,
            148: self.autopilot_version, 242: self.home_position, 245: self.extended_sys_state,
            331: self.odometry,
        }

    def time_boot_ms(self) -> int:
        return round(self.ap.t * 1000.0)

    def time_usec(self) -> int:
        return round(self.ap.t * 1e6)

    def heartbeat(self, _: VehicleState | None = None) -> mavlink.MAVLink_message:
        ap = self.ap
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if ap.armed else 0)
        status = (mavlink.MAV_STATE_EMERGENCY if ap.crashed else
                  mavlink.MAV_STATE_ACTIVE if ap.armed else mavlink.MAV_STATE_STANDBY)
        return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, ap.personality.mav_autopilot, base,
                                                 ap.mode.custom_mode, status, 3)

    def sys_status(self, _: VehicleState) -> mavlink.MAVLink_message:
        """The pre-arm check bit as PX4 (>= 1.14) sets it: clear while disarmed in a mode that cannot arm
        (real SIH in AUTO.LAND), so a companion waiting for it does not ask to arm; always clear once crashed."""
        ap = self.ap
        unready = ap.crashed or (ap.px4_user_mode_intention and not ap.armed and not ap.would_arm)
        health = SENSORS & ~mavlink.MAV_SYS_STATUS_PREARM_CHECK if unready else SENSORS
        return mavlink.MAVLink_sys_status_message(SENSORS, SENSORS, health, 200, 16200, 500 if self.ap.armed else 20,
                                                  90, 0, 0, 0, 0, 0, 0, 0, 0, 0)

    def system_time(self, _: VehicleState) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_system_time_message(round(time.time() * 1e6), self.time_boot_ms())

    def gps_raw_int(self, s: VehicleState) -> mavlink.MAVLink_message:
        lat, lon, alt = geodetic(s.x, s.y, s.z)
        ground = math.hypot(s.vx, s.vy)
        cog = round(math.degrees(math.atan2(s.vx, s.vy)) % 360.0 * 100.0) % 36000
        return mavlink.MAVLink_gps_raw_int_message(self.time_usec(), 3, lat, lon, alt, 80, 120, round(ground * 100),
                                                   cog, 12)

    def attitude(self, s: VehicleState) -> mavlink.MAVLink_message:
        roll, pitch, yaw = frames.euler_enu_to_ned(s.phi, s.theta, s.psi)
        p, q, r = frames.flu_to_frd((s.p, s.q, s.r))
        return mavlink.MAVLink_attitude_message(self.time_boot_ms(), roll, pitch, yaw, p, q, r)

    def attitude_quaternion(self, s: VehicleState) -> mavlink.MAVLink_message:
        q = frames.quat_ned_from_enu_euler(s.phi, s.theta, s.psi)
        p, qq, r = frames.flu_to_frd((s.p, s.q, s.r))
        return mavlink.MAVLink_attitude_quaternion_message(self.time_boot_ms(), *q, p, qq, r)

    def local_position_ned(self, s: VehicleState) -> mavlink.MAVLink_message:
        hx, hy, hz, _ = self.ap.home
        n, e, d = frames.enu_to_ned((s.x - hx, s.y - hy, s.z - hz))
        vn, ve, vd = frames.enu_to_ned((s.vx, s.vy, s.vz))
        return mavlink.MAVLink_local_position_ned_message(self.time_boot_ms(), n, e, d, vn, ve, vd)

    def global_position_int(self, s: VehicleState) -> mavlink.MAVLink_message:
        lat, lon, alt = geodetic(s.x, s.y, s.z)
        vn, ve, vd = frames.enu_to_ned((s.vx, s.vy, s.vz))
        hdg = round(math.degrees(frames.yaw_enu_to_ned(s.psi)) % 360.0 * 100.0) % 36000
        rel = round((s.z - self.ap.home[2]) * 1000.0)
        return mavlink.MAVLink_global_position_int_message(self.time_boot_ms(), lat, lon, alt, rel, round(vn * 100),
                                                           round(ve * 100), round(vd * 100), hdg)

    def vfr_hud(self, s: VehicleState) -> mavlink.MAVLink_message:
        hdg = round(math.degrees(frames.yaw_enu_to_ned(s.psi)) % 360.0) % 360
        throttle = round(100.0 * self.ap.u.thrust_n / self.ap.full_thrust_n)
        return mavlink.MAVLink_vfr_hud_message(0.0, math.hypot(s.vx, s.vy), hdg, throttle, HOME_ALT_M + s.z, s.vz)

    def highres_imu(self, s: VehicleState) -> mavlink.MAVLink_message:
        # Specific force (FRD): the collective thrust per unit mass along body -z.
        mass = self.ap.hover_thrust * self.ap.full_thrust_n / self.ap.gravity
        az = -(self.ap.u.thrust_n / mass if not self.ap.on_ground else self.ap.gravity)
        p, q, r = frames.flu_to_frd((s.p, s.q, s.r))
        pressure = 1013.25 * (1.0 - 2.25577e-5 * (HOME_ALT_M + s.z)) ** 5.25588
        return mavlink.MAVLink_highres_imu_message(self.time_usec(), 0.0, 0.0, az, p, q, r, 0.21, 0.0, 0.43,
                                                   pressure, 0.0, HOME_ALT_M + s.z, 25.0, 0x1FFF)

    def battery_status(self, _: VehicleState) -> mavlink.MAVLink_message:
        cells = [4050, 4050, 4050, 4050] + [65535] * 6
        return mavlink.MAVLink_battery_status_message(0, mavlink.MAV_BATTERY_FUNCTION_ALL,
                                                      mavlink.MAV_BATTERY_TYPE_LIPO, 2500, cells, 500, -1, -1, 90)

    def home_position(self, _: VehicleState | None = None) -> mavlink.MAVLink_message:
        hx, hy, hz, _yaw = self.ap.home
        lat, lon, alt = geodetic(hx, hy, hz)
        return mavlink.MAVLink_home_position_message(lat, lon, alt, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                                     self.time_usec())

    def extended_sys_state(self, _: VehicleState) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, self.ap.landed_state())

    def odometry(self, s: VehicleState) -> mavlink.MAVLink_message:
        hx, hy, hz, _ = self.ap.home
        n, e, d = frames.enu_to_ned((s.x - hx, s.y - hy, s.z - hz))
        q = frames.quat_ned_from_enu_euler(s.phi, s.theta, s.psi)
        # PX4 sends ODOMETRY's velocity in the child frame (body FRD).
        c, sn = math.cos(s.psi), math.sin(s.psi)
        forward, left = c * s.vx + sn * s.vy, -sn * s.vx + c * s.vy
        p, qq, r = frames.flu_to_frd((s.p, s.q, s.r))
        nan21 = [math.nan] + [0.0] * 20
        return mavlink.MAVLink_odometry_message(self.time_usec(), mavlink.MAV_FRAME_LOCAL_NED,
                                                mavlink.MAV_FRAME_BODY_FRD, n, e, d, list(q), forward, -left, -s.vz,
                                                p, qq, r, nan21, nan21, 0, mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT, 100)

    def autopilot_version(self, _: VehicleState | None = None) -> mavlink.MAVLink_message:
        px4 = self.ap.personality.is_px4
        caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | (mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE if px4
                   else mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST))
        major, minor = self.ap.px4_version
        version = (major << 24 | minor << 16 | 0xFF) if px4 else 0x040500FF  # PX4 vX.Y.0 / ArduCopter 4.5.0
        return mavlink.MAVLink_autopilot_version_message(caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
                                                         0x52534D43, [0] * 18)


class Streams:
    """Per-link message intervals in physics steps, and when each is next due."""

    def __init__(self, rates: dict[int, float], dt: float) -> None:
        self.dt = dt
        self.interval: dict[int, int] = {}
        self.next_due: dict[int, int] = {}
        self.defaults = dict(rates)
        for msg_id, hz in rates.items():
            self.set_rate(msg_id, hz, 0)

    def set_rate(self, msg_id: int, hz: float, now_step: int) -> None:
        """``hz <= 0`` stops the stream."""
        if hz <= 0.0:
            self.interval.pop(msg_id, None)
            self.next_due.pop(msg_id, None)
            return
        steps = max(1, round(1.0 / (hz * self.dt)))
        self.interval[msg_id] = steps
        self.next_due[msg_id] = now_step + steps if msg_id in self.next_due else now_step

    def set_interval_us(self, msg_id: int, interval_us: float, now_step: int) -> None:
        """SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, else the interval in microseconds."""
        if interval_us == 0:
            self.set_rate(msg_id, self.defaults.get(msg_id, 0.0), now_step)
        elif interval_us < 0:
            self.set_rate(msg_id, 0.0, now_step)
        else:
            self.set_rate(msg_id, 1e6 / interval_us, now_step)

    def due(self, step: int) -> list[int]:
        out = []
        for msg_id, due in self.next_due.items():
            if step >= due:
                out.append(msg_id)
                self.next_due[msg_id] = due + self.interval[msg_id] if step - due < self.interval[msg_id] \
                    else step + self.interval[msg_id]
        return out

    def next_step(self) -> int | None:
        return min(self.next_due.values(), default=None)


def statustext_messages(severity: int, text: str, text_id: int) -> list[mavlink.MAVLink_statustext_message]:
    """One STATUSTEXT, or for a text over 50 characters its chunks (``id`` ``text_id``, ``chunk_seq`` 0..;
    ``core/statustext.py``)."""
    parts = statustext.chunks(text)
    if len(parts) == 1:
        return [mavlink.MAVLink_statustext_message(severity, parts[0], 0, 0)]
    return [mavlink.MAVLink_statustext_message(severity, chunk, text_id, seq) for seq, chunk in enumerate(parts)]
