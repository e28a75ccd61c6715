"""The baselines (ADRC, LQR, PX4-style PID): tracking on the paper plant, and what each method promises.

Bounds on the helix are set a little above what the tuned gains in ``config/paper.yaml`` give, so a
change that weakens a baseline fails here as well as one that breaks it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from rasmc_offboard.core.controllers.adrc import Eso
from rasmc_offboard.core.controllers.factory import make_controller
from rasmc_offboard.core.controllers.lqr import chain_gain, lqr_gain, solve_care
from rasmc_offboard.core.controllers.pid import PidAttitude
from rasmc_offboard.core.profile import Profile, load_profile
from rasmc_offboard.core.scenario import Disturbance, Initial, Scenario, Signal, Trajectory, load_scenario
from rasmc_offboard.core.types import AttitudeTarget, ControlInput, Reference, VehicleState
from rasmc_offboard.lab.offline import run_offline
from sim_bridge.paper_plant import PaperPlant, paper_params_from_profile

PAPER = load_profile("paper")
LIMITED = load_profile("paper_limited")  # the paper's vehicle under limits that a saturation test can reach
BASELINES = ("adrc", "lqr", "pid")


def _with(profile: Profile, name: str, gains: object) -> Profile:
    return dataclasses.replace(profile, controllers=dataclasses.replace(profile.controllers, **{name: gains}))


def _hover(duration_s: float, disturbances: list[Disturbance] | None = None) -> Scenario:
    return Scenario(name="hover", duration_s=duration_s, trajectory=Trajectory(kind="hover", center_m=(0, 0, 2)),
                    initial=Initial(position_m=(0, 0, 2)), disturbances=disturbances or [])


def _errors(scenario: Scenario, profile: Profile, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rec = run_offline(scenario, profile, name, "paper").record
    state = np.asarray(rec.state)
    return np.asarray(rec.t), state, np.asarray(rec.reference)[:, :3] - state[:, :3]


# --- tracking on the nominal paper plant ---------------------------------------------------------

@pytest.mark.parametrize("name", BASELINES)
def test_holds_hover_on_the_nominal_plant(name: str) -> None:
    _, state, error = _errors(_hover(10.0), PAPER, name)
    assert np.abs(error).max() < 1e-6
    assert np.abs(state[:, 6:9]).max() < 1e-6


# (settling time to 5 % of the 1.5 m step, overshoot along the step): PX4's defaults are slower.
STEP_BOUNDS = {"adrc": (2.0, 0.02), "lqr": (2.0, 0.02), "pid": (4.5, 0.25)}


@pytest.mark.parametrize("name", BASELINES)
def test_settles_after_a_step(name: str) -> None:
    step = (1.0, -1.0, 0.5)
    scn = Scenario(name="step", duration_s=10.0, initial=Initial(position_m=(0, 0, 2)),
                   trajectory=Trajectory(kind="step", center_m=(0, 0, 2), step_m=step, step_time_s=1.0, yaw_rad=0.3))
    t, state, error = _errors(scn, PAPER, name)
    size = float(np.linalg.norm(step))
    outside = np.nonzero(np.linalg.norm(error, axis=1) > 0.05 * size)[0]
    settle_bound, overshoot_bound = STEP_BOUNDS[name]
    assert t[outside[-1]] - 1.0 < settle_bound
    travelled = (state[:, :3] - (0, 0, 2)) @ (np.asarray(step) / size)
    assert travelled.max() - size < overshoot_bound * size
    assert np.linalg.norm(error[-1]) < 0.01
    assert abs(state[-1, 8] - 0.3) < 1e-3


# Per phase of paper_helix: (nominal RMS, disturbance max, fault max), metres.
HELIX_BOUNDS = {"adrc": (0.02, 0.08, 0.12), "lqr": (0.015, 0.045, 0.06), "pid": (0.35, 0.42, 0.35)}


@pytest.mark.parametrize("name", BASELINES)
def test_tracks_the_papers_helix(name: str) -> None:
    scn = load_scenario("paper_helix")
    t, _, error = _errors(scn, PAPER, name)
    e = np.linalg.norm(error, axis=1)
    nominal, disturbance, fault = ((t >= p.start_s) & (t < p.end_s) for p in scn.phases)
    rms_bound, dist_bound, fault_bound = HELIX_BOUNDS[name]
    assert math.sqrt(float(np.mean(e[nominal] ** 2))) < rms_bound
    assert e[disturbance].max() < dist_bound
    assert e[fault].max() < fault_bound


# --- LQR ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_riccati_solution_matches_scipy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, m = 2 + seed % 3, 1 + seed % 2
    a = rng.standard_normal((n, n))
    b = rng.standard_normal((n, m))
    c = rng.standard_normal((n, n))
    q = c @ c.T + 1e-3 * np.eye(n)
    d = rng.standard_normal((m, m))
    r = d @ d.T + 0.1 * np.eye(m)
    expected = scipy.linalg.solve_continuous_are(a, b, q, r)
    np.testing.assert_allclose(solve_care(a, b, q, r), expected, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(lqr_gain(a, b, q, r), np.linalg.solve(r, b.T @ expected), rtol=1e-8, atol=1e-10)


def test_loop_gains_match_scipy_for_the_configured_weights() -> None:
    g = PAPER.controllers.lqr
    a, b = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    for qe, qv, r in ((g.position_q_error[0], g.position_q_rate[0], g.position_r),
                      (g.attitude_q_error[0], g.attitude_q_rate[0], g.attitude_r)):
        q, rr = np.diag([qe, qv]), np.array([[r]])
        expected = np.linalg.solve(rr, b.T @ scipy.linalg.solve_continuous_are(a, b, q, rr))[0]
        np.testing.assert_allclose(chain_gain((qe, qv), r), expected, rtol=1e-9)


@pytest.mark.parametrize("w", [0.5, 3.5, 30.0, 100.0])
def test_riccati_is_accurate_when_the_closed_loop_poles_repeat(w: float) -> None:
    """Q = diag(w^6, 3 w^4, 3 w^2) gives a triple pole at -w: a defective Hamiltonian, the hard case."""
    a, b = np.eye(3, k=1), np.array([[0.0], [0.0], [1.0]])
    q, r = np.diag([w**6, 3 * w**4, 3 * w**2]), np.eye(1)
    np.testing.assert_allclose(solve_care(a, b, q, r), scipy.linalg.solve_continuous_are(a, b, q, r), rtol=1e-10)
    np.testing.assert_allclose(chain_gain((w**6, 3 * w**4, 3 * w**2), 1.0), (w**3, 3 * w * w, 3 * w), rtol=1e-10)


def test_bandwidth_weights_give_a_double_pole() -> None:
    """Q = diag(w^4, 2 w^2), R = 1 on a double integrator: K = [w^2, 2 w] (the tuning rule in paper.yaml)."""
    w = 3.5
    np.testing.assert_allclose(chain_gain((w**4, 2 * w**2), 1.0), (w * w, 2 * w), rtol=1e-10)


def test_riccati_refuses_an_undetectable_mode() -> None:
    a, b = np.eye(3, k=1), np.array([[0.0], [0.0], [1.0]])
    with pytest.raises(ValueError, match="detectable"):
        solve_care(a, b, np.diag([0.0, 1.0, 1.0]), np.eye(1))


def test_lqr_integral_state_removes_a_constant_disturbance() -> None:
    w, wi = 3.5, 0.9  # poles at -w, -w, -wi (paper.yaml's formula)
    q = (w**4 * wi**2, w**4 + 2 * w**2 * wi**2, 2 * w**2 + wi**2)
    lqi = dataclasses.replace(PAPER.controllers.lqr, position_q_integral=(q[0],) * 3, position_q_error=(q[1],) * 3,
                              position_q_rate=(q[2],) * 3)
    scn = _hover(20.0, [Disturbance(start_s=1.0, signal=Signal(offset=0.5), axes=("x", "z"))])
    _, _, plain = _errors(scn, PAPER, "lqr")
    _, _, integral = _errors(scn, _with(PAPER, "lqr", lqi), "lqr")
    assert abs(plain[-1, 0]) == pytest.approx(0.5 / 3.5**2, rel=0.02)  # LQR alone: d / w^2 steady error
    assert np.abs(integral[-1]).max() < 2e-3


# --- ADRC -----------------------------------------------------------------------------------------

def test_eso_poles_are_where_the_bandwidth_puts_them() -> None:
    dt, wo = 0.02, 12.0
    eso = Eso(wo, 1.0, dt)
    ad = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    gain = np.array([eso._l1, eso._l2, eso._l3])
    error_map = (np.eye(3) - np.outer(gain, [1.0, 0.0, 0.0])) @ ad
    np.testing.assert_allclose(np.linalg.eigvals(error_map), [math.exp(-wo * dt)] * 3, atol=1e-4)


def test_eso_converges_to_a_constant_disturbance() -> None:
    """Open loop: y'' = d + b0 u with u a known sinusoid; z3 -> d, exactly for a piecewise-constant u."""
    b0, d, dt = 0.8, -1.7, 0.005
    eso = Eso(60.0, b0, dt)
    y = v = 0.0
    for k in range(600):
        eso.update(y, v, dt)
        u = math.sin(0.02 * k)
        eso.hold(u)
        assert (eso.z1, eso.z2) == (pytest.approx(y, abs=0.05), pytest.approx(v, abs=2.0))
        acc = d + b0 * u
        y, v = y + dt * v + 0.5 * dt * dt * acc, v + dt * acc
    assert eso.z3 == pytest.approx(d, abs=1e-6)
    assert (eso.z1, eso.z2) == (pytest.approx(y - dt * v + 0.5 * dt * dt * acc, abs=1e-8),
                                pytest.approx(v - dt * acc, abs=1e-6))  # the last measurement's y, y'


def test_adrc_estimates_and_cancels_a_constant_disturbance_in_flight() -> None:
    scn = _hover(15.0, [Disturbance(start_s=1.0, signal=Signal(offset=0.5), axes=("x", "z", "roll"))])
    rec = run_offline(scn, PAPER, "adrc", "paper").record
    est = {k: v[-1] for k, v in rec.estimates.items()}
    assert est["eso_x"] == pytest.approx(0.5, abs=1e-3)
    assert est["eso_z"] == pytest.approx(0.5, abs=1e-3)
    assert est["eso_phi"] == pytest.approx(0.5, abs=1e-3)  # rad/s^2
    assert abs(est["eso_y"]) < 1e-6
    assert np.abs(np.asarray(rec.state[-1][:3]) - (0, 0, 2)).max() < 1e-4


# --- PID ------------------------------------------------------------------------------------------

def test_pid_integrators_remove_a_constant_disturbance() -> None:
    scn = _hover(30.0, [Disturbance(start_s=1.0, signal=Signal(offset=0.5), axes=("x", "z", "roll"))])
    _, state, error = _errors(scn, PAPER, "pid")
    assert np.abs(error[-1]).max() < 2e-3
    assert abs(state[-1, 6]) < 1e-4
    no_i = PAPER.controllers.pid
    no_i = dataclasses.replace(no_i, position=dataclasses.replace(no_i.position, velocity_i=(0.0, 0.0, 0.0)))
    _, _, p_only = _errors(scn, _with(PAPER, "pid", no_i), "pid")
    assert abs(p_only[-1, 0]) == pytest.approx(0.5 / (0.95 * 1.8), rel=0.05)  # d / (Kp_pos Kp_vel)


def _attitude_bench(rate_hz: float) -> tuple[PaperPlant, PidAttitude, float]:
    plant = PaperPlant(paper_params_from_profile(PAPER), PAPER.loops.physics_dt_s)
    plant.reset((0, 0, 5), 0.0)
    att = PidAttitude(PAPER.controllers.pid, PAPER.vehicle.inertia_kgm2, PAPER.limits.torque_max_nm, rate_hz)
    return plant, att, PAPER.vehicle.mass_kg * PAPER.vehicle.gravity_mps2


def test_pid_attitude_standalone_tracks_attitude_and_rate_setpoints() -> None:
    """The simulated autopilot's inner loop: its own rate (250 Hz), attitude or body-rate setpoints."""
    plant, att, weight = _attitude_bench(250.0)
    steps = 4  # 1 kHz physics, 250 Hz loop
    for _ in range(500):
        torques = att.update(plant.t, plant.true_state(), AttitudeTarget(weight, 0.2, -0.1, 0.3))
        plant.advance(ControlInput(weight, torques.roll, torques.pitch, torques.yaw), steps)
    s = plant.true_state()
    assert (s.phi, s.theta) == (pytest.approx(0.2, abs=2e-3), pytest.approx(-0.1, abs=2e-3))
    assert s.psi == pytest.approx(0.3, abs=0.02)
    for _ in range(1500):  # PX4's yaw-rate PI (P 0.2, I 0.1) has a slow pole at 0.6 rad/s
        torques = att.update_rates(plant.t, plant.true_state(), 0.0, 0.0, 0.5)
        plant.advance(ControlInput(weight, torques.roll, torques.pitch, torques.yaw), steps)
    s = plant.true_state()
    assert (s.p, s.q, s.r) == (pytest.approx(0.0, abs=1e-3), pytest.approx(0.0, abs=1e-3),
                               pytest.approx(0.5, abs=0.01))


