"""What the real autopilots taught the node (issue 10), each flown against the bridge.

Every shipped scenario flies at its intended height (the autopilot's own takeoff first), a mode
counts only when the HEARTBEAT shows it, torque setpoints are refused where they would be ignored,
the node announces itself, its hover estimate does not learn on the ground, and a flight ends at
rest. Instances 180-192, clear of the other suites (instance N shares a port with N +- 40).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.lab.sitl import SitlOptions, run_sitl
from rasmc_offboard.onboard import exit_codes
from rasmc_offboard.onboard.flight_log import read_flight_log
from sim_bridge.launcher import BridgeProcess

SCENARIOS = sorted(p.stem for p in Path("config/scenarios").glob("*.yaml"))


def events(log, name: str) -> list[dict]:
    return [e for e in log.events if e.get("event") == name]


@pytest.mark.parametrize(("scenario", "instance"), [(name, 180 + i) for i, name in enumerate(SCENARIOS)])
def test_every_shipped_scenario_flies_at_its_intended_height(tmp_path: Path, scenario: str, instance: int) -> None:
    """The vehicle starts on the ground (z = 0); the trajectory is flown at the scenario's own heights."""
    scn = load_scenario(scenario)
    config = "paper_tuned" if scn.plant == "paper" else "f450"  # the printed gains diverge under the limits
    result, _ = run_sitl(SitlOptions(scenario=scenario, config=config, instance=instance, out_dir=tmp_path,
                                     realtime=scenario == "telemetry_loss"))
    log = read_flight_log(result["logs"]["flight_log"])
    start = events(log, "control_start")[0]
    start_height = scn.initial.position_m[2]
    assert start["position"][2] == pytest.approx(start_height, abs=0.5)  # the autopilot's takeoff reached it
    assert start["origin"][2] == pytest.approx(0.0, abs=0.05)  # heights are above the ground it left
    first_event = min(scn.first_event_s(), scn.pilot_switch.t_s if scn.pilot_switch else 1e9,
                      *(d.start_s for d in scn.link.telemetry_dropouts))
    settled = max(2.0, min(p.start_s for p in scn.phases))  # after the scenario's own transient
    rows = [r for r in log.steps if settled <= r["t"] < min(first_event, scn.duration_s) and not r["stopping"]]
    assert rows
    for row in rows:
        assert row["state"][2] == pytest.approx(row["ref"][2], abs=0.25), row["t"]
    if start_height > 0.3:
        assert min(r["state"][2] for r in rows) > 0.5 * start_height  # flown in the air, not sat on the ground


def test_a_flight_ends_at_rest_before_the_hand_back(tmp_path: Path) -> None:
    """paper_helix ends at 3 m/s: the node brakes (no step in acceleration) and hands back at rest."""
    result, code = run_sitl(SitlOptions(scenario="paper_helix", config="paper_tuned", instance=187, out_dir=tmp_path))
    assert code == 0, result["outcome"]
    log = read_flight_log(result["logs"]["flight_log"])
    assert events(log, "stopping")[0]["speed_mps"] > 2.5
    assert events(log, "at_rest")[0]["at_rest"]
    last = log.steps[-1]
    assert sum(v * v for v in last["state"][3:6]) ** 0.5 < 0.2
    # disarmed, PX4 is back in the last mode chosen that can arm (LAND cannot)
    assert result["outcome"]["reason"] == "done" and result["vehicle_final"]["mode"] == "OFFBOARD"


def test_hover_estimate_does_not_learn_on_the_ground(tmp_path: Path) -> None:
    result, code = run_sitl(SitlOptions(scenario="paper_helix", config="paper_tuned", instance=188, out_dir=tmp_path))
    assert code == 0
    log = read_flight_log(result["logs"]["flight_log"])
    seed = events(log, "hover_thrust_seed")[0]["value"]
    on_ground = [r for r in log.steps if r["state"][2] < 0.01 and abs(r["state"][5]) < 0.01]
    assert on_ground, "the helix starts on the ground"
    assert all(r["hover_thrust"] == seed for r in on_ground)
    assert log.steps[-1]["hover_thrust"] != seed  # it does learn in the air


