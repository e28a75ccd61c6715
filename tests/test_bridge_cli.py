"""The command line: clear errors for bad input, clean stops on signals, link faults from a scenario."""

from __future__ import annotations

import itertools
import json
import signal
import socket
import subprocess
import sys
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient

RATE_HZ = 50.0


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "sim_bridge", *args], capture_output=True, text=True, timeout=60)


def test_bad_input_is_a_clear_error() -> None:
    bad = run_cli("--instance", "10", "--scenario", "no_such_scenario")
    assert bad.returncode == 2 and "no such scenario 'no_such_scenario'" in bad.stderr
    assert "Traceback" not in bad.stderr
    assert run_cli("--speed", "-1").returncode == 2
    assert run_cli("--lockstep", "--speed", "2").returncode == 2  # one clock at a time
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as squatter:
        squatter.bind(("127.0.0.1", 14580 + 11))
        busy = run_cli("--instance", "11", "--no-gcs")
    assert busy.returncode == 2 and "cannot bind UDP 127.0.0.1:14591" in busy.stderr


def test_sigint_stops_cleanly(tmp_path: Path) -> None:
    status = tmp_path / "status.json"
    bridge = BridgeProcess(["--instance", "12", "--no-gcs", "--status-json", str(status)]).start()
    try:
        bridge.proc.send_signal(signal.SIGINT)  # type: ignore[union-attr]
        code = bridge.proc.wait(timeout=10)  # type: ignore[union-attr]
    finally:
        bridge.stop()
    assert code == 0 and bridge.summary.startswith("rasmc-sim-bridge: sim")
    vehicle = json.loads(status.read_text())["vehicle"]
    assert vehicle == {**vehicle, "mode": "AUTO.LOITER", "armed": False, "landed": True, "crashed": False}


def test_link_faults_from_the_scenario(tmp_path: Path) -> None:
    scenario = tmp_path / "link.yaml"
    scenario.write_text("name: link\nduration_s: 30\ntrajectory: {kind: hover}\ninitial: {yaw_rad: 1.5707963}\n"
                        "link:\n  telemetry_dropouts: [{start_s: 0.5, end_s: 1.0}]\n  latency_ms: 20\n"
                        "  jitter_ms: 10\n  packet_loss: 0.05\n")
    status = tmp_path / "status.json"
    args = ["--instance", "13", "--lockstep", "--no-gcs", "--scenario", str(scenario), "--status-json", str(status)]
    with BridgeProcess(args):
        c = LockstepClient(13)
        try:
            tick = c.takeoff(RATE_HZ)
            tick = c.fly(tick, 1.2, c.answer_hold, RATE_HZ)
            tick = c.next_tick()
            assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == 0  # scenario time 0
            entered = tick.time_boot_ms
            times = []
            while tick.time_boot_ms < entered + 3000:
                c.answer_hold(tick)
                tick = c.next_tick()
                times.append(tick.time_boot_ms)
        finally:
            c.close()
    gaps = [b - a for a, b in itertools.pairwise(times)]
    assert max(gaps) >= 500  # the dropout window: no ticks, and the bridge did not wait for any
    assert sum(1 for g in gaps if g > 20) >= 3  # and packet loss here and there
    data = json.loads(status.read_text())
    assert data["frames"]["dropped_by_link_faults"] > 0 and data["lockstep"]["timeouts"] == 0
