"""``--backend mavsdk``: the node flying through MAVSDK's plugins (real MAVSDK, real UDP on 127.0.0.1).

Against the bridge, in real time (MAVSDK cannot take part in lockstep): an ``--auto`` flight to the
scenario's height and back, a pilot override, the refusals; and against a minimal autopilot made of
pymavlink, MAVSDK's 20 Hz re-send of the last setpoint ended by the guard when the node goes silent
in OFFBOARD; a fault plan through MAVSDK's Failure plugin. Instances 260-265 (no other test shares their ports).
"""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

pytest.importorskip("mavsdk")

from rasmc_offboard.core import modes
from rasmc_offboard.lab.sitl import SitlOptions, run_sitl
from rasmc_offboard.onboard import exit_codes
from rasmc_offboard.onboard.flight_log import read_flight_log
from rasmc_offboard.onboard.mavsdk_link import RESEND_GUARD_S, MavsdkLink, mav_result, mavsdk_url
from sim_bridge.launcher import BridgeProcess

SHORT_HOVER = """
name: short_hover
description: hold 8 s at 2.5 m
plant: f450
duration_s: 8.0
trajectory: {kind: hover, center_m: [0.0, 0.0, 2.5]}
initial: {position_m: [0.0, 0.0, 2.5]}
phases:
  - {name: hold, start_s: 3.0, end_s: 8.0}
"""


def _sitl(tmp_path: Path, scenario: str, instance: int, **kw: Any) -> tuple[dict[str, Any], int]:
    return run_sitl(SitlOptions(scenario=scenario, plant="f450", config="f450", controller="ftrasmc",
                                setpoint="attitude", instance=instance, realtime=True, backend="mavsdk",
                                out_dir=tmp_path, **kw))


