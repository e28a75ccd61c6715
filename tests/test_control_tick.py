"""One control step on its own (``onboard/control_tick.py``): a real controller, synthetic vehicle states."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from rasmc_offboard.core.profile import Profile, load_profile
from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.core.types import ControlInput, Reference, VehicleState
from rasmc_offboard.onboard.control_tick import ControlTick
from rasmc_offboard.onboard.flight_log import FlightLog, read_flight_log
from rasmc_offboard.onboard.hover_thrust import HoverThrustEstimator
from sim_bridge.plant import make_plant

PROFILE = load_profile("paper_tuned")


@pytest.fixture
def log(tmp_path: Path) -> Iterator[FlightLog]:
    flight_log = FlightLog(tmp_path / "log.jsonl", {"scenario": "t"})
    yield flight_log
    flight_log.close()


def tick(log: FlightLog, scenario: str = "prototype_circle", setpoint: str = "attitude") -> ControlTick:
    hover = HoverThrustEstimator(PROFILE.vehicle.hover_thrust_normalised, PROFILE.vehicle.gravity_mps2)
    return ControlTick(PROFILE, load_scenario(scenario), "rasmc", setpoint, hover, log)


def test_the_trajectory_is_flown_from_where_and_how_the_vehicle_pointed_when_control_began(log: FlightLog) -> None:
    ct = tick(log)  # prototype_circle: starts at (1, 0, 2.5), heading 0
    here = VehicleState(x=10.0, y=-3.0, z=7.0, psi=1.0)
    assert not ct.started and ct.scenario_time(5.0) is None
    assert ct.begin(5000, here, None) == 0.0
    assert ct.started and ct.scenario_time(5.5) == pytest.approx(0.5)
    ref = ct.reference(0.0)
    assert (ref.x, ref.y, ref.z, ref.psi) == pytest.approx((10.0, -3.0, 7.0, 1.0))
    assert ct.start_position() == pytest.approx((10.0, -3.0, 7.0))
    assert ct.begin(5020, VehicleState(), None) == pytest.approx(0.02)  # the clock started once
    log.close()
    (start,) = [e for e in read_flight_log(log.path).events if e["event"] == "control_start"]
    assert start["origin"] == pytest.approx([9.0, -3.0, 4.5])


def test_with_auto_the_start_height_is_above_the_ground_the_vehicle_took_off_from(log: FlightLog) -> None:
    ct = tick(log)
    ct.begin(0, VehicleState(x=1.0, z=2.9), ground_z=0.3)
    assert ct.reference(0.0).z == pytest.approx(2.8)  # 2.5 m above the ground at 0.3, not where it hovers


def test_the_position_loop_runs_on_the_ticks_that_fall_on_its_period(log: FlightLog) -> None:
    ct = tick(log, setpoint="actuator")  # 200 Hz ticks, 50 Hz position loop
    due = []
    for k in range(9):
        tau = ct.begin(1000 + 5 * k, VehicleState(x=1.0, z=2.5), None)
        due.append(ct.position(tau, VehicleState(x=1.0, z=2.5)).due)
    assert due == [True, False, False, False, True, False, False, False, True]


def test_a_tick_that_comes_a_little_early_is_still_a_position_step(log: FlightLog) -> None:
    """Against a real-time autopilot the ticks jitter: on PX4 SIH with attitude setpoints (50 Hz ticks, each
    a position step) 5-35 % came a few milliseconds early, and the steps fell to the tick after them."""
    ct = tick(log)
    times = [1000, 1016, 1040, 1058, 1080, 1097, 1120, 1124, 1140]  # the 1124 of a burst is no step
    due = []
    for ms in times:
        tau = ct.begin(ms, VehicleState(x=1.0, z=2.5), None)
        due.append(ct.position(tau, VehicleState(x=1.0, z=2.5)).due)
    assert due == [True, True, True, True, True, True, True, False, True]


def test_a_setpoint_carries_the_derate_and_the_angle_boost_compensation(log: FlightLog) -> None:
    state = VehicleState(x=1.0, z=2.5, phi=0.2, theta=-0.1)
    plain, derated, boosted = (tick(log, setpoint="actuator") for _ in range(3))
    boosted.angle_boost = True
    sps = []
    for ct, derate in ((plain, 1.0), (derated, 0.5), (boosted, 1.0)):
        step = ct.position(ct.begin(0, state, None), state)
        sp, row = ct.setpoint(step, state, derate)
        sps.append(sp)
        assert row["derate"] == derate and row["thrust_norm"] == ct.last_thrust_norm
    full, half, compensated = sps
    assert half.thrust == pytest.approx(0.5 * full.thrust)
    assert half.torque == pytest.approx(tuple(0.5 * t for t in full.torque))
    assert compensated.thrust == pytest.approx(full.thrust * math.cos(0.2) * math.cos(-0.1))
    assert any(full.torque) and all(abs(t) <= 1.0 for t in full.torque)  # normalised by the torque limit


def test_after_the_trajectory_the_reference_brakes_to_rest_continuously(log: FlightLog) -> None:
    ct = tick(log)
    ct.begin(0, VehicleState(x=1.0, z=2.5), None)
    end = ct.scenario.duration_s
    before = ct.reference(end - 1e-6)
    ct.begin(round(end * 1000), VehicleState(x=1.0, z=2.5, vx=2.0), None)
    assert ct.brake(VehicleState(vx=3.0, vy=4.0)) == pytest.approx(5.0)
    at_end, later = ct.reference(end), ct.reference(end + 12.0)
    assert (at_end.x, at_end.y, at_end.vx, at_end.vy) == pytest.approx((before.x, before.y, before.vx, before.vy),
                                                                       abs=1e-4)
    assert math.hypot(later.vx, later.vy, later.vz) < 1e-3


def test_proof_of_life_is_level_at_the_current_heading_idle_on_the_ground_and_hover_in_the_air(
        log: FlightLog) -> None:
    ct = tick(log)
    ground = ct.proof_of_life(0.0, VehicleState(psi=0.7), airborne=False)
    air = ct.proof_of_life(0.0, VehicleState(psi=0.7), airborne=True)
    assert (ground.thrust, ground.roll, ground.pitch, ground.yaw) == (0.0, 0.0, 0.0, 0.7)
    assert air.thrust == ct.hover.hover
    assert ct.proof_of_life(0.0, None, airborne=True).yaw == 0.0  # no state: nothing better than heading 0


def test_the_hover_thrust_estimate_learns_only_in_control_airborne_and_in_the_nodes_mode(log: FlightLog) -> None:
    ct = tick(log)
    ct.last_thrust_norm = 0.8  # commanded well above the hover thrust, and not climbing: it is lower
    gates = [dict(in_control=False, airborne=True, in_node_mode=True),
             dict(in_control=True, airborne=False, in_node_mode=True),
             dict(in_control=True, airborne=True, in_node_mode=False)]
    for gate in gates:
        for k in range(50):
            ct.learn_hover(20 * k, 0.0, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), **gate)
    assert ct.hover.updates == 0
    for k in range(50):
        ct.learn_hover(2000 + 20 * k, 0.0, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), in_control=True, airborne=True,
                       in_node_mode=True)
    assert ct.hover.updates > 0


def test_with_the_prediction_on_half_the_response_is_predicted_and_the_gains_fit_the_rest(log: FlightLog) -> None:
    predicting = replace(PROFILE, node=replace(PROFILE.node, attitude_prediction=True))
    hover = HoverThrustEstimator(PROFILE.vehicle.hover_thrust_normalised, PROFILE.vehicle.gravity_mps2)
    ct = ControlTick(predicting, load_scenario("prototype_circle"), "rasmc", "attitude", hover, log)
    velocity_gain = ct.ctrl.position.horizontal_velocity_gain()
    ct.fit_to_parameters(0.25)  # 0.25 s + PX4's unseen 0.10 s
    assert ct.predictor is not None and ct.predictor.horizon_s == pytest.approx(0.175)
    assert ct.ctrl.horizontal_scale == pytest.approx(min(1.0, 1.0 / (velocity_gain * 0.21)))
    plain = tick(log)  # the default: no prediction, the gains fitted to the whole response
    plain.fit_to_parameters(0.25)
    assert plain.predictor is None
    assert plain.ctrl.horizontal_scale == pytest.approx(min(1.0, 1.0 / (velocity_gain * 0.35)))
    rates = ControlTick(predicting, load_scenario("prototype_circle"), "rasmc", "rates", hover, log)
    assert rates.predictor is None  # rates: the companion closes the attitude loop itself
    log.close()
    fits = [e for e in read_flight_log(log.path).events if e["event"] == "position_loop_fit"]
    assert [e["predicted_s"] for e in fits] == pytest.approx([0.175, 0.0])


@pytest.mark.parametrize("held", [True, False])
@pytest.mark.parametrize(("plant_kind", "profile_name", "roll_nm"),
                         [("paper", "paper_tuned", 2.0), ("f450", "f450", 0.05)])
def test_with_torque_setpoints_the_proof_of_life_holds_the_vehicle_level(log: FlightLog, held: bool, plant_kind: str,
                                                                         profile_name: str, roll_nm: float) -> None:
    """From PX4's OFFBOARD ACK to the HEARTBEAT that shows it (up to 1 s) the autopilot flies the proof of life.
    Under a constant roll torque (paper vehicle 2 N m; F450 0.05 N m, a 3 mm offset of its centre of mass) a
    second of it keeps the vehicle within 0.03 rad of level; zero torque (``held=False``: what the node sent
    before) lets it roll past 0.5 rad. ``pytest -s`` prints the worst roll."""
    profile = load_profile(profile_name)
    hover = HoverThrustEstimator(profile.vehicle.hover_thrust_normalised, profile.vehicle.gravity_mps2)
    ct = ControlTick(profile, load_scenario("hover"), "rasmc", "actuator", hover, log)
    plant = make_plant(plant_kind, profile)
    plant.reset((0.0, 0.0, 2.5), 0.3)
    tmax, rate = profile.limits.torque_max_nm, profile.loops.attitude_hz
    hover_n = profile.vehicle.mass_kg * profile.vehicle.gravity_mps2
    worst = 0.0
    for k in range(round(rate)):  # one second of ticks
        state = plant.true_state()
        sp = ct.proof_of_life(k / rate, state, airborne=True)
        assert sp.thrust == ct.hover.hover and sp.roll == sp.pitch == 0.0 and sp.yaw == pytest.approx(state.psi)
        torque = [sp.torque[i] * tmax[i] if held else 0.0 for i in range(3)]
        plant.advance(ControlInput(hover_n, torque[0] + roll_nm, torque[1], torque[2]), round(1.0 / (rate * plant.dt)))
        worst = max(worst, abs(plant.true_state().phi), abs(plant.true_state().theta))
    print(f"{plant_kind}, {roll_nm} N m, {'held level' if held else 'zero torque'}: worst tilt {worst:.3f} rad")
    assert worst < 0.03 if held else worst > 0.5


def test_the_level_hold_acts_only_in_the_air_and_not_with_attitude_setpoints(log: FlightLog) -> None:
    tilted = VehicleState(phi=0.2, p=0.5, psi=0.1)
    actuator = tick(log, "hover", "actuator")
    assert actuator.proof_of_life(0.0, tilted, airborne=False).torque == (0.0, 0.0, 0.0)  # idle on the ground
    roll = actuator.proof_of_life(0.005, tilted, airborne=True).torque[0]
    assert roll < -0.01  # against the tilt and the rate
    assert tick(log, "hover", "attitude").proof_of_life(0.0, tilted, airborne=True).torque == (0.0, 0.0, 0.0)


def _handed(ct: ControlTick, tau: float, state: VehicleState) -> Reference:
    """The reference the position loop is handed on the tick at ``tau``."""
    seen: list[Reference] = []
    update = ct.ctrl.position.update
    ct.ctrl.position.update = lambda t, st, ref: seen.append(ref) or update(t, st, ref)  # type: ignore[method-assign]
    ct.last_position_ms = None  # due now
    ct.position(tau, state)
    ct.ctrl.position.update = update  # type: ignore[method-assign]
    return seen[0]


def test_the_feed_forward_acceleration_is_led_by_the_response_identified_in_flight(log: FlightLog) -> None:
    ct = tick(log)  # attitude setpoints, prototype_circle: r = 1 m at 1 rad/s, so a = -(x, y) about the centre
    state = VehicleState(x=1.0, z=2.5)
    ct.begin(0, state, None)
    ct.fit_to_parameters(0.25)  # the guess before the flight: slow on purpose, so no lead from it
    assert ct.feedforward_lead_s == 0.0
    ct.fit_position_loop(2.5, 0.2, "identified in flight")
    assert ct.feedforward_lead_s == pytest.approx(0.2)
    handed, now, ahead = _handed(ct, 3.0, state), ct.reference(3.0), ct.reference(3.2)
    assert (handed.ax, handed.ay) == pytest.approx((ahead.ax, ahead.ay))
    assert (handed.ax, handed.ay) != pytest.approx((now.ax, now.ay), abs=0.05)
    assert (handed.x, handed.y, handed.z, handed.vx, handed.vy, handed.az) == \
        pytest.approx((now.x, now.y, now.z, now.vx, now.vy, now.az))  # the loops' errors are to the reference now
    log.close()
    fits = [e for e in read_flight_log(log.path).events if e["event"] == "position_loop_fit"]
    assert [e["feedforward_lead_s"] for e in fits] == pytest.approx([0.0, 0.2])


def _profile_leading(setting: str | bool) -> Profile:
    return replace(PROFILE, node=replace(PROFILE.node, feedforward_lead=setting))


@pytest.mark.parametrize(("setpoint", "setting", "autopilot", "leads"), [
    ("attitude", "auto", "px4", True), ("rates", "auto", "px4", True),
    ("attitude", "auto", "ardupilot", False),  # real ArduCopter tracked worse with it
    ("attitude", True, "ardupilot", True), ("attitude", False, "px4", False),
    ("actuator", True, "px4", False),  # the node's own attitude loop: nothing lags behind it
])
def test_where_the_feed_forward_is_led(log: FlightLog, setpoint: str, setting: str | bool, autopilot: str,
                                      leads: bool) -> None:
    hover = HoverThrustEstimator(PROFILE.vehicle.hover_thrust_normalised, PROFILE.vehicle.gravity_mps2)
    ct = ControlTick(_profile_leading(setting), load_scenario("prototype_circle"), "rasmc", setpoint, hover, log,
                     autopilot)
    ct.begin(0, VehicleState(x=1.0, z=2.5), None)
    ct.fit_position_loop(2.5, 0.2, "identified in flight")
    assert ct.feedforward_lead_s == (0.2 if leads else 0.0)
    handed, ahead, now = _handed(ct, 3.0, VehicleState(x=1.0, z=2.5)), ct.reference(3.2), ct.reference(3.0)
    assert (handed.ax, handed.ay) == pytest.approx((ahead.ax, ahead.ay) if leads else (now.ax, now.ay))
