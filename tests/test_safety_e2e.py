"""Each safety promise of the node, flown against the bridge and judged by what crossed the wire.

Every test here looks at what the node sent (through ``conftest.Relay``), what mode the vehicle
ended in and who asked for it (the bridge's own event log: "mode AUTO.LOITER (commanded)" is a
DO_SET_MODE, "(offboard loss)" is PX4's own failsafe), never at node internals. A mechanism that
never fires ends the node's run at the harness deadline and fails the test; it never hangs.
Instances 100-119 (see ``conftest.py``).
"""

from __future__ import annotations

import itertools
import math
import struct

import pytest
from pymavlink.dialects.v20 import common as mavlink
from safety_harness import all_finite, setpoint_values

from rasmc_offboard.core import frames, modes
from rasmc_offboard.lab.experiment import prepare, simulate
from rasmc_offboard.onboard import exit_codes

PX4_HOLD = modes.do_set_mode_params("px4", "AUTO.LOITER")
PX4_LAND = modes.do_set_mode_params("px4", "AUTO.LAND")
FORBIDDEN_ONBOARD = ("sim_bridge", "numba", "matplotlib", "scipy")

# Climb to 1.5 m above where control began and hold it.
HOVER = ("name: hover_short\nplant: paper\nduration_s: {duration}\n"
         "trajectory: {{kind: hover, center_m: [0.0, 0.0, 1.5]}}\n")


def hover(duration_s: float) -> str:
    return HOVER.format(duration=duration_s)


def profile(safety_yaml: str = "", node_yaml: str = "") -> str:
    text = "base: paper_tuned\nname: safety_test\n"
    if safety_yaml:
        text += f"safety: {{{safety_yaml}}}\n"
    if node_yaml:
        text += f"node: {{{node_yaml}}}\n"
    return text


def assert_handed_back_by_the_node(flight, mode_params: tuple[float, ...], mode: str) -> None:
    """The vehicle ended in ``mode`` because the node asked for it, and the node's stream had stopped."""
    assert flight.code == exit_codes.FAILSAFE, flight.output[-2000:]
    assert flight.vehicle["mode"] == mode and not flight.vehicle["crashed"]
    assert flight.bridge_events(f"mode {mode} (commanded)"), flight.status["events"]
    assert flight.vehicle["failsafes"] == 0, flight.status["events"]  # PX4's own offboard-loss never fired
    hand_back = [f for f in flight.commands(mavlink.MAV_CMD_DO_SET_MODE)
                 if (f.msg.param1, f.msg.param2, f.msg.param3) == mode_params]
    assert hand_back, flight.set_mode_commands()
    after = [f for f in flight.setpoints() if f.n > hand_back[0].n]
    assert after == [], f"{len(after)} setpoints after the hand-back"


def stamp_s(frame) -> float:
    """The autopilot time a setpoint answers (its echoed ``time_boot_ms``)."""
    msg = frame.msg
    return msg.time_usec / 1e6 if msg.get_type() == "SET_ACTUATOR_CONTROL_TARGET" else msg.time_boot_ms / 1e3


def control_start_s(flight) -> float:
    """When control began, in autopilot time: the first setpoint after the HEARTBEAT showed OFFBOARD
    (a mode counts only when the HEARTBEAT shows it; the node's request is not enough)."""
    offboard = next(f for f in flight.received("HEARTBEAT") if f.msg.get_srcComponent() == 1
                    and f.msg.custom_mode == modes.PX4_MODES["OFFBOARD"])
    return stamp_s(next(f for f in flight.setpoints() if f.n > offboard.n))


# --- an exception in the control path ------------------------------------------------------------

RAISE_IN_POSITION_LOOP = """
from rasmc_offboard.core.controllers.rasmc import RasmcPosition
_update = RasmcPosition.update
def update(self, t, st, ref):
    if t >= 3.0:
        raise ZeroDivisionError("a bug planted in the position loop at 3 s")
    return _update(self, t, st, ref)
RasmcPosition.update = update
"""


def test_an_exception_in_the_control_path_hands_back_to_hold(node_flights) -> None:
    flight = node_flights.fly(100, hover(10.0), bug=RAISE_IN_POSITION_LOOP, node_args=("--setpoint", "actuator"))
    assert_handed_back_by_the_node(flight, PX4_HOLD, "AUTO.LOITER")
    (failsafe,) = flight.events("failsafe")
    assert "ZeroDivisionError" in failsafe["reason"] and failsafe["action"] == "hold"
    # the stream stopped at the tick that raised: the last setpoint answers the telemetry of 3 s
    assert stamp_s(flight.setpoints()[-1]) - control_start_s(flight) == pytest.approx(3.0, abs=0.011)


