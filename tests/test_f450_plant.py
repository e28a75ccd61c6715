"""The F450 plant: equilibrium, free fall, the paper's signs, rigid-body invariants, faults, wind, noise."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rasmc_offboard.core.frames import euler_from_quat
from rasmc_offboard.core.plant_params import PaperPlantParams
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.scenario import (
    ActuatorFault,
    Disturbance,
    Gust,
    MotorFault,
    Scenario,
    Signal,
    Trajectory,
    Wind,
)
from rasmc_offboard.core.types import ControlInput
from sim_bridge.f450_plant import F450Plant
from sim_bridge.paper_plant import PaperPlant
from sim_bridge.plant import make_plant
from sim_bridge.wind import WindField

PROFILE = load_profile("f450")
PARAMS = PROFILE.plant.f450
DT = PROFILE.loops.physics_dt_s
M, G = PARAMS.mass_kg, PARAMS.gravity_mps2
WEIGHT = M * G
HOVER = ControlInput(WEIGHT, 0.0, 0.0, 0.0)
ZERO = ControlInput(0.0, 0.0, 0.0, 0.0)
F_HOVER = WEIGHT / 4.0
CALM = dataclasses.replace(PARAMS, drag_linear_ns_m=(0.0, 0.0, 0.0), drag_quadratic_ns2_m2=0.0,
                           drag_rotational_nms_rad=(0.0, 0.0, 0.0))


def scenario(**events: object) -> Scenario:
    return Scenario(name="test", duration_s=10.0, trajectory=Trajectory(kind="hover"), plant="f450",
                    **events)  # type: ignore[arg-type]


def make(params=PARAMS, scn: Scenario | None = None, *, noise: bool = False, seed: int = 0,
         position=(0.0, 0.0, 2.5), yaw: float = 0.0) -> F450Plant:
    plant = F450Plant(params, DT, scn, noise=noise, seed=seed)
    plant.reset(position, yaw)
    return plant


def rotation(q: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def seconds(t: float) -> int:
    return round(t / DT)


# --- equilibrium and free fall ------------------------------------------------------------


def test_hover_thrust_holds_position() -> None:
    plant = make(position=(1.0, -2.0, 2.5), yaw=0.7)
    plant.advance(HOVER, seconds(2.0))
    s = plant.true_state()
    assert (s.x, s.y, s.z) == pytest.approx((1.0, -2.0, 2.5), abs=1e-9)
    assert (s.vx, s.vy, s.vz, s.p, s.q, s.r) == pytest.approx((0.0,) * 6, abs=1e-9)
    assert (s.phi, s.theta, s.psi) == pytest.approx((0.0, 0.0, 0.7), abs=1e-12)
    assert plant.applied_input().thrust_n == pytest.approx(WEIGHT)
    assert plant.t == pytest.approx(2.0)


def test_zero_thrust_falls_at_g() -> None:
    plant = make(CALM)
    plant.advance(ZERO, seconds(0.5))  # the rotors spin down (tau 0.03 s)
    s0 = plant.true_state()
    plant.advance(ZERO, seconds(0.5))
    s1 = plant.true_state()
    assert s1.vz - s0.vz == pytest.approx(-G * 0.5, abs=1e-6)
    assert s1.z - s0.z == pytest.approx(s0.vz * 0.5 - 0.5 * G * 0.25, abs=1e-6)
    assert (s1.vx, s1.vy) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_thrust_max_is_four_rotors_at_full_speed() -> None:
    expected = 4 * PARAMS.rotor_thrust_coeff_n_per_rad2_s2 * PARAMS.rotor_speed_max_rad_s**2
    assert make().thrust_max_n() == pytest.approx(expected)
    assert PROFILE.limits.thrust_max_n < expected


# --- signs: paper Eq. 20 in the z-up frame --------------------------------------------------


@pytest.mark.parametrize(("yaw", "torque", "tilt", "moves"), [
    (0.0, (0.01, 0.0, 0.0), "phi", ("vy", -1)),               # +roll: right side down, towards -y
    (0.0, (0.0, 0.01, 0.0), "theta", ("vx", +1)),             # +pitch: nose down, towards +x
    (math.pi / 2, (0.0, 0.01, 0.0), "theta", ("vy", +1)),     # heading north, +pitch goes north
    (math.pi / 2, (0.01, 0.0, 0.0), "phi", ("vx", +1)),       # heading north, +roll goes east
])
def test_tilt_accelerates_the_papers_way(yaw: float, torque: tuple[float, float, float], tilt: str,
                                         moves: tuple[str, int]) -> None:
    plant = make(CALM, yaw=yaw)
    plant.advance(ControlInput(WEIGHT, *torque), seconds(0.2))
    plant.advance(HOVER, seconds(0.3))
    s = plant.true_state()
    axis, sign = moves
    other = "vx" if axis == "vy" else "vy"
    assert getattr(s, tilt) > 0.01
    assert sign * getattr(s, axis) > 0.01
    assert abs(getattr(s, other)) < 1e-3 * abs(getattr(s, axis))


def test_positive_yaw_torque_turns_left() -> None:
    plant = make(CALM, yaw=0.3)
    plant.advance(ControlInput(WEIGHT, 0.0, 0.0, 0.01), seconds(0.3))
    s = plant.true_state()
    assert s.r > 0.0 and s.psi > 0.3


@pytest.mark.parametrize("torque", [(0.004, 0.0, 0.0), (0.0, -0.003, 0.0), (0.0, 0.0, 0.002)])
def test_small_motions_match_the_paper_plant(torque: tuple[float, float, float]) -> None:
    """With fast motors and no quadratic drag the full model reduces to paper Eq. 20 near hover,
    one axis at a time (with several, Euler-angle and body rates differ at second order)."""
    params = dataclasses.replace(PARAMS, motor_time_constant_s=0.002, drag_quadratic_ns2_m2=0.0)
    f450 = make(params)
    paper = PaperPlant(PaperPlantParams(M, params.inertia_kgm2, params.drag_linear_ns_m,
                                        params.drag_rotational_nms_rad, G), DT)
    paper.reset((0.0, 0.0, 2.5), 0.0)
    for plant in (f450, paper):
        plant.advance(ControlInput(WEIGHT, *torque), seconds(0.3))
        plant.advance(HOVER, seconds(0.7))
    a, b = f450.true_state().as_tuple(), paper.true_state().as_tuple()
    assert a == pytest.approx(b, rel=0.01, abs=1e-5)


# --- rigid body: invariants ------------------------------------------------------------------


def tumbling(params, drag: bool) -> F450Plant:
    params = dataclasses.replace(params, inertia_kgm2=(0.015, 0.02, 0.027),
                                 drag_rotational_nms_rad=(0.01, 0.01, 0.012) if drag else (0.0, 0.0, 0.0))
    plant = make(params)
    plant.advance(ControlInput(WEIGHT, 0.05, -0.08, 0.02), seconds(0.3))
    plant.advance(ZERO, seconds(0.6))  # the rotors spin down: from here on no torque at all
    return plant


def body_momentum(plant: F450Plant) -> tuple[np.ndarray, float]:
    s = plant.true_state()
    inertia = np.diag(plant.params.inertia_kgm2)
    w = np.array([s.p, s.q, s.r])
    return rotation(plant.quaternion()) @ inertia @ w, 0.5 * float(w @ inertia @ w)


def test_torque_free_body_keeps_inertial_angular_momentum_and_energy() -> None:
    """Checks Euler's equations (the sign of w x Iw) and the quaternion kinematics together."""
    plant = tumbling(CALM, drag=False)
    h0, e0 = body_momentum(plant)
    rates0 = plant.true_state().as_tuple()[9:]
    plant.advance(ZERO, seconds(3.0))
    h1, e1 = body_momentum(plant)
    assert np.linalg.norm(h1 - h0) < 1e-8 * np.linalg.norm(h0)
    assert e1 == pytest.approx(e0, rel=1e-8)
    assert plant.true_state().as_tuple()[9:] != pytest.approx(rates0, abs=1e-3)  # it really tumbles


