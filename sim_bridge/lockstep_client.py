"""A reference lockstep client on pymavlink: what the companion node does, in the fewest lines.

Used by the bridge's tests and benchmark, and as the worked example of ``docs/lockstep.md``:
connect on the API port, attach, then for every tick read the state, optionally send
commands, and answer with exactly one setpoint echoing the tick's ``time_boot_ms``. Angles
and positions here are MAVLink's (NED / FRD); convert with ``rasmc_offboard.core.frames``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import frames
from rasmc_offboard.core.statustext import TextJoiner
from sim_bridge.lockstep import USER_1

PX4_HOLD = 50593792  # AUTO.LOITER


class BridgeTimeoutError(TimeoutError):
    """The bridge did not answer in time."""


@dataclass
class Tick:
    """One lockstep tick: the bridge's state at ``time_boot_ms``, in MAVLink's frames."""

    time_boot_ms: int
    position_ned: tuple[float, float, float]
    velocity_ned: tuple[float, float, float]
    euler_ned: tuple[float, float, float]
    rates_frd: tuple[float, float, float]
    position_time_ms: int  # older than the tick when a lossy link dropped the tick's own position


class LockstepClient:
    def __init__(self, instance: int, *, sysid: int = 255, compid: int = 190, timeout_s: float = 10.0) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{14540 + instance}", source_system=sysid,
                                               source_component=compid, dialect="common")
        self.timeout_s = timeout_s
        self.heartbeat: mavlink.MAVLink_heartbeat_message | None = None
        self.landed_state = 0
        self.sys_status: mavlink.MAVLink_sys_status_message | None = None
        self.statustext: list[str] = []  # every STATUSTEXT so far, chunks joined
        self._texts = TextJoiner()
        self._position: mavlink.MAVLink_message | None = None
        self._pending_tick: mavlink.MAVLink_message | None = None  # a tick that arrived during command()
        self._beat_at = -math.inf  # when it last sent its own HEARTBEAT

    def close(self) -> None:
        self.conn.close()

    @property
    def mav(self) -> mavlink.MAVLink:
        return self.conn.mav

    def recv(self) -> mavlink.MAVLink_message:
        msg = self.conn.recv_match(blocking=True, timeout=self.timeout_s)
        if msg is None:
            raise BridgeTimeoutError(f"nothing from the bridge for {self.timeout_s} s")
        if time.monotonic() - self._beat_at >= 1.0:  # as a ground station does: PX4 says its STATUSTEXTs only then
            self._beat_at = time.monotonic()  # (after a frame came: udpin knows where to send only then)
            self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            self.heartbeat = msg
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = msg.landed_state
        elif kind == "SYS_STATUS":
            self.sys_status = msg
        elif kind == "LOCAL_POSITION_NED":
            self._position = msg
        elif kind == "STATUSTEXT":
            self._statustext(msg)
        return msg

    def _statustext(self, msg: mavlink.MAVLink_statustext_message) -> None:
        """A text, or a chunk of one (MAVLink 2: a shared ``id``; the last chunk is shorter than 50)."""
        text = self._texts.add(msg.id, msg.text)
        if text is not None:
            self.statustext.append(text)

    def wait_heartbeat(self) -> mavlink.MAVLink_heartbeat_message:
        while self.heartbeat is None:
            self.recv()
        return self.heartbeat

    def command(self, command: int, *params: float) -> int:
        """COMMAND_LONG to the autopilot; returns its MAV_RESULT (ticks meanwhile are kept). PX4 answers
        DO_SET_MODE twice, ACCEPTED as its MAVLink receiver hands the request on and then Commander's
        result, which is the answer; reading both leaves no stale ACK for the next request."""
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(1, 1, command, 0, *p)
        def its_ack(m: mavlink.MAVLink_message) -> bool:
            return m.get_type() == "COMMAND_ACK" and m.command == command

        ack = self.reply(its_ack)
        if command == mavlink.MAV_CMD_DO_SET_MODE and self.wait_heartbeat().autopilot == mavlink.MAV_AUTOPILOT_PX4:
            ack = self.reply(its_ack)  # Commander's, after the receiver's
        return ack.result

    def reply(self, wanted: Callable[[mavlink.MAVLink_message], bool]) -> mavlink.MAVLink_message:
        """The next message ``wanted`` accepts; a tick arriving meanwhile is kept for ``next_tick``."""
        while True:
            msg = self.recv()
            if wanted(msg):
                return msg
            if msg.get_type() == "ATTITUDE":
                self._pending_tick = msg

    def attach(self, rate_hz: float) -> int:
        self.wait_heartbeat()
        return self.command(USER_1, 1.0, rate_hz)

    def next_tick(self) -> Tick:
        """The next tick: LOCAL_POSITION_NED, then ATTITUDE, both stamped with the tick's time."""
        msg, self._pending_tick = self._pending_tick, None
        while msg is None or msg.get_type() != "ATTITUDE":
            msg = self.recv()
        return self.tick_from(msg)

    def tick_from(self, msg: mavlink.MAVLink_message) -> Tick:
        """The tick an ATTITUDE marker (already received) closes."""
        pos = self._position
        if pos is None:
            raise RuntimeError(f"tick {msg.time_boot_ms}: no LOCAL_POSITION_NED received yet")
        return Tick(msg.time_boot_ms, (pos.x, pos.y, pos.z), (pos.vx, pos.vy, pos.vz),
                    (msg.roll, msg.pitch, msg.yaw), (msg.rollspeed, msg.pitchspeed, msg.yawspeed),
                    pos.time_boot_ms)

    def answer_attitude(self, tick: Tick, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        """SET_ATTITUDE_TARGET (NED Euler angles, normalised thrust) echoing the tick."""
        q = frames.quat_from_euler(roll, pitch, yaw)
        self.mav.set_attitude_target_send(tick.time_boot_ms, 1, 1, 0b111, list(q), 0.0, 0.0, 0.0, thrust)

    def answer_hold(self, tick: Tick) -> None:
        """SET_POSITION_TARGET_LOCAL_NED holding the tick's position: an answer that commands nothing new."""
        self.answer_position(tick, *tick.position_ned, yaw=tick.euler_ned[2])

    def answer_position(self, tick: Tick, north: float, east: float, down: float, yaw: float = math.nan) -> None:
        mask = 0b100111111000 if math.isfinite(yaw) else 0b110111111000  # position (+ yaw) only
        self.mav.set_position_target_local_ned_send(tick.time_boot_ms, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask,
                                                    north, east, down, 0, 0, 0, 0, 0, 0,
                                                    yaw if math.isfinite(yaw) else tick.euler_ned[2], 0)

    def param(self, name: str) -> float:
        """PARAM_REQUEST_READ by name; the raw float of PARAM_VALUE (INT32 values come bytewise from PX4)."""
        self.mav.param_request_read_send(1, 1, name.encode(), -1)
        return self.reply(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name).param_value

    def set_param(self, name: str, value: float, param_type: int = mavlink.MAV_PARAM_TYPE_REAL32) -> float:
        self.mav.param_set_send(1, 1, name.encode(), value, param_type)
        return self.reply(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name).param_value

    def fly(self, tick: Tick, seconds: float, answer: Callable[[Tick], None], rate_hz: float) -> Tick:
        """Answer ``seconds`` of ticks at ``rate_hz`` with ``answer``; returns the last tick, answered."""
        for _ in range(round(seconds * rate_hz)):
            answer(tick)
            tick = self.next_tick()
        answer(tick)
        return tick

    def _arm_and_take_off(self, rate_hz: float) -> Tick:
        if self.attach(rate_hz) != 0:
            raise RuntimeError("lockstep attach refused")
        tick = self.next_tick()
        if self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) or self.command(
                mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan):
            raise RuntimeError("arm or takeoff refused")
        return tick

    def takeoff(self, rate_hz: float) -> Tick:
        """Attach, arm, NAV_TAKEOFF (PX4: to MIS_TAKEOFF_ALT), answer with holds until at rest in Hold
        (PX4's Hold stops short of the takeoff altitude: ``px4_takeoff``)."""
        return self.until_at_rest_in_hold(self._arm_and_take_off(rate_hz), rate_hz, above_m=1.5)

    def until_at_rest_in_hold(self, tick: Tick, rate_hz: float, above_m: float = 0.0, timeout_s: float = 20.0,
                              below_m: float = math.inf) -> Tick:
        """Answer with holds until PX4's Hold shows, the climb rate has stayed under 0.02 m/s for 0.5 s and
        the height is between ``above_m`` and ``below_m``; that tick, or BridgeTimeoutError."""
        still = 0
        for _ in range(round(timeout_s * rate_hz)):
            self.answer_hold(tick)
            tick = self.next_tick()
            still = still + 1 if self.mode() == PX4_HOLD and abs(tick.velocity_ned[2]) < 0.02 else 0
            if still >= 0.5 * rate_hz and above_m < -tick.position_ned[2] < below_m:
                return tick
        raise BridgeTimeoutError(f"not at rest in Hold between {above_m} and {below_m} m: {tick}, mode {self.mode()}")

    def climb_trace(self, rate_hz: float, seconds: float) -> list[tuple[float, float, float]]:
        """Arm and NAV_TAKEOFF, answered with holds: (t s from the command, height m, climb rate m/s)."""
        tick = self._arm_and_take_off(rate_hz)
        t0, trace = tick.time_boot_ms, []
        for _ in range(round(seconds * rate_hz)):
            self.answer_hold(tick)
            tick = self.next_tick()
            trace.append(((tick.time_boot_ms - t0) / 1000.0, -tick.position_ned[2], -tick.velocity_ned[2]))
        return trace

    def fly_until_mode(self, tick: Tick, custom_mode: int, answer: Callable[[Tick], None], rate_hz: float,
                       timeout_s: float = 1.5) -> Tick:
        """Answer ticks until a HEARTBEAT shows ``custom_mode``; returns that tick, not yet answered.

        A mode change shows in the next HEARTBEAT: ArduPilot sends one at once, PX4 once a second."""
        for _ in range(round(timeout_s * rate_hz)):
            if self.mode() == custom_mode:
                return tick
            answer(tick)
            tick = self.next_tick()
        raise BridgeTimeoutError(f"mode {custom_mode} not in a HEARTBEAT within {timeout_s:g} s: {self.mode()}")

    def mode(self) -> int:
        return self.wait_heartbeat().custom_mode

    def armed(self) -> bool:
        return bool(self.wait_heartbeat().base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def prearm_ok(self) -> bool | None:
        """The latest SYS_STATUS's pre-arm check bit (PX4: arming would pass now); None before one came."""
        status = self.sys_status
        return None if status is None else bool(status.onboard_control_sensors_health
                                                 & mavlink.MAV_SYS_STATUS_PREARM_CHECK)