@pytest.mark.parametrize("failsafe_action", ["hold", "land"])
def test_the_failsafe_commands_the_profiles_action(node_flights, failsafe_action: str) -> None:
    """``safety.failsafe_action: land`` is honoured: the same failure commands LAND, not Hold."""
    instance = {"hold": 101, "land": 102}[failsafe_action]
    flight = node_flights.fly(instance, hover(10.0), profile=profile(f"failsafe_action: {failsafe_action}"),
                              bug=RAISE_IN_POSITION_LOOP, node_args=("--setpoint", "actuator"))
    expected, other = (PX4_HOLD, PX4_LAND) if failsafe_action == "hold" else (PX4_LAND, PX4_HOLD)
    assert_handed_back_by_the_node(flight, expected, "AUTO.LOITER" if failsafe_action == "hold" else "AUTO.LAND")
    assert other not in flight.set_mode_commands()
    (failsafe,) = flight.events("failsafe")
    assert failsafe["action"] == failsafe_action


# --- a non-finite setpoint ------------------------------------------------------------------------

NAN_TORQUES = """
import itertools
import math
from rasmc_offboard.core.controllers.rasmc import RasmcAttitude
from rasmc_offboard.core.types import BodyTorques
_update = RasmcAttitude.update
def update(self, t, st, target):
    torques = _update(self, t, st, target)
    return BodyTorques(math.nan, math.nan, math.nan) if 3.0 <= t < 3.1 else torques
RasmcAttitude.update = update
"""

NAN_THRUST = """
import dataclasses, math
from rasmc_offboard.core.controllers.rasmc import RasmcPosition
_update = RasmcPosition.update
def update(self, t, st, ref):
    target = _update(self, t, st, ref)
    return dataclasses.replace(target, thrust_n=math.nan) if 3.0 <= t < 3.1 else target
RasmcPosition.update = update
"""


@pytest.mark.parametrize(("setpoint", "bug", "ticks", "instance"),
                         [("actuator", NAN_TORQUES, 20, 103), ("attitude", NAN_THRUST, 5, 104)])
def test_a_non_finite_setpoint_never_reaches_the_vehicle(node_flights, setpoint: str, bug: str, ticks: int,
                                                         instance: int) -> None:
    """The controller returns NaN for 0.1 s: the last good setpoint goes instead, and the flight goes on."""
    flight = node_flights.fly(instance, hover(6.0), bug=bug, node_args=("--setpoint", setpoint))
    assert flight.code == 0, flight.output[-2000:]
    assert flight.status["setpoints_rejected"] == 0  # the vehicle never received a non-finite setpoint
    sent = flight.setpoints()
    assert sent and all(all_finite(setpoint_values(f.msg)) for f in sent)
    assert flight.summary["link"]["nonfinite_setpoints_blocked"] == ticks
    t0 = control_start_s(flight)
    window = [f for f in sent if 3.0 - 1e-6 <= stamp_s(f) - t0 < 3.1 - 1e-6]
    before = [f for f in sent if stamp_s(f) - t0 < 3.0 - 1e-6][-1]
    assert len(window) == ticks
    assert all(setpoint_values(f.msg) == setpoint_values(before.msg) for f in window)  # the last good one, held
    assert flight.summary["outcome"]["reason"] == "done"
    assert flight.vehicle["landed"] and not flight.vehicle["armed"] and not flight.vehicle["crashed"]


# --- telemetry loss -------------------------------------------------------------------------------

def telemetry_loss(at_s: float) -> str:
    return hover(10.0) + f"link:\n  telemetry_dropouts:\n    - {{start_s: {at_s}}}\n"


def test_telemetry_loss_hands_back_to_hold_before_px4s_own_failsafe(node_flights) -> None:
    """Real time: the link goes silent at 3 s; the node (not PX4's offboard-loss failsafe) commands Hold."""
    flight = node_flights.fly(105, telemetry_loss(3.0), realtime=True, node_args=("--setpoint", "attitude"),
                              deadline_s=30.0)
    assert_handed_back_by_the_node(flight, PX4_HOLD, "AUTO.LOITER")
    failsafe = flight.summary["failsafe"]
    assert failsafe["triggered"] and "no telemetry" in failsafe["reason"]
    assert failsafe["detection_latency_s"] < 0.5
    assert failsafe["t_s"] == pytest.approx(3.0 + failsafe["detection_latency_s"], abs=0.1)


