"""The node against real PX4 SITL with SIH (issue 10): field mode, --auto, safety.

Each test boots a fresh PX4 (ready about 15 s after boot), flies in real time and asserts what a
safe, correct node does: a mode change counts when the HEARTBEAT shows it, the node takes off before
--auto control and flies at the scenario's height, brings the vehicle to rest before handing back
to Hold, and never leaves a vehicle that refuses to arm.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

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

HOLDING = {"AUTO.LOITER", "POSCTL"}
# SIH's own position estimate wanders: PX4's own position controller flew this circle at 0.96 / 0.53 m
# max / RMS (docs/real-sitl-results.md). FT-RASMC flies it at 0.34-0.44 / 0.17-0.23 m since the response fit and
# the velocity were fixed (2026-12-21); before, one flight varied from the next by 0.1-0.2 m, with the fit.
CIRCLE_MAX_M, CIRCLE_RMS_M = 0.8, 0.45
HOVER_MAX_M, HOVER_RMS_M = 0.6, 0.4  # PX4's own hover on SIH: 0.37 / 0.21 m
# The paper's RASMC as printed rings on PX4's attitude loop (its bound only grows; docs/real-sitl-results.md):
# the node's behaviour is what these tests check, so they fly the fault-tolerant RASMC.
CONTROLLER = "ftrasmc"
BRAKED_MPS = 0.3  # a Hold at rest: SIH's simulated GPS makes its position wander at about 0.1 m/s


def take_off_and_start_node(sitl: Sitl, pilot: Pilot, tmp_path: Path, kind: str = "hover",
                            duration_s: float = 15.0, url: str | None = None, backend: str = "pymavlink") -> Node:
    pilot.take_off(START_HEIGHT_M)
    pilot.wait("Hold after takeoff", lambda: pilot.mode == "AUTO.LOITER", 20.0)
    return Node(tmp_path, url or sitl.node_url, "px4", scenario(tmp_path, f"px4_{kind}", kind, duration_s),
                "--backend", backend, controller=CONTROLLER)


def assert_still(pilot: Pilot, seconds: float, why: str, tolerance_m: float = 1.0) -> None:
    """PX4 SIH's Hold wanders up to about 0.6 m in 6 s with its simulated GPS: a take-over moves metres."""
    worst_z, worst_xy = pilot.motion(seconds)
    assert worst_z < tolerance_m and worst_xy < tolerance_m, \
        f"{why}: moved {worst_z:.2f} m vertically, {worst_xy:.2f} m across"


def assert_handed_back_holding(pilot: Pilot, node: Node) -> None:
    pilot.wait("hand-back to Hold", lambda: pilot.mode in HOLDING, 5.0)
    assert pilot.armed and pilot.altitude - pilot.ground > 1.5, (pilot.mode, pilot.altitude, node.event_names())
    time.sleep(2.0)  # PX4's Hold brakes on its own trajectory first
    assert_still(pilot, 4.0, f"after the hand-back ({pilot.mode})")


def enter_offboard(pilot: Pilot, node: Node) -> None:
    time.sleep(3.0)  # the node connects and streams its proof of life
    pilot.set_mode("OFFBOARD", timeout_s=15.0)  # a pilot retries until the node's stream is up
    node.wait_event("control_start", 5.0)


def test_field_mode_hover_and_hand_back(px4, tmp_path: Path) -> None:
    sitl, pilot = px4
    node = take_off_and_start_node(sitl, pilot, tmp_path)
    try:
        time.sleep(3.0)
        assert_still(pilot, 6.0, "in Hold, before the pilot selected OFFBOARD")
        enter_offboard(pilot, node)
        code = node.wait(60.0)
        summary = node.summary
        assert code == 0 and summary["outcome"]["reason"] == "done", summary
        errors = tracking_errors(node.steps())
        assert max(errors) < HOVER_MAX_M, f"hover error max {max(errors):.2f} m"
        assert_handed_back_holding(pilot, node)
        pilot.land()
        pilot.arm(10.0)  # after the flight the vehicle arms again (no LAND left on a disarmed vehicle)
        pilot.command(400, 0)  # disarm
    finally:
        node.stop()