def test_pid_rate_integrator_does_not_wind_up_in_saturation() -> None:
    att = PidAttitude(LIMITED.controllers.pid, LIMITED.vehicle.inertia_kgm2, LIMITED.limits.torque_max_nm, 200.0)
    limit = LIMITED.limits.torque_max_nm[0]
    state = VehicleState(z=5.0)
    for k in range(400):  # 2 s of an unreachable rate demand, vehicle held still
        torques = att.update_rates(k * 0.005, state, 3.0, 0.0, 0.0)
        assert torques.roll == pytest.approx(limit)
    assert att.estimates()["rate_int_p"] < 0.05 * LIMITED.controllers.pid.attitude.rate_i_max_rad_s2[0]


# --- every baseline: finite, deterministic --------------------------------------------------------

def bounded(limit: float) -> st.SearchStrategy[float]:
    return st.floats(-limit, limit, allow_nan=False, allow_infinity=False)


envelope = st.builds(
    VehicleState, x=bounded(100), y=bounded(100), z=bounded(100), vx=bounded(15), vy=bounded(15), vz=bounded(8),
    phi=bounded(1.2), theta=bounded(1.2), psi=bounded(math.pi), p=bounded(8), q=bounded(8), r=bounded(4))
references = st.builds(
    Reference, x=bounded(100), y=bounded(100), z=bounded(100), vx=bounded(10), vy=bounded(10), vz=bounded(5),
    ax=bounded(10), ay=bounded(10), az=bounded(5), psi=bounded(math.pi))