def test_passive_energy_decays_under_drag() -> None:
    """Falling and tumbling with no thrust: drag only ever removes energy (and without drag none is lost)."""
    for params, drag in ((PARAMS, True), (CALM, False)):
        plant = tumbling(params, drag)
        energies = []
        for _ in range(300):
            plant.advance(ZERO, 10)
            s = plant.true_state()
            _, rotational = body_momentum(plant)
            energies.append(0.5 * M * (s.vx**2 + s.vy**2 + s.vz**2) + M * G * s.z + rotational)
        steps = np.diff(energies)
        if drag:
            assert (steps < 0.0).all()
        else:
            assert np.abs(steps).max() < 1e-8


def test_quaternion_stays_unit_and_matches_the_euler_angles() -> None:
    plant = tumbling(PARAMS, drag=False)
    for _ in range(50):
        plant.advance(ControlInput(WEIGHT, 0.1, 0.05, -0.02), 100)
        q = plant.quaternion()
        assert math.sqrt(sum(c * c for c in q)) == pytest.approx(1.0, abs=1e-12)
        s = plant.true_state()
        assert (s.phi, s.theta, s.psi) == pytest.approx(euler_from_quat(q), abs=1e-12)


# --- motor faults ------------------------------------------------------------------------------


@pytest.mark.parametrize(("fault", "thrusts"), [
    (MotorFault(start_s=0.0, motor=1, kind="loss", effectiveness=0.7), (0.7 * F_HOVER, F_HOVER, F_HOVER, F_HOVER)),
    (MotorFault(start_s=0.0, motor=2, kind="bias", bias_n=1.0), (F_HOVER, F_HOVER + 1.0, F_HOVER, F_HOVER)),
    (MotorFault(start_s=0.0, motor=3, kind="bias", bias_n=-10.0), (F_HOVER, F_HOVER, 0.0, F_HOVER)),
    (MotorFault(start_s=0.0, motor=4, kind="off"), (F_HOVER, F_HOVER, F_HOVER, 0.0)),
])
def test_motor_fault_changes_the_wrench(fault: MotorFault, thrusts: tuple[float, ...]) -> None:
    plant = make(scn=scenario(motor_faults=[fault]))
    plant.advance(HOVER, 1)
    got, want = plant.applied_input().as_tuple(), plant.mixer.wrench(thrusts).as_tuple()  # type: ignore[arg-type]
    assert got == pytest.approx(want, abs=1e-9)
    assert got != pytest.approx(HOVER.as_tuple(), abs=1e-3)


