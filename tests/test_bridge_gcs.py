"""The bridge as a ground station sees it: STATUSTEXT reasons, the empty mission, the GCS port and bind
address, and PX4's takeoff and Return as PX4 runs them (navigator/takeoff.cpp, rtl.cpp, rtl_direct.cpp).

Real pymavlink clients on 127.0.0.1 (a GCS like MAVProxy on the GCS link, the lockstep reference
client on the API link). SITL instances 205-209, clear of the other suites (instance N shares a port with N +- 40).
"""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core.statustext import TextJoiner
from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient, Tick

ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED = 0, 1, 2, 3
HOLD, RTL, LAND, OFFBOARD = 50593792, 84148224, 100925440, 393216
RATE_HZ = 50.0
HOME_AMSL_M = 488.0  # PX4 SITL's home (sim_bridge/home.py); the scenario-less bridge starts on it


class Gcs:
    """A ground station on the GCS link, as MAVProxy connects: listens on its port, answers the sender."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190,
                                               dialect="common")
        self.texts: list[str] = []
        self._texts = TextJoiner()
        self._beat_at = -math.inf

    def _beat(self) -> None:
        """A HEARTBEAT as MAV_TYPE_GCS once a second, as MAVProxy sends: PX4 says STATUSTEXT only then (from
        the first frame heard on: udpin knows where to send only then)."""
        if self.conn.clients and time.monotonic() - self._beat_at >= 1.0:  # mavutil udpin: its peers
            self._beat_at = time.monotonic()
            self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def _add(self, msg: mavlink.MAVLink_statustext_message) -> None:
        """Join MAVLink 2 chunks (a shared id; the last one shorter than 50), as QGroundControl does."""
        text = self._texts.add(msg.id, msg.text)
        if text is not None:
            self.texts.append(text)

    def close(self) -> None:
        self.conn.close()

    def recv(self, kind: str, timeout_s: float = 10.0) -> mavlink.MAVLink_message:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self._beat()
            msg = self.conn.recv_match(blocking=True, timeout=0.2)
            if msg is None:
                continue
            if msg.get_type() == "STATUSTEXT":
                self._add(msg)
            if msg.get_type() == kind:
                return msg
        raise TimeoutError(f"no {kind} on the GCS link")

    def command(self, command: int, *params: float) -> int:
        """The command's final answer: PX4 acknowledges a mode change twice, ACCEPTED first."""
        p = list(params) + [0.0] * (7 - len(params))
        self._beat()
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        results = []
        while not results or results[-1] == ACCEPTED:
            try:
                ack = self.recv("COMMAND_ACK", timeout_s=10.0 if not results else 0.5)
            except TimeoutError:
                break
            if ack.command == command:
                results.append(ack.result)
        return results[-1]

    def text_matching(self, part: str, timeout_s: float = 5.0) -> str:
        deadline = time.monotonic() + timeout_s
        while True:
            for text in self.texts:
                if part in text:
                    return text
            if time.monotonic() > deadline:
                raise AssertionError(f"no STATUSTEXT with {part!r}; got {self.texts}")
            self._beat()
            msg = self.conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.2)
            if msg is not None:
                self._add(msg)