@pytest.mark.parametrize("name", BASELINES)
@settings(max_examples=40, deadline=None)
@given(steps=st.lists(st.tuples(envelope, references, st.floats(0.001, 0.05)), min_size=1, max_size=40))
def test_outputs_stay_finite_over_random_sequences(name: str, steps) -> None:
    """Long random sequences with jittered time steps, so integrators and observers accumulate state."""
    ctrl = make_controller(name, PAPER)
    t = 0.0
    for state, ref, dt in steps:
        t += dt
        target = ctrl.position.update(t, state, ref)
        torques = ctrl.attitude.update(t, state, target)
        values = (target.thrust_n, target.roll, target.pitch, target.yaw, torques.roll, torques.pitch, torques.yaw)
        assert all(math.isfinite(v) for v in values), values
        assert all(math.isfinite(v) for v in ctrl.estimates().values())


@settings(max_examples=40, deadline=None)
@given(steps=st.lists(st.tuples(envelope, bounded(10), bounded(10), bounded(5)), min_size=1, max_size=40))
def test_pid_rate_mode_stays_finite_and_limited(steps) -> None:
    att = PidAttitude(LIMITED.controllers.pid, LIMITED.vehicle.inertia_kgm2, LIMITED.limits.torque_max_nm, 250.0)
    for k, (state, p_sp, q_sp, r_sp) in enumerate(steps):
        torques = att.update_rates(k * 0.004, state, p_sp, q_sp, r_sp)
        for value, limit in zip((torques.roll, torques.pitch, torques.yaw), LIMITED.limits.torque_max_nm, strict=True):
            assert math.isfinite(value) and abs(value) <= limit


@pytest.mark.parametrize("name", BASELINES)
def test_same_inputs_same_outputs_also_after_reset(name: str) -> None:
    rng = np.random.default_rng(3)
    inputs = [(VehicleState(*rng.uniform(-0.5, 0.5, 12)), Reference(*rng.uniform(-1.0, 1.0, 10))) for _ in range(60)]

    def trace(ctrl) -> list[tuple[float, ...]]:
        out = []
        for k, (state, ref) in enumerate(inputs):
            target = ctrl.position.update(k * 0.02, state, ref)
            torques = ctrl.attitude.update(k * 0.02, state, target)
            out.append((target.thrust_n, target.roll, target.pitch, torques.roll, torques.pitch, torques.yaw,
                        *ctrl.estimates().values()))
        return out

    ctrl = make_controller(name, PAPER)
    first = trace(ctrl)
    assert trace(make_controller(name, PAPER)) == first
    ctrl.reset()
    assert trace(ctrl) == first
