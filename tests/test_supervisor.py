"""The safety supervisor's rules one at a time (``onboard/supervisor.py``): rule X fires when Y, and the action is Z."""

from __future__ import annotations

import math

import pytest

from rasmc_offboard.core.safety import Geofence, SafetyConfig
from rasmc_offboard.core.types import Reference, VehicleState
from rasmc_offboard.onboard.setpoints import Setpoint
from rasmc_offboard.onboard.supervisor import HandBack, SafetySupervisor, hand_back_action, may_stream, sendable

ORIGIN = (0.0, 0.0, 2.5)


def supervisor(**safety: object) -> SafetySupervisor:
    return SafetySupervisor(SafetyConfig(**safety), "OFFBOARD")  # type: ignore[arg-type]


def test_setpoints_go_out_in_the_nodes_mode_and_to_px4_only_where_it_ignores_them() -> None:
    assert may_stream("px4", "OFFBOARD", "OFFBOARD", ready=True)
    assert may_stream("px4", "AUTO.LOITER", "OFFBOARD", ready=True)  # PX4's proof of life before OFFBOARD
    assert may_stream("ardupilot", "GUIDED_NOGPS", "GUIDED_NOGPS", ready=True)
    assert not may_stream("ardupilot", "GUIDED", "GUIDED_NOGPS", ready=True)  # ArduCopter obeys them in GUIDED
    assert not may_stream("ardupilot", "LOITER", "GUIDED_NOGPS", ready=True)  # and needs no proof of life
    for autopilot, mode in (("px4", "AUTO.LOITER"), ("px4", "OFFBOARD"), ("ardupilot", "GUIDED_NOGPS")):
        assert not may_stream(autopilot, mode, mode if autopilot == "ardupilot" else "OFFBOARD", ready=False)


def test_a_non_finite_setpoint_is_replaced_by_the_last_good_one_or_withheld() -> None:
    good, bad = Setpoint("attitude", 0.5, 0.1, 0.0, 0.0), Setpoint("attitude", math.nan, 0.1, 0.0, 0.0)
    assert sendable(good, None) is good
    assert sendable(bad, good) is good
    assert sendable(bad, None) is None
    assert sendable(Setpoint("actuator", 0.5, 0.0, 0.0, 0.0, (0.0, math.inf, 0.0)), good) is good


def test_telemetry_loss_fires_after_the_timeout_and_says_how_long_the_node_flew_blind() -> None:
    sup = supervisor(telemetry_timeout_s=0.3)
    assert sup.telemetry_lost(100.0) is None  # nothing received yet: the connect timeout's business
    sup.watchdog.feed(100.0)
    assert sup.telemetry_lost(100.29) is None
    reason, latency = sup.telemetry_lost(100.35) or ("", 0.0)
    assert "no telemetry" in reason and latency == pytest.approx(0.35)


def test_the_geofence_fires_first_and_alone() -> None:
    sup = supervisor(geofence=Geofence(radius_m=5.0))
    outside = VehicleState(x=6.0, z=2.5)
    fence, error = sup.measure(outside, Reference(x=0.0, z=2.5), ORIGIN)
    assert fence is not None and "geofence" in fence and error == pytest.approx(6.0)
    assert sup.flight_guards(1.0, outside, fence, error) == fence
    assert sup.measure(VehicleState(x=4.0, z=2.5), Reference(x=4.0, z=2.5), ORIGIN) == (None, 0.0)


def test_the_tracking_guard_fires_on_a_sustained_error_after_the_start_transient() -> None:
    sup = supervisor(tracking_error_max_m=1.0, tracking_error_time_s=1.0, tracking_guard_after_s=5.0)
    level = VehicleState(z=2.5)
    assert sup.flight_guards(1.0, level, None, 3.0) is None  # the start transient is not judged
    assert sup.flight_guards(6.0, level, None, 3.0) is None  # above the bound, not yet for long
    reason = sup.flight_guards(7.0, level, None, 3.0)
    assert reason is not None and reason.startswith("tracking error")


