"""The node's link through MAVSDK (``fly --backend mavsdk``, PX4 only).

The node speaks MAVLink messages (``node.py``, ``autopilot_client.py``); this module gives it the
same ``recv``/``send`` interface as ``link.MavlinkLink`` but talks to the vehicle through MAVSDK's
plugins, so the state machine, safety rules and logs are the node's own:

- **in**: Telemetry's attitude (Euler, with the autopilot's ``time_boot_ms``), angular velocity,
  position/velocity NED, flight mode, armed, landed state, health and home become the ATTITUDE,
  LOCAL_POSITION_NED, HEARTBEAT, EXTENDED_SYS_STATE, SYS_STATUS and HOME_POSITION messages the node
  reads. Position has no timestamp in MAVSDK: it carries the time of the newest attitude sample.
- **out**: SET_ATTITUDE_TARGET becomes Offboard's ``set_attitude`` (type_mask 7) or
  ``set_attitude_rate`` (128); DO_SET_MODE becomes Offboard ``start`` (OFFBOARD) or Action's
  ``hold``/``land``/``return_to_launch``/``takeoff``; ARM_DISARM, NAV_TAKEOFF, NAV_LAND Action's;
  SET_MESSAGE_INTERVAL Telemetry's ``set_rate_*``; PARAM_REQUEST_READ Param's; REQUEST_MESSAGE for
  AUTOPILOT_VERSION Info's; INJECT_FAILURE Failure's. The result comes back as the COMMAND_ACK
  (or PARAM_VALUE) the node waits for. A repeat of a command still in MAVSDK's hands is not sent
  again: MAVSDK retries by itself.
- **not possible**: lockstep (MAVSDK stamps setpoints with its own clock, so the bridge cannot tell
  which tick one answers: the attach is answered UNSUPPORTED and the flight runs in real time);
  ArduPilot (MAVSDK's offboard cannot drive GUIDED_NOGPS); actuator setpoints; signing. The node
  sends its own HEARTBEAT; MAVSDK already sends one as a companion computer, so the node's is dropped.

**MAVSDK re-sends the last setpoint at 20 Hz for as long as the vehicle shows OFFBOARD**, even when
the node stops producing them (``tests/test_mavsdk_backend.py`` sees them go on against a fake
autopilot while the node is silent). A stalled node would then hide behind a live stream, and PX4's offboard-loss
failsafe (``COM_OF_LOSS_T``) would never fire. So a guard thread, independent of the event loop,
calls Offboard ``stop`` (PX4 Hold) when no setpoint came from the node for ``RESEND_GUARD_S`` in
OFFBOARD, and counts it in ``stats.resend_stops``.

The ``.tlog`` holds the node's side of the adapter: the messages made from MAVSDK's telemetry and
the ones the node sent, not the wire traffic (MAVSDK does not expose it; its re-sends are not in it).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import sys
import threading
import time
import types
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import frames, modes
from rasmc_offboard.core.config import InputError
from rasmc_offboard.onboard.link import Inbox, LinkClosed, LinkError, LinkStats, TlogWriter, parse_url

RESEND_GUARD_S = 0.5  # > the node's own telemetry watchdog (0.3 s), < PX4's COM_OF_LOSS_T default (1 s)
GUARD_PERIOD_S = 0.05
CLOSE_WAIT_S = 2.0  # for MAVSDK's answers still out when the node closes the link (its timeouts are 1.5 s)
MAV_TYPE_QUADROTOR = 2
MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4
PARAM_REAL32 = 9
LOCKSTEP_COMMAND = 31010  # docs/lockstep.md; not possible through MAVSDK
SENSOR_BITS = {"gyro": 0x1, "accel": 0x2, "mag": 0x4, "gps": 0x20}
PREARM_CHECK = 0x10000000

# MAVSDK's flight modes by the PX4 names the node uses (``core/modes.py``).
FLIGHT_MODE_NAMES = {
    "READY": "AUTO.READY", "TAKEOFF": "AUTO.TAKEOFF", "HOLD": "AUTO.LOITER", "MISSION": "AUTO.MISSION",
    "RETURN_TO_LAUNCH": "AUTO.RTL", "LAND": "AUTO.LAND", "OFFBOARD": "OFFBOARD", "MANUAL": "MANUAL",
    "ALTCTL": "ALTCTL", "POSCTL": "POSCTL", "ACRO": "ACRO", "STABILIZED": "STABILIZED",
}


def refuse_unsupported(autopilot: str, setpoint: str) -> None:
    """InputError for what this backend cannot fly, naming what it can."""
    if autopilot != "px4":
        raise InputError("--backend mavsdk flies PX4 only: MAVSDK's offboard plugin cannot drive ArduCopter's "
                         "GUIDED_NOGPS; use --backend pymavlink (the default) for ArduPilot")
    if setpoint not in ("attitude", "rates"):
        raise InputError(f"--backend mavsdk: --setpoint {setpoint} is not possible (PX4 >= 1.14 ignores torque "
                         "setpoints); use --setpoint attitude or rates")


def mav_result(name: str) -> int | None:
    """A MAVSDK result name as a MAV_RESULT; None where MAVSDK got no answer (the node retries)."""
    if name == "SUCCESS":
        return mavlink.MAV_RESULT_ACCEPTED
    if name in ("TIMEOUT", "NO_SYSTEM", "CONNECTION_ERROR"):
        return None
    if name in ("BUSY", "NO_SETPOINT_SET"):
        return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    if name.startswith("COMMAND_DENIED") or name == "DENIED":
        return mavlink.MAV_RESULT_DENIED
    if name == "UNSUPPORTED":
        return mavlink.MAV_RESULT_UNSUPPORTED
    return mavlink.MAV_RESULT_FAILED


def mavsdk_url(url: str) -> str:
    """Our connection URL in MAVSDK's spelling (``tcp://`` is MAVSDK's ``tcpout://``)."""
    ep = parse_url(url)
    if ep.scheme == "serial":
        return f"serial://{ep.device}:{ep.baud}"
    host = f"[{ep.host}]" if ":" in ep.host else ep.host
    return f"{'tcpout' if ep.scheme == 'tcp' else ep.scheme}://{host}:{ep.port}"