def test_pilot_override_stops_the_node(px4, tmp_path: Path) -> None:
    sitl, pilot = px4
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0)
    try:
        enter_offboard(pilot, node)
        time.sleep(5.0)
        pilot.set_mode("AUTO.LOITER")
        node.wait_event("pilot_override", 2.0)
        time.sleep(2.0)
        assert_still(pilot, 5.0, "in Hold after the pilot took over")
        assert pilot.mode == "AUTO.LOITER", pilot.modes_seen[-3:]
        assert node.wait(20.0) == exit_codes.OVERRIDE, node.summary
    finally:
        node.stop()


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_telemetry_loss_hands_back_to_hold(px4, tmp_path: Path, backend: str) -> None:
    """Through MAVSDK too: its Hold request is still out when the node closes, and the process must exit."""
    sitl, pilot = px4
    relay = LinkCutter("udp", 14540, 14600)  # PX4 -> 14540 (relay) -> the node on 14600
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0, url="udpin://127.0.0.1:14600",
                                   backend=backend)
    try:
        enter_offboard(pilot, node)
        time.sleep(5.0)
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
def test_a_signal_hands_back_and_exits_cleanly(px4, tmp_path: Path, stop: signal.Signals) -> None:
    """SIGTERM (systemctl stop) and SIGHUP (the SSH session the node was started from dropped)."""
    sitl, pilot = px4
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0)
    try:
        enter_offboard(pilot, node)
        time.sleep(5.0)
        node.proc.send_signal(stop)
        assert node.wait(10.0) == 128 + stop, node.summary  # the documented clean stop
        assert_handed_back_holding(pilot, node)
    finally:
        node.stop()


def test_sigterm_during_the_auto_takeoff_hands_back_to_hold(px4, tmp_path: Path) -> None:
    """The node's own takeoff is climbing when it is stopped: it asks for Hold and waits for a HEARTBEAT
    that shows it, not taking a beat PX4 sent before the request (still AUTO.TAKEOFF, a mode the node set
    off itself) for someone else's choice."""
    sitl, pilot = px4
    pilot.wait("local position", lambda: pilot.position is not None, 60.0)
    time.sleep(10.0)  # ready to arm about 15 s after boot
    node = Node(tmp_path, sitl.node_url, "px4", scenario(tmp_path, "px4_auto_stop", "hover", 20.0), "--auto",
                controller=CONTROLLER)
    try:
        pilot.wait("the node's takeoff", lambda: pilot.mode == "AUTO.TAKEOFF", 60.0)
        node.terminate()
        assert node.wait(15.0) == 128 + signal.SIGTERM, node.summary
        pilot.wait("Hold after SIGTERM", lambda: pilot.mode == "AUTO.LOITER", 10.0)
        (handed,) = node.events("handed_back")
        assert handed["mode"] == "AUTO.LOITER" and "asked" not in handed, handed
        assert pilot.armed and node.events("disarmed") == []  # never a disarm mid-takeoff
    finally:
        node.stop()