def test_the_oscillation_guard_fires_on_a_sustained_fast_roll_swing() -> None:
    sup = supervisor(oscillation_max_rad=0.5, oscillation_min_hz=0.4, oscillation_window_s=4.0)
    reason = None
    for k in range(300):  # 1 Hz, +-0.4 rad, 50 Hz for 6 s
        t = k * 0.02
        reason = reason or sup.flight_guards(t, VehicleState(phi=0.4 * math.sin(2 * math.pi * t)), None, 0.0)
    assert reason is not None and reason.startswith("roll oscillation")


def test_pilot_override_counts_only_while_the_node_has_control_and_only_once() -> None:
    sup = supervisor()
    assert not sup.pilot_override(False, "POSCTL", None)  # before control (or handing back): not an override
    assert not sup.pilot_override(True, "OFFBOARD", 1.0)  # the node's own mode
    assert sup.pilot_override(True, "POSCTL", 2.5)
    assert (sup.override_detected, sup.override_t_s) == (True, 2.5)
    assert not sup.pilot_override(True, "ALTCTL", 3.0)  # recorded once
    assert sup.override_t_s == 2.5


def test_the_first_failsafe_counts_with_the_rules_action_or_the_profiles() -> None:
    sup = supervisor(failsafe_action="land")
    assert sup.trip("no telemetry", 3.0, None, 0.31)
    assert sup.failsafe == {"triggered": True, "reason": "no telemetry", "t_s": pytest.approx(3.31),
                            "detection_latency_s": 0.31, "action": "land"}  # telemetry froze: t is later
    assert not sup.trip("geofence", 4.0, "hold", None)
    assert sup.failsafe["reason"] == "no telemetry"
    other = supervisor(failsafe_action="land")
    assert other.trip("geofence", 4.0, "hold", None) and other.failsafe["action"] == "hold"


def hand_back(reason: str = "done", action: str | None = None, *, had_control: bool = True, auto: bool = False,
              autopilot: str = "px4", armed: bool = True, mode: str = "OFFBOARD", on_ground: bool = False,
              taking_off: bool = False) -> HandBack:
    return hand_back_action(reason, action, had_control=had_control, auto=auto, autopilot=autopilot, armed=armed,
                            mode=mode, node_mode="OFFBOARD" if autopilot == "px4" else "GUIDED_NOGPS",
                            on_ground=on_ground, taking_off=taking_off)


def test_the_hand_back_fits_the_vehicles_state() -> None:
    assert hand_back("override") == HandBack.WATCH  # the pilot has it
    assert hand_back("signal", had_control=False) == HandBack.NOTHING  # never ours
    assert hand_back("signal") == HandBack.HOLD  # SIGTERM mid-flight hands back
    assert hand_back("signal", had_control=False, auto=True) == HandBack.HOLD  # --auto armed it: ours
    assert hand_back("done") == HandBack.HOLD  # field: airborne -> Hold
    assert hand_back("done", auto=True) == HandBack.LAND_AND_DISARM
    assert hand_back("failsafe", "land") == HandBack.LAND
    assert hand_back("failsafe", "land", auto=True) == HandBack.LAND_AND_DISARM
    assert hand_back("failsafe", "hold", auto=True) == HandBack.HOLD
    assert hand_back("signal", "land") == HandBack.HOLD  # the failsafe's action only for a failsafe


def test_on_the_ground_disarm_or_hold_but_a_takeoff_under_way_is_held() -> None:
    assert hand_back("done", auto=True, on_ground=True) == HandBack.DISARM
    assert hand_back("done", on_ground=True) == HandBack.HOLD
    assert hand_back("signal", auto=True, on_ground=True, taking_off=True) == HandBack.HOLD


def test_a_disarmed_vehicle_is_never_landed_and_px4_is_taken_out_of_offboard() -> None:
    assert hand_back("done", armed=False, mode="OFFBOARD") == HandBack.HOLD
    assert hand_back("done", auto=True, armed=False, mode="AUTO.LAND") == HandBack.LEAVE
    assert hand_back("done", autopilot="ardupilot", armed=False, mode="GUIDED_NOGPS") == HandBack.LEAVE
