"""The rotorpy adapter: frames and signs, hover, allocation against rotorpy's own wrench, rotor loss, wind,
every controller on hover / circle / wind / rotor loss, a campaign, and a third-party plant object."""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from rasmc_offboard import cli
from rasmc_offboard.core.controllers.factory import CONTROLLERS
from rasmc_offboard.core.plant_params import RotorpyParams
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.scenario import (
    Disturbance,
    Gust,
    Initial,
    MotorFault,
    Phase,
    Scenario,
    Trajectory,
    Wind,
    load_scenario,
)
from rasmc_offboard.core.types import ControlInput, VehicleState
from rasmc_offboard.lab import metrics
from rasmc_offboard.lab.campaign import crash_conditions
from rasmc_offboard.lab.offline import run_offline
from sim_bridge.perturbations import Perturbations
from sim_bridge.plant import PlantConfigError, make_plant

pytest.importorskip("rotorpy")

from sim_bridge.rotorpy_plant import MISSING, RotorpyPlant, airframe_params, px4_order

PROFILE = load_profile("rotorpy_hummingbird")
PARAMS = PROFILE.plant.rotorpy
DT = PROFILE.loops.physics_dt_s
M, G = PROFILE.vehicle.mass_kg, PROFILE.vehicle.gravity_mps2
WEIGHT = M * G
PERIOD = 5  # physics steps per attitude period (200 Hz)


def scenario(**fields: object) -> Scenario:
    base = {"name": "test", "duration_s": 10.0, "trajectory": Trajectory(kind="hover", center_m=(0.0, 0.0, 2.0)),
            "plant": "rotorpy", "initial": Initial(position_m=(0.0, 0.0, 2.0))}
    return Scenario(**{**base, **fields})  # type: ignore[arg-type]


def make(scn: Scenario | None = None, params: RotorpyParams = PARAMS, **kw: object) -> RotorpyPlant:
    plant = RotorpyPlant(params, DT, scn, **kw)  # type: ignore[arg-type]
    plant.reset((0.0, 0.0, 2.0), 0.0)
    return plant


def hold(plant: RotorpyPlant, u: ControlInput, seconds: float) -> VehicleState:
    for _ in range(round(seconds / (PERIOD * DT))):
        plant.advance(u, PERIOD)
    return plant.true_state()


# --- frames, signs and the airframe -----------------------------------------------------------------

def test_rotors_are_matched_to_px4_numbers_by_position_and_spin() -> None:
    # Hummingbird: r1 front-left (+yaw torque), r2 front-right (-), r3 rear-right (+), r4 rear-left (-).
    assert px4_order(airframe_params(PARAMS)) == [1, 3, 0, 2]
    # PX4 SIH's quad X is numbered as PX4 is.
    assert px4_order(airframe_params(dataclasses.replace(PARAMS, airframe="px4_sihsim_quadx"))) == [0, 1, 2, 3]