def test_each_refusal_comes_with_its_reason_and_the_mission_is_empty() -> None:
    with BridgeProcess(["--instance", "205", "--lockstep", "--gcs-port", "14777"]):
        gcs = Gcs(14777)
        try:
            gcs.recv("HEARTBEAT")  # the bridge sends to the port we asked for
            # Disarmed, PX4 (>= 1.14) takes OFFBOARD with no stream and refuses to arm in it, in its own words
            # (``command`` reads past PX4's first ACK, ACCEPTED, to Commander's)
            assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == ACCEPTED
            assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == TEMPORARILY_REJECTED
            assert gcs.text_matching("Arming") == "Arming denied: Resolve system health failures first"
            assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 3) == ACCEPTED  # back to Hold
            assert gcs.command(mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500) == UNSUPPORTED
            assert gcs.text_matching("DO_SET_SERVO") == "Command DO_SET_SERVO (183) is not supported"
            assert gcs.command(mavlink.MAV_CMD_INJECT_FAILURE, 101, 1, 1) == DENIED
            assert "SYS_FAILURE_EN is 0" in gcs.text_matching("Failure injection")
            # NAV_TAKEOFF while disarmed is taken too: AUTO.TAKEOFF, the climb (and what PX4 says of it, its
            # default altitude) waits for arming, as on SIH
            assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan) == ACCEPTED
            gcs.recv("HEARTBEAT")
            gcs.recv("HEARTBEAT")  # a second of the link's traffic, its STATUSTEXTs read
            assert not any("takeoff altitude" in text for text in gcs.texts), gcs.texts

            gcs.conn.waypoint_request_list_send()  # MAVProxy's `wp list`
            count = gcs.recv("MISSION_COUNT")
            assert (count.count, count.mission_type, count.target_system) == (0, 0, 255)
            for kind in (mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY):  # `fence list`, `rally list`
                gcs.conn.mav.mission_request_list_send(1, 1, kind)
                count = gcs.recv("MISSION_COUNT")
                assert (count.count, count.mission_type) == (0, kind)
            gcs.conn.mav.mission_count_send(1, 1, 0, 0)  # an empty upload: done at once
            assert gcs.recv("MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
            gcs.conn.waypoint_clear_all_send()
            assert gcs.recv("MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
            gcs.conn.mav.mission_count_send(1, 1, 3, 0)  # a real one: refused with a reason, not left hanging
            assert gcs.recv("MISSION_ACK").type == mavlink.MAV_MISSION_UNSUPPORTED
            assert "flies no missions" in gcs.text_matching("Mission upload")
            gcs.conn.mav.mission_request_int_send(1, 1, 0, 0)
            assert gcs.recv("MISSION_ACK").type == mavlink.MAV_MISSION_INVALID_SEQUENCE
        finally:
            gcs.close()


def _ping_answered(sock: socket.socket, port: int) -> bool:
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    for _ in range(3):
        sock.sendto(mav.ping_encode(1234, 1, 0, 0).pack(mav), ("127.0.0.1", port))
        sock.settimeout(0.5)
        try:
            while True:
                data, _ = sock.recvfrom(65535)
                for msg in mavlink.MAVLink(None).parse_buffer(data) or []:
                    if msg.get_type() == "PING" and msg.time_usec == 1234:
                        return True
        except TimeoutError:
            continue
    return False


@pytest.mark.parametrize("bind", ["127.0.0.1", "0.0.0.0"])
def test_other_hosts_are_answered_only_when_the_bind_address_says_so(bind: str) -> None:
    instance = 206 if bind == "127.0.0.1" else 207
    args = ["--instance", str(instance), "--lockstep", "--no-gcs"] + (["--bind", bind] if bind != "127.0.0.1" else [])
    with BridgeProcess(args) as bridge, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as elsewhere:
        elsewhere.bind(("127.0.0.2", 0))  # another address than the bridge's own: a host elsewhere
        answered = _ping_answered(elsewhere, 14580 + instance)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as local:
            local.bind(("127.0.0.1", 0))
            assert _ping_answered(local, 14580 + instance)  # this machine: always
    warned = any("warning: bound to 0.0.0.0" in line for line in bridge.output)
    assert answered == warned == (bind == "0.0.0.0"), bridge.output


@pytest.mark.parametrize(("args", "said"), [(["--bind", "example.org"], "expected an IPv4 address"),
                                            (["--gcs-port", "0"], "must be a UDP port 1..65535")])
def test_bad_gcs_port_or_bind_address(args: list[str], said: str) -> None:
    bad = subprocess.run([sys.executable, "-m", "sim_bridge", *args], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and said in bad.stderr and "Traceback" not in bad.stderr


def _hold(c: LockstepClient, tick: Tick, seconds: float) -> Tick:
    return c.fly(tick, seconds, c.answer_hold, RATE_HZ)


def _climb_to(c: LockstepClient, tick: Tick, up_m: float, timeout_s: float = 20.0) -> Tick:
    """Until at rest in Hold, near a takeoff's altitude: the navigator calls the takeoff reached
    NAV_MC_ALT_RAD (0.8 m) below it and Hold stops where the climb's braking ends (real SIH from the ground:
    0.2-0.35 m short; the bridge's 0.15 m short, and 0.06 m over from 2.35 m up, where SIH was not flown;
    ``sim_bridge/px4_takeoff.py``)."""
    return c.until_at_rest_in_hold(tick, RATE_HZ, above_m=up_m - 0.45, below_m=up_m + 0.15, timeout_s=timeout_s)


def test_px4_takeoff_reads_param7_as_amsl_says_its_default_and_never_descends() -> None:
    with BridgeProcess(["--instance", "208", "--lockstep", "--no-gcs"]):
        c = LockstepClient(208)
        try:
            assert c.attach(RATE_HZ) == ACCEPTED
            tick = c.next_tick()
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
            assert c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan) == ACCEPTED  # QGC: NaN
            tick = _climb_to(c, tick, 2.5)  # MIS_TAKEOFF_ALT above where it was
            assert "Using default takeoff altitude: 2.5 m" in c.statustext
            assert c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, HOME_AMSL_M + 5.0) == ACCEPTED
            tick = _climb_to(c, tick, 5.0)  # AMSL 493 m: 5 m above home
            assert c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0) == ACCEPTED  # MAVProxy `takeoff 5`
            before = -tick.position_ned[2]
            tick = _hold(c, tick, 3.0)
            assert abs(-tick.position_ned[2] - before) < 0.1  # 5 m AMSL is below it: it stays, and says so
            assert c.statustext[-1] == "Already higher than takeoff altitude"
        finally:
            c.close()


