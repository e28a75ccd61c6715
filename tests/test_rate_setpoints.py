"""Body-rate setpoints (``--setpoint rates``): the reduction of the torque law, and flights on both personalities."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink import mavutil

from rasmc_offboard.core.shaping import sqrt_controller
from rasmc_offboard.core.types import AttitudeTarget, VehicleState
from rasmc_offboard.lab.sitl import SitlOptions, run_sitl
from rasmc_offboard.onboard import exit_codes
from rasmc_offboard.onboard.control_tick import UNSHAPED_RATES_RESPONSE_FACTOR, ControlTick
from rasmc_offboard.onboard.flight_log import read_flight_log
from rasmc_offboard.onboard.rate_command import RateCommand, TargetShaping
from sim_bridge.attitude_shaping import PX4_RATE_DELAY_S, Px4Response

ARDUCOPTER = TargetShaping(0.15, (math.radians(1100.0), math.radians(1100.0), math.radians(270.0)))  # its defaults


def test_rate_command_puts_the_error_on_the_sliding_surface() -> None:
    """Level, no command motion: p, q, r = c e, so e' = -c e (s = e' + c e = 0)."""
    rc = RateCommand((10.0, 8.0, 2.0), (3.84, 3.84, 3.49), 0.02, 0.005)
    target = AttitudeTarget(10.0, 0.05, -0.02, 0.3)
    rc.new_target(target)
    rc.new_target(target)
    p, q, r = rc.body_rates(VehicleState(), target)
    assert (p, q, r) == pytest.approx((0.5, -0.16, 0.6))
    assert rc.body_rates(VehicleState(), AttitudeTarget(10.0, 1.0, 0.0, 0.0))[0] == pytest.approx(3.84)  # limited


def test_rate_command_feeds_forward_the_commands_own_rate() -> None:
    rc = RateCommand((10.0, 10.0, 2.0), (10.0, 10.0, 10.0), 0.02, 0.005)
    for k in range(200):  # roll command ramping at 0.5 rad/s, tracked exactly
        rc.new_target(AttitudeTarget(10.0, 0.01 * k, 0.0, 0.0))
    state = VehicleState(phi=1.99)
    assert rc.body_rates(state, AttitudeTarget(10.0, 1.99, 0.0, 0.0))[0] == pytest.approx(0.5, rel=1e-3)


def test_without_feed_forward_the_rate_command_is_px4s_attitude_p_loop() -> None:
    """PX4's own attitude loop on an offboard target: rate = MC_*_P x error, nothing fed forward."""
    rc = RateCommand((4.0, 4.0, 2.8), (10.0, 10.0, 10.0), 0.02, 0.005,
                     feed_forward=False)  # as ControlTick builds it for every controller but the paper's RASMC
    for k in range(200):
        rc.new_target(AttitudeTarget(10.0, 0.01 * k, 0.0, 0.0))
    assert rc.body_rates(VehicleState(phi=1.89), AttitudeTarget(10.0, 1.99, 0.0, 0.0))[0] == pytest.approx(0.4)
    assert rc.time_constant_s == pytest.approx(0.25)


def test_the_square_root_controller_is_linear_near_zero_and_stops_at_its_acceleration_beyond() -> None:
    assert sqrt_controller(0.01, 10.0, 19.2, 0.0) == pytest.approx(0.1)  # within accel / p^2 = 0.19 rad
    assert sqrt_controller(-0.5, 10.0, 19.2, 0.0) == pytest.approx(-math.sqrt(2 * 19.2 * (0.5 - 0.096)))
    assert sqrt_controller(0.5, 10.0, 0.0, 0.0) == pytest.approx(5.0)  # no limit: linear
    assert sqrt_controller(0.001, 1000.0, 0.0, 0.005) == pytest.approx(0.2)  # never past the target in one step