def test_stuck_motor_keeps_its_speed() -> None:
    plant = make(scn=scenario(motor_faults=[MotorFault(start_s=0.0, motor=2, kind="stuck")]))
    hover_speed = plant.rotor_speeds()[1]
    plant.advance(ControlInput(2 * WEIGHT, 0.0, 0.0, 0.0), seconds(0.5))
    w1, w2, w3, w4 = plant.rotor_speeds()
    assert w2 == hover_speed
    assert min(w1, w3, w4) > 1.3 * hover_speed


def test_off_motor_spins_down_and_restarts_when_the_fault_ends() -> None:
    plant = make(scn=scenario(motor_faults=[MotorFault(start_s=0.0, end_s=0.5, motor=1, kind="off")]))
    plant.advance(HOVER, seconds(0.5))
    assert plant.rotor_speeds()[0] < 1e-3 * plant.rotor_speeds()[1]
    plant.advance(HOVER, seconds(0.5))
    assert plant.rotor_speeds()[0] == pytest.approx(plant.rotor_speeds()[1], rel=1e-5)


def test_motor_fault_follows_its_window_and_the_origin() -> None:
    fault = MotorFault(start_s=0.5, end_s=1.0, motor=2, kind="loss", effectiveness=0.5)
    plant = make(scn=scenario(motor_faults=[fault]))
    thrust = []
    for _ in range(3):
        plant.advance(HOVER, seconds(0.4))
        thrust.append(plant.applied_input().thrust_n)
        plant.advance(HOVER, seconds(0.1))
    assert thrust == pytest.approx([WEIGHT, WEIGHT - 0.5 * F_HOVER, WEIGHT])
    unset = make(scn=scenario(motor_faults=[fault]))
    unset.perturbations.origin_s = None  # SITL before OFFBOARD: no scenario event applies
    unset.advance(HOVER, seconds(0.7))
    assert unset.applied_input().thrust_n == pytest.approx(WEIGHT)