def fly_args(tmp_path: Path, instance: int, *args: str) -> list[str]:
    return [sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect", f"udpin://127.0.0.1:{14540 + instance}",
            "--config", "paper_tuned", "--scenario", "paper_helix", "--log-dir", str(tmp_path / "logs"), *args]


def fly(tmp_path: Path, instance: int, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(fly_args(tmp_path, instance, *args), capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(("autopilot", "bridge_args", "instance"),
                         [("ardupilot", ["--param", "GUID_OPTIONS=8"], 189), ("px4", [], 190)])
def test_torque_setpoints_are_refused_where_the_autopilot_ignores_them(tmp_path: Path, autopilot: str,
                                                                       bridge_args: list[str], instance: int) -> None:
    with BridgeProcess(["--instance", str(instance), "--no-gcs", "--autopilot", autopilot, *bridge_args]):
        done = fly(tmp_path, instance, "--autopilot", autopilot, "--setpoint", "actuator", "--auto")
    assert done.returncode == 2, done.stdout + done.stderr
    assert "SET_ACTUATOR_CONTROL_TARGET" in done.stderr and "--setpoint attitude" in done.stderr


def test_a_refused_offboard_is_an_error_not_a_flight(tmp_path: Path) -> None:
    """COM_OF_LOSS_T 0: no setpoint is ever fresh enough, PX4 answers ACCEPTED then TEMPORARILY_REJECTED."""
    with BridgeProcess(["--instance", "191", "--no-gcs", "--lockstep", "--px4-version", "1.13",
                        "--param", "COM_OF_LOSS_T=0", "--config", "config/paper_tuned.yaml"]):
        done = fly(tmp_path, 191, "--setpoint", "actuator", "--auto")
    assert done.returncode == 1, done.stdout + done.stderr
    assert "mode OFFBOARD: not confirmed" in done.stderr and "TEMPORARILY_REJECTED" in done.stderr
    log = read_flight_log(next((tmp_path / "logs").glob("*.jsonl")))
    assert events(log, "control_start") == [] and not log.steps
    assert events(log, "disarmed")  # it armed the vehicle itself: it leaves it disarmed on the ground


def set_mode_from_a_gcs(gcs, custom: tuple[float, float], shown: int) -> None:
    for _ in range(50):
        gcs.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1, *custom, 0, 0, 0, 0)
        beat = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
        if beat is not None and beat.custom_mode == shown:
            return
    raise AssertionError(f"the bridge never showed custom mode {shown}")


def gcs_arms_until_done(gcs, node: subprocess.Popen[str], seconds: float | None = None) -> str:
    """A pilot at the ground station tries to arm, again and again (beating as a GCS) while the node runs."""
    deadline = None if seconds is None else time.monotonic() + seconds
    while node.poll() is None and (deadline is None or time.monotonic() < deadline):
        gcs.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        gcs.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
    if node.poll() is None:
        node.send_signal(signal.SIGINT)
    return node.communicate(timeout=60)[1]


def test_auto_reports_a_vehicle_left_in_a_mode_that_cannot_arm(tmp_path: Path) -> None:
    """PX4 (>= 1.14) left disarmed in AUTO.LAND clears its pre-arm bit (real SIH: ``tests_real_sitl/test_px4.py``,
    the same name), so the node never asks to arm; ``--auto`` ends after 90 s with an error naming the mode and
    what to select. What PX4 tells a ground station that tries to arm meanwhile never reaches the node: PX4
    sends STATUSTEXT only on a link a GCS HEARTBEAT came from, as real SIH did."""
    with BridgeProcess(["--instance", "270", "--lockstep", "--gcs-port", "14778", "--config",
                        "config/paper_tuned.yaml"]):
        gcs = mavutil.mavlink_connection("udpin:127.0.0.1:14778", source_system=255, source_component=190,
                                         dialect="common")
        try:
            assert gcs.wait_heartbeat(timeout=10) is not None
            set_mode_from_a_gcs(gcs, (4, 6), (4 << 16) | (6 << 24))  # AUTO.LAND: main mode 4, sub mode 6
            node = subprocess.Popen(fly_args(tmp_path, 270, "--setpoint", "attitude", "--auto"),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            stderr = gcs_arms_until_done(gcs, node)
        finally:
            gcs.close()
    assert node.returncode == 1, stderr
    assert "rasmc-offboard fly: vehicle not ready to arm within 90 s: pre-arm checks failing in SYS_STATUS; " \
           "mode AUTO.LAND; PX4 does not arm in AUTO.LAND: select Hold (AUTO.LOITER) or Position first\n" in stderr
    log = read_flight_log(next((tmp_path / "logs").glob("*.jsonl")))
    assert events(log, "autopilot_text") == []
    assert events(log, "control_start") == [] and not log.steps


def test_what_arducopter_says_is_in_the_flight_log(tmp_path: Path) -> None:
    """ArduPilot sends STATUSTEXT on every link (real ArduCopter told the node "Arming motors", "Disarming
    motors", ...): the node logs each, here the reason it refused a ground station's arming in LAND."""
    with BridgeProcess(["--instance", "271", "--autopilot", "ardupilot", "--param", "GUID_OPTIONS=8",
                        "--gcs-port", "14779", "--config", "config/paper_tuned.yaml"]):
        gcs = mavutil.mavlink_connection("udpin:127.0.0.1:14779", source_system=255, source_component=190,
                                         dialect="common")
        try:
            assert gcs.wait_heartbeat(timeout=10) is not None
            set_mode_from_a_gcs(gcs, (9, 0), 9)  # LAND
            node = subprocess.Popen(fly_args(tmp_path, 271, "--autopilot", "ardupilot", "--setpoint", "attitude"),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            time.sleep(2.0)  # the node connects
            stderr = gcs_arms_until_done(gcs, node, seconds=2.0)
        finally:
            gcs.close()
    assert node.returncode == exit_codes.SIGNAL_BASE + signal.SIGINT, stderr
    log = read_flight_log(next((tmp_path / "logs").glob("*.jsonl")))
    said = [{k: e[k] for k in ("severity", "text")} for e in events(log, "autopilot_text")]
    assert {"severity": "CRITICAL", "text": "Arming denied: cannot arm in LAND"} in said, said
    assert "| autopilot: 'Arming denied: cannot arm in LAND'" in stderr  # on the live status line too


def test_the_node_announces_itself_as_an_onboard_controller(tmp_path: Path) -> None:
    result, _ = run_sitl(SitlOptions(scenario="hover", instance=192, out_dir=tmp_path))
    conn = mavutil.mavlink_connection(result["logs"]["tlog"], dialect="common")
    beats = []
    while (msg := conn.recv_match(type="HEARTBEAT")) is not None:
        if msg.get_srcComponent() == 191:
            beats.append(msg)
    assert beats and all(b.type == 18 and b.autopilot == 8 for b in beats)  # ONBOARD_CONTROLLER, no autopilot
    assert len(beats) >= int(result["wall_s"]) - 3  # 1 Hz
    # The paper profile's 100 N vehicle hovers at 0.118: a minimum thrust of PX4's 0.12 would keep its LAND
    # climbing for ever (sim_bridge/autopilot.py MIN_THRUST_HOVER_SHARE).
    final = result["vehicle_final"]
    assert final["landed"] and not final["armed"], final


def test_hover_estimate_does_not_learn_while_held_on_the_ground(tmp_path: Path) -> None:
    """In control but on the ground (the reference is below it): thrust under hover and no acceleration, which
    an ungated estimator reads as a lower hover thrust (real ArduCopter: 0.37 to 0.315 after arming)."""
    scenario = tmp_path / "pressed.yaml"
    scenario.write_text("name: pressed\nplant: paper\nduration_s: 4.0\n"
                        "trajectory: {kind: hover, center_m: [0.0, 0.0, -0.3]}\n"
                        "phases:\n  - {name: all, start_s: 0.0, end_s: 4.0}\n")
    result, _ = run_sitl(SitlOptions(scenario=str(scenario), config="paper_tuned", instance=196, out_dir=tmp_path))
    log = read_flight_log(result["logs"]["flight_log"])
    seed = events(log, "hover_thrust_seed")[0]["value"]
    assert log.steps and all(abs(r["state"][2]) < 0.01 for r in log.steps)  # it never left the ground
    assert min(r["thrust_norm"] for r in log.steps) < 0.9 * seed  # pressing down: the estimator had its chance
    assert all(r["hover_thrust"] == seed for r in log.steps)
