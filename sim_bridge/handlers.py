"""Incoming MAVLink -> the simulated autopilot, and the replies PX4 (or ArduPilot) would give.

Commands (COMMAND_LONG / COMMAND_INT) are answered with COMMAND_ACK to the sender; a command
for another system gets FAILED, one for another component of ours is left to that component
(none exists, so nobody answers, as on a real vehicle). Setpoints are converted from NED/FRD
with ``rasmc_offboard.core.frames`` and checked: any non-finite field, a zero quaternion, an
unsupported frame or type mask is counted and dropped, and is no proof of life.

Every refusal is also explained in a STATUSTEXT (``refusals.py``), as PX4 and ArduPilot do for a
ground station. The mission protocol holds no mission: a list request is answered with an empty
list (MISSION_COUNT 0), an empty upload or a clear with MISSION_ACK ACCEPTED, and a real upload
with MISSION_ACK UNSUPPORTED and a STATUSTEXT saying so, so no ground station waits for ever.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import frames
from rasmc_offboard.core.types import Reference
from sim_bridge import autopilot as ap_mod
from sim_bridge import refusals
from sim_bridge.autopilot import Autopilot, Setpoint
from sim_bridge.endpoint import Endpoint
from sim_bridge.lockstep import LOCKSTEP_IDLE, USER_1, Lockstep
from sim_bridge.params import ParamError
from sim_bridge.response_time import ResponseTimer
from sim_bridge.telemetry import HOME_ALT_M, Streams, Telemetry

SYSID, COMPID = 1, 1
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
SEVERITY_CRITICAL, SEVERITY_WARNING, SEVERITY_INFO = 2, 4, 6

# SET_ATTITUDE_TARGET type_mask bits (set = ignore)
ATT_IGNORE_RATES = 0b111
ATT_IGNORE_THRUST = 64
ATT_IGNORE_ATTITUDE = 128
ARDUPILOT_THRUST_IS_THRUST = 8  # GUID_OPTIONS bit 3

# SET_POSITION_TARGET_LOCAL_NED type_mask bits (set = ignore)
POS_IGNORE = (1, 2, 4)
VEL_IGNORE = (8, 16, 32)
ACC_IGNORE = (64, 128, 256)
FORCE_SET, YAW_IGNORE, YAW_RATE_IGNORE = 512, 1024, 2048


@dataclass
class HandlerCounters:
    commands: int = 0
    commands_rejected: int = 0
    params_set: int = 0
    unhandled: int = 0
    foreign_target: int = 0


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class Handlers:
    """Dispatch by message type; ``streams`` is per endpoint (SET_MESSAGE_INTERVAL is per link)."""

    def __init__(self, ap: Autopilot, telemetry: Telemetry, lockstep: Lockstep,
                 streams: dict[str, Streams], on_setpoint_answer: Callable[[], None],
                 response: ResponseTimer | None = None) -> None:
        self.ap = ap
        self.tel = telemetry
        self.lockstep = lockstep
        self.streams = streams
        self.counters = HandlerCounters()
        self._answered = on_setpoint_answer
        self.response = response or ResponseTimer()
        self._dispatch: dict[str, Callable[[mavlink.MAVLink_message, Endpoint, tuple[str, int]], None]] = {
            "COMMAND_LONG": self._command_long,
            "COMMAND_INT": self._command_int,
            "SET_ATTITUDE_TARGET": self._set_attitude_target,
            "SET_POSITION_TARGET_LOCAL_NED": self._set_position_target,
            "SET_ACTUATOR_CONTROL_TARGET": self._set_actuator_control_target,
            "PARAM_REQUEST_READ": self._param_request_read,
            "PARAM_REQUEST_LIST": self._param_request_list,
            "PARAM_SET": self._param_set,
            "SET_MODE": self._set_mode_msg,
            "TIMESYNC": self._timesync,
            "PING": self._ping,
            "HEARTBEAT": self._heartbeat,
            "MISSION_REQUEST_LIST": self._mission_request_list,
            "MISSION_COUNT": self._mission_count,
            "MISSION_CLEAR_ALL": self._mission_clear_all,
            "MISSION_REQUEST_INT": self._mission_request_item,
            "MISSION_REQUEST": self._mission_request_item,
            "MISSION_ACK": lambda *_: None,
        }

    def handle(self, msg: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        fn = self._dispatch.get(msg.get_type())
        if fn is None:
            self.counters.unhandled += 1
            return
        fn(msg, ep, addr)

    def _send(self, ep: Endpoint, msg: mavlink.MAVLink_message, addr: tuple[str, int] | None = None) -> None:
        ep.send_frame(ep.encode(msg), addr)

    # --- commands ------------------------------------------------------------------------

    def _command_long(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        self._command(m, ep, addr, (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7))

    def _command_int(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        self._command(m, ep, addr, (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z))

    def _command(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int],
                 p: tuple[float, ...]) -> None:
        if m.target_component not in (0, COMPID):
            return  # another component's business
        self.counters.commands += 1
        if m.target_system not in (0, SYSID):
            self.counters.foreign_target += 1
            result = FAILED
        else:
            try:
                result = self._run_command(m.command, p, m, ep, addr)
                why = self._refusal(m.command, p, result) if result != ACCEPTED else None
            except (ValueError, OverflowError):  # e.g. int() of a huge or NaN parameter
                result = DENIED
                why = f"Command {refusals.command_name(m.command)} denied: a parameter is out of range"
            if why is not None:
                self.ap.say(SEVERITY_WARNING if result == UNSUPPORTED else SEVERITY_CRITICAL, why)
        if result != ACCEPTED:
            self.counters.commands_rejected += 1
        if m.command == mavlink.MAV_CMD_DO_SET_MODE and self.ap.personality.is_px4:
            # PX4's MAVLink receiver answers DO_SET_MODE ACCEPTED as it hands it on (mavlink_receiver.cpp), and
            # Commander then answers its own result: two ACKs for every request, a refusal or not, as on SIH.
            self._send(ep, mavlink.MAVLink_command_ack_message(m.command, ACCEPTED, 0, 0, m.get_srcSystem(),
                                                               m.get_srcComponent()), addr)
        ack = mavlink.MAVLink_command_ack_message(m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())
        self._send(ep, ack, addr)
        if result == ACCEPTED and m.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            self._send(ep, self.tel.builders[int(p[0])](self.ap.state), addr)
        if result == ACCEPTED and m.command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send(ep, self.tel.autopilot_version(), addr)

    def _refusal(self, cmd: int, p: tuple[float, ...], result: int) -> str | None:
        """The STATUSTEXT explaining a refused command (None for the lockstep probe, a private protocol)."""
        ap = self.ap
        if cmd == USER_1:
            return None
        if cmd == mavlink.MAV_CMD_DO_SET_MODE:
            return refusals.mode_refusal(ap, ap.personality.from_set_mode(p[0], p[1], p[2]), p)
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return refusals.mode_refusal(ap, ap.personality.by_name(ap.personality.return_mode), p)
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return refusals.arm_refusal(ap, p[0] >= 0.5)
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            return refusals.takeoff_refusal(ap)
        if cmd == mavlink.MAV_CMD_INJECT_FAILURE:
            return refusals.failure_refusal(ap, result)
        if cmd in (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE):
            return f"{refusals.command_name(cmd)}: message {p[0]:g} is not available here"
        return refusals.generic(ap, cmd, result)

    def _run_command(self, cmd: int, p: tuple[float, ...], m: mavlink.MAVLink_message, ep: Endpoint,
                     addr: tuple[str, int]) -> int:
        ap = self.ap
        if cmd == mavlink.MAV_CMD_DO_SET_MODE:
            mode = ap.personality.from_set_mode(p[0], p[1], p[2])
            return ap.set_mode(mode) if mode is not None else UNSUPPORTED
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            force = p[1] == ap_mod.FORCE_MAGIC  # MAVSDK leaves unused params NaN
            return ap.arm(force) if p[0] >= 0.5 else ap.disarm(force)
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(p[6])
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            return ap.land()
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ap.set_mode(ap.personality.by_name(ap.personality.return_mode))
        if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id = int(p[0])
            if msg_id not in self.tel.builders or not math.isfinite(p[1]):
                return FAILED
            self.streams[ep.name].set_interval_us(msg_id, p[1], ap.steps)
            return ACCEPTED
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            return ACCEPTED if int(p[0]) in self.tel.builders else UNSUPPORTED
        if cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return ACCEPTED
        if cmd == mavlink.MAV_CMD_INJECT_FAILURE:
            return ap.inject_failure(int(p[0]), int(p[1]), int(p[2]))
        if cmd == USER_1:
            if p[0] == LOCKSTEP_IDLE:  # the tick answered without a setpoint (docs/lockstep.md)
                lock = self.lockstep
                if not lock.attached or not lock.from_client(m.get_srcSystem(), m.get_srcComponent()):
                    return DENIED
                if lock.answer(int(p[1])):
                    self._answered()
                return ACCEPTED
            if p[0] >= 0.5:
                return self.lockstep.attach(m.get_srcSystem(), m.get_srcComponent(), p[1])
            if self.lockstep.from_client(m.get_srcSystem(), m.get_srcComponent()):
                self.lockstep.detach()
            return ACCEPTED if self.lockstep.enabled else UNSUPPORTED
        return UNSUPPORTED

    def _takeoff(self, param7: float) -> int:
        """NAV_TAKEOFF. PX4 (navigator/takeoff.cpp) reads param7 as AMSL altitude; NaN means the current
        altitude + MIS_TAKEOFF_ALT; a target below the vehicle is raised to where it is (no descent). Both
        are said in STATUSTEXT. ArduPilot reads param7 above home."""
        ap = self.ap
        if not ap.personality.is_px4:
            return ap.takeoff(param7 if math.isfinite(param7) else None)
        home_amsl = HOME_ALT_M + ap.ground_z
        now_above_home = ap.state.z - ap.ground_z
        notes: list[tuple[int, str]] = []
        if math.isfinite(param7):
            above_home = param7 - home_amsl
        else:
            default = ap.params["MIS_TAKEOFF_ALT"]
            above_home = now_above_home + default
            notes.append((SEVERITY_INFO, ap_mod.default_takeoff_text(default)))
        if above_home < now_above_home:
            above_home = now_above_home
            notes.append((SEVERITY_CRITICAL, "Already higher than takeoff altitude"))
        return ap.takeoff(above_home, tuple(notes))

    def _set_mode_msg(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        """The deprecated SET_MODE message: no ACK on the wire, the HEARTBEAT shows the result."""
        if m.target_system != SYSID:
            self.counters.foreign_target += 1
            return
        ap = self.ap
        custom = m.custom_mode
        mode = (ap.personality.by_custom_mode(custom) if ap.personality.is_px4 or custom >= 0 else None)
        if mode is not None:
            ap.set_mode(mode)

    # --- setpoints -----------------------------------------------------------------------

    def _setpoint(self, m: mavlink.MAVLink_message, sp: Setpoint | None, echoed_ms: int,
                  ignored: bool = False) -> None:
        """A setpoint, or None when invalid. From the lockstep client it must answer the pending tick;
        an invalid one still answers it (time moves on) but, as on PX4, is no proof of life."""
        ap = self.ap
        lock = self.lockstep
        answering = lock.attached and lock.from_client(m.get_srcSystem(), m.get_srcComponent())
        if answering and not lock.answer(echoed_ms):
            return
        if sp is None and not ignored:
            ap.counters.setpoints_rejected += 1
        else:
            ap.offer_setpoint(sp)
        if answering:
            self._answered()

    def _for_us(self, m: mavlink.MAVLink_message) -> bool:
        if m.target_system not in (0, SYSID):
            self.counters.foreign_target += 1
            return False
        return True

    def _set_attitude_target(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if self._for_us(m):
            if ep.name == "api" and not self.lockstep.attached:
                self.response.setpoint((*m.q, m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, m.thrust))
            self._setpoint(m, self._attitude_setpoint(m), m.time_boot_ms)

    def _attitude_setpoint(self, m: mavlink.MAVLink_message) -> Setpoint | None:
        ap = self.ap
        q = tuple(m.q)
        values = (*q, m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, m.thrust)
        mask = m.type_mask
        if not _finite(*values):
            return None
        last = ap.setpoint
        thrust = (last.thrust if last is not None else ap.hover_thrust) if mask & ATT_IGNORE_THRUST else m.thrust
        rates_ignored = mask & ATT_IGNORE_RATES
        if ap.personality.is_px4:
            if not mask & ATT_IGNORE_ATTITUDE:
                if frames.quat_norm(q) < 1e-6:  # type: ignore[arg-type]
                    return None
                roll, pitch, yaw = frames.enu_euler_from_quat_ned(q)  # type: ignore[arg-type]
                return Setpoint("attitude", thrust=thrust, roll=roll, pitch=pitch, yaw=yaw)
            if rates_ignored == ATT_IGNORE_RATES:
                return None
            p, qq, r = frames.frd_to_flu((m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate))
            return Setpoint("rates", thrust=thrust, rates=(0.0 if mask & 1 else p, 0.0 if mask & 2 else qq,
                                                          0.0 if mask & 4 else r))
        # ArduPilot Copter: attitude (+ optional yaw rate) with thrust, or body rates alone (attitude ignored,
        # all three rates); unit quaternion unless ignored; rates all-or-none (GCS_MAVLink_Copter.cpp).
        if mask & ATT_IGNORE_THRUST:
            return None
        if mask & ATT_IGNORE_ATTITUDE:
            if rates_ignored:
                return None
            p, qq, r = frames.frd_to_flu((m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate))
            return Setpoint("rates", thrust=thrust, rates=(p, qq, r))
        if rates_ignored not in (0, ATT_IGNORE_RATES, 3) or abs(frames.quat_norm(q) - 1.0) > 1e-3:  # type: ignore[arg-type]
            return None
        roll, pitch, yaw = frames.enu_euler_from_quat_ned(q)  # type: ignore[arg-type]
        if ap.params["GUID_OPTIONS"] and int(ap.params["GUID_OPTIONS"]) & ARDUPILOT_THRUST_IS_THRUST:
            return Setpoint("attitude", thrust=thrust, roll=roll, pitch=pitch, yaw=yaw)
        t = min(max(thrust, 0.0), 1.0)
        if t >= 0.5:
            climb = (t - 0.5) * 2.0 * ap.params["WPNAV_SPEED_UP"] / 100.0
        else:
            climb = -(0.5 - t) * 2.0 * ap.params["WPNAV_SPEED_DN"] / 100.0
        return Setpoint("climb", thrust=climb, roll=roll, pitch=pitch, yaw=yaw)

    def _set_position_target(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if self._for_us(m):
            self._setpoint(m, self._position_setpoint(m), m.time_boot_ms)

    def _position_setpoint(self, m: mavlink.MAVLink_message) -> Setpoint | None:
        mask = m.type_mask
        if mask & FORCE_SET or m.coordinate_frame not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_NED):
            return None
        pos, vel, acc = (m.x, m.y, m.z), (m.vx, m.vy, m.vz), (m.afx, m.afy, m.afz)
        used = [v for v, bit in zip(pos + vel + acc, POS_IGNORE + VEL_IGNORE + ACC_IGNORE, strict=True)
                if not mask & bit]
        yaw_used = not mask & YAW_IGNORE
        rate_used = not mask & YAW_RATE_IGNORE
        if not _finite(*used, *((m.yaw,) if yaw_used else ()), *((m.yaw_rate,) if rate_used else ())):
            return None
        if not used and not yaw_used and not rate_used:
            return None
        ap = self.ap
        st = ap.state
        hx, hy, hz, _ = ap.home

        def keep(values: tuple[float, float, float], bits: tuple[int, int, int]) -> tuple[float, float, float]:
            return tuple(0.0 if mask & b else v for v, b in zip(values, bits, strict=True))  # type: ignore[return-value]

        vel_ned, acc_ned = keep(vel, VEL_IGNORE), keep(acc, ACC_IGNORE)
        if m.coordinate_frame == mavlink.MAV_FRAME_BODY_NED:  # velocities along the heading, NED axes
            heading = frames.yaw_enu_to_ned(st.psi)
            c, s = math.cos(heading), math.sin(heading)
            vel_ned = (c * vel_ned[0] - s * vel_ned[1], s * vel_ned[0] + c * vel_ned[1], vel_ned[2])
            acc_ned = (c * acc_ned[0] - s * acc_ned[1], s * acc_ned[0] + c * acc_ned[1], acc_ned[2])
        px, py, pz = frames.ned_to_enu(keep(pos, POS_IGNORE))
        vx, vy, vz = frames.ned_to_enu(vel_ned)
        ax, ay, az = frames.ned_to_enu(acc_ned)
        hold_ned = tuple(bool(mask & b) for b in POS_IGNORE)
        hold = (hold_ned[1], hold_ned[0], hold_ned[2])  # ENU axis order
        yaw = frames.yaw_ned_to_enu(m.yaw) if yaw_used else (ap.setpoint.yaw if ap.setpoint else st.psi)
        ref = Reference(px + hx, py + hy, pz + hz, vx, vy, vz, ax, ay, az, yaw)
        return Setpoint("position", reference=ref, hold_axes=hold, yaw=yaw,
                        yaw_rate=-m.yaw_rate if rate_used and not yaw_used else None)

    def _set_actuator_control_target(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if not self._for_us(m):
            return
        echoed_ms = m.time_usec // 1000 if m.time_usec % 1000 == 0 else -1
        if not self.ap.acts_on_actuator_setpoints:  # no handler: it answers a lockstep tick, nothing more
            self.ap.counters.setpoints_ignored += 1
            self._setpoint(m, None, echoed_ms, ignored=True)
            return
        if m.group_mlx != 0 or not _finite(*m.controls[:4]):
            self._setpoint(m, None, 0)
            return
        roll, pitch, yaw = frames.frd_to_flu(tuple(m.controls[:3]))  # type: ignore[arg-type]
        sp = Setpoint("torque", thrust=m.controls[3], torque=(roll, pitch, yaw))
        self._setpoint(m, sp, m.time_usec // 1000 if m.time_usec % 1000 == 0 else -1)

    # --- parameters ----------------------------------------------------------------------

    def _param_value(self, name: str) -> mavlink.MAVLink_message:
        params = self.ap.params
        value, kind = params.wire(name)
        return mavlink.MAVLink_param_value_message(name.encode(), value, kind, len(params), params.index(name))

    def _param_name(self, raw: bytes | str) -> str:
        return (raw.decode("ascii", "replace") if isinstance(raw, bytes) else raw).rstrip("\x00")

    def _param_request_read(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if not self._for_us(m):
            return
        params = self.ap.params
        name = params.name_at(m.param_index) if m.param_index >= 0 else self._param_name(m.param_id)
        if name is None or name not in params:
            err = mavlink.MAVLink_param_error_message(m.get_srcSystem(), m.get_srcComponent(),
                                                      self._param_name(m.param_id).encode()[:16], m.param_index,
                                                      mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)
            self._send(ep, err, addr)
            return
        self._send(ep, self._param_value(name), addr)

    def _param_request_list(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if not self._for_us(m):
            return
        for spec in self.ap.params.specs:
            self._send(ep, self._param_value(spec.name), addr)

    def _param_set(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if not self._for_us(m):
            return
        name = self._param_name(m.param_id)
        params = self.ap.params
        try:
            value = params.from_wire(name, m.param_value, m.param_type)
            params.set(name, value)
            self.counters.params_set += 1
            self.ap.param_changed(name)
        except ParamError:
            if name not in params:
                err = mavlink.MAVLink_param_error_message(m.get_srcSystem(), m.get_srcComponent(), name.encode()[:16],
                                                          -1, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)
                self._send(ep, err, addr)
                return
        # PX4 and ArduPilot answer every PARAM_SET with the (possibly unchanged) value, on all links.
        msg = self._param_value(name)
        self._send(ep, msg)

    # --- missions: none is held ----------------------------------------------------------

    def _mission_ack(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int], result: int) -> None:
        ack = mavlink.MAVLink_mission_ack_message(m.get_srcSystem(), m.get_srcComponent(), result, m.mission_type)
        self._send(ep, ack, addr)

    def _mission_request_list(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if self._for_us(m):
            count = mavlink.MAVLink_mission_count_message(m.get_srcSystem(), m.get_srcComponent(), 0, m.mission_type)
            self._send(ep, count, addr)

    def _mission_count(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if not self._for_us(m):
            return
        if m.count == 0:
            self._mission_ack(m, ep, addr, mavlink.MAV_MISSION_ACCEPTED)
            return
        self.ap.say(SEVERITY_CRITICAL, "Mission upload refused: the simulator flies no missions")
        self._mission_ack(m, ep, addr, mavlink.MAV_MISSION_UNSUPPORTED)

    def _mission_clear_all(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if self._for_us(m):
            self._mission_ack(m, ep, addr, mavlink.MAV_MISSION_ACCEPTED)

    def _mission_request_item(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if self._for_us(m):  # there is no item to give
            self._mission_ack(m, ep, addr, mavlink.MAV_MISSION_INVALID_SEQUENCE)

    # --- time ----------------------------------------------------------------------------

    def _timesync(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if m.tc1 == 0:
            self._send(ep, mavlink.MAVLink_timesync_message(round(self.ap.t * 1e9), m.ts1), addr)

    def _heartbeat(self, m: mavlink.MAVLink_message, ep: Endpoint, _addr: tuple[str, int]) -> None:
        ep.heard_heartbeat(m.type)
        self.ap.heard_heartbeat(m.type)

    def _ping(self, m: mavlink.MAVLink_message, ep: Endpoint, addr: tuple[str, int]) -> None:
        if m.target_system == 0:
            self._send(ep, mavlink.MAVLink_ping_message(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent()),
                       addr)