def _log_to_stderr(level: Any, message: str, _file: str | None, _line: int) -> bool:
    """MAVSDK's warnings and errors to stderr (beside the status line); its debug and info nowhere."""
    if level.name in ("WARN", "ERROR"):
        print(f"mavsdk {level.name.lower()}: {message}", file=sys.stderr)
    return True  # MAVSDK's own printing (to stdout) stays off


Start = Callable[[Callable[[Any], None]], None]  # starts one MAVSDK request; it calls back once with the result


def _async(method: Callable[..., None], *args: Any) -> Start:
    """A MAVSDK ``*_async`` request: MAVSDK calls back with its result; no thread waits on it."""
    return lambda reply: method(*args, lambda result, _user_data: reply(result))


def _blocking(call: Callable[[], Any]) -> Start:
    """A MAVSDK call that exists only blocking (Param, Info, Failure), on a daemon thread: a call that
    MAVSDK never answers must not keep the process from exiting (a pool's threads are joined at exit)."""
    def start(reply: Callable[[Any], None]) -> None:
        def run() -> None:
            try:
                result: Any = call()
            except Exception as exc:  # every MAVSDK *Error carries its result code
                result = getattr(exc, "result", exc)
            reply(result)
        threading.Thread(target=run, name="mavsdk-call", daemon=True).start()
    return start


@dataclass
class MavsdkStats(LinkStats):
    """``LinkStats`` plus what only this backend has."""

    resend_stops: int = 0  # times the guard ended MAVSDK's re-sending (a node silent in OFFBOARD)
    untranslated: int = 0  # messages from the node with no MAVSDK equivalent (dropped)