def test_telemetry_lost_during_the_auto_takeoff_ends_the_flight_at_once(node_flights) -> None:
    """Real time: ATTITUDE and LOCAL_POSITION_NED stop once the autopilot's takeoff has begun. The node
    armed the vehicle: it hands back to Hold after the telemetry timeout, not after the 2-minute mission
    timeout (it used to wait that long, blind)."""
    seen = {"takeoff": False}

    def silence_after_takeoff(relay, msg):
        # Climbing, not the HEARTBEAT's AUTO.TAKEOFF: PX4 shows a mode at its 1 Hz beat, and a 2 m takeoff
        # can fall between two beats.
        if msg.get_type() == "LOCAL_POSITION_NED" and msg.z < -0.3:
            seen["takeoff"] = True
        if seen["takeoff"] and msg.get_type() in ("ATTITUDE", "LOCAL_POSITION_NED"):
            return []
        return None

    in_the_air = ("name: hover_high\nplant: paper\nduration_s: 10.0\n"  # --auto: the autopilot's takeoff first
                  "trajectory: {kind: hover, center_m: [0.0, 0.0, 2.0]}\ninitial: {position_m: [0.0, 0.0, 2.0]}\n")
    flight = node_flights.fly(121, in_the_air, realtime=True, node_args=("--setpoint", "attitude"),
                              tamper=silence_after_takeoff, deadline_s=30.0)
    assert seen["takeoff"]
    assert flight.code == exit_codes.FAILSAFE, flight.output[-2000:]
    failsafe = flight.summary["failsafe"]
    assert "no telemetry" in failsafe["reason"] and "during the --auto mission" in failsafe["reason"]
    assert failsafe["detection_latency_s"] < 0.5
    assert flight.events("control_start") == []
    assert flight.vehicle["mode"] == "AUTO.LOITER" and flight.vehicle["armed"] and not flight.vehicle["crashed"]


def test_telemetry_that_turns_non_finite_stops_the_stream_and_hands_back(node_flights) -> None:
    """Real time: from 3 s on every ATTITUDE still arrives but is NaN. None is used; the node holds its last
    setpoint until its watchdog fires, then stops answering and commands Hold."""
    seen = {"offboard_ms": None, "last_ms": 0, "corrupted": 0, "hold_lost": 0}

    def corrupt(relay, msg):
        kind = msg.get_type()
        if kind == "HEARTBEAT" and seen["offboard_ms"] is None and msg.custom_mode == modes.PX4_MODES["OFFBOARD"]:
            seen["offboard_ms"] = seen["last_ms"]
        if kind != "ATTITUDE":
            return None
        seen["last_ms"] = msg.time_boot_ms
        if seen["offboard_ms"] is None or msg.time_boot_ms - seen["offboard_ms"] < 3000:
            return None
        seen["corrupted"] += 1
        return [mavlink.MAVLink_attitude_message(msg.time_boot_ms, math.nan, msg.pitch, msg.yaw, msg.rollspeed,
                                                 msg.pitchspeed, msg.yawspeed)]

    def lose_first_hold(msg) -> bool:
        """The hand-back then waits 0.5 s for its retry: the stream must not run meanwhile either."""
        hold = msg.get_type() == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_DO_SET_MODE \
            and (msg.param1, msg.param2, msg.param3) == PX4_HOLD
        if not hold or seen["hold_lost"]:
            return False
        seen["hold_lost"] = 1
        return True

    flight = node_flights.fly(106, hover(10.0), realtime=True, node_args=("--setpoint", "attitude"), tamper=corrupt,
                              drop=lose_first_hold, deadline_s=30.0)
    assert_handed_back_by_the_node(flight, PX4_HOLD, "AUTO.LOITER")
    (lost,) = flight.dropped
    assert [f for f in flight.setpoints() if f.wall_s > lost.wall_s] == []  # stopped before the hand-back began
    assert "no telemetry" in flight.summary["failsafe"]["reason"]
    rejected = flight.summary["link"]["telemetry_rejected"]
    assert seen["corrupted"] > 0 and 0 < rejected["non_finite"] <= seen["corrupted"]
    # what went out after the first NaN sample: only the last good setpoint, repeated, and nothing after Hold
    first_nan_ms = seen["offboard_ms"] + 3000
    held = [f for f in flight.setpoints() if f.msg.time_boot_ms >= first_nan_ms]
    good = [f for f in flight.setpoints() if f.msg.time_boot_ms < first_nan_ms]
    assert held and all(setpoint_values(f.msg) == setpoint_values(good[-1].msg) for f in held)
    assert len(held) < 50  # 0.3 s of 50 Hz ticks, held; under 1 s (PX4's own COM_OF_LOSS_T) even on a slow machine