def test_lumped_disturbance_of_a_motor_loss() -> None:
    """The truth RASMC's sigma estimates are judged against: the fault's accelerations, per axis."""
    plant = make(scn=scenario(motor_faults=[MotorFault(start_s=0.0, motor=1, kind="loss", effectiveness=0.7)]))
    plant.advance(HOVER, 1)
    truth = plant.truth()
    lost = 0.3 * F_HOVER
    arm = PARAMS.arm_length_m / math.sqrt(2.0)
    ratio = PARAMS.rotor_torque_coeff_nm_per_rad2_s2 / PARAMS.rotor_thrust_coeff_n_per_rad2_s2
    ixx, iyy, izz = PARAMS.inertia_kgm2
    assert truth["sigma_z"] == pytest.approx(lost / M, rel=1e-6)
    assert truth["sigma_phi"] == pytest.approx(lost * arm / ixx, rel=1e-6)
    assert truth["sigma_theta"] == pytest.approx(lost * arm / iyy, rel=1e-6)
    assert truth["sigma_psi"] == pytest.approx(lost * ratio / izz, rel=1e-6)
    assert truth["sigma_x"] == pytest.approx(0.0, abs=1e-9)
    assert (truth["kx"], truth["ky"], truth["kz"]) == PARAMS.drag_linear_ns_m
    assert (truth["k1"], truth["k2"], truth["k3"]) == PARAMS.drag_rotational_nms_rad


def test_paper_faults_and_disturbances_act_as_on_the_paper_plant() -> None:
    """Eq. 19 faults on the commanded U (before the mixer), d_i as accelerations."""
    scn = scenario(actuator_faults=[ActuatorFault(start_s=0.0, effectiveness=0.5, inputs=("thrust",))],
                   disturbances=[Disturbance(start_s=0.0, signal=Signal(offset=1.0), axes=("x", "yaw"))])
    plant = make(CALM, scn)
    plant.advance(HOVER, 1)
    truth = plant.truth()
    assert (truth["sigma_x"], truth["sigma_psi"], truth["sigma_y"]) == pytest.approx((1.0, 1.0, 0.0), abs=1e-6)
    plant.advance(HOVER, seconds(0.5))
    assert plant.applied_input().thrust_n == pytest.approx(0.5 * WEIGHT, rel=1e-5)
    assert plant.truth()["sigma_z"] == pytest.approx(0.5 * G, rel=1e-5)


# --- wind ------------------------------------------------------------------------------------------


def test_wind_drag_pushes_downwind() -> None:
    plant = make(scn=scenario(wind=Wind(steady_mps=(3.0, 0.0, 0.0))))
    plant.advance(HOVER, 1)
    k, kq = PARAMS.drag_linear_ns_m[0], PARAMS.drag_quadratic_ns2_m2
    assert plant.truth()["sigma_x"] == pytest.approx((k * 3.0 + kq * 9.0) / M, rel=1e-9)
    plant.advance(HOVER, seconds(1.0))
    s = plant.true_state()
    assert s.vx > 0.3 and s.x > 0.1
    assert abs(s.y) < 1e-12 and abs(s.vy) < 1e-12


def test_moving_with_the_wind_has_no_drag() -> None:
    """Drag acts on the air-relative velocity: level flight at the wind's speed feels none."""
    plant = make(scn=scenario(wind=Wind(steady_mps=(0.0, 0.0, -1.0))))
    plant.advance(HOVER, seconds(1.0))  # a 1 m/s downdraft: the vehicle sinks towards -1 m/s
    assert -1.0 < plant.true_state().vz < -0.1


def test_gust_is_one_minus_cosine_in_scenario_time() -> None:
    gust = Gust(start_s=1.0, duration_s=2.0, peak_mps=(4.0, -2.0, 0.0))
    wind = WindField(Wind(steady_mps=(1.0, 0.0, 0.0), gusts=[gust]), DT, np.random.default_rng(0))
    assert wind.step(0.5) == (1.0, 0.0, 0.0)
    assert wind.step(1.5) == pytest.approx((1.0 + 2.0, -1.0, 0.0))
    assert wind.step(2.0) == pytest.approx((5.0, -2.0, 0.0))
    assert wind.step(3.0) == (1.0, 0.0, 0.0)
    assert wind.step(None) == (1.0, 0.0, 0.0)  # before the origin only the steady wind blows


