"""Field mode end to end, both personalities: how the node runs on a real vehicle.

A pilot script (``field_pilot.py``, pymavlink on the GCS link) takes off and holds; the node
(``rasmc-offboard fly`` without ``--auto``, a subprocess on the API link) must send nothing the
autopilot would obey until the pilot selects the node's mode, then fly the scenario relative to
where and how the vehicle was pointing, bring it to rest and hand back; or stop at once when the
pilot takes over. The evidence is what went on the wire (the node's .tlog), the modes the vehicle
showed and who asked for them (the bridge's events), and the node's flight log.

Instances 127-135, clear of the other suites (instance N shares a port with N +- 40).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from field_pilot import Pilot
from pymavlink import mavutil

from rasmc_offboard.core import modes
from rasmc_offboard.onboard import exit_codes
from rasmc_offboard.onboard.flight_log import read_flight_log
from sim_bridge.launcher import BridgeProcess

HEADING = 0.6  # the vehicle's heading at takeover; the node's scenario asks for yaw 0 relative to it
TAKEOFF_M = 2.5


def scenario_file(tmp_path: Path, name: str, yaw: float, duration_s: float = 6.0) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"""name: {name}
plant: f450
duration_s: {duration_s}
trajectory: {{kind: hover, center_m: [0.0, 0.0, 2.5], yaw_rad: 0.0}}
initial: {{position_m: [0.0, 0.0, 2.5], yaw_rad: {yaw}}}
phases:
  - {{name: hold, start_s: 2.0, end_s: {duration_s}}}