@pytest.mark.parametrize("kind", ["hover", "circle"])
def test_auto_flies_at_the_scenario_height(px4, tmp_path: Path, kind: str) -> None:
    sitl, pilot = px4
    pilot.wait("local position", lambda: pilot.position is not None, 60.0)
    time.sleep(10.0)  # ready to arm about 15 s after boot
    ground = pilot.altitude  # the node's logged state is in the same local frame (it drifts ~1 m in 30 s)
    duration = 20.0
    node = Node(tmp_path, sitl.node_url, "px4", scenario(tmp_path, f"px4_auto_{kind}", kind, duration), "--auto",
                controller=CONTROLLER)
    try:
        code = node.wait(duration + 120.0)
        summary = node.summary
        assert code == 0 and summary["outcome"]["reason"] == "done", summary
        steps = node.steps()
        heights = [s["state"][2] for s in steps]
        flown = min(heights[len(heights) // 4:]) - ground if heights else None
        assert flown is not None and flown > START_HEIGHT_M - 0.8, \
            f"flown at {flown} m above the ground, scenario at {START_HEIGHT_M} m"
        errors = tracking_errors(steps, after_s=5.0)
        worst, spread = (CIRCLE_MAX_M, CIRCLE_RMS_M) if kind == "circle" else (HOVER_MAX_M, HOVER_RMS_M)
        assert max(errors) < worst and rms(errors) < spread, \
            f"{kind}: max {max(errors):.3f} m, rms {rms(errors):.3f} m"
        pilot.wait("landed and disarmed", lambda: not pilot.armed, 60.0)
        pilot.arm(10.0)  # arming works after the node's landing sequence (issue 10, defect 11)
        pilot.command(400, 0)
    finally:
        node.stop()


def test_a_full_disk_stops_the_flight_log_not_the_flight(px4, tmp_path: Path) -> None:
    """The node's files stop at 150 kB, a few seconds into control: it flies on, lands, disarms, and says
    the record is incomplete (exit 1; tests/test_node_survives_its_own_faults.py against the bridge)."""
    sitl, pilot = px4
    pilot.wait("local position", lambda: pilot.position is not None, 60.0)
    time.sleep(10.0)  # ready to arm about 15 s after boot
    node = Node(tmp_path, sitl.node_url, "px4", scenario(tmp_path, "px4_full_disk", "hover", 20.0), "--auto",
                controller=CONTROLLER, max_file_bytes=150_000)
    try:
        assert_log_stopped(node, node.wait(140.0))
        pilot.wait("landed and disarmed", lambda: not pilot.armed, 60.0)
    finally:
        node.stop()


@pytest.mark.parametrize("controller", ["lqr", "ftrasmc"])
def test_auto_circle_with_the_position_loop_fitted_to_px4s_attitude_response(px4, tmp_path: Path,
                                                                              controller: str) -> None:
    """Before the fit (core/controllers/base.py: inner_loop_scale) LQR and RASMC rang at 0.5-1 Hz on this
    circle until the oscillation guard handed back. Now the node slows the horizontal loop to PX4's
    response (1 / MC_ROLL_P + the 0.10 s SIH delay, then the fit at 2.5 s) and flies it to the end."""
    sitl, pilot = px4
    pilot.wait("local position", lambda: pilot.position is not None, 60.0)
    time.sleep(10.0)  # ready to arm about 15 s after boot
    duration = 20.0
    node = Node(tmp_path, sitl.node_url, "px4", scenario(tmp_path, f"px4_fit_{controller}", "circle", duration),
                "--auto", controller=controller)
    try:
        code = node.wait(duration + 120.0)
        summary = node.summary
        assert code == 0 and summary["outcome"]["reason"] == "done", summary
        fits = node.events("position_loop_fit")
        assert fits and fits[0]["scale"] < 1.0, fits
        errors = tracking_errors(node.steps(), after_s=5.0)
        assert max(errors) < CIRCLE_MAX_M and rms(errors) < CIRCLE_RMS_M, \
            f"max {max(errors):.3f} m, rms {rms(errors):.3f} m"
        pilot.wait("landed and disarmed", lambda: not pilot.armed, 60.0)
    finally:
        node.stop()


@pytest.mark.parametrize("controller", [
    pytest.param("rasmc", marks=pytest.mark.xfail(strict=True, reason=(
        "the paper's RASMC: its bounds only grow, and on PX4 it rang with attitude setpoints and with rate "
        "setpoints (issue 11; docs/real-sitl-results.md)"))),
    "lqr", "ftrasmc"])
def test_auto_circle_with_body_rate_setpoints(px4, tmp_path: Path, controller: str) -> None:
    """``--setpoint rates`` on PX4: the node's attitude P loop at PX4's own ``MC_*_P`` and PX4's rate loop
    inside the position loop, which is fitted to that response as with attitude setpoints. The circle must
    be flown to the end within the same bounds as with attitude setpoints, with nothing ringing."""
    sitl, pilot = px4
    pilot.wait("local position", lambda: pilot.position is not None, 60.0)
    time.sleep(10.0)  # ready to arm about 15 s after boot
    duration = 20.0
    node = Node(tmp_path, sitl.node_url, "px4", scenario(tmp_path, f"px4_rates_{controller}", "circle", duration),
                "--auto", "--setpoint", "rates", controller=controller)
    try:
        code = node.wait(duration + 120.0)
        summary = node.summary
        assert code == 0 and summary["outcome"]["reason"] == "done", summary
        errors = tracking_errors(node.steps(), after_s=5.0)
        assert max(errors) < CIRCLE_MAX_M and rms(errors) < CIRCLE_RMS_M, \
            f"max {max(errors):.3f} m, rms {rms(errors):.3f} m"
        pilot.wait("landed and disarmed", lambda: not pilot.armed, 60.0)
    finally:
        node.stop()


# --- the same node through MAVSDK (--backend mavsdk) ----------------------------------------------------

def test_mavsdk_backend_field_mode_and_pilot_override(px4, tmp_path: Path) -> None:
    """Field mode through MAVSDK: nothing moves before the pilot selects OFFBOARD; the node takes over, and
    stops when the pilot selects Hold."""
    sitl, pilot = px4
    pilot.take_off(START_HEIGHT_M)
    pilot.wait("Hold after takeoff", lambda: pilot.mode == "AUTO.LOITER", 20.0)
    node = Node(tmp_path, sitl.node_url, "px4", scenario(tmp_path, "px4_mavsdk_field", "hover", 30.0),
                "--backend", "mavsdk", controller="ftrasmc")
    try:
        time.sleep(3.0)
        assert_still(pilot, 5.0, "in Hold, before the pilot selected OFFBOARD (MAVSDK backend)")
        enter_offboard(pilot, node)
        time.sleep(6.0)
        pilot.set_mode("AUTO.LOITER")
        node.wait_event("pilot_override", 3.0)
        assert node.wait(20.0) == exit_codes.OVERRIDE, node.summary
        errors = tracking_errors(node.steps(), after_s=3.0)
        assert errors and max(errors) < HOVER_MAX_M, f"hover error max {max(errors):.2f} m"
        time.sleep(2.0)
        # PX4's own Hold, braking from the node's hover: 1.04 m across in one flight (SIH's estimate wanders)
        assert_still(pilot, 4.0, "in Hold after the pilot took over (MAVSDK backend)", tolerance_m=1.5)
    finally:
        node.stop()


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_auto_circle_through_each_backend(px4, tmp_path: Path, backend: str) -> None:
    """The suite's 20 s circle, FT-RASMC, --auto, through each backend in the same sitting: both fly it to the
    end, land and disarm; MAVSDK's re-send guard never had to act."""
    sitl, pilot = px4
    pilot.wait("local position", lambda: pilot.position is not None, 60.0)
    time.sleep(10.0)  # ready to arm about 15 s after boot
    duration = 20.0
    node = Node(tmp_path, sitl.node_url, "px4", scenario(tmp_path, f"px4_{backend}_circle", "circle", duration),
                "--auto", "--backend", backend, controller="ftrasmc")
    try:
        code = node.wait(duration + 120.0)
        summary = node.summary
        assert code == 0 and summary["outcome"]["reason"] == "done", summary
        assert summary["link"]["backend"] == backend
        assert summary["link"].get("mavsdk_resend_stops", 0) == 0
        errors = tracking_errors(node.steps(), after_s=5.0)
        assert max(errors) < CIRCLE_MAX_M and rms(errors) < CIRCLE_RMS_M, \
            f"max {max(errors):.3f} m, rms {rms(errors):.3f} m"
        pilot.wait("landed and disarmed", lambda: not pilot.armed, 60.0)
        pilot.arm(10.0)
        pilot.command(400, 0)
    finally:
        node.stop()


def test_mavsdk_backend_fault_plan_through_the_failure_plugin(px4, tmp_path: Path) -> None:
    """A fault plan through MAVSDK's Failure plugin on real PX4: SYS_FAILURE_EN read through the Param
    plugin, motor 2 WRONG injected and cleared (on PX4 a wrong ESC report only, so nothing moves), both
    ACCEPTED; the flight ends as planned."""
    sitl, pilot = px4
    pilot.wait("local position", lambda: pilot.position is not None, 60.0)
    pilot.set_int_param("SYS_FAILURE_EN", 1)
    time.sleep(10.0)  # ready to arm about 15 s after boot
    plan = tmp_path / "plan.yaml"
    plan.write_text("min_altitude_m: 1.5\nabort_error_m: 1.0\n"
                    "events: [{t_s: 4.0, kind: motor_wrong, motor: 2, end_s: 5.0}]\n")
    node = Node(tmp_path, sitl.node_url, "px4", scenario(tmp_path, "px4_mavsdk_fault_plan", "hover", 12.0),
                "--auto", "--backend", "mavsdk", "--fault-plan", str(plan), "--allow-fault-injection",
                controller=CONTROLLER)
    try:
        code = node.wait(12.0 + 120.0)
        assert code == 0 and node.summary["outcome"]["reason"] == "done", node.summary
        (check,) = node.events("fault_plan_check")
        assert check["allowed"] and check["sys_failure_en"] == 1.0, check
        acks = [(a["command"], a["unit"], a["type"], a["instance"], a["result"]) for a in node.events("fault_ack")]
        assert acks == [("InjectFailure", 101, 4, 2, "ACCEPTED"), ("ClearFailure", 101, 0, 2, "ACCEPTED")], acks
        assert [r["what"] for r in node.events("fault_plan")][:2] == ["fired", "ended"]
    finally:
        node.stop()


@pytest.mark.parametrize("takeoff_by", ["DO_SET_MODE", "NAV_TAKEOFF"])
def test_disarmed_px4_takes_any_mode_and_checks_it_when_arming(px4, takeoff_by: str) -> None:
    """What the bridge's PX4 (>= 1.14) copies (``tests/test_bridge_px4.py``, the same name): disarmed, PX4
    takes OFFBOARD with no setpoint stream and AUTO.LAND, acknowledging each DO_SET_MODE twice (its MAVLink
    receiver, then Commander), and refuses to arm in them; AUTO.TAKEOFF, chosen or set by a NAV_TAKEOFF
    (one ACK: Commander's), takes off to MIS_TAKEOFF_ALT once armed; landed by AUTO.LAND and disarmed it is
    back in Hold, the last mode chosen that can arm."""
    _, pilot = px4
    pilot.wait("local position", lambda: pilot.position is not None, 120.0)
    time.sleep(8.0)  # the estimator settles; arming is refused before it
    for mode in ("OFFBOARD", "AUTO.LAND", "AUTO.TAKEOFF"):
        with pilot.lock:
            first = len(pilot.acks)
        if mode == "AUTO.TAKEOFF" and takeoff_by == "NAV_TAKEOFF":
            nan = float("nan")
            assert pilot.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan) == 0
            pilot.wait("AUTO.TAKEOFF shown", lambda: pilot.mode == "AUTO.TAKEOFF", 3.0)
            assert not pilot.armed
            break
        number = pilot.modes[mode]
        pilot.conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0,
                                         mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, (number >> 16) & 0xFF,
                                         (number >> 24) & 0xFF, 0, 0, 0, 0)
        pilot.wait(f"{mode} shown", lambda m=mode: pilot.mode == m, 3.0)
        time.sleep(0.5)
        with pilot.lock:
            acks = [result for command, result in pilot.acks[first:] if command == mavlink.MAV_CMD_DO_SET_MODE]
        assert acks == [0, 0], (mode, acks)
        if mode != "AUTO.TAKEOFF":
            assert pilot.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 1  # TEMPORARILY_REJECTED
            pilot.wait("the reason", lambda: any("Resolve system health failures" in t for t in pilot.statustext), 3.0)
            assert not pilot.armed
    ground = pilot.altitude
    assert pilot.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    pilot.wait("takeoff into Hold", lambda: pilot.mode == "AUTO.LOITER", 30.0)
    # MIS_TAKEOFF_ALT 2.5 m, as SIH's drifting height reports it (GPS noise 0.5 m vertical: 1.73 m seen once)
    assert pilot.altitude - ground > 1.5
    pilot.land()
    time.sleep(1.5)  # the next 1 Hz HEARTBEAT
    assert not pilot.armed and pilot.mode == "AUTO.LOITER"


