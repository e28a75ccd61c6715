"""The node flying the bridge end to end over real MAVLink on 127.0.0.1 (lockstep keeps it fast).

Each test uses its own SITL instance number, so ports never collide under pytest-xdist. Instance N
uses UDP 14540+N, 14580+N and 18570+N, so two instances 40 apart would share a port: every test in
this suite takes its instance from 1-39 (0, the default, is left to a SITL the developer runs).
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.lab.experiment import prepare, simulate
from rasmc_offboard.lab.sitl import SitlOptions, affinity_restored, one_core, run_sitl
from rasmc_offboard.onboard import exit_codes
from rasmc_offboard.onboard.flight_log import FlightLogError, read_flight_log
from rasmc_offboard.onboard.node import LOCKSTEP_MONITOR_HZ
from sim_bridge.launcher import BridgeProcess

CONFIG = "paper_tuned"


def sitl(tmp_path: Path, scenario: str, instance: int, expect: int = exit_codes.DONE, **kw) -> dict:
    result, code = run_sitl(SitlOptions(scenario=scenario, config=CONFIG, instance=instance, out_dir=tmp_path, **kw))
    assert code == expect, result["outcome"]
    return result


def test_paper_helix_over_mavlink_matches_the_offline_run(tmp_path: Path) -> None:
    flown = sitl(tmp_path, "paper_helix", 20, setpoint="actuator")
    offline, _ = simulate(prepare("paper_helix", "paper", CONFIG), "rasmc")
    for name, phase in offline["phases"].items():
        over_mavlink = flown["phases"][name]["pos_err_rms_m"]
        assert over_mavlink <= phase["pos_err_rms_m"] * 1.10 + 0.005, (name, over_mavlink, phase["pos_err_rms_m"])
        assert over_mavlink >= phase["pos_err_rms_m"] * 0.90 - 0.005, (name, over_mavlink, phase["pos_err_rms_m"])
    assert flown["outcome"]["reason"] == "done"
    # disarmed, PX4 is back in the last mode chosen that can arm (LAND cannot), as real PX4 sat after a flight
    assert flown["vehicle_final"] == {"mode": "OFFBOARD", "armed": False, "landed": True, "crashed": False,
                                      "offboard_requests_after_override": 0}
    assert flown["link"]["lockstep"] and flown["link"]["nonfinite_setpoints_blocked"] == 0
    # PX4's streams the node never reads (ATTITUDE_QUATERNION, HIGHRES_IMU, ...) are cut out undecoded
    assert flown["link"]["unread_skipped"] > 0 and flown["link"]["rejected_frames"] == 0
    assert Path(flown["logs"]["tlog"]).stat().st_size > 0
    assert flown["cpu"] is None or flown["cpu"] in os.sched_getaffinity(0)
    # PX4's own takeoff and the landing are watched at the monitor rate (docs/lockstep.md), the node's mode
    # is asked for at the control rate, and no tick is lost in the switches.
    lock = flown["bridge"]["lockstep"]
    # every tick answered, but perhaps the last: the node may detach before it comes
    assert lock["timeouts"] == 0 and lock["stale_answers"] == 0 and lock["ticks"] - 1 <= lock["answered"], lock
    log = read_flight_log(flown["logs"]["flight_log"])
    timing = [e for e in log.events if e["event"] == "timing"]
    assert [e["control_hz"] for e in timing] == [200.0, LOCKSTEP_MONITOR_HZ, 200.0, LOCKSTEP_MONITOR_HZ], timing
    steps = [e for e in log.events if e["event"] in ("mission_step", "timing")]
    asked_at = steps.index(timing[2])
    assert steps[asked_at - 1]["step"] == "proof of life" and steps[asked_at + 1]["step"] == "mode OFFBOARD", steps
    sim_s = flown["bridge"]["sim_time_s"]
    (land,) = [e for e in flown["bridge"]["events"] if "mode AUTO.LAND" in e]
    landing_s = sim_s - float(land.split()[0])  # from the LAND command to the end
    asked_s = timing[2]["time_boot_ms"] / 1000.0  # arming and the proof of life: paper_helix starts on the ground
    assert landing_s > 10.0 and asked_s > 0.5, (flown["bridge"]["events"], timing)
    at_full_rate = sim_s * 200.0
    watched_s = landing_s + asked_s
    assert lock["ticks"] < at_full_rate - watched_s * (200.0 - LOCKSTEP_MONITOR_HZ) * 0.9, (lock, sim_s, watched_s)


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="CPU affinity is Linux's")
def test_lockstep_puts_node_and_every_bridge_thread_on_one_core_and_gives_the_affinity_back() -> None:
    before = os.sched_getaffinity(0)
    # A stand-in bridge with a second thread, started (as run_sitl starts it) before any pinning.
    script = ("import os, sys, threading, time\n"
              "threading.Thread(target=lambda: time.sleep(30), daemon=True).start()\n"
              "print('up', flush=True); sys.stdin.readline()\n"
              "print(sorted(sorted(os.sched_getaffinity(int(t))) for t in os.listdir('/proc/self/task')))\n")
    child = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdin is not None
        assert child.stdout.readline().strip() == "up"
        with affinity_restored():
            core = one_core(child.pid)
            assert core in before and os.sched_getaffinity(0) == {core}
            child.stdin.write("\n")
            child.stdin.flush()
            assert child.stdout.readline().strip() == f"[[{core}], [{core}]]"  # both of its threads
        assert os.sched_getaffinity(0) == before
    finally:
        child.kill()
        child.wait()


def test_attitude_setpoints_fly_through_the_autopilots_inner_loop(tmp_path: Path) -> None:
    flown = sitl(tmp_path, "pilot_override", 21, exit_codes.OVERRIDE, setpoint="attitude")
    phase = flown["phases"]["before_override"]
    assert phase["pos_err_max_m"] < 0.3
    assert not flown["vehicle_final"]["crashed"]


def test_pilot_override_is_respected(tmp_path: Path) -> None:
    flown = sitl(tmp_path, "pilot_override", 22, exit_codes.OVERRIDE)
    assert flown["pilot_override"]["detected"]
    assert flown["pilot_override"]["t_s"] == pytest.approx(6.0, abs=0.05)
    assert flown["outcome"]["reason"] == "override"
    final = flown["vehicle_final"]
    assert final["mode"] == "POSCTL" and final["armed"] and not final["crashed"]
    assert final["offboard_requests_after_override"] == 0
    events = [e["event"] for e in read_flight_log(flown["logs"]["flight_log"]).events]
    assert "pilot_override" in events and "handed_back" not in events  # the pilot has it: no mode change from us


def test_telemetry_loss_is_detected_and_the_vehicle_ends_safe(tmp_path: Path) -> None:
    flown = sitl(tmp_path, "telemetry_loss", 23, exit_codes.FAILSAFE, realtime=True)
    failsafe = flown["failsafe"]
    assert failsafe["triggered"] and "no telemetry" in failsafe["reason"]
    assert failsafe["detection_latency_s"] < 0.5
    assert failsafe["t_s"] == pytest.approx(8.0 + failsafe["detection_latency_s"], abs=0.1)
    final = flown["vehicle_final"]
    assert final["mode"] in ("AUTO.LOITER", "AUTO.LAND") and not final["crashed"]


def _fly_subprocess(instance: int, log_dir: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect", f"udpin://127.0.0.1:{14540 + instance}",
         "--config", CONFIG, "--scenario", "paper_helix", "--setpoint", "actuator", "--auto",
         "--log-dir", str(log_dir)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait_for_steps(log_dir: Path, t_min: float, timeout_s: float = 20.0) -> Path:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        logs = list(log_dir.glob("*.jsonl"))
        if logs:
            try:
                log = read_flight_log(logs[0])
            except FlightLogError:
                log = None  # created, header not written yet
            if log is not None and log.steps and log.steps[-1]["t"] >= t_min:
                return logs[0]
        time.sleep(0.05)
    raise TimeoutError(f"no flight log with steps past {t_min} s in {log_dir}")


@pytest.mark.parametrize(("sig", "instance"), [(signal.SIGTERM, 24), (signal.SIGINT, 25)])
def test_signal_mid_flight_hands_back_and_exits_cleanly(tmp_path: Path, sig: int, instance: int) -> None:
    status = tmp_path / "status.json"
    with BridgeProcess(["--instance", str(instance), "--lockstep", "--lockstep-timeout", "1.5", "--px4-version", "1.13",
                        "--config", f"config/{CONFIG}.yaml", "--scenario", "paper_helix",
                        "--status-json", str(status)]):
        node = _fly_subprocess(instance, tmp_path)
        try:
            log_path = _wait_for_steps(tmp_path, 3.0)
            node.send_signal(sig)
            out, _ = node.communicate(timeout=30)
        finally:
            if node.poll() is None:
                node.kill()
        assert node.returncode == 128 + sig, out
    log = read_flight_log(log_path)
    assert not log.truncated
    events = {e["event"]: e for e in log.events}
    assert events["finish"]["reason"] == "signal"
    assert events["handed_back"]["mode"] == "AUTO.LOITER"
    assert "summary" in events
    assert json.loads(status.read_text())["vehicle"]["mode"] == "AUTO.LOITER"


def test_a_flight_log_cut_by_sigkill_still_reads(tmp_path: Path) -> None:
    with BridgeProcess(["--instance", "26", "--lockstep", "--lockstep-timeout", "1.5", "--px4-version", "1.13",
                        "--config", f"config/{CONFIG}.yaml", "--scenario", "paper_helix"]):
        node = _fly_subprocess(26, tmp_path)
        try:
            log_path = _wait_for_steps(tmp_path, 2.0)
            os.kill(node.pid, signal.SIGKILL)
            node.wait(10)
        finally:
            if node.poll() is None:
                node.kill()
    log = read_flight_log(log_path)
    assert log.steps and log.steps[-1]["t"] >= 2.0
    report = subprocess.run([sys.executable, "-m", "rasmc_offboard.cli", "report", str(log_path), "--out",
                             str(tmp_path / "report")], capture_output=True, text=True, timeout=120)
    assert report.returncode == 0, report.stderr
    data = json.loads((tmp_path / "report" / "report.json").read_text())
    assert data["steps"] == len(log.steps) and data["phases"]["nominal"]["pos_err_rms_m"] is not None


def _hostile_sender(port: int, stop: threading.Event, sent: list[int]) -> None:
    """Garbage, a bad CRC, and well-formed telemetry from a foreign system, at the node's port."""
    foreign = mavlink.MAVLink(None, srcSystem=42, srcComponent=1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = __import__("random").Random(5)
    try:
        while not stop.is_set():
            attitude = foreign.attitude_encode(1000, 3.0, -3.0, 1.0, 50.0, 50.0, 50.0).pack(foreign)
            bad_crc = bytearray(attitude)
            bad_crc[-1] ^= 0xFF
            for datagram in (bytes(rng.getrandbits(8) for _ in range(40)), bytes(bad_crc), attitude, attitude[:7]):
                sock.sendto(datagram, ("127.0.0.1", port))
                sent[0] += 1
            time.sleep(0.002)
    finally:
        sock.close()


def test_hostile_datagrams_and_foreign_telemetry_change_nothing(tmp_path: Path) -> None:
    clean = sitl(tmp_path / "clean", "pilot_override", 27, exit_codes.OVERRIDE)
    stop, sent = threading.Event(), [0]
    sender = threading.Thread(target=_hostile_sender, args=(14540 + 28, stop, sent), daemon=True)
    sender.start()
    try:
        attacked = sitl(tmp_path / "attacked", "pilot_override", 28, exit_codes.OVERRIDE)
    finally:
        stop.set()
        sender.join(5)
    assert sent[0] > 100
    assert attacked["link"]["rejected_frames"] > 0 and attacked["link"]["foreign_dropped"] > 0
    for name, phase in clean["phases"].items():
        assert attacked["phases"][name]["pos_err_rms_m"] == pytest.approx(phase["pos_err_rms_m"], rel=1e-9, abs=1e-12)
    assert attacked["vehicle_final"] == clean["vehicle_final"]


def _profile(tmp_path: Path, safety_yaml: str) -> str:
    path = tmp_path / "profile.yaml"
    path.write_text(f"base: {CONFIG}\nname: guarded\nsafety:\n{safety_yaml}")
    return str(path)


def _scenario(tmp_path: Path, trajectory_yaml: str) -> str:
    path = tmp_path / "scenario.yaml"
    path.write_text("name: guard\nplant: paper\nduration_s: 14\ninitial: {position_m: [0, 0, 0]}\n"
                    f"trajectory:\n{trajectory_yaml}")
    return str(path)


def test_leaving_the_geofence_hands_back_to_hold(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, "  kind: waypoints\n  waypoints:\n"
                                   "    - {t_s: 0, position_m: [0, 0, 2]}\n    - {t_s: 4, position_m: [0, 0, 2]}\n"
                                   "    - {t_s: 10, position_m: [12, 0, 2]}\n")
    result, code = run_sitl(SitlOptions(scenario=scenario, config=_profile(tmp_path, "  geofence: {radius_m: 5.0}\n"),
                                        instance=29, out_dir=tmp_path))
    assert code == exit_codes.FAILSAFE
    assert result["failsafe"]["triggered"] and result["failsafe"]["reason"].startswith("geofence")
    assert 4.0 < result["failsafe"]["t_s"] < 10.0
    assert result["vehicle_final"]["mode"] == "AUTO.LOITER" and not result["vehicle_final"]["crashed"]


def test_sustained_tracking_error_hands_back_to_hold(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, "  kind: step\n  center_m: [0, 0, 2]\n  step_m: [3, 0, 0]\n  step_time_s: 6\n")
    profile = _profile(tmp_path, "  tracking_error_max_m: 0.5\n  tracking_error_time_s: 0.3\n")
    result, code = run_sitl(SitlOptions(scenario=scenario, config=profile, instance=19, out_dir=tmp_path))
    assert code == exit_codes.FAILSAFE
    assert result["failsafe"]["triggered"] and result["failsafe"]["reason"].startswith("tracking error")
    assert 6.3 <= result["failsafe"]["t_s"] < 7.0
    assert result["vehicle_final"]["mode"] == "AUTO.LOITER"


def test_two_flights_started_together_into_one_directory_keep_separate_logs(tmp_path: Path) -> None:
    """Log names carry the second they were made in; two ``sitl`` runs side by side once wrote one file."""
    scenario = tmp_path / "short.yaml"
    scenario.write_text("name: short\nplant: paper\nduration_s: 3\ninitial: {position_m: [0, 0, 2]}\n"
                        "trajectory: {kind: hover, center_m: [0, 0, 2]}\n")
    runs = [subprocess.Popen([sys.executable, "-m", "rasmc_offboard.cli", "sitl", "--scenario", str(scenario),
                              "--config", CONFIG, "--controller", controller, "--instance", str(instance),
                              "--out", str(tmp_path), "-q", "--json", str(tmp_path / f"{controller}.json")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for controller, instance in (("lqr", 14), ("pid", 15))]
    for run in runs:
        out, err = run.communicate(timeout=120)
        assert run.returncode == exit_codes.DONE, err
        # the summary line's latencies to the microsecond (they were printed as raw floats)
        assert re.search(r"latency p50 \d+\.\d{3} ms p99 \d+\.\d{3} ms; outcome done;", out), out
    logs = sorted((tmp_path / "logs").glob("*.jsonl"))
    assert len(logs) == 2
    controllers = sorted(read_flight_log(log).header["controller"] for log in logs)
    assert controllers == ["lqr", "pid"]
    for controller in ("lqr", "pid"):
        summary = json.loads((tmp_path / f"{controller}.json").read_text())
        assert summary["controller"] == read_flight_log(summary["log"]).header["controller"] == controller


def test_two_lockstep_runs_fly_the_same_flight_to_the_disarm(tmp_path: Path) -> None:
    """Every control step and every event the same, the hand-back's included (its LAND, the touchdown, the
    disarm): its waits move on ticks in lockstep (``wait_clock.py``). When they polled the wall clock
    every 10 ms, two runs of motor_loss_30 logged the disarm 0.1 s apart, and paper_helix's LAND showed a
    second apart."""
    scenario = tmp_path / "short.yaml"
    scenario.write_text("name: short\nplant: paper\nduration_s: 3\ninitial: {position_m: [0, 0, 2]}\n"
                        "trajectory: {kind: hover, center_m: [0, 0, 2]}\n")
    logs = []
    for run, instance in (("a", 30), ("b", 31)):
        flown = sitl(tmp_path / run, str(scenario), instance)
        logs.append(read_flight_log(flown["logs"]["flight_log"]))
    steps = [[{k: v for k, v in step.items() if k != "link"} for step in log.steps] for log in logs]
    events = [[(e["event"], e.get("t"), e.get("mode")) for e in log.events if e["event"] != "summary"]
              for log in logs]
    assert steps[0] == steps[1]
    assert events[0] == events[1]
    shown = [name for name, _, _ in events[0]]
    assert {"handed_back", "landed", "disarmed"} <= set(shown), shown