def test_turbulence_has_the_configured_std_and_time_constant() -> None:
    tau, std = 0.05, 0.8
    wind = WindField(Wind(turbulence_std_mps=std, turbulence_time_constant_s=tau), DT, np.random.default_rng(3))
    samples = np.array([wind.step(0.0) for _ in range(200_000)])
    assert samples.std(axis=0) == pytest.approx((std,) * 3, rel=0.08)
    lag = round(tau / DT)
    x = samples[:, 0] - samples[:, 0].mean()
    assert float(x[:-lag] @ x[lag:] / (x @ x)) == pytest.approx(math.exp(-1.0), abs=0.06)


# --- noise and determinism -------------------------------------------------------------------------

TURBULENT = scenario(wind=Wind(steady_mps=(2.0, 1.0, 0.0), turbulence_std_mps=1.0, turbulence_time_constant_s=0.5))


def fly(plant: F450Plant) -> list[tuple[float, ...]]:
    out = []
    for _ in range(100):
        plant.advance(HOVER, 10)
        out.append(plant.true_state().as_tuple() + plant.measured_state().as_tuple())
    return out


def test_same_seed_same_flight_and_reset_repeats_it() -> None:
    a = make(scn=TURBULENT, noise=True, seed=7)
    first = fly(a)
    assert fly(make(scn=TURBULENT, noise=True, seed=7)) == first
    assert fly(make(scn=TURBULENT, noise=True, seed=8)) != first
    a.reset((0.0, 0.0, 2.5), 0.0)
    assert fly(a) == first


def test_measuring_does_not_change_the_flight() -> None:
    """Sensor noise and turbulence draw from separate generators: how often a controller samples
    the state cannot change the wind the vehicle meets."""
    watched, unwatched = make(scn=TURBULENT, noise=True, seed=1), make(scn=TURBULENT, noise=True, seed=1)
    for _ in range(50):
        for _ in range(3):
            watched.measured_state()
        watched.advance(HOVER, 10)
        unwatched.advance(HOVER, 10)
    assert watched.true_state() == unwatched.true_state()


def test_sensor_noise_is_off_unless_asked_and_has_the_configured_std() -> None:
    quiet = make(scn=TURBULENT)
    quiet.advance(HOVER, 10)
    assert quiet.measured_state() == quiet.true_state()
    noisy = make(noise=True, seed=2)
    truth = np.array(noisy.true_state().as_tuple())
    errors = np.array([noisy.measured_state().as_tuple() for _ in range(4000)]) - truth
    n = PARAMS.sensor_noise
    expected = [n.position_m] * 3 + [n.velocity_mps] * 3 + [n.attitude_rad] * 3 + [n.rate_rad_s] * 3
    assert errors.std(axis=0) == pytest.approx(expected, rel=0.06)


def test_make_plant_builds_the_f450_from_the_profile() -> None:
    plant = make_plant("f450", PROFILE, scenario(sensor_noise=True))
    assert isinstance(plant, F450Plant)
    assert plant.noise == PARAMS.sensor_noise and plant.dt == DT


# --- the compiled kernel against the pure-Python plant it replaced (tests/f450_reference.py) ----------

EVERYTHING = scenario(
    disturbances=[Disturbance(start_s=0.5, end_s=2.5, axes=["x", "phi", "psi"],
                              signal=Signal(offset=0.2, amplitude=0.5, frequency_hz=1.5, phase_rad=0.3))],
    actuator_faults=[ActuatorFault(start_s=1.0, inputs=["U1", "U3"], effectiveness=0.8,
                                   bias=Signal(offset=0.1, amplitude=0.05, frequency_hz=2.0))],
    motor_faults=[MotorFault(start_s=0.8, end_s=1.6, motor=2, kind="loss", effectiveness=0.6),
                  MotorFault(start_s=1.2, end_s=2.0, motor=3, kind="bias", bias_n=-0.7),
                  MotorFault(start_s=1.9, end_s=2.4, motor=1, kind="stuck"),
                  MotorFault(start_s=2.6, end_s=2.9, motor=4, kind="off")],
    wind=Wind(steady_mps=(1.0, -0.5, 0.0), gusts=[Gust(start_s=0.4, duration_s=1.0, peak_mps=(2.0, 1.0, 0.3))],
              turbulence_std_mps=0.4, turbulence_time_constant_s=0.5))