def test_auto_reports_a_vehicle_left_in_a_mode_that_cannot_arm(px4, tmp_path: Path) -> None:
    """PX4 left disarmed in AUTO.LAND: its SYS_STATUS pre-arm bit, set in Hold, is cleared (so the node never
    asks to arm), and ``--auto`` ends with an error that names the mode and what to select, instead of
    waiting for ever. PX4's reason for refusing a pilot's arming meanwhile reaches the pilot's GCS link only,
    not the node's (``tests/test_node_autopilot_rules.py``, the same against the bridge)."""
    sitl, pilot = px4
    pilot.wait("local position", lambda: pilot.position is not None, 120.0)
    pilot.wait("ready to arm in Hold", lambda: pilot.prearm_ok is True, 60.0)
    number = pilot.modes["AUTO.LAND"]
    pilot.conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                     (number >> 16) & 0xFF, (number >> 24) & 0xFF, 0, 0, 0, 0)
    pilot.wait("AUTO.LAND shown", lambda: pilot.mode == "AUTO.LAND", 3.0)
    pilot.wait("pre-arm bit cleared in AUTO.LAND", lambda: pilot.prearm_ok is False, 5.0)
    node = Node(tmp_path, sitl.node_url, "px4", scenario(tmp_path, "px4_hover", "hover", 10.0), "--auto",
                controller=CONTROLLER)
    try:
        node.wait_event("connected", 30.0)
        time.sleep(2.0)
        assert pilot.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 1  # a pilot tries: TEMPORARILY_REJECTED
        assert node.wait(150.0) == exit_codes.ERROR
    finally:
        node.stop()
    error = node.err_path.read_text()
    assert "vehicle not ready to arm within 90 s" in error and "PX4 does not arm in AUTO.LAND" in error, error
    # PX4 told the pilot why (a GCS link) but not the node: STATUSTEXT goes only where a GCS HEARTBEAT came from
    assert "Resolve system health failures first" in "".join(pilot.statustext), pilot.statustext  # in chunks
    assert node.events("autopilot_text") == [] and "the autopilot said" not in error
    assert not pilot.armed and not node.steps()