class MavsdkLink:
    """``await MavsdkLink.open(url, ...)``; then as ``MavlinkLink`` for the node."""

    def __init__(self, url: str, target_system: int, source_system: int, source_component: int) -> None:
        self.url = url
        self.target_system = target_system
        self.stats = MavsdkStats()
        self.mav = mavlink.MAVLink(types.SimpleNamespace(write=lambda _b: None), source_system, source_component)
        self._loop = asyncio.get_running_loop()
        self._inbox = Inbox(self.stats)
        self._tlog: TlogWriter | None = None
        self._pending: set[tuple[Any, Any]] = set()  # requests in MAVSDK's hands: (command, param1), ("param", name)
        self._attitude_ms: int | None = None
        self._rates = (0.0, 0.0, 0.0)
        self._position: Any = None  # a PositionVelocityNed not yet sent on (its stamp was not newer)
        self._position_ms: int | None = None
        self._mode: str | None = None  # none until MAVSDK reports one: no HEARTBEAT is made up before
        self._armed = False
        self._home_amsl: float | None = None
        self._last_setpoint = time.monotonic()  # written on the loop, read by the guard thread
        self._guard_stop = threading.Event()
        self._mavsdk: Any = None
        self._system: Any = None
        self._plugins: dict[str, Any] = {}
        self._offboard: tuple[Any, Any, Any] = (None, None, None)  # the plugin and its setpoint types
        self._subscriptions: list[tuple[Any, Callable[[Any], None]]] = []

    @classmethod
    async def open(cls, url: str, *, source_system: int = 1, source_component: int = 191, target_system: int = 1,
                   target_component: int = 1, signing_key_file: str | None = None,
                   tlog_path: str | None = None) -> MavsdkLink:
        """Start MAVSDK on ``url``; discovery runs on in the background (the node's connect timeout
        applies). InputError for what MAVSDK cannot do or a bad URL; LinkError if MAVSDK cannot open it."""
        if signing_key_file is not None:
            raise InputError("--backend mavsdk: MAVSDK's Python binding has no MAVLink 2 signing; "
                             "use --backend pymavlink for a signed link")
        if target_component != 1:
            raise InputError(f"--backend mavsdk talks to the autopilot component (1), not {target_component}")
        try:
            import mavsdk
        except ImportError:
            raise InputError("--backend mavsdk needs the mavsdk package: pip install 'rasmc-offboard[mavsdk]'") \
                from None
        murl = mavsdk_url(url)
        link = cls(url, target_system, source_system, source_component)
        mavsdk.log_subscribe(_log_to_stderr)  # MAVSDK logs to stdout, where `fly` prints its JSON
        link._mavsdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(
            mavsdk.ComponentType.COMPANION_COMPUTER))
        result = link._mavsdk.add_any_connection(murl)
        if result.name != "SUCCESS":
            link._mavsdk.destroy()
            raise LinkError(f"cannot open {url} with MAVSDK ({murl}): {result.name}")
        if tlog_path is not None:
            link._tlog = TlogWriter(tlog_path, link.stats)
        link._mavsdk.first_autopilot_async(-1.0, lambda system: link._loop.call_soon_threadsafe(link._attach, system))
        threading.Thread(target=link._guard, name="mavsdk-resend-guard", daemon=True).start()
        return link

    # --- discovery and subscriptions (MAVSDK's threads post to the loop) ------------------------

    def _attach(self, system: Any) -> None:
        if system is None or self._inbox.closed is not None:
            return
        if system.get_system_id() != self.target_system:
            self._close(f"MAVSDK found system {system.get_system_id()}, the profile expects {self.target_system}")
            return
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.failure import Failure
        from mavsdk.plugins.info import Info
        from mavsdk.plugins.offboard import Attitude, AttitudeRate, Offboard
        from mavsdk.plugins.param import Param
        from mavsdk.plugins.telemetry import Telemetry
        self._system = system
        self._plugins = {"action": Action(system), "failure": Failure(system), "info": Info(system),
                         "offboard": Offboard(system), "param": Param(system), "telemetry": Telemetry(system)}
        # Looked up once: every setpoint (50-200 Hz) goes through them.
        self._offboard = (self._plugins["offboard"], Attitude, AttitudeRate)
        tel = self._plugins["telemetry"]
        for subscribe, unsubscribe, handler in (
                (tel.subscribe_attitude_euler, tel.unsubscribe_attitude_euler, self._on_euler),
                (tel.subscribe_attitude_angular_velocity_body, tel.unsubscribe_attitude_angular_velocity_body,
                 self._on_rates),
                (tel.subscribe_position_velocity_ned, tel.unsubscribe_position_velocity_ned, self._on_position),
                (tel.subscribe_flight_mode, tel.unsubscribe_flight_mode, self._on_mode),
                (tel.subscribe_armed, tel.unsubscribe_armed, self._on_armed),
                (tel.subscribe_landed_state, tel.unsubscribe_landed_state, self._on_landed),
                (tel.subscribe_health, tel.unsubscribe_health, self._on_health),
                (tel.subscribe_home, tel.unsubscribe_home, self._on_home)):
            handle = subscribe(self._posting(handler))
            self._subscriptions.append((handle, unsubscribe))

    def _posting(self, handler: Callable[[Any, float], None]) -> Callable[[Any, Any], None]:
        """A MAVSDK callback that hands its data, and when it came, to ``handler`` on the loop."""
        def callback(data: Any, _user_data: Any) -> None:
            if self._inbox.closed is None:
                self._loop.call_soon_threadsafe(handler, data, time.monotonic())
        return callback

    def _push(self, msg: Any) -> None:
        self._inbox.put(msg)
        self.stats.frames_in += 1
        if self._tlog is not None:
            self._tlog.write(msg.pack(self.mav))
        self._inbox.wake()

    def _on_euler(self, e: Any, _t: float) -> None:
        ms = int(e.timestamp_us // 1000)
        self._attitude_ms = ms
        if self._position is not None:
            self._on_position(self._position, _t)
        self._push(mavlink.MAVLink_attitude_message(ms, math.radians(e.roll_deg), math.radians(e.pitch_deg),
                                                    math.radians(e.yaw_deg), *self._rates))

    def _on_rates(self, w: Any, _t: float) -> None:
        self._rates = (w.roll_rad_s, w.pitch_rad_s, w.yaw_rad_s)

    def _on_position(self, pv: Any, _t: float) -> None:
        ms = self._attitude_ms
        if ms is None or (self._position_ms is not None and ms <= self._position_ms):
            self._position = pv  # sent on with the next attitude sample's time
            return
        self._position, self._position_ms = None, ms
        p, v = pv.position, pv.velocity
        self._push(mavlink.MAVLink_local_position_ned_message(ms, p.north_m, p.east_m, p.down_m, v.north_m_s,
                                                              v.east_m_s, v.down_m_s))

    def _heartbeat(self) -> None:
        if self._mode is None:
            return
        base = modes.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (modes.MAV_MODE_FLAG_SAFETY_ARMED if self._armed else 0)
        custom = modes.PX4_MODES.get(self._mode, 0)  # MAVSDK's UNKNOWN: 0, which the node names UNKNOWN(0)
        self._push(mavlink.MAVLink_heartbeat_message(MAV_TYPE_QUADROTOR, modes.MAV_AUTOPILOT_PX4, base, custom,
                                                     MAV_STATE_ACTIVE if self._armed else MAV_STATE_STANDBY, 3))

    def _on_mode(self, mode: Any, _t: float) -> None:
        self._mode = FLIGHT_MODE_NAMES.get(mode.name, "UNKNOWN")
        self._heartbeat()

    def _on_armed(self, armed: bool, _t: float) -> None:
        self._armed = bool(armed)
        self._heartbeat()

    def _on_landed(self, state: Any, _t: float) -> None:
        self._push(mavlink.MAVLink_extended_sys_state_message(0, int(state)))

    def _on_health(self, h: Any, _t: float) -> None:
        healthy = (SENSOR_BITS["gyro"] * h.is_gyrometer_calibration_ok
                   | SENSOR_BITS["accel"] * h.is_accelerometer_calibration_ok
                   | SENSOR_BITS["mag"] * h.is_magnetometer_calibration_ok
                   | SENSOR_BITS["gps"] * h.is_global_position_ok | PREARM_CHECK * h.is_armable)
        present = sum(SENSOR_BITS.values())
        self._push(self.mav.sys_status_encode(present, present, healthy, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0))

    def _on_home(self, home: Any, _t: float) -> None:
        self._home_amsl = home.absolute_altitude_m
        self._push(self.mav.home_position_encode(int(home.latitude_deg * 1e7), int(home.longitude_deg * 1e7),
                                                 int(home.absolute_altitude_m * 1000), home.local_north_m,
                                                 home.local_east_m, home.local_down_m, [1.0, 0.0, 0.0, 0.0],
                                                 0.0, 0.0, 0.0))

    # --- receiving ------------------------------------------------------------------------------

    async def recv(self, timeout: float | None = None) -> Any | None:
        """The next message, in arrival order; None after ``timeout``; LinkClosed once closed and drained."""
        return await self._inbox.get(timeout)

    # --- sending ----------------------------------------------------------------------------------

    def send(self, msg: Any) -> None:
        """Carry out one message of the node's through MAVSDK (see the module docstring)."""
        if self._inbox.closed is not None:
            raise LinkClosed(self._inbox.closed)
        if self._tlog is not None:
            self._tlog.write(msg.pack(self.mav))
        kind = msg.get_type()
        if not self._plugins:
            self.stats.tx_dropped += 1  # no autopilot discovered yet
        elif kind == "SET_ATTITUDE_TARGET":
            self._setpoint(msg)
        elif kind == "COMMAND_LONG":
            self._command(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                                        msg.param7))
        elif kind == "PARAM_REQUEST_READ":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            self._call(("param", name), _blocking(lambda: self._read_param(name.rstrip("\x00"))),
                       self._param_answer(name))
        elif kind == "HEARTBEAT":
            return  # MAVSDK sends the companion's own
        else:
            self.stats.untranslated += 1
            return
        self.stats.frames_out += 1

    def _setpoint(self, msg: Any) -> None:
        offboard, attitude, attitude_rate = self._offboard
        if msg.type_mask == 128:
            rates = (math.degrees(msg.body_roll_rate), math.degrees(msg.body_pitch_rate),
                     math.degrees(msg.body_yaw_rate))
            offboard.set_attitude_rate(attitude_rate(*rates, msg.thrust))
        elif msg.type_mask == 7:
            roll, pitch, yaw = (math.degrees(a) for a in frames.euler_from_quat(tuple(msg.q)))
            offboard.set_attitude(attitude(roll, pitch, yaw, msg.thrust))
        else:
            self.stats.untranslated += 1
            return
        self._last_setpoint = time.monotonic()

    def _command(self, command: int, p: tuple[float, ...]) -> None:
        action, offboard = self._plugins["action"], self._plugins["offboard"]
        start: Start | None = None
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            custom = int(p[1]) << 16 | int(p[2]) << 24
            mode = next((name for name, number in modes.PX4_MODES.items() if number == custom), None)
            method = {"OFFBOARD": offboard.start_async, "AUTO.LOITER": action.hold_async,
                      "AUTO.LAND": action.land_async, "AUTO.RTL": action.return_to_launch_async,
                      "AUTO.TAKEOFF": action.takeoff_async}.get(mode or "")
            start = None if method is None else _async(method)
        elif command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            start = _async(action.arm_async if p[0] >= 0.5 else action.disarm_async)
        elif command == mavlink.MAV_CMD_NAV_LAND:
            start = _async(action.land_async)
        elif command == mavlink.MAV_CMD_NAV_TAKEOFF:
            start = self._takeoff(p[6])
        elif command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            start = self._rate_setter(int(p[0]), 1e6 / p[1] if p[1] > 0 else 0.0)
        elif command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            start = self._requested(int(p[0]))
        elif command == mavlink.MAV_CMD_INJECT_FAILURE:
            failure = self._plugins["failure"]

            def inject() -> Any:
                from mavsdk.plugins.failure import FailureType, FailureUnit
                return failure.inject(FailureUnit(int(p[0])), FailureType(int(p[1])), int(p[2]))
            start = _blocking(inject)
        if start is None:  # lockstep (see the module docstring), or nothing in MAVSDK does it
            self._push(mavlink.MAVLink_command_ack_message(command, mavlink.MAV_RESULT_UNSUPPORTED))
            return
        self._call((command, p[0]), start, lambda result: self._ack(command, result))

    def _takeoff(self, altitude_amsl: float) -> Start:
        """NAV_TAKEOFF's param7 is AMSL (as the node sends PX4); MAVSDK takes the height above home."""
        action = self._plugins["action"]
        if not math.isfinite(altitude_amsl) or self._home_amsl is None:
            return _async(action.takeoff_async)

        def start(reply: Callable[[Any], None]) -> None:
            def then(result: Any, _user_data: Any) -> None:
                if result.name == "SUCCESS":
                    action.takeoff_async(lambda r, _u: reply(r))
                else:
                    reply(result)
            action.set_takeoff_altitude_async(altitude_amsl - self._home_amsl, then)
        return start

    def _rate_setter(self, message_id: int, rate_hz: float) -> Start | None:
        tel = self._plugins["telemetry"]
        setter = {mavlink.MAVLINK_MSG_ID_ATTITUDE: tel.set_rate_attitude_euler_async,
                  mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: tel.set_rate_position_velocity_ned_async,
                  mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: tel.set_rate_landed_state_async,
                  mavlink.MAVLINK_MSG_ID_SYS_STATUS: tel.set_rate_health_async}.get(message_id)
        return None if setter is None else _async(setter, rate_hz)

    def _requested(self, message_id: int) -> Start | None:
        if message_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            info = self._plugins["info"]

            def version() -> str:
                v = info.get_version()
                number = v.flight_sw_major << 24 | v.flight_sw_minor << 16 | v.flight_sw_patch << 8 \
                    | int(v.flight_sw_version_type)
                self._loop.call_soon_threadsafe(self._push, self.mav.autopilot_version_encode(
                    0, number, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0))
                return "SUCCESS"
            return _blocking(version)
        if message_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:  # MAVSDK asks PX4 for it
            return _async(self._plugins["telemetry"].set_rate_home_async, 1.0)
        return None

    def _read_param(self, name: str) -> float:
        param = self._plugins["param"]
        try:
            return float(param.get_param_float(name))
        except Exception as exc:
            if "WRONG_TYPE" in str(exc):
                return float(param.get_param_int(name))
            return math.nan  # the node reads NaN as "the autopilot does not have it"

    def _param_answer(self, name: str) -> Callable[[Any], None]:
        def answer(value: Any) -> None:
            if isinstance(value, float):
                self._push(self.mav.param_value_encode(name.encode()[:16], value, PARAM_REAL32, 0, 65535))
        return answer

    def _ack(self, command: int, result: Any) -> None:
        code = mav_result(getattr(result, "name", str(result)))
        if code is not None:
            self._push(mavlink.MAVLink_command_ack_message(command, code))

    def _call(self, key: Any, start: Start, done: Callable[[Any], None]) -> None:
        """Start a MAVSDK request unless the same one is still out (MAVSDK retries by itself); ``done``
        gets its result back on the loop."""
        if key in self._pending:
            return
        self._pending.add(key)

        def reply(result: Any) -> None:  # on a MAVSDK or call thread
            with contextlib.suppress(RuntimeError):  # the loop is gone: nobody waits any more
                self._loop.call_soon_threadsafe(self._finish_call, key, done, result)
        start(reply)

    def _finish_call(self, key: Any, done: Callable[[Any], None], result: Any) -> None:
        self._pending.discard(key)
        if self._inbox.closed is None:
            done(result)

    # --- the re-send guard (a thread: it must work while the loop is stalled) -------------------------

    def _guard(self) -> None:
        stopped = False
        while not self._guard_stop.wait(GUARD_PERIOD_S):
            silent = time.monotonic() - self._last_setpoint > RESEND_GUARD_S
            if self._mode == "OFFBOARD" and silent and not stopped and "offboard" in self._plugins:
                stopped = True
                self.stats.resend_stops += 1
                # Whether PX4 took Hold the HEARTBEAT shows; if it refused, PX4's own loss failsafe follows.
                self._plugins["offboard"].stop_async(lambda _result, _user_data: None)
            elif not silent:
                stopped = False

    # --- closing ----------------------------------------------------------------------------------

    def _close(self, why: str) -> None:
        if self._inbox.closed is None:
            self._inbox.close(why)

    async def close(self) -> None:
        self._close("closed")
        self._guard_stop.set()
        for handle, unsubscribe in self._subscriptions:
            unsubscribe(handle)
        self._subscriptions.clear()
        if self._tlog is not None:
            self._tlog.close()
        deadline = self._loop.time() + CLOSE_WAIT_S
        while self._pending and self._loop.time() < deadline:  # let MAVSDK answer what is still out
            await asyncio.sleep(0.05)
        if self._mavsdk is not None:
            await self._loop.run_in_executor(None, self._mavsdk.destroy)
            self._mavsdk = None

    @property
    def peer(self) -> None:
        return None