def test_an_unknown_airframe_and_a_missing_rotorpy_are_one_clear_line(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(PlantConfigError, match="no airframe 'nope'"):
        RotorpyPlant(dataclasses.replace(PARAMS, airframe="nope"), DT)
    monkeypatch.setitem(sys.modules, "rotorpy.vehicles.multirotor", None)
    with pytest.raises(PlantConfigError) as err:
        RotorpyPlant(PARAMS, DT)
    assert str(err.value) == MISSING and "pip install 'rasmc-offboard[rotorpy]'" in MISSING


def test_the_mixer_gives_rotorpy_the_wrench_we_asked_for() -> None:
    """Our allocation, rotorpy's own body wrench: the same U (rotor thrusts and reactions, no airspeed)."""
    plant = make(params=dataclasses.replace(PARAMS, aero=False))
    u = ControlInput(6.0, 0.12, -0.08, 0.03)
    speeds = np.zeros(4)
    for motor, f in enumerate(plant.mixer.allocate(u)):
        speeds[plant.order[motor]] = math.sqrt(f / plant.quad["k_eta"])
    force, moment = plant.vehicle.compute_body_wrench(np.zeros(3), speeds, np.zeros(3))
    np.testing.assert_allclose(force, [0.0, 0.0, u.thrust_n], atol=1e-9)
    np.testing.assert_allclose(moment, [u.roll_nm, u.pitch_nm, u.yaw_nm], atol=1e-9)


def test_hover_needs_mass_times_g_and_holds_still() -> None:
    plant = make()
    s = hold(plant, ControlInput(WEIGHT, 0.0, 0.0, 0.0), 1.0)
    assert abs(s.z - 2.0) < 1e-3 and math.hypot(s.x, s.y) < 1e-6
    assert plant.applied_input().thrust_n == pytest.approx(WEIGHT, rel=1e-6)
    # 10 % short, it sinks: 0.49 m/s in 0.5 s in vacuum, less with rotorpy's induced-inflow damping
    assert -0.49 < hold(make(), ControlInput(0.9 * WEIGHT, 0.0, 0.0, 0.0), 0.5).vz < -0.3


def test_thrust_up_accelerates_up_at_the_expected_rate() -> None:
    plant = make(params=dataclasses.replace(PARAMS, aero=False))
    s = hold(plant, ControlInput(1.2 * WEIGHT, 0.0, 0.0, 0.0), 0.5)
    assert s.vz == pytest.approx(0.2 * G * 0.5, rel=0.05)  # 5 ms motor lag: a 1 % lag in 0.5 s


@pytest.mark.parametrize(("axis", "index"), [("roll", 9), ("pitch", 10), ("yaw", 11)])
def test_a_positive_torque_turns_the_body_positively_about_flu(axis: str, index: int) -> None:
    torque = {"roll": (0.02, 0.0, 0.0), "pitch": (0.0, 0.02, 0.0), "yaw": (0.0, 0.0, 0.02)}[axis]
    s = hold(make(), ControlInput(WEIGHT, *torque), 0.1)
    rates = s.as_tuple()[9:12]
    assert rates[index - 9] > 0.05
    assert all(abs(r) < 1e-3 for i, r in enumerate(rates) if i != index - 9)


def test_tilting_moves_the_vehicle_as_paper_eq_20_says() -> None:
    """+roll accelerates toward -y and +pitch toward +x at yaw 0 (README, Frames)."""
    rolled = make()
    hold(rolled, ControlInput(WEIGHT, 0.01, 0.0, 0.0), 0.1)
    s = hold(rolled, ControlInput(WEIGHT, 0.0, 0.0, 0.0), 0.5)
    assert s.phi > 0.05 and s.vy < -0.1 and abs(s.vx) < 0.02
    pitched = make()
    hold(pitched, ControlInput(WEIGHT, 0.0, 0.01, 0.0), 0.1)
    s = hold(pitched, ControlInput(WEIGHT, 0.0, 0.0, 0.0), 0.5)
    assert s.theta > 0.05 and s.vx > 0.1 and abs(s.vy) < 0.02


def test_heading_and_quaternion_follow_our_convention() -> None:
    plant = RotorpyPlant(PARAMS, DT)
    plant.reset((1.0, 2.0, 3.0), 0.7)
    s = plant.true_state()
    assert (s.x, s.y, s.z) == (1.0, 2.0, 3.0) and s.psi == pytest.approx(0.7) and s.phi == s.theta == 0.0
    assert plant.quaternion() == pytest.approx((math.cos(0.35), 0.0, 0.0, math.sin(0.35)))


# --- faults and wind -------------------------------------------------------------------------------------

def test_a_rotor_loss_scales_that_rotors_thrust_in_rotorpys_wrench() -> None:
    """Motor 1 (front-right, CCW) at half thrust: less lift, and +roll, +pitch, +yaw torque."""
    plant = make(scenario(motor_faults=[MotorFault(start_s=0.0, motor=1, kind="loss", effectiveness=0.5)]))
    plant.advance(ControlInput(WEIGHT, 0.0, 0.0, 0.0), 1)
    u = plant.applied_input()
    arm = 0.17 / math.sqrt(2.0)
    lost = 0.5 * WEIGHT / 4.0
    assert u.thrust_n == pytest.approx(WEIGHT - lost, rel=1e-3)
    assert (u.roll_nm, u.pitch_nm) == pytest.approx((arm * lost, arm * lost), rel=1e-3)
    assert u.yaw_nm == pytest.approx(plant.quad["k_m"] / plant.quad["k_eta"] * lost, rel=1e-3)
    force, moment = plant.vehicle.compute_body_wrench(np.zeros(3), plant.state["rotor_speeds"], np.zeros(3))
    assert force[2] == pytest.approx(u.thrust_n, rel=1e-6)
    assert moment == pytest.approx([u.roll_nm, u.pitch_nm, u.yaw_nm], rel=1e-6)


def test_a_stuck_rotor_keeps_its_speed_and_off_stops_it() -> None:
    stuck = make(scenario(motor_faults=[MotorFault(start_s=0.0, motor=2, kind="stuck")]))
    before = stuck.rotor_speeds()[1]
    hold(stuck, ControlInput(2.0 * WEIGHT, 0.0, 0.0, 0.0), 0.1)
    assert stuck.rotor_speeds()[1] == pytest.approx(before) and stuck.rotor_speeds()[0] > 1.3 * before
    off = make(scenario(motor_faults=[MotorFault(start_s=0.0, motor=3, kind="off")]))
    hold(off, ControlInput(WEIGHT, 0.0, 0.0, 0.0), 0.1)
    assert off.rotor_speeds()[2] < 0.01 * before


def test_wind_pushes_through_rotorpys_aerodynamics_and_a_rotorpy_wind_profile_does_the_same() -> None:
    from rotorpy.wind.default_winds import ConstantWind

    ours = make(scenario(wind=Wind(steady_mps=(3.0, 0.0, 0.0))))
    s = hold(ours, ControlInput(WEIGHT, 0.0, 0.0, 0.0), 0.5)
    assert s.vx > 0.1 and abs(s.vy) < 1e-3
    theirs = make(wind=ConstantWind(3.0, 0.0, 0.0))
    np.testing.assert_allclose(hold(theirs, ControlInput(WEIGHT, 0.0, 0.0, 0.0), 0.5).as_tuple(), s.as_tuple(),
                               atol=1e-9)
    calm = make(params=dataclasses.replace(PARAMS, aero=False), scn=scenario(wind=Wind(steady_mps=(3.0, 0.0, 0.0))))
    assert abs(hold(calm, ControlInput(WEIGHT, 0.0, 0.0, 0.0), 0.5).vx) < 1e-6  # no aerodynamics, no wind


def test_the_paper_disturbances_are_refused_with_the_reason() -> None:
    with pytest.raises(PlantConfigError, match="rotorpy's model has no input"):
        make_plant("rotorpy", PROFILE, scenario(disturbances=[Disturbance(start_s=1.0)]))


def test_noise_is_the_profiles_and_a_reset_repeats_the_run() -> None:
    scn = scenario(sensor_noise=True, wind=Wind(turbulence_std_mps=0.5))
    plant = make_plant("rotorpy", PROFILE, scn)
    runs = []
    for _ in range(2):
        plant.reset((0.0, 0.0, 2.0), 0.0)
        measured = [plant.measured_state().x for _ in range(200)]
        runs.append((measured, hold(plant, ControlInput(WEIGHT, 0.0, 0.0, 0.0), 0.3).as_tuple()))
    assert runs[0] == runs[1]
    assert np.std(runs[0][0]) == pytest.approx(PARAMS.sensor_noise.position_m, rel=0.2)


# --- every controller on the four cases ------------------------------------------------------------------

def _short(name: str, duration: float, **changes: object) -> Scenario:
    scn = load_scenario(name)
    return dataclasses.replace(scn, duration_s=duration, **changes)  # type: ignore[arg-type]


CASES = {
    "hover": (_short("hover", 3.0, phases=[Phase("hold", 1.0, 3.0)]), 0.02),
    "circle": (_short("prototype_circle", 6.0, wind=Wind(), sensor_noise=False,
                      phases=[Phase("tracking", 4.0, 6.0)]), 0.4),
    "wind": (_short("prototype_circle", 5.0, phases=[Phase("gust", 3.0, 5.0)],
                    wind=Wind(steady_mps=(3.0, 0.0, 0.0), gusts=[Gust(start_s=3.0, duration_s=1.5,
                                                                       peak_mps=(0.0, 4.0, 0.0))])), 1.0),
    "rotor_loss": (_short("motor_loss_30", 4.0, phases=[Phase("fault", 1.0, 4.0)],
                          motor_faults=[MotorFault(start_s=1.0, motor=1, kind="loss", effectiveness=0.7)]), 0.5),
}


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("case", list(CASES))
def test_every_controller_flies_every_case_on_rotorpy(case: str, controller: str) -> None:
    scn, bound = CASES[case]
    result = run_offline(scn, PROFILE, controller, "rotorpy", estimates=False)
    record = result.record
    assert record.plant == "rotorpy"
    states = np.asarray(record.state)
    assert not any(c.any() for c in crash_conditions(states))
    phase = metrics.compute(record, scn, result.dt_s, result.wall_s)["phases"]
    worst = max(p["pos_err_max_m"] for p in phase.values())
    assert worst < bound, f"{controller} {case}: {worst:.3f} m"
    assert np.abs(states[-1, 6:8]).max() < 0.5  # still upright at the end


# --- a campaign, and a plant from outside ------------------------------------------------------------------

def short_hover(tmp_path: Path, duration_s: float = 4.0) -> Path:
    path = tmp_path / "short_hover.yaml"
    path.write_text(f"name: short_hover\nplant: rotorpy\nduration_s: {duration_s}\n"
                    "trajectory: {kind: hover, center_m: [0, 0, 2]}\ninitial: {position_m: [0, 0, 2]}\n"
                    f"phases: [{{name: hold, start_s: 0.5, end_s: {duration_s}}}]\n")
    return path


def test_sim_flies_rotorpy_with_its_profile_and_sitl_refuses_it(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path, out = short_hover(tmp_path, 1.0), tmp_path / "sim.json"
    assert cli.main(["sim", "--scenario", str(path), "--plant", "rotorpy", "--controller", "lqr",
                     "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert (data["plant"], data["profile"]) == ("rotorpy", "rotorpy_hummingbird")
    assert data["phases"]["hold"]["pos_err_max_m"] < 0.01
    assert cli.main(["sitl", "--scenario", str(path), "--instance", "210"]) == 2  # refused before any port opens
    assert "'rotorpy' flies offline only" in capsys.readouterr().err


@pytest.mark.timeout(300)
def test_a_small_campaign_flies_on_rotorpy(tmp_path: Path) -> None:
    path = short_hover(tmp_path)
    out = tmp_path / "campaign.json"
    assert cli.main(["campaign", "--scenario", str(path), "--plant", "rotorpy", "--runs", "2", "--seed", "3",
                     "--workers", "1", "--controllers", "ftrasmc", "pid", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["campaign"]["plant"] == "rotorpy" and data["campaign"]["profile"] == "rotorpy_hummingbird"
    assert [(r["run"], r["controller"]) for r in data["results"]] == [(0, "ftrasmc"), (0, "pid"), (1, "ftrasmc"),
                                                                      (1, "pid")]
    for r in data["results"]:
        assert r["draw"]["fault"]["target"].startswith("motor ") and r["phases"]["hold"]["pos_err_max_m"] > 0.0


class PointMass:
    """A plant from outside the repository: a point mass whose attitude follows the torque's sign instantly.

    Just enough of the ``Plant`` protocol to fly: the runner must take it as it is."""

    kind = "point_mass"

    def __init__(self, mass: float, dt: float) -> None:
        self.mass, self.dt, self.t = mass, dt, 0.0
        self.perturbations = Perturbations(None)
        self.state = VehicleState()
        self.resets = 0

    def reset(self, position: tuple[float, float, float], yaw: float) -> None:
        self.state, self.t = VehicleState(*position, psi=yaw), 0.0
        self.resets += 1

    def advance(self, u: ControlInput, steps: int = 1) -> None:
        h = steps * self.dt
        s = self.state
        az = u.thrust_n / self.mass - G
        self.state = dataclasses.replace(s, z=s.z + h * s.vz, vz=s.vz + h * az)
        self.t += h

    def true_state(self) -> VehicleState:
        return self.state

    def measured_state(self) -> VehicleState:
        return self.state

    def applied_input(self) -> ControlInput:
        return ControlInput()

    def truth(self) -> dict[str, float]:
        return {}

    def thrust_max_n(self) -> float:
        return 4.0 * self.mass * G


def test_a_third_party_plant_object_is_flown_as_it_is() -> None:
    plant = PointMass(M, DT)
    scn = scenario(duration_s=3.0, initial=Initial(position_m=(0.0, 0.0, 1.5)), phases=[Phase("hold", 2.0, 3.0)])
    record = run_offline(scn, PROFILE, "pid", plant).record
    assert plant.resets == 1 and record.plant == "point_mass"
    assert abs(record.state[-1][2] - 2.0) < 0.1 < abs(record.state[0][2] - 2.0)  # it climbed to the reference


def test_the_results_section_is_replaced_in_place_or_added_before_speed() -> None:
    from rasmc_offboard.lab.results_rotorpy import HEADING, replace_section

    section = [HEADING, "", "new table"]
    fresh = replace_section("# Results\n\n## Campaigns\n\nc\n\n## Speed\n\ns\n", section)
    assert fresh == f"# Results\n\n## Campaigns\n\nc\n\n{HEADING}\n\nnew table\n\n## Speed\n\ns\n"
    again = replace_section(fresh.replace("new table", "old table"), section)
    assert again == fresh