def kill_in_offboard(pilot: Pilot, node: Node) -> tuple[int, float]:
    """The pilot selects OFFBOARD, the node flies 5 s and is SIGKILLed; the mode changes seen by then, and when."""
    enter_offboard(pilot, node)
    time.sleep(5.0)
    seen, killed = len(pilot.modes_seen), time.monotonic()
    node.proc.send_signal(signal.SIGKILL)
    assert node.wait(5.0) == -signal.SIGKILL
    return seen, killed


@pytest.mark.parametrize(("sitl_params", "then"), [({"NAV_RCL_ACT": 2}, "AUTO.RTL"), ({}, None)],
                         ids=["rc_loss_returns", "rc_loss_disabled"])
def test_a_node_that_dies_leaves_px4_to_its_own_failsafe(px4, tmp_path: Path, then: str | None) -> None:
    """SIGKILL in OFFBOARD: nothing of the node hands back. With no RC, PX4's offboard-loss action (Position,
    which needs one) becomes its RC-loss action NAV_RCL_ACT: Return for 2, PX4's default; none for the bench's
    0, and the vehicle stays in OFFBOARD with no setpoint, as the node warned before the flight."""
    sitl, pilot = px4
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0)
    try:
        seen, killed = kill_in_offboard(pilot, node)
        warned = [e["what"] for e in node.events("warning") if "dies in OFFBOARD" in e["what"]]
        if then is None:
            height = pilot.altitude
            worst_z, worst_xy = pilot.motion(10.0)
            print(f"10 s after the kill: {pilot.mode}, height {pilot.altitude - height:+.2f} m (worst {worst_z:.2f}), "
                  f"{worst_xy:.2f} m across at most")  # README "A node that dies" (shown with -rP)
            assert pilot.modes_seen[seen:] == [] and pilot.mode == "OFFBOARD" and pilot.armed, pilot.modes_seen[-3:]
            assert len(warned) == 1 and "NAV_RCL_ACT 0" in warned[0], warned
            return
        pilot.wait("PX4's failsafe", lambda: pilot.mode == then, 5.0)
        print(f"{then} shown {pilot.modes_seen[seen][0] - killed:.2f} s after the kill")  # README (shown with -rP)
        assert pilot.modes_seen[seen][0] - killed < 3.0  # COM_OF_LOSS_T (1 s), then a 1 Hz HEARTBEAT shows it
        assert any("Failsafe activated" in text for text in pilot.statustext), pilot.statustext[-5:]
        pilot.wait("Return's landing and disarm", lambda: not pilot.armed, 40.0)
        assert warned == []
    finally:
        node.stop()