def _step(rc: RateCommand, roll: float, ticks: int) -> list[float]:
    """A roll step of ``roll`` flown by a vehicle that follows each rate command exactly; the roll rates."""
    state, out = VehicleState(), []
    target = AttitudeTarget(10.0, roll, 0.0, 0.0)
    for _ in range(ticks):
        rc.new_target(target)
        p = rc.body_rates(state, target)[0]
        out.append(p)
        state = VehicleState(phi=state.phi + p * rc.tick_s)
    return out


def test_a_shaped_target_asks_for_rates_the_autopilot_can_slew_to_and_stop_from() -> None:
    """ArduCopter slews each rate setpoint at ATC_ACCEL_R_MAX: shaped, the command does too and stops on the
    target; unshaped, a 0.5 rad step asks at once for the limit, 3.84 rad/s (what rang on real ArduCopter)."""
    raw = _step(RateCommand((10.0, 10.0, 2.0), (3.84, 3.84, 3.49), 0.02, 0.005), 0.5, 400)
    assert raw[0] == pytest.approx(3.84)
    rc = RateCommand((10.0, 10.0, 2.0), (3.84, 3.84, 3.49), 0.02, 0.005)
    rc.shape(ARDUCOPTER)
    shaped = _step(rc, 0.5, 400)
    accel = ARDUCOPTER.accel_max[0]
    steps = [b - a for a, b in zip([0.0, *shaped], shaped, strict=False)]
    assert max(abs(d) for d in steps) <= 1.1 * accel * 0.005  # slewed about as ArduCopter would (+ c e)
    assert max(shaped) < 3.84 and abs(shaped[-1]) < 1e-3  # below the limit, and at rest on the target


def test_the_shaped_target_starts_again_from_the_vehicle_when_control_begins() -> None:
    rc = RateCommand((10.0, 10.0, 2.0), (3.84, 3.84, 3.49), 0.02, 0.005)
    rc.shape(ARDUCOPTER)
    _step(rc, 0.5, 100)
    rc.restart()
    tilted = VehicleState(phi=0.3)
    assert rc.body_rates(tilted, AttitudeTarget(10.0, 0.3, 0.0, 0.0))[0] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(("autopilot", "instance"), [("px4", 136), ("ardupilot", 137)])
def test_rates_fly_hover_on_both_personalities(tmp_path: Path, autopilot: str, instance: int) -> None:
    """FT-RASMC; the paper's RASMC, whose rate command is its surface law, rings on PX4 here as on real SIH."""
    result, code = run_sitl(SitlOptions(scenario="motor_loss_30", config="f450", setpoint="rates", autopilot=autopilot,
                                        controller="ftrasmc", instance=instance, out_dir=tmp_path))
    assert code == 0 and result["outcome"]["reason"] == "done", result["outcome"]
    assert result["phases"]["nominal"]["pos_err_max_m"] < 0.15
    assert result["phases"]["fault"]["pos_err_max_m"] < 0.3
    conn = mavutil.mavlink_connection(result["logs"]["tlog"], dialect="common")
    sent = []
    while (msg := conn.recv_match(type="SET_ATTITUDE_TARGET")) is not None:
        if msg.get_srcComponent() == 191:
            sent.append(msg)
    assert sent and all(m.type_mask == 128 for m in sent)  # body rates + thrust, attitude ignored
    assert max(abs(m.body_roll_rate) for m in sent) > 0.01 and all(math.isfinite(m.body_pitch_rate) for m in sent)
    assert read_flight_log(result["logs"]["flight_log"]).header["setpoint"] == "rates"