def test_auto_flight_through_mavsdk_reaches_the_height_holds_it_and_lands(tmp_path: Path) -> None:
    scenario = tmp_path / "short_hover.yaml"
    scenario.write_text(SHORT_HOVER)
    flown, code = _sitl(tmp_path, str(scenario), 260)
    assert code == exit_codes.DONE, flown["outcome"]
    assert flown["link"]["backend"] == "mavsdk" and not flown["link"]["lockstep"]
    assert flown["phases"]["hold"]["pos_err_max_m"] < 0.1
    log = read_flight_log(flown["logs"]["flight_log"])
    heights = [row["state"][2] for row in log.steps]  # z, up
    assert min(heights[len(heights) // 2:]) > 2.0  # flown at the scenario's height, not on the ground
    modes_seen = [e["to"] for e in log.events if e["event"] == "mode"]
    assert "AUTO.TAKEOFF" in modes_seen and "OFFBOARD" in modes_seen and "AUTO.LAND" in modes_seen
    assert not any(m.startswith("UNKNOWN") for m in modes_seen)  # no HEARTBEAT made up before MAVSDK knew
    # disarmed, PX4 is back in the last mode chosen that can arm (LAND cannot), as real PX4 sat after a flight
    assert flown["vehicle_final"] == {"mode": "OFFBOARD", "armed": False, "landed": True, "crashed": False,
                                      "offboard_requests_after_override": 0}
    assert flown["link"]["mavsdk_resend_stops"] == 0 and flown["link"]["untranslated"] == 0
    wire = flown["bridge"]["setpoint_response_ms"]  # measured on the bridge's side of the wire
    assert wire["n"] > 100 and wire["p50"] is not None


def test_pilot_override_through_mavsdk_is_respected(tmp_path: Path) -> None:
    flown, code = _sitl(tmp_path, "pilot_override", 261)
    assert code == exit_codes.OVERRIDE, flown["outcome"]
    assert flown["pilot_override"]["detected"]
    assert flown["pilot_override"]["t_s"] == pytest.approx(6.0, abs=0.3)  # heartbeats reach MAVSDK at 1 Hz or so
    final = flown["vehicle_final"]
    assert final["mode"] == "POSCTL" and final["armed"] and not final["crashed"]
    assert final["offboard_requests_after_override"] == 0


@pytest.mark.parametrize(("extra", "says"), [
    (["--autopilot", "ardupilot"], "flies PX4 only"),
    (["--setpoint", "actuator"], "use --setpoint attitude or rates"),
])
def test_what_mavsdk_cannot_fly_is_refused_with_what_can(tmp_path: Path, extra: list[str], says: str) -> None:
    run = subprocess.run([sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect", "udpin://127.0.0.1:14802",
                          "--config", "f450", "--backend", "mavsdk", "--log-dir", str(tmp_path), "-q", *extra],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stderr
    assert says in run.stderr and "Traceback" not in run.stderr


def test_results_and_urls_in_mavlinks_terms() -> None:
    assert mav_result("SUCCESS") == mavlink.MAV_RESULT_ACCEPTED
    assert mav_result("COMMAND_DENIED_NOT_LANDED") == mavlink.MAV_RESULT_DENIED
    assert mav_result("NO_SETPOINT_SET") == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert mav_result("TIMEOUT") is None  # no answer: the node's own retry and timeout apply
    assert mavsdk_url("tcp://127.0.0.1:5760") == "tcpout://127.0.0.1:5760"
    assert mavsdk_url("udpin://0.0.0.0:14540") == "udpin://0.0.0.0:14540"
    assert mavsdk_url("serial:///dev/ttyAMA0:921600") == "serial:///dev/ttyAMA0:921600"


class FakePx4:
    """Heartbeats in a chosen mode, ATTITUDE, ACKs; counts SET_ATTITUDE_TARGETs and DO_SET_MODEs."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
        self.custom_mode = modes.PX4_MODES["OFFBOARD"]
        self.setpoint_times: list[float] = []
        self.modes_asked: list[int] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)

    def run(self) -> None:
        last, t0 = 0.0, time.monotonic()
        while not self.stop.is_set():
            now = time.monotonic()
            if now - last > 0.2:
                self.conn.mav.heartbeat_send(2, 12, 1 | 128, self.custom_mode, 4)
                self.conn.mav.attitude_send(int((now - t0) * 1000), 0, 0, 0, 0, 0, 0)
                last = now
            msg = self.conn.recv_match(blocking=True, timeout=0.02)
            if msg is None:
                continue
            if msg.get_type() == "SET_ATTITUDE_TARGET":
                self.setpoint_times.append(time.monotonic())
            elif msg.get_type() == "COMMAND_LONG":
                self.conn.mav.command_ack_send(msg.command, 0)
                if msg.command == mavlink.MAV_CMD_DO_SET_MODE:
                    self.custom_mode = int(msg.param2) << 16 | int(msg.param3) << 24
                    self.modes_asked.append(self.custom_mode)

    def count(self, since: float, until: float) -> int:
        return sum(since <= t < until for t in self.setpoint_times)


def test_a_node_silent_in_offboard_is_not_hidden_by_mavsdks_resend() -> None:
    """MAVSDK re-sends the last setpoint at 20 Hz in OFFBOARD however long the node is silent; the
    guard thread must end that (Offboard stop: Hold) even while the event loop itself is stalled."""
    fake = FakePx4(14540 + 262)
    fake.thread.start()

    async def fly() -> tuple[float, float, int]:
        link = await MavsdkLink.open(f"udpin://127.0.0.1:{14540 + 262}")
        try:
            while link.stats.frames_in < 3 or not link._plugins:
                await asyncio.sleep(0.05)
            for _ in range(10):  # the node streams, then stalls
                link.send(link.mav.set_attitude_target_encode(0, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5))
                await asyncio.sleep(0.02)
            silent_from = time.monotonic()
            time.sleep(RESEND_GUARD_S + 1.5)  # the loop itself is stuck: only a thread can act
            await asyncio.sleep(1.0)
            return silent_from, time.monotonic(), link.stats.resend_stops
        finally:
            await link.close()

    try:
        silent_from, end, stops = asyncio.run(fly())
    finally:
        fake.stop.set()
        fake.thread.join(2.0)
    assert fake.count(silent_from, silent_from + RESEND_GUARD_S - 0.1) >= 5  # MAVSDK's re-send, unasked
    assert stops == 1
    assert modes.PX4_MODES["AUTO.LOITER"] in fake.modes_asked  # Offboard stop asks for Hold
    assert fake.count(silent_from + RESEND_GUARD_S + 0.5, end) == 0  # and the stream ended


def test_a_cut_link_ends_the_flight_and_the_process_exits(tmp_path: Path) -> None:
    """The node's watchdog trips while MAVSDK still has the Hold request out; the process must then
    exit (3, failsafe), not hang on a MAVSDK call that can no longer be answered."""
    from tests_real_sitl.flight import LinkCutter

    scenario = tmp_path / "short_hover.yaml"
    scenario.write_text(SHORT_HOVER.replace("duration_s: 8.0", "duration_s: 30.0").replace("end_s: 8.0", "end_s: 30.0"))
    bridge = BridgeProcess(["--plant", "f450", "--scenario", str(scenario), "--instance", "263"]).start()
    relay = LinkCutter("udp", 14540 + 263, 14540 + 264)
    node = subprocess.Popen([sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect",
                             f"udpin://127.0.0.1:{14540 + 264}", "--config", "f450", "--scenario", str(scenario),
                             "--controller", "lqr", "--backend", "mavsdk", "--auto", "--log-dir", str(tmp_path), "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not any(
                e.get("event") == "control_start" for log in tmp_path.glob("*.jsonl")
                for e in read_flight_log(str(log)).events):
            time.sleep(0.2)
        time.sleep(1.0)
        relay.cut = True
        assert node.wait(timeout=20.0) == exit_codes.FAILSAFE
    finally:
        if node.poll() is None:
            node.kill()
        relay.close()
        bridge.stop()
    events = [e["event"] for e in read_flight_log(str(next(tmp_path.glob("*.jsonl")))).events]
    assert "failsafe" in events and "summary" in events


def test_a_fault_plan_goes_through_mavsdks_failure_plugin(tmp_path: Path) -> None:
    """``--fault-plan`` with ``--backend mavsdk``: PX4's motor failure injected and cleared through
    MAVSDK's Failure plugin (unit SYSTEM_MOTOR, type WRONG, motor 2), each answer logged; the bridge saw
    one injection and no motor is left faulted. Instance 265 (and its partners 225, 305: no test's)."""
    scenario = tmp_path / "hold.yaml"
    scenario.write_text("name: hold\nplant: f450\nduration_s: 9.0\n"
                        "trajectory: {kind: hover, center_m: [0.0, 0.0, 2.5]}\n"
                        "initial: {position_m: [0.0, 0.0, 2.5]}\n")
    plan = tmp_path / "plan.yaml"
    plan.write_text("min_altitude_m: 1.5\nabort_error_m: 1.0\n"
                    "events: [{t_s: 3.0, kind: motor_wrong, motor: 2, end_s: 3.4}]\n")
    status = tmp_path / "status.json"
    with BridgeProcess(["--plant", "f450", "--scenario", str(scenario), "--instance", "265", "--no-gcs",
                        "--param", "SYS_FAILURE_EN=1", "--status-json", str(status)]):
        node = subprocess.run(
            [sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect", f"udpin://127.0.0.1:{14540 + 265}",
             "--backend", "mavsdk", "--config", "f450", "--scenario", str(scenario), "--controller", "ftrasmc",
             "--setpoint", "attitude", "--auto", "-q", "--log-dir", str(tmp_path / "logs"),
             "--fault-plan", str(plan), "--allow-fault-injection"], capture_output=True, text=True, timeout=100)
    assert node.returncode == exit_codes.DONE, node.stderr[-2000:]
    (log_path,) = (tmp_path / "logs").glob("*.jsonl")
    log = read_flight_log(log_path)
    events = lambda name: [e for e in log.events if e["event"] == name]  # noqa: E731
    (check,) = events("fault_plan_check")
    assert check["allowed"] and check["sys_failure_en"] == 1.0  # read through MAVSDK's Param plugin
    acks = [(a["command"], a["unit"], a["type"], a["instance"], a["result"]) for a in events("fault_ack")]
    assert acks == [("InjectFailure", 101, 4, 2, "ACCEPTED"), ("ClearFailure", 101, 0, 2, "ACCEPTED")], acks
    fired, ended = events("fault_plan")[:2]
    assert (fired["what"], ended["what"]) == ("fired", "ended")
    assert fired["t"] == pytest.approx(3.0, abs=0.1) and ended["t"] == pytest.approx(3.4, abs=0.1)
    bridge = json.loads(status.read_text())
    said = [e.split(" ", 1)[1] for e in bridge["events"] if "inject failure" in e]
    assert said == ["inject failure motor 2 type 4", "inject failure motor 2 type 0"], said  # WRONG, then OK
    assert bridge["vehicle"]["motor_faults"] == {}, bridge["vehicle"]