@pytest.mark.parametrize("sitl_params", [{"COM_RC_IN_MODE": 1}], ids=["joystick"])
def test_a_node_that_dies_leaves_px4_with_an_rc_in_position_mode(px4, tmp_path: Path) -> None:
    """With manual control present (a ground station's joystick, sticks centred), COM_OBL_RC_ACT 0 is what it
    says: Position mode, holding where it is, even with the bench's NAV_RCL_ACT 0."""
    sitl, pilot = px4
    pilot.joystick = True
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0)
    try:
        seen, killed = kill_in_offboard(pilot, node)
        pilot.wait("PX4's failsafe", lambda: pilot.mode == "POSCTL", 5.0)
        assert pilot.modes_seen[seen][0] - killed < 3.0, pilot.modes_seen[seen:]
        time.sleep(2.0)
        assert_still(pilot, 5.0, "in Position mode after the node died")
        assert pilot.armed
    finally:
        node.stop()


def test_a_restarted_node_hands_an_orphaned_vehicle_to_hold(px4, tmp_path: Path) -> None:
    """The bench's NAV_RCL_ACT 0 leaves PX4 in OFFBOARD when the node dies; systemd starts it again 5 s later.
    The new node finds the vehicle armed in OFFBOARD and asks Hold before it streams anything."""
    sitl, pilot = px4
    node = take_off_and_start_node(sitl, pilot, tmp_path, duration_s=30.0)
    try:
        seen, _ = kill_in_offboard(pilot, node)
    finally:
        node.stop()
    time.sleep(5.0)
    assert pilot.modes_seen[seen:] == [] and pilot.mode == "OFFBOARD"
    restarted = restarted_node(tmp_path, sitl.node_url, "px4", controller=CONTROLLER)
    try:
        pilot.wait("the restarted node's Hold", lambda: pilot.mode == "AUTO.LOITER", 15.0)
        handed = restarted.wait_event("handed_back", 5.0)  # on its own link's HEARTBEAT, after the pilot's
        assert handed["mode"] == "AUTO.LOITER" and pilot.armed
        # PX4's Hold brakes on its own trajectory first, from however fast the abandoned vehicle drifted: 2 s
        # was not always enough (one flight of 2026-12-25 still moved 1.01 m in the 4 s watched after it)
        time.sleep(2.0)
        print(f"Hold 2 s after the restart's hand-back: {pilot.speed:.2f} m/s")
        pilot.wait("PX4's Hold braked", lambda: pilot.speed < BRAKED_MPS, 8.0)
        assert_still(pilot, 4.0, "in Hold, the restarted node waiting for its pilot")
        assert_restarted_node_held(pilot, restarted, "OFFBOARD", "AUTO.LOITER")
    finally:
        restarted.stop()