def test_the_node_asks_for_its_telemetry_rates(node_flights) -> None:
    """SET_MESSAGE_INTERVAL for ATTITUDE at the control rate (50 Hz with attitude setpoints) and
    LOCAL_POSITION_NED at the position loop's; in real time the bridge then streams at those rates
    (its own defaults are 100 Hz and 30 Hz)."""
    flight = node_flights.fly(107, hover(3.0), realtime=True, node_args=("--setpoint", "attitude"))
    assert flight.code == 0, flight.output[-2000:]
    intervals = {int(f.msg.param1): f.msg.param2 for f in flight.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)}
    assert intervals[mavlink.MAVLINK_MSG_ID_ATTITUDE] == pytest.approx(20_000)
    assert intervals[mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == pytest.approx(20_000)
    acks = [f.msg.result for f in flight.received("COMMAND_ACK") if f.msg.command == 511]
    assert acks and set(acks) == {0}
    in_flight = [f.msg.time_boot_ms for f in flight.received("ATTITUDE")][20:-20]
    steps = sorted(b - a for a, b in itertools.pairwise(in_flight))
    assert steps[len(steps) // 2] == 20  # ms, in the vehicle's own time


# --- ArduPilot: thrust is a climb rate unless GUID_OPTIONS bit 3 ------------------------------------

@pytest.mark.parametrize(("guid_options", "instance"), [(0, 108), (7, 109)])
def test_ardupilot_attitude_setpoints_are_refused_without_guid_options_bit_3(node_flights, guid_options: int,
                                                                             instance: int) -> None:
    flight = node_flights.fly(instance, hover(4.0), bridge_args=("--autopilot", "ardupilot"),
                              node_args=("--autopilot", "ardupilot", "--setpoint", "attitude"),
                              setup=lambda relay: relay.set_param("GUID_OPTIONS", float(guid_options)))
    assert flight.code == 2, flight.output[-2000:]  # refused: bad configuration, not worth a restart
    assert "GUID_OPTIONS" in flight.output
    assert flight.setpoints() == []  # not one setpoint went out
    assert flight.commands(mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == [] and flight.set_mode_commands() == []
    assert flight.status["setpoints"] == 0 and not flight.vehicle["armed"]


def test_ardupilot_attitude_setpoints_fly_with_guid_options_bit_3(node_flights) -> None:
    flight = node_flights.fly(110, hover(4.0), bridge_args=("--autopilot", "ardupilot"),
                              node_args=("--autopilot", "ardupilot", "--setpoint", "attitude"),
                              setup=lambda relay: relay.set_param("GUID_OPTIONS", 8.0))
    assert flight.code == 0, flight.output[-2000:]
    assert flight.summary["outcome"]["reason"] == "done" and len(flight.setpoints()) > 100
    assert not flight.vehicle["crashed"]


# --- flown relative to where and how the vehicle pointed when control began -------------------------

def test_the_trajectory_is_flown_from_the_start_position_and_heading(node_flights) -> None:
    """The scenario says: start at (2, 1, 0) facing 0, climb to (2, 1, 1.5). The vehicle stands at (1.5, -1, 0)
    facing 1 rad (ENU; its local position, which is all the node sees, is 0 there). Flown relative to where
    and how it pointed when control began, it climbs 1.5 m straight up and keeps its heading: every attitude
    setpoint points at 1 rad."""
    scenario = ("name: offset\nplant: paper\nduration_s: 5.0\ninitial: {position_m: [2.0, 1.0, 0.0]}\n"
                "trajectory: {kind: hover, center_m: [2.0, 1.0, 1.5]}\n")
    vehicle = hover(5.0) + "initial: {position_m: [1.5, -1.0, 0.0], yaw_rad: 1.0}\n"
    flight = node_flights.fly(111, scenario, bridge_scenario=vehicle, node_args=("--setpoint", "attitude"))
    assert flight.code == 0, flight.output[-2000:]
    yaws = [frames.enu_euler_from_quat_ned(tuple(f.msg.q))[2] for f in flight.setpoints()]
    assert len(yaws) > 100 and max(abs(y - 1.0) for y in yaws) < 0.01
    local = [(f.msg.x, f.msg.y, f.msg.z) for f in flight.received("LOCAL_POSITION_NED")]
    assert max(math.hypot(north, east) for north, east, _ in local) < 0.1  # straight up and down
    assert -min(down for _, _, down in local) == pytest.approx(1.5, abs=0.1)
    x, y, _ = flight.vehicle["position_enu_m"]
    assert math.hypot(x - 1.5, y + 1.0) < 0.1  # and landed where it started


# --- the tuned RASMC's own accuracy on paper_helix --------------------------------------------------

# Bounds on paper_helix with config/paper_tuned.yaml: about 25 % above what the README's tables report
# (offline and over MAVLink), so a controller that loses a term or a sign fails them.
HELIX_BOUNDS = {  # phase: (pos max m, pos RMS m, att max rad)
    "nominal": (0.13, 0.065, 0.02),
    "disturbance": (0.065, 0.045, 0.11),
    "fault": (0.07, 0.04, 0.12),
}


def assert_helix_accuracy(result: dict) -> None:
    for name, (pos_max, pos_rms, att_max) in HELIX_BOUNDS.items():
        phase = result["phases"][name]
        assert phase["pos_err_max_m"] < pos_max, (name, phase)
        assert phase["pos_err_rms_m"] < pos_rms, (name, phase)
        assert phase["att_err_max_rad"] < att_max, (name, phase)
    assert result["transient"]["settled"] and result["transient"]["settling_time_s"] < 3.0


def test_tuned_rasmc_tracks_paper_helix_within_bounds_offline() -> None:
    result, _ = simulate(prepare("paper_helix", "paper", "paper_tuned"), "rasmc")
    assert_helix_accuracy(result)


def test_tuned_rasmc_tracks_paper_helix_within_bounds_over_mavlink(node_flights) -> None:
    from rasmc_offboard.lab.report import build_report

    flight = node_flights.fly(112, "paper_helix", node_args=("--setpoint", "actuator"), deadline_s=90.0)
    assert flight.code == 0, flight.output[-2000:]
    result, _, _ = build_report(str(flight.log_path))
    assert_helix_accuracy(result)
    assert not any(m.split(".")[0] in FORBIDDEN_ONBOARD for m in flight.modules)  # a whole flight's imports


# --- retries of fault injections --------------------------------------------------------------------

def test_a_lost_fault_injection_and_a_lost_clear_are_sent_again(node_flights, tmp_path) -> None:
    """The relay loses the node's first MAV_CMD_INJECT_FAILURE and its first clear: both go again."""
    lost: list[float] = []

    def lose_first(msg) -> bool:
        if msg.get_type() == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_INJECT_FAILURE \
                and msg.param2 not in lost:
            lost.append(msg.param2)
            return True
        return False

    def enable_failure_injection(relay) -> None:
        one = struct.unpack("<f", struct.pack("<i", 1))[0]  # PX4 sends INT32 parameters bytewise
        relay.set_param("SYS_FAILURE_EN", one, mavlink.MAV_PARAM_TYPE_INT32)

    plan = tmp_path / "plan.yaml"
    plan.write_text("min_altitude_m: 1.0\nabort_error_m: 5.0\n"
                    "events: [{t_s: 3.0, kind: motor_off, motor: 1, end_s: 3.1}]\n")
    # A motor off until the retried clear lands (0.6 s) is a hard knock: this test is about the retries, so
    # the tracking and oscillation guards are widened rather than the fault made milder (the roll swings
    # about 2 rad peak to peak while it recovers, at the oscillation guard's limit).
    flight = node_flights.fly(113, hover(12.0), setup=enable_failure_injection, drop=lose_first,
                              profile=profile("tracking_error_max_m: 5.0, oscillation_max_rad: 4.0"),
                              node_args=("--setpoint", "actuator", "--fault-plan", str(plan),
                                         "--allow-fault-injection"))
    assert flight.code == 0, flight.output[-2000:]
    assert sorted(lost) == [0.0, 1.0]  # one OFF and one OK (the clear) never reached the vehicle
    sent = [(f.msg.param1, f.msg.param2, f.msg.param3) for f in flight.commands(mavlink.MAV_CMD_INJECT_FAILURE)]
    off, clear = (101.0, 1.0, 1.0), (101.0, 0.0, 1.0)  # SYSTEM_MOTOR, OFF / OK, motor 1
    assert off in sent and clear in sent and sent.index(off) < sent.index(clear)  # the retries, which did
    assert flight.vehicle["failures_injected"] == 2 and flight.vehicle["motor_faults"] == {}