@pytest.mark.parametrize(("scn", "origin_at"), [(None, None), (EVERYTHING, 0.3), (EVERYTHING, None)])
def test_the_compiled_plant_matches_the_pure_python_one(scn: Scenario | None, origin_at: float | None) -> None:
    from f450_reference import F450Plant as PythonF450Plant

    compiled, python = F450Plant(PARAMS, DT, scn, seed=3), PythonF450Plant(PARAMS, DT, scn, seed=3)
    for plant in (compiled, python):
        plant.reset((0.5, -1.0, 2.5), 0.4)
        plant.perturbations.origin_s = None
    steps = 0
    for k in range(300):  # 3 s in chunks of 1-19 steps, the command changing each chunk (saturating at times)
        chunk = 1 + (7 * k) % 19
        u = ControlInput(WEIGHT * (1.0 + 0.9 * math.sin(0.05 * k)), 0.3 * math.sin(0.11 * k),
                         0.25 * math.cos(0.07 * k), 0.08 * math.sin(0.13 * k))
        if origin_at is not None and steps * DT >= origin_at:
            compiled.perturbations.origin_s = python.perturbations.origin_s = origin_at
        compiled.advance(u, chunk)
        python.advance(u, chunk)
        steps += chunk
        assert np.allclose(compiled._s, python._s, rtol=0.0, atol=1e-12), (k, compiled._s - np.asarray(python._s))
        assert compiled.applied_input().as_tuple() == pytest.approx(python.applied_input().as_tuple(), abs=1e-12)
    assert compiled.t == python.t
    truth_c, truth_p = compiled.truth(), python.truth()
    assert truth_c == pytest.approx(truth_p, abs=1e-12)
    if scn is not None and origin_at is not None:
        assert truth_p["sigma_x"] > 0.1  # the faults, disturbances and wind really acted
    assert compiled.true_state().as_tuple() == pytest.approx(python.true_state().as_tuple(), abs=1e-12)


@pytest.mark.parametrize("kind", ["f450", "paper"])
def test_the_reported_state_follows_every_step_and_reset(kind: str) -> None:
    """The true state is built once per state and reused (the bridge asks for it up to five times a
    tick): a step or a reset must never leave the old one behind."""
    plant = make_plant(kind, load_profile("paper_tuned" if kind == "paper" else "f450"), scenario())
    plant.reset((1.0, 2.0, 0.0))
    first = plant.true_state()
    assert plant.measured_state() == first and (first.x, first.y, first.z) == (1.0, 2.0, 0.0)
    plant.advance(ZERO, 10)  # falls
    fallen = plant.true_state()
    assert fallen.z < 0.0 and fallen.vz < 0.0 and fallen != first
    plant.reset((3.0, 0.0, 5.0))
    assert (plant.true_state().x, plant.true_state().z, plant.true_state().vz) == (3.0, 5.0, 0.0)


def test_resting_on_the_ground_keeps_the_rotors_time_and_wind_running() -> None:
    """The bridge's ground contact after a tick that did not lift off (``Plant.rest_on_ground``): back on
    the ground, level and still, heading kept; rotor speeds, time and the wind go on, so a thrust ramped
    over many ticks (PX4's takeoff) spins the rotors up and lifts off. ``reset`` would restart all three."""
    scn = scenario(wind=Wind(steady_mps=(3.0, 0.0, 0.0), turbulence_std_mps=0.6, turbulence_time_constant_s=2.0))
    plant = make(scn=scn, position=(1.0, 0.0, 0.0), yaw=0.4)
    up = ControlInput(1.6 * WEIGHT, 0.01, 0.0, 0.0)
    lifted_after = None
    for tick in range(200):  # 4 ms ticks
        plant.advance(up, 4)
        if plant.true_state().z >= 0.0:
            lifted_after = tick
            break
        speeds, t = plant.rotor_speeds(), plant.t
        plant.rest_on_ground(0.0)
        s = plant.true_state()
        assert (s.z, s.vx, s.vy, s.vz, s.phi, s.theta, s.p, s.q, s.r) == pytest.approx((0.0,) * 9, abs=1e-12)
        assert s.psi == pytest.approx(0.4, abs=1e-3) and plant.rotor_speeds() == speeds and plant.t == t
    assert lifted_after is not None and lifted_after > 0, lifted_after  # the first ticks stay down: rotors lag