""")
    return path


@contextmanager
def bench(tmp_path: Path, instance: int, autopilot: str) -> Iterator[tuple[Pilot, Path]]:
    """A lockstep bridge (its vehicle pointing at HEADING) and a pilot on its GCS link."""
    status = tmp_path / "status.json"
    args = ["--instance", str(instance), "--lockstep", "--lockstep-timeout", "2", "--plant", "f450",
            "--autopilot", autopilot, "--scenario", str(scenario_file(tmp_path, "vehicle", HEADING)),
            "--status-json", str(status)]
    if autopilot == "ardupilot":
        args += ["--param", "GUID_OPTIONS=8"]
    with BridgeProcess(args):
        pilot = Pilot(instance, autopilot)
        try:
            yield pilot, status
        finally:
            pilot.close()


def start_node(tmp_path: Path, instance: int, autopilot: str, duration_s: float = 6.0) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect", f"udpin://127.0.0.1:{14540 + instance}",
         "--autopilot", autopilot, "--config", "f450", "--scenario",
         str(scenario_file(tmp_path, "node", 0.0, duration_s)), "--log-dir", str(tmp_path / "logs")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def finish(node: subprocess.Popen[str], timeout_s: float = 60.0) -> str:
    try:
        out, _ = node.communicate(timeout=timeout_s)
    finally:
        if node.poll() is None:
            node.kill()
    return out


def attitude_setpoints(tmp_path: Path) -> list[int]:
    """time_boot_ms of every SET_ATTITUDE_TARGET the node sent (its .tlog holds both directions)."""
    tlog = next((tmp_path / "logs").glob("*.tlog"))
    conn = mavutil.mavlink_connection(str(tlog), dialect="common")
    stamps = []
    while (msg := conn.recv_match(type="SET_ATTITUDE_TARGET")) is not None:
        if msg.get_srcComponent() == 191:
            stamps.append(msg.time_boot_ms)
    return stamps


def flight_log(tmp_path: Path):
    return read_flight_log(next((tmp_path / "logs").glob("*.jsonl")))


def events(log, name: str) -> list[dict]:
    return [e for e in log.events if e.get("event") == name]


@pytest.mark.parametrize(("autopilot", "instance"), [("px4", 127), ("ardupilot", 128)])
def test_field_mode_waits_takes_over_flies_relative_and_hands_back(tmp_path: Path, autopilot: str,
                                                                    instance: int) -> None:
    node_mode, hold = modes.offboard_mode(autopilot), modes.hold_mode(autopilot)
    with bench(tmp_path, instance, autopilot) as (pilot, status):
        node = start_node(tmp_path, instance, autopilot)
        held = pilot.take_off_and_hold(TAKEOFF_M)
        samples = pilot.track(3.0)  # the pilot's hold, with the node connected and waiting
        drift = max(abs(s.north - held.north) + abs(s.east - held.east) + abs(s.down - held.down) for s in samples)
        pilot.select(node_mode)
        takeover_s = pilot.t_s
        pilot.until(lambda: pilot.mode == hold, "the node's hand-back")
        out = finish(node)
        assert node.returncode == 0, out
    assert drift < 0.05, "the vehicle moved while the pilot held it"
    sent = attitude_setpoints(tmp_path)
    before = [t for t in sent if t / 1000.0 < takeover_s - 1.0]
    if autopilot == "ardupilot":
        assert before == [], "ArduCopter obeys attitude setpoints in GUIDED: none may go out before GUIDED_NOGPS"
    else:
        assert len(before) > 50, "PX4 needs a fresh stream (proof of life) before it enters OFFBOARD"
    log = flight_log(tmp_path)
    start = events(log, "control_start")[0]
    assert start["position"][2] == pytest.approx(-held.down, abs=0.15)  # relative to where control began
    rows = [r for r in log.steps if not r["stopping"]]
    assert max(abs(r["cmd"][2] - HEADING) for r in rows) < 0.05  # ... and to how it was pointing
    assert max(abs(r["state"][2] - r["ref"][2]) for r in rows) < 0.15
    assert events(log, "finish")[0]["reason"] == "done"
    assert events(log, "handed_back")[0]["mode"] == hold
    bridge = json.loads(status.read_text())
    assert any(f"mode {hold} (commanded)" in e for e in bridge["events"])
    assert bridge["vehicle"]["armed"] and not bridge["vehicle"]["crashed"]


@pytest.mark.parametrize(("autopilot", "instance"), [("px4", 129), ("ardupilot", 130)])
def test_pilot_override_stops_the_stream_and_the_node_lets_go(tmp_path: Path, autopilot: str, instance: int) -> None:
    node_mode = modes.offboard_mode(autopilot)
    takeback = "POSCTL" if autopilot == "px4" else "LOITER"
    with bench(tmp_path, instance, autopilot) as (pilot, status):
        node = start_node(tmp_path, instance, autopilot, duration_s=30.0)
        pilot.take_off_and_hold(TAKEOFF_M)
        pilot.select(node_mode)
        pilot.wait_sim(3.0)
        pilot.select(takeback)
        out = finish(node)
        pilot.wait_sim(2.0)
        final_mode = pilot.mode
        assert node.returncode == exit_codes.OVERRIDE, out
    log = flight_log(tmp_path)
    assert events(log, "finish")[0]["reason"] == "override"
    assert events(log, "handed_back") == []  # the pilot has it: no mode change from the node
    bridge = json.loads(status.read_text())
    override_s = next(float(e.split()[0]) for e in bridge["events"] if e.endswith(f"mode {takeback} (commanded)"))
    sent = attitude_setpoints(tmp_path)
    # The node sees the change in the next HEARTBEAT: ArduPilot sends one at once, PX4 within a second
    # (its setpoints meanwhile are ignored outside OFFBOARD); then at most one more 50 Hz tick.
    heartbeat_s = 1.0 if autopilot == "px4" else 0.0
    assert max(sent) / 1000.0 <= override_s + heartbeat_s + 0.025, "setpoints after the pilot took over"
    assert final_mode == takeback
    assert bridge["vehicle"]["offboard_requests_after_override"] == 0


@pytest.mark.parametrize(("autopilot", "instance"), [("px4", 131), ("ardupilot", 132)])
def test_sigterm_while_waiting_leaves_the_pilots_mode_alone(tmp_path: Path, autopilot: str, instance: int) -> None:
    with bench(tmp_path, instance, autopilot) as (pilot, _):
        node = start_node(tmp_path, instance, autopilot)
        pilot.take_off_and_hold(TAKEOFF_M)
        held_mode = pilot.mode
        node.send_signal(signal.SIGTERM)
        out = finish(node)
        pilot.wait_sim(1.0)
        assert node.returncode == 128 + signal.SIGTERM, out
        assert pilot.mode == held_mode
    log = flight_log(tmp_path)
    assert not log.truncated and events(log, "finish")[0]["reason"] == "signal"
    assert events(log, "handed_back") == [] and events(log, "control_start") == []


@pytest.mark.parametrize(("autopilot", "instance"), [("px4", 133), ("ardupilot", 134)])
def test_sigterm_in_control_hands_back_to_hold(tmp_path: Path, autopilot: str, instance: int) -> None:
    hold = modes.hold_mode(autopilot)
    with bench(tmp_path, instance, autopilot) as (pilot, _):
        node = start_node(tmp_path, instance, autopilot, duration_s=30.0)
        pilot.take_off_and_hold(TAKEOFF_M)
        pilot.select(modes.offboard_mode(autopilot))
        pilot.wait_sim(2.0)
        node.send_signal(signal.SIGTERM)
        out = finish(node)
        assert node.returncode == 128 + signal.SIGTERM, out
        pilot.until(lambda: pilot.mode == hold, "Hold after SIGTERM")
    log = flight_log(tmp_path)
    assert events(log, "finish")[0]["reason"] == "signal"
    assert events(log, "handed_back")[0]["mode"] == hold and "summary" in {e["event"] for e in log.events}


def test_px4_in_offboard_while_disarmed_is_no_takeover_and_no_override(tmp_path: Path) -> None:
    """After a flight PX4 sits in OFFBOARD, disarmed; the next arming passes through AUTO.TAKEOFF."""
    with bench(tmp_path, 135, "px4") as (pilot, _):
        node = start_node(tmp_path, 135, "px4")
        pilot.until(lambda: pilot.position is not None, "telemetry")
        pilot.wait_sim(2.0)  # the node is waiting for the pilot, streaming proof of life
        pilot.select("OFFBOARD")  # accepted: the node's proof of life is fresh; the vehicle is disarmed
        pilot.wait_sim(1.0)
        pilot.take_off_and_hold(TAKEOFF_M)  # arm -> AUTO.TAKEOFF -> AUTO.LOITER
        pilot.wait_sim(1.0)
        still_waiting = node.poll() is None
        node.send_signal(signal.SIGTERM)
        out = finish(node)
    assert still_waiting, out
    log = flight_log(tmp_path)
    assert events(log, "not_taking_control") and events(log, "pilot_override") == []
    assert events(log, "control_start") == [] and events(log, "finish")[0]["reason"] == "signal"


def test_sigterm_during_the_auto_takeoff_hands_back_to_hold(tmp_path: Path) -> None:
    """--auto: the node armed the vehicle, so a SIGTERM while the autopilot's takeoff climbs still hands back."""
    with bench(tmp_path, 194, "px4") as (pilot, status):
        node = subprocess.Popen(
            [sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect", "udpin://127.0.0.1:14734", "--config",
             "f450", "--scenario", str(scenario_file(tmp_path, "node", 0.0)), "--auto", "--log-dir",
             str(tmp_path / "logs")], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        pilot.until(lambda: pilot.mode == "AUTO.TAKEOFF", "the node's takeoff")
        node.send_signal(signal.SIGTERM)
        out = finish(node)
        assert node.returncode == 128 + signal.SIGTERM, out
        pilot.until(lambda: pilot.mode == "AUTO.LOITER", "Hold after SIGTERM")
    log = flight_log(tmp_path)
    assert events(log, "finish")[0]["reason"] == "signal" and events(log, "control_start") == []
    assert events(log, "disarmed") == [] and events(log, "disarm_failed") == []  # never a disarm mid-takeoff
    assert events(log, "handed_back")[0]["mode"] == "AUTO.LOITER"
    bridge = json.loads(status.read_text())
    assert not bridge["vehicle"]["crashed"]  # (the takeoff may have reached Hold by itself before the request)


def test_a_silent_link_while_waiting_changes_nothing_and_the_takeover_still_works(tmp_path: Path) -> None:
    """The bridge stops (SIGSTOP) for 2 s while the node waits for the pilot: no command, no failsafe; then
    the pilot selects OFFBOARD and the node flies as usual."""
    status = tmp_path / "status.json"
    args = ["--instance", "195", "--lockstep", "--lockstep-timeout", "2", "--plant", "f450", "--scenario",
            str(scenario_file(tmp_path, "vehicle", HEADING)), "--status-json", str(status)]
    with BridgeProcess(args) as bridge:
        pilot = Pilot(195, "px4")
        try:
            node = start_node(tmp_path, 195, "px4")
            pilot.take_off_and_hold(TAKEOFF_M)
            assert bridge.proc is not None
            bridge.proc.send_signal(signal.SIGSTOP)
            time.sleep(2.0)
            bridge.proc.send_signal(signal.SIGCONT)
            still_waiting = node.poll() is None
            pilot.select("OFFBOARD")
            pilot.until(lambda: pilot.mode == "AUTO.LOITER", "the node's hand-back")
            out = finish(node)
        finally:
            pilot.close()
    assert still_waiting and node.returncode == 0, out
    log = flight_log(tmp_path)
    assert events(log, "failsafe") == [] and events(log, "finish")[0]["reason"] == "done"
    assert len(events(log, "handed_back")) == 1  # the node commanded one mode in the whole flight: the Hold