def test_px4_return_climbs_flies_home_and_lands_in_auto_rtl_then_disarms() -> None:
    with BridgeProcess(["--instance", "209", "--lockstep", "--no-gcs"]):
        c = LockstepClient(209)
        try:
            tick = c.takeoff(RATE_HZ)
            away = lambda t: c.answer_position(t, 6.0, 0.0, -2.5)  # noqa: E731 - 6 m north
            tick = c.fly(tick, 1.2, away, RATE_HZ)
            assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == ACCEPTED
            tick = c.fly(tick, 12.0, away, RATE_HZ)
            distance = math.hypot(tick.position_ned[0], tick.position_ned[1])
            assert 5.8 < distance < 6.2
            assert c.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == ACCEPTED
            tick = c.fly_until_mode(tick, RTL, c.answer_hold, RATE_HZ)  # PX4's next 1 Hz HEARTBEAT
            track, modes = [], set()
            for _ in range(round(60 * RATE_HZ)):
                c.answer_hold(tick)
                tick = c.next_tick()
                track.append((math.hypot(tick.position_ned[0], tick.position_ned[1]), -tick.position_ned[2]))
                if not c.armed():
                    break
                modes.add(c.mode())
            # 6 m from home is inside NAV_ACC_RAD (10 m): the return altitude is twice the distance, 12 m
            assert "RTL: start return at 500 m (12 m above destination)" in c.statustext
            assert not c.armed() and modes == {RTL}  # never AUTO.LAND: PX4 lands inside Return
            # disarmed, back in the user's last mode that can arm (Return cannot): as real PX4 sat after a flight
            assert c.mode() == OFFBOARD
            top = max(range(len(track)), key=lambda i: track[i][1])
            assert track[top][1] == pytest.approx(2.0 * distance, abs=0.3)
            assert track[top][0] > 5.0  # climbed where it was before it flew home
            assert track[-1][0] < 0.5 and track[-1][1] < 0.05  # landed on home
            assert "RTL: land at destination" in c.statustext
        finally:
            c.close()


def test_statustext_longer_than_one_message_comes_in_chunks() -> None:
    from sim_bridge.telemetry import statustext_messages

    text = "RTL: start return at 500 m (12 m above destination)"
    chunks = statustext_messages(6, text, 7)
    assert len(chunks) == 2 and {m.id for m in chunks} == {7} and [m.chunk_seq for m in chunks] == [0, 1]
    assert "".join(m.text for m in chunks) == text
    (short,) = statustext_messages(6, "RTL: land at destination", 8)
    assert short.id == 0
    exact = statustext_messages(2, "x" * 100, 9)  # the last chunk full: an empty one says it was the last
    assert [len(m.text) for m in exact] == [50, 50, 0]