def test_the_position_loop_is_fitted_on_both_and_px4s_rate_command_is_its_attitude_p_loop(tmp_path: Path) -> None:
    """ArduCopter's ATC_INPUT_TC and ATC_ACCEL_*_MAX shape the targets; on PX4 the rate command is P times the
    error, as PX4's own attitude loop, nothing fed forward. On both the position loop is fitted to the response,
    before the flight and again from the response identified in flight. On real PX4 SIH the unfitted loop rang at
    0.5 Hz into the oscillation guard (LQR and FT-RASMC), and so did the fitted one with the feed-forward
    (docs/real-sitl-results.md). Identified in flight: 0.16 s on both (the bridge's PX4 delays rate setpoints as
    SIH does, ``test_the_bridges_px4_rate_path_rings_the_old_law_as_sih_did``)."""
    fits, tracking = {}, {}
    for autopilot, instance in (("ardupilot", 16), ("px4", 17)):
        result, code = run_sitl(SitlOptions(scenario="prototype_circle", config="f450", setpoint="rates",
                                            controller="ftrasmc", autopilot=autopilot, instance=instance,
                                            out_dir=tmp_path / autopilot))
        assert code == 0, result["outcome"]
        log = read_flight_log(result["logs"]["flight_log"])
        fits[autopilot] = [e for e in log.events if e["event"] == "position_loop_fit"]
        tracking[autopilot] = result["phases"]["tracking"]["pos_err_max_m"]
        shaping = [e for e in log.events if e["event"] == "rate_target_shaping"]
        if autopilot == "ardupilot":
            assert shaping[0]["input_tc_s"] == pytest.approx(0.15)
            assert shaping[0]["accel_max_rad_s2"] == pytest.approx([math.radians(1100.0), math.radians(1100.0),
                                                                    math.radians(270.0)])
        else:
            assert not shaping
    assert len(fits["ardupilot"]) == 2
    before, in_flight = fits["px4"]
    assert before["response_s"] == pytest.approx(1.0 / 6.5 + 0.10)  # the rate command's 1 / P + PX4's delay
    assert before["fitted_s"] == pytest.approx(UNSHAPED_RATES_RESPONSE_FACTOR * before["response_s"])
    assert before["scale"] < 0.6
    assert in_flight["source"] == "identified in flight"
    assert in_flight["response_s"] == pytest.approx(0.16, abs=0.03)  # real SIH: 0.16 s (0.04 + 0.12)
    assert in_flight["scale"] > before["scale"]
    assert tracking["ardupilot"] < 0.08 and tracking["px4"] < 0.1


def test_the_bridges_px4_rate_path_delays_a_rate_setpoint_and_restarts_after_a_pause() -> None:
    response = Px4Response(250.0)
    sent = [(0.004 * k, (0.1 * k, 0.0, 0.0)) for k in range(20)]
    applied = [response.delayed_rates(t, r) for t, r in sent]
    delay_ticks = round(PX4_RATE_DELAY_S / 0.004)
    assert applied[:delay_ticks + 1] == [sent[0][1]] * (delay_ticks + 1)
    assert applied[19] == sent[19 - delay_ticks][1]
    assert response.delayed_rates(1.0, (9.0, 0.0, 0.0)) == (9.0, 0.0, 0.0)  # after a pause, nothing stale


def test_the_bridges_px4_rate_path_rings_the_old_law_as_sih_did(tmp_path: Path, monkeypatch) -> None:
    """The node's law before it became PX4's own attitude loop (the target's rate fed forward, the position loop
    not fitted) rang into the oscillation guard at 0.5 Hz on real PX4 SIH, LQR at 4.4 s and FT-RASMC at 3.8 s; the
    bridge flew it until its PX4 delayed rate setpoints as SIH does (``PX4_RATE_DELAY_S``), and now rings at
    0.5-0.6 Hz too. Flown here the old way: the bridge, not the node, is under test."""
    old_init = ControlTick.__init__

    def old_law(self: ControlTick, *args: object, **kwargs: object) -> None:
        old_init(self, *args, **kwargs)
        self.rate_command.feed_forward = True

    monkeypatch.setattr(ControlTick, "__init__", old_law)
    monkeypatch.setattr(ControlTick, "_position_loop_sees_a_lagging_attitude", lambda self: False)
    result, code = run_sitl(SitlOptions(scenario="prototype_circle", config="f450", setpoint="rates", controller="lqr",
                                        instance=18, out_dir=tmp_path))
    assert code == exit_codes.FAILSAFE and "oscillation" in result["outcome"]["detail"], result["outcome"]
    assert result["outcome"]["t_s"] < 10.0
