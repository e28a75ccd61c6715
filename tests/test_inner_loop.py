"""With the autopilot's attitude loop inside, no position observer feeds its lag back.

In attitude and rate setpoint modes the autopilot's attitude controller (0.15 s lag on the bridge's
PX4 SIH and ArduCopter ATC_INPUT_TC personalities, as measured on the real ones) sits between the
position loop and the vehicle. ADRC's position ESO, driven with the *commanded* thrust direction,
and FT-RASMC's observer, allowed to lump 0.05 rad of inner-loop lag, estimated that lag as a
disturbance and cancelled it through the same lag: on ``motor_loss_30`` both limit-cycled at
0.5-0.8 Hz until the oscillation guard ended the flight (ADRC on both autopilots, FT-RASMC on PX4).
The node now builds them with ``inner_loop="autopilot"``: the observers see the thrust along the
measured attitude only.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rasmc_offboard.core.controllers.base import INNER_LOOP_PHASE_BUDGET_RAD, inner_loop_scale
from rasmc_offboard.core.controllers.factory import make_controller
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.types import Reference, VehicleState
from rasmc_offboard.lab.sitl import SitlOptions, run_sitl
from rasmc_offboard.onboard import exit_codes
from rasmc_offboard.onboard.flight_log import read_flight_log

F450 = load_profile("f450")
# Instances whose +-40 neighbours no other test uses (ports are shared 40 apart).
FLIGHTS = [("adrc", "px4", 237), ("adrc", "ardupilot", 238), ("ftrasmc", "px4", 239), ("ftrasmc", "ardupilot", 158)]


def test_the_factory_wires_the_observers_to_the_measured_attitude_only_for_the_autopilots_loop() -> None:
    assert make_controller("adrc", F450).position.observe_measured_attitude is False
    assert make_controller("adrc", F450, "autopilot").position.observe_measured_attitude is True
    assert make_controller("ftrasmc", F450).position.lag_max == pytest.approx(0.05)
    assert make_controller("ftrasmc", F450, "autopilot").position.lag_max == 0.0


@pytest.mark.parametrize(("controller", "autopilot", "instance"), FLIGHTS)
def test_observer_controllers_fly_a_motor_fault_on_attitude_setpoints_without_a_limit_cycle(
        tmp_path: Path, controller: str, autopilot: str, instance: int) -> None:
    result, code = run_sitl(SitlOptions(scenario="motor_loss_30", controller=controller, plant="f450", config="f450",
                                        instance=instance, setpoint="attitude", autopilot=autopilot,
                                        out_dir=tmp_path))
    assert code == exit_codes.DONE, result["outcome"]
    assert not result["failsafe"]["triggered"]
    fault = result["phases"]["fault"]
    # FT-RASMC on PX4: max 0.235-0.251 m, RMS 0.080-0.086 m in 7 of 8 sensor-noise seeds (0.15 / 0.04 in
    # one), the code before this bound's change alike; the 0.2 / 0.06 it had held only for the default seed.
    assert fault["pos_err_max_m"] < 0.3 and fault["pos_err_rms_m"] < 0.1, fault
    # a hover's commands are small, but they are enough to identify the response with (attitude_response.py:
    # ``MIN_EXPLAINED``): until 2026-12-22 FT-RASMC's flights here kept the slow guess from the parameters
    fits = [e for e in result["events"] if e["event"] == "position_loop_fit"]
    assert fits[-1]["source"] == "identified in flight", fits
    steps = [s for s in read_flight_log(result["log"]).steps if s["t"] is not None and 12.0 <= s["t"] <= 20.0]
    for axis in (6, 7):  # the vehicle's own roll and pitch, after the fault's transient
        swing = max(s["state"][axis] for s in steps) - min(s["state"][axis] for s in steps)
        assert swing < 0.4, (axis, swing)  # measured 0.05-0.30 rad; the guard ends a flight at 0.5


# --- the position loop fitted to the autopilot's attitude response -----------------------------------

def test_the_inner_loop_rule_slows_only_what_would_lose_too_much_phase() -> None:
    assert inner_loop_scale(4.0, 0.2) == 1.0  # 0.8 rad: within the budget
    assert inner_loop_scale(5.625, 0.22) == pytest.approx(INNER_LOOP_PHASE_BUDGET_RAD / (5.625 * 0.22))
    assert inner_loop_scale(5.0, float("nan")) == 1.0 and inner_loop_scale(5.0, 0.0) == 1.0


@pytest.mark.parametrize("name", ["rasmc", "ftrasmc", "adrc", "lqr", "pid"])
def test_slowing_scales_the_horizontal_velocity_gain_and_leaves_the_vertical_alone(name: str) -> None:
    ctrl = make_controller(name, F450, "autopilot")
    before = ctrl.position.horizontal_velocity_gain()
    hover = VehicleState(z=2.0)
    climb = Reference(z=2.5)
    thrust_before = ctrl.position.update(0.0, hover, climb).thrust_n
    ctrl.reset()
    r = ctrl.fit_inner_loop(2.0 * INNER_LOOP_PHASE_BUDGET_RAD / before)
    assert r == pytest.approx(0.5)
    assert ctrl.position.horizontal_velocity_gain() == pytest.approx(0.5 * before)
    assert ctrl.position.update(0.0, hover, climb).thrust_n == pytest.approx(thrust_before)  # z untouched
    assert ctrl.fit_inner_loop(4.0 * INNER_LOOP_PHASE_BUDGET_RAD / before) == pytest.approx(0.25)
    assert ctrl.position.horizontal_velocity_gain() == pytest.approx(0.25 * before)
    # a faster response measured later brings the gains back, but never past the profile's
    assert ctrl.fit_inner_loop(0.5 * INNER_LOOP_PHASE_BUDGET_RAD / before) == 1.0
    assert ctrl.position.horizontal_velocity_gain() == pytest.approx(before)


def test_lqr_slowed_in_flight_keeps_its_integrators_share_of_the_command() -> None:
    ctrl = make_controller("lqr", F450, "autopilot")
    pos = ctrl.position
    state = VehicleState(x=-0.1, z=2.0)
    for k in range(200):  # an integral builds up against a steady 0.1 m offset
        target = pos.update(0.02 * k, state, Reference(z=2.0))
    share = pos.estimates()["pos_int_x"]
    assert share > 0.05
    pos.scale_horizontal(0.6)
    assert pos.estimates()["pos_int_x"] == pytest.approx(share)
    assert target.roll == pytest.approx(pos.update(4.0, state, Reference(z=2.0)).roll, abs=0.05)


@pytest.mark.parametrize(("controller", "instance"), [("lqr", 341), ("ftrasmc", 342)])
def test_on_px4s_attitude_loop_the_circle_flies_without_a_limit_cycle(tmp_path: Path, controller: str,
                                                                      instance: int) -> None:
    """Before the fit both rang at 0.5 Hz (0.69 and 1.01 rad peak to peak) and the guard ended the flight."""
    result, code = run_sitl(SitlOptions(scenario="prototype_circle", controller=controller, plant="f450",
                                        config="f450", instance=instance, setpoint="attitude", out_dir=tmp_path))
    assert code == exit_codes.DONE, result["outcome"]
    fits = [e for e in result["events"] if e.get("event") == "position_loop_fit"]
    assert fits[0]["source"].startswith("autopilot parameters") and fits[0]["scale"] < 1.0
    assert result["phases"]["tracking"]["pos_err_rms_m"] < 0.06, result["phases"]["tracking"]


def _with_and_without(tmp_path: Path, scenario: str, plant: str, config: str, without: str,
                      instance: int) -> dict[str, dict]:
    """One attitude-setpoint FT-RASMC flight over the bridge's PX4 with ``config`` and one with ``without`` (a
    profile over it, YAML), as ``{"with": result, "without": result}``."""
    off = tmp_path / "without.yaml"
    off.write_text(f"base: {config}\nname: {config}_without\n{without}\n")
    results = {}
    for name, profile in (("with", config), ("without", str(off))):
        result, code = run_sitl(SitlOptions(scenario=scenario, controller="ftrasmc", plant=plant, config=profile,
                                            instance=instance, setpoint="attitude", out_dir=tmp_path / name))
        assert code == exit_codes.DONE, result["outcome"]
        results[name] = result
    return results


def test_behind_px4s_attitude_loop_the_led_feed_forward_tracks_the_circle_closer(tmp_path: Path) -> None:
    """FT-RASMC compensates the drag and observes the wind, so what is left on the 1 m/s circle is the
    feed-forward arriving a response late: measured 0.065 / 0.035 m (max / RMS) without the lead,
    0.046 / 0.021 with it (docs/behind-the-autopilot.md, "The feed-forward, led")."""
    flights = _with_and_without(tmp_path, "prototype_circle", "f450", "f450", "node: {feedforward_lead: false}", 348)
    leads = {name: [e["feedforward_lead_s"] for e in r["events"] if e.get("event") == "position_loop_fit"]
             for name, r in flights.items()}
    tracking = {name: r["phases"]["tracking"] for name, r in flights.items()}
    assert leads["without"] == [0.0, 0.0] and leads["with"][0] == 0.0 and 0.1 < leads["with"][1] < 0.4, leads
    assert tracking["with"]["pos_err_rms_m"] < 0.75 * tracking["without"]["pos_err_rms_m"], tracking
    assert tracking["with"]["pos_err_max_m"] < tracking["without"]["pos_err_max_m"], tracking


def test_behind_px4s_attitude_loop_ftrasmc_lumps_what_the_loop_delivers_apart_from_its_command(
        tmp_path: Path) -> None:
    """paper_helix's fault swings the tilt at 1.5 Hz; behind PX4's attitude loop the thrust times the late
    tilt has a mean the command has not (0.4 m/s^2). Fed the measured attitude only, FT-RASMC's observers
    took it for the vehicle's own input: a steady error of 4.5 cm (-2.5, -3.1, +2.2 cm) over the fault
    phase. Lumping the slow gap to the command through the response leaves 0.4 cm."""
    flights = _with_and_without(tmp_path, "paper_helix", "paper", "paper_tuned",
                                "controllers: {ftrasmc: {position: {delivery_gap_time_constant_s: 0.0}}}", 356)
    steady, fault = {}, {}
    for name, result in flights.items():
        steps = [s for s in read_flight_log(result["log"]).steps if not s["stopping"] and 10.0 <= s["t"] < 20.0]
        mean = [sum(s["state"][i] - s["ref"][i] for s in steps) / len(steps) for i in range(3)]
        steady[name] = math.hypot(*mean)
        fault[name] = result["phases"]["fault"]
        gaps = [s["estimates"]["delivery_gap_x"] for s in steps]
        assert (max(map(abs, gaps)) > 0.05) == (name == "with"), (name, max(map(abs, gaps)))
    assert steady["without"] > 0.03 and steady["with"] < 0.015, steady
    assert fault["with"]["pos_err_rms_m"] < 0.8 * fault["without"]["pos_err_rms_m"], fault
    assert fault["with"]["pos_err_max_m"] < fault["without"]["pos_err_max_m"], fault
