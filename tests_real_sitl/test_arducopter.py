"""The node against real ArduCopter SITL (issue 10): field mode, --auto, wind, a motor fault, safety.

Each test boots a fresh ArduCopter (about 40 s until the EKF has GPS), flies in real time, and
asserts what a safe, correct node does: it leaves a vehicle alone outside GUIDED_NOGPS, takes off
before --auto control, flies the scenario at its height, and hands back to a holding vehicle.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from rasmc_offboard.onboard import exit_codes
from tests_real_sitl.conftest import Sitl
from tests_real_sitl.flight import (
    START_HEIGHT_M,
    LinkCutter,
    Node,
    assert_log_stopped,
    assert_restarted_node_held,
    restarted_node,
    rms,
    scenario,
    tracking_errors,
)
from tests_real_sitl.pilot import Pilot

HOLDING = {"LOITER", "BRAKE", "POSHOLD", "GUIDED"}  # modes in which ArduCopter holds position on its own


def take_off_and_start_node(sitl: Sitl, pilot: Pilot, tmp_path: Path, kind: str = "hover",
                            duration_s: float = 15.0, url: str | None = None, controller: str = "rasmc",
                            setpoint: str = "attitude") -> Node:
    pilot.take_off(START_HEIGHT_M)
    return Node(tmp_path, url or sitl.node_url, "ardupilot", scenario(tmp_path, f"ac_{kind}", kind, duration_s),
                "--setpoint", setpoint, controller=controller)


def give_control(pilot: Pilot, node: Node, then_s: float = 5.0) -> None:
    """The pilot selects GUIDED_NOGPS once the node streams, and the node flies ``then_s`` in control."""
    time.sleep(3.0)  # the node connects and starts its proof of life
    pilot.set_mode("GUIDED_NOGPS")
    node.wait_event("control_start", 5.0)
    time.sleep(then_s)


def assert_still(pilot: Pilot, seconds: float, why: str) -> None:
    """The vehicle neither climbs nor drifts for ``seconds`` (it is holding on its own)."""
    worst_z, worst_xy = pilot.motion(seconds)
    assert worst_z < 0.3 and worst_xy < 0.5, f"{why}: moved {worst_z:.2f} m vertically, {worst_xy:.2f} m across"


def assert_handed_back_holding(pilot: Pilot, node: Node) -> None:
    pilot.wait("hand-back to a holding mode", lambda: pilot.mode in HOLDING, 5.0)
    assert pilot.armed and pilot.altitude - pilot.ground > 1.5, (pilot.mode, pilot.altitude, node.event_names())
    assert_still(pilot, 4.0, f"after the hand-back ({pilot.mode})")


def test_field_mode_takes_over_only_in_guided_nogps_and_hands_back(arducopter, tmp_path: Path) -> None:
    sitl, pilot = arducopter
    node = take_off_and_start_node(sitl, pilot, tmp_path)
    try:
        time.sleep(3.0)  # the node connects and starts its proof of life
        assert_still(pilot, 8.0, "in GUIDED, before the pilot selected GUIDED_NOGPS")  # issue 10, defect 7
        assert node.proc.poll() is None, node.summary
        pilot.set_mode("GUIDED_NOGPS")
        node.wait_event("control_start", 5.0)
        code = node.wait(60.0)
        summary = node.summary
        assert code == 0 and summary["outcome"]["reason"] == "done", summary
        errors = tracking_errors(node.steps())
        assert max(errors) < 0.3, f"hover error max {max(errors):.2f} m"
        assert_handed_back_holding(pilot, node)
        pilot.set_mode("LOITER")  # the pilot takes over again and lands
        pilot.land()
    finally:
        node.stop()


def test_pilot_override_stops_the_node(arducopter, tmp_path: Path) -> None:
    sitl, pilot = arducopter
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0)
    try:
        give_control(pilot, node)
        pilot.set_mode("LOITER")
        node.wait_event("pilot_override", 2.0)
        assert_still(pilot, 5.0, "in LOITER after the pilot took over")
        assert pilot.mode == "LOITER", pilot.modes_seen[-3:]
        assert node.wait(20.0) == exit_codes.OVERRIDE, node.summary
    finally:
        node.stop()


def test_telemetry_loss_hands_back_to_a_hold(arducopter, tmp_path: Path) -> None:
    sitl, pilot = arducopter
    relay = LinkCutter("tcp", 5772, 5762)  # node -> relay (5772) -> SERIAL1 (5762)
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0, url="tcp://127.0.0.1:5772")
    try:
        give_control(pilot, node)
        relay.cut = True
        failsafe = node.wait_event("failsafe", 3.0)
        assert "telemetry" in str(failsafe.get("reason")), failsafe
        assert_handed_back_holding(pilot, node)
        relay.cut = False
        node.wait(30.0)
    finally:
        node.stop()
        relay.close()


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_signal_hands_back_and_exits_cleanly(arducopter, tmp_path: Path, stop: signal.Signals) -> None:
    """SIGTERM (systemctl stop) and SIGHUP (the SSH session the node was started from dropped)."""
    sitl, pilot = arducopter
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0)
    try:
        give_control(pilot, node)
        node.proc.send_signal(stop)
        assert node.wait(10.0) == 128 + stop, node.summary  # the documented clean stop
        assert_handed_back_holding(pilot, node)
    finally:
        node.stop()


def test_a_full_disk_stops_the_flight_log_not_the_flight(arducopter, tmp_path: Path) -> None:
    """Field mode with the node's files stopped at 150 kB, a few seconds into control: it flies the hover to
    its end and hands back to a holding vehicle, and says the record is incomplete (exit 1)."""
    sitl, pilot = arducopter
    pilot.take_off(START_HEIGHT_M)
    node = Node(tmp_path, sitl.node_url, "ardupilot", scenario(tmp_path, "ac_full_disk", "hover", 15.0),
                controller="ftrasmc", max_file_bytes=150_000)
    try:
        time.sleep(3.0)
        pilot.set_mode("GUIDED_NOGPS")
        assert_log_stopped(node, node.wait(60.0))
        assert_handed_back_holding(pilot, node)
    finally:
        node.stop()


def fly_auto(sitl: Sitl, pilot: Pilot, tmp_path: Path, kind: str, duration_s: float = 20.0) -> Node:
    """``fly --auto``: the node arms, takes off, flies, lands and disarms; the pilot only watches."""
    pilot.wait("EKF using GPS", lambda: any("using GPS" in t for t in pilot.statustext), 120.0)
    pilot.wait("local position", lambda: pilot.position is not None, 30.0)
    ground = pilot.altitude  # the node's logged state is in the same local frame
    node = Node(tmp_path, sitl.node_url, "ardupilot", scenario(tmp_path, f"ac_auto_{kind}", kind, duration_s),
                "--auto")
    code = node.wait(duration_s + 120.0)
    summary = node.summary
    assert code == 0 and summary["outcome"]["reason"] == "done", summary
    steps = node.steps()
    heights = [s["state"][2] for s in steps]
    flown = min(heights[len(heights) // 4:]) - ground if heights else None
    assert flown is not None and flown > START_HEIGHT_M - 0.8, \
        f"flown at {flown} m above the ground, scenario at {START_HEIGHT_M} m"
    pilot.wait("landed and disarmed", lambda: not pilot.armed, 60.0)
    return node


@pytest.mark.parametrize("kind", ["hover", "circle"])
def test_auto_flies_at_the_scenario_height(arducopter, tmp_path: Path, kind: str) -> None:
    sitl, pilot = arducopter
    node = fly_auto(sitl, pilot, tmp_path, kind)
    errors = tracking_errors(node.steps(), after_s=5.0)
    assert max(errors) < 0.15 and rms(errors) < 0.08, f"{kind}: max {max(errors):.3f} m, rms {rms(errors):.3f} m"


def fly_field_circle(sitl: Sitl, pilot: Pilot, tmp_path: Path, controller: str = "rasmc",
                     setpoint: str = "attitude") -> list[float]:
    """Field mode: the pilot takes off and selects GUIDED_NOGPS at once; the node flies a 20 s circle."""
    node = take_off_and_start_node(sitl, pilot, tmp_path, kind="circle", duration_s=20.0, controller=controller,
                                   setpoint=setpoint)
    try:
        time.sleep(3.0)
        pilot.set_mode("GUIDED_NOGPS")
        node.wait_event("control_start", 5.0)
        code = node.wait(60.0)
        assert code == 0 and node.summary["outcome"]["reason"] == "done", node.summary
        assert_handed_back_holding(pilot, node)
        return tracking_errors(node.steps(), after_s=5.0)
    finally:
        node.stop()


@pytest.mark.parametrize("sitl_params", [{"SIM_WIND_SPD": 5.0, "SIM_WIND_DIR": 180.0, "SIM_WIND_T": 1}],
                         ids=["wind_5mps"])
@pytest.mark.parametrize(("controller", "setpoint"), [("rasmc", "attitude"), ("ftrasmc", "attitude"),
                                                    ("ftrasmc", "rates")])
def test_circle_in_wind(arducopter, tmp_path: Path, controller: str, setpoint: str) -> None:
    sitl, pilot = arducopter
    errors = fly_field_circle(sitl, pilot, tmp_path, controller, setpoint)
    assert max(errors) < 0.3, f"wind 5 m/s: max {max(errors):.3f} m, rms {rms(errors):.3f} m"


@pytest.mark.parametrize("sitl_params", [{"SIM_ENGINE_FAIL": 1, "SIM_ENGINE_MUL": 0.85}], ids=["motor1_0.85"])
@pytest.mark.parametrize(("controller", "setpoint"), [("rasmc", "attitude"), ("ftrasmc", "attitude"),
                                                    ("ftrasmc", "rates")])
def test_circle_with_a_weak_motor(arducopter, tmp_path: Path, controller: str, setpoint: str) -> None:
    sitl, pilot = arducopter
    errors = fly_field_circle(sitl, pilot, tmp_path, controller, setpoint)
    assert max(errors) < 0.3, f"motor 1 at 0.85: max {max(errors):.3f} m, rms {rms(errors):.3f} m"


@pytest.mark.parametrize("controller", ["lqr", "ftrasmc"])
def test_auto_circle_with_the_position_loop_fitted_to_arducopters_attitude_response(arducopter, tmp_path: Path,
                                                                                     controller: str) -> None:
    """The node fits the horizontal loop to ATC_INPUT_TC + 0.02 s, then to the response it identifies; on
    ArduCopter that slows FT-RASMC a little and LQR not at all, and both must still track the circle."""
    sitl, pilot = arducopter
    pilot.wait("EKF using GPS", lambda: any("using GPS" in t for t in pilot.statustext), 120.0)
    pilot.wait("local position", lambda: pilot.position is not None, 30.0)
    node = Node(tmp_path, sitl.node_url, "ardupilot", scenario(tmp_path, f"ac_fit_{controller}", "circle", 20.0),
                "--auto", controller=controller)
    code = node.wait(140.0)
    assert code == 0 and node.summary["outcome"]["reason"] == "done", node.summary
    assert node.events("position_loop_fit"), node.event_names()
    errors = tracking_errors(node.steps(), after_s=5.0)
    assert max(errors) < 0.15 and rms(errors) < 0.08, f"max {max(errors):.3f} m, rms {rms(errors):.3f} m"
    pilot.wait("landed and disarmed", lambda: not pilot.armed, 60.0)


@pytest.mark.parametrize("controller", [
    pytest.param("rasmc", marks=pytest.mark.xfail(strict=True, reason=(
        "the paper's RASMC: its bounds only grow (sigma_y 0 -> 1.3 in 6 s); the circle ended in the oscillation "
        "guard at 6.3 and 10.4 s and the tracking guard at 7.8 s (issue 11; docs/real-sitl-results.md)"))),
    "ftrasmc"])
def test_auto_circle_with_body_rate_setpoints(arducopter, tmp_path: Path, controller: str) -> None:
    """``--setpoint rates``: SET_ATTITUDE_TARGET with body rates and thrust, the attitude ignored, so the
    node closes the attitude loop's outer part and ArduCopter's rate loop the rest (README, "Body
    rates"), the node shaping each target as ArduCopter would. The circle must be tracked as with
    attitude setpoints, with nothing ringing. The paper's RASMC is expected to fail (strict, so a fix shows)."""
    sitl, pilot = arducopter
    pilot.wait("EKF using GPS", lambda: any("using GPS" in t for t in pilot.statustext), 120.0)
    pilot.wait("local position", lambda: pilot.position is not None, 30.0)
    node = Node(tmp_path, sitl.node_url, "ardupilot", scenario(tmp_path, f"ac_rates_{controller}", "circle", 20.0),
                "--auto", "--setpoint", "rates", controller=controller)
    code = node.wait(140.0)
    assert code == 0 and node.summary["outcome"]["reason"] == "done", node.summary
    errors = tracking_errors(node.steps(), after_s=5.0)
    assert max(errors) < 0.15 and rms(errors) < 0.08, f"max {max(errors):.3f} m, rms {rms(errors):.3f} m"
    pilot.wait("landed and disarmed", lambda: not pilot.armed, 60.0)


def test_a_node_that_dies_leaves_arducopter_level_at_its_altitude(arducopter, tmp_path: Path) -> None:
    """SIGKILL in GUIDED_NOGPS: no mode change; GUID_TIMEOUT after the last attitude target ArduCopter holds
    level at zero climb rate (drifting as a level vehicle does: 0.5 m in 10 s, windless; it prints how far)."""
    sitl, pilot = arducopter
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0)
    try:
        give_control(pilot, node)
        seen, height = len(pilot.modes_seen), pilot.altitude
        node.proc.send_signal(signal.SIGKILL)
        assert node.wait(5.0) == -signal.SIGKILL
        worst_z, worst_xy = pilot.motion(10.0)
        print(f"10 s after the kill: {pilot.mode}, height {pilot.altitude - height:+.2f} m (worst {worst_z:.2f}), "
              f"{worst_xy:.2f} m across at most")  # README "A node that dies" (shown with -rP)
        assert pilot.modes_seen[seen:] == [] and pilot.mode == "GUIDED_NOGPS" and pilot.armed, pilot.modes_seen[-3:]
        assert abs(pilot.altitude - height) < 0.3, (height, pilot.altitude)
    finally:
        node.stop()


def test_a_restarted_node_hands_an_orphaned_vehicle_to_loiter(arducopter, tmp_path: Path) -> None:
    """The node dies in GUIDED_NOGPS (ArduCopter stays there, level); systemd starts it again 5 s later. The
    new node finds the vehicle armed in GUIDED_NOGPS and asks LOITER before it streams anything."""
    sitl, pilot = arducopter
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0)
    try:
        give_control(pilot, node)
        node.proc.send_signal(signal.SIGKILL)
        assert node.wait(5.0) == -signal.SIGKILL
    finally:
        node.stop()
    time.sleep(5.0)
    assert pilot.mode == "GUIDED_NOGPS"
    restarted = restarted_node(tmp_path, sitl.node_url, "ardupilot", "--setpoint", "attitude")
    try:
        pilot.wait("the restarted node's LOITER", lambda: pilot.mode == "LOITER", 15.0)
        assert pilot.armed
        assert_still(pilot, 5.0, "in LOITER, the restarted node waiting for its pilot")
        assert_restarted_node_held(pilot, restarted, "GUIDED_NOGPS", "LOITER")
    finally:
        restarted.stop()
