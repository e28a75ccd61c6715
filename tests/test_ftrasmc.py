"""Fault-tolerant RASMC (docs/ft-rasmc.md): what the observer, leakage, saturation freeze and per-unit gains promise."""

from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np
import pytest

from rasmc_offboard.core.controllers.allocation import quad_x_matrix
from rasmc_offboard.core.controllers.factory import make_controller
from rasmc_offboard.core.profile import Profile, load_profile
from rasmc_offboard.core.scenario import Disturbance, Initial, Phase, Scenario, Signal, Trajectory, load_scenario
from rasmc_offboard.core.types import AttitudeTarget, Reference, VehicleState
from rasmc_offboard.lab.offline import run_offline
from sim_bridge.mixer import Mixer

TUNED = load_profile("paper_tuned")
F450 = load_profile("f450")


def _hover(duration_s: float, disturbances: list[Disturbance]) -> Scenario:
    return Scenario(name="hover", duration_s=duration_s, trajectory=Trajectory(kind="hover", center_m=(0, 0, 2)),
                    initial=Initial(position_m=(0, 0, 2)), disturbances=disturbances)


def _fly(scenario: Scenario, profile: Profile, controller: str = "ftrasmc"):
    rec = run_offline(scenario, profile, controller, "paper").record
    a = rec.arrays()
    return a["t"], a["reference"][:, :3] - a["state"][:, :3], {k: np.asarray(v) for k, v in rec.estimates.items()}


CONSTANT = [Disturbance(start_s=1.0, signal=Signal(offset=0.8), axes=("x", "z", "roll"))]


def test_a_constant_disturbance_leaves_no_steady_error() -> None:
    """The observer's estimate converges to the disturbance, and its compensation removes the error."""
    t, error, est = _fly(_hover(12.0, CONSTANT), TUNED)
    late = t >= 8.0
    assert np.abs(error[late]).max() < 1e-4
    assert est["dist_x"][late] == pytest.approx(0.8, abs=1e-3)
    assert est["dist_z"][late] == pytest.approx(0.8, abs=1e-3)
    assert est["dist_phi"][late] == pytest.approx(0.8, abs=1e-3)
    # The paper's RASMC, same plant and disturbance: the bounded tanh term leaves a steady offset.
    _, rasmc_error, _ = _fly(_hover(12.0, CONSTANT), TUNED, "rasmc")
    assert np.abs(rasmc_error[late]).max() > 10 * np.abs(error[late]).max()


def test_a_velocity_estimate_biased_against_its_position_leaves_no_steady_error() -> None:
    """PX4 SIH's estimator reports a velocity that is not its position's derivative (0.06-0.27 m/s over 20 s).
    The law alone holds ``c e' + h (e' + c e) = 0`` with ``e' = -bias``, so ``e = bias (c + h) / (c h)``; the
    observers' velocity takes the bias out."""
    bias = (0.2, -0.2, 0.1)

    def biased(state: VehicleState) -> VehicleState:
        return dataclasses.replace(state, vx=state.vx + bias[0], vy=state.vy + bias[1], vz=state.vz + bias[2])

    def steady_error(profile: Profile) -> np.ndarray:
        a = run_offline(_hover(15.0, []), profile, "ftrasmc", "paper", sensor=biased, estimates=False).record.arrays()
        late = a["t"] >= 10.0
        return np.abs(a["reference"][late, :3] - a["state"][late, :3]).max(axis=0)

    g = TUNED.controllers.ftrasmc
    off = dataclasses.replace(g, position=dataclasses.replace(g.position, velocity_bias_time_constant_s=0.0))
    without = steady_error(dataclasses.replace(TUNED, controllers=dataclasses.replace(TUNED.controllers, ftrasmc=off)))
    c, h = np.array(g.position.c), np.array(g.position.h)
    assert without == pytest.approx(np.abs(bias) * (c + h) / (c * h), rel=0.1)  # 11.4, 11.4, 5.7 cm
    assert steady_error(TUNED).max() < 0.002


def test_bounds_decrease_after_the_disturbance_stops() -> None:
    """Leakage: the bound follows the disturbance down instead of ratcheting at its peak (paper's law)."""
    pulse = [Disturbance(start_s=1.0, end_s=4.0, signal=Signal(amplitude=2.0, frequency_hz=1.5), axes=("x",))]
    t, _, est = _fly(_hover(15.0, pulse), TUNED)
    sigma = est["sigma_x"]
    peak = sigma[t < 4.5].max()
    assert peak > 0.01
    assert sigma[-1] < 0.1 * peak
    _, _, rasmc = _fly(_hover(15.0, pulse), TUNED, "rasmc")
    assert rasmc["sigma_x"][-1] == pytest.approx(rasmc["sigma_x"].max())  # the paper's bound never comes down


def test_adaptation_is_frozen_while_the_torque_saturates() -> None:
    ctrl = make_controller("ftrasmc", TUNED)
    limit = TUNED.limits.torque_max_nm[0]
    before = ctrl.attitude.estimates()
    state = VehicleState(z=2.0, p=0.5)
    for k in range(100):  # a 1 rad roll demand: far beyond 50 N m on 1.25 kg m^2
        torques = ctrl.attitude.update(k * 0.005, state, AttitudeTarget(11.8, 1.0, 0.0, 0.0))
        assert abs(torques.roll) == pytest.approx(limit)
    after = ctrl.attitude.estimates()
    assert after["sigma_phi"] == before["sigma_phi"] and after["k1"] == before["k1"]
    # The same demand within the limit adapts: the freeze, not a zero gain, kept the estimates.
    small = make_controller("ftrasmc", TUNED)
    for k in range(100):
        small.attitude.update(k * 0.005, state, AttitudeTarget(11.8, 0.001, 0.0, 0.0))
    assert small.attitude.estimates()["sigma_phi"] > 0.0 and small.attitude.estimates()["k1"] != before["k1"]


def test_adaptation_is_frozen_while_the_tilt_limit_saturates() -> None:
    ctrl = make_controller("ftrasmc", TUNED)
    far = Reference(x=50.0, z=2.0)
    for k in range(50):
        target = ctrl.position.update(k * 0.02, VehicleState(z=2.0, vx=0.3), far)
        assert ctrl.position.saturated[0]
    tilt = max(abs(target.roll), abs(target.pitch))
    assert tilt == pytest.approx(TUNED.limits.tilt_max_rad, abs=1e-6)
    est = ctrl.position.estimates()
    assert est["sigma_x"] == 0.0 and est["kx"] == pytest.approx(TUNED.vehicle.drag_translational_ns_m[0])


def _scaled(profile: Profile, mass: float, inertia: float) -> Profile:
    """The same airframe with mass x ``mass`` and inertia x ``inertia``: drag and limits scale with them."""
    v, lim = profile.vehicle, profile.limits
    vehicle = dataclasses.replace(
        v, mass_kg=v.mass_kg * mass, inertia_kgm2=tuple(i * inertia for i in v.inertia_kgm2),
        drag_translational_ns_m=tuple(k * mass for k in v.drag_translational_ns_m),
        drag_rotational_nms_rad=tuple(k * inertia for k in v.drag_rotational_nms_rad))
    limits = dataclasses.replace(lim, thrust_max_n=lim.thrust_max_n * mass,
                                 torque_max_nm=tuple(t * inertia for t in lim.torque_max_nm))
    return dataclasses.replace(profile, vehicle=vehicle, limits=limits)


def test_gains_carry_across_airframes() -> None:
    """The same gains on a vehicle 2x as heavy with 0.1x the inertia fly the same closed loop."""
    scn = Scenario(name="circle", duration_s=8.0, initial=Initial(position_m=(1.0, 0.0, 2.0)),
                   trajectory=Trajectory(kind="circle", center_m=(0, 0, 2), radius_m=1.0, omega_rad_s=1.0),
                   disturbances=[Disturbance(start_s=2.0, signal=Signal(offset=0.5, amplitude=0.5,
                                                                        frequency_hz=1.0))])
    other = _scaled(TUNED, 2.0, 0.1)
    _, error, est = _fly(scn, TUNED)
    _, error_other, est_other = _fly(scn, other)
    assert np.abs(error).max() > 0.01  # something to compare
    assert np.abs(error - error_other).max() < 1e-6
    assert np.abs(est["sigma_phi"] - est_other["sigma_phi"]).max() < 1e-6
    # RASMC's drag laws are absolute (gamma v s / m): the same numbers are not the same loop.
    _, rasmc, _ = _fly(scn, TUNED, "rasmc")
    _, rasmc_other, _ = _fly(scn, other, "rasmc")
    assert np.abs(rasmc - rasmc_other).max() > 1e-4


def test_estimates_stay_bounded_on_a_long_noisy_flight() -> None:
    """Two minutes of the F450 circle in 3 m/s wind, turbulence and sensor noise: no drift, no growing oscillation."""
    base = load_scenario("prototype_circle")
    scn = dataclasses.replace(base, duration_s=120.0, phases=[Phase("first", 10.0, 40.0), Phase("last", 90.0, 120.0)])
    rec = run_offline(scn, F450, "ftrasmc", "f450").record
    a = rec.arrays()
    t, error = a["t"], np.linalg.norm(a["reference"][:, :3] - a["state"][:, :3], axis=1)
    first, last = error[(t >= 10) & (t < 40)], error[t >= 90]
    assert np.sqrt(np.mean(last**2)) < 1.2 * np.sqrt(np.mean(first**2))
    assert last.max() < 0.05
    gains = F450.controllers.ftrasmc
    for i, name in enumerate(("x", "y", "z")):
        sigma = np.asarray(rec.estimates[f"sigma_{name}"])
        assert sigma.max() < 0.5 * gains.position.sigma_max[i]  # tracks, never sits at its projection
        assert sigma[t >= 90].max() < 1.5 * sigma[(t >= 10) & (t < 40)].max() + 1e-3
    for name in ("phi", "theta", "psi"):
        assert np.asarray(rec.estimates[f"sigma_{name}"]).max() < 0.5 * gains.attitude.sigma_max[0]
    for n in ("kx", "ky", "kz", "k1", "k2", "k3"):
        assert np.isfinite(rec.estimates[n]).all()


def test_motor_effectiveness_is_read_from_the_disturbance_estimate() -> None:
    """motor_loss_30: motor 1 at 0.7 from 10 s; the estimate is within 0.05 within 1 s and no healthy one drops."""
    rec = run_offline(load_scenario("motor_loss_30"), F450, "ftrasmc", "f450").record
    t = np.asarray(rec.t)
    eff = {i: np.asarray(rec.estimates[f"eff_m{i}"]) for i in range(1, 5)}
    assert np.abs(eff[1][t >= 11.0] - 0.7).max() <= 0.05
    assert min(eff[i].min() for i in (2, 3, 4)) > 0.9
    assert eff[1][(t > 1.0) & (t < 10.0)].min() > 0.9  # no false alarm before the fault


def test_allocation_is_the_bridge_mixers() -> None:
    """The onboard copy of the X layout agrees with sim_bridge's (which the node may not import)."""
    p = F450.plant.f450
    assert p is not None
    mixer = Mixer.from_params(p)
    ratio = p.rotor_torque_coeff_nm_per_rad2_s2 / p.rotor_thrust_coeff_n_per_rad2_s2
    assert np.allclose(quad_x_matrix(p.arm_length_m, ratio), np.asarray(mixer.matrix))
    assert F450.vehicle.arm_length_m == p.arm_length_m
    assert F450.vehicle.rotor_torque_ratio_m == pytest.approx(ratio, rel=0.01)


def test_reset_restores_the_initial_estimates() -> None:
    ctrl = make_controller("ftrasmc", F450)
    first = ctrl.estimates()
    for k in range(20):
        state = VehicleState(x=0.1, z=2.0, vx=0.5, phi=0.05, p=0.2)
        target = ctrl.position.update(k * 0.02, state, Reference(z=2.5))
        ctrl.attitude.update(k * 0.02, state, target)
    assert ctrl.estimates() != first
    ctrl.reset()
    assert ctrl.estimates() == first


def test_ftrasmc_survives_15_ms_of_latency() -> None:
    """paper_helix with the state 15 ms late (three attitude ticks): within 7 cm after the start.

    The bounded surface is what carries the torque-limited start through: with the paper's linear surface
    everywhere (``surface_authority: 0``) the same flight is off by metres, as is the paper's RASMC.
    """
    def delayed(ticks: int):
        line: deque[VehicleState] = deque()

        def sensor(state: VehicleState) -> VehicleState:
            line.append(state)
            return line.popleft() if len(line) > ticks else line[0]
        return sensor

    def worst(profile: Profile, controller: str) -> float:
        a = run_offline(load_scenario("paper_helix"), profile, controller, "paper", sensor=delayed(3),
                        estimates=False).record.arrays()
        error = np.linalg.norm(a["reference"][:, :3] - a["state"][:, :3], axis=1)
        return float(error[a["t"] >= 2.0].max())

    assert worst(TUNED, "ftrasmc") < 0.07  # measured 0.068 m
    g = TUNED.controllers.ftrasmc
    linear = dataclasses.replace(g, position=dataclasses.replace(g.position, surface_authority=0.0),
                                 attitude=dataclasses.replace(g.attitude, surface_authority=0.0))
    assert worst(dataclasses.replace(TUNED, controllers=dataclasses.replace(TUNED.controllers, ftrasmc=linear)),
                 "ftrasmc") > 1.0  # measured 3.4 m
    assert worst(TUNED, "rasmc") > 1.0


def test_the_surface_is_the_papers_near_the_origin_and_brakes_within_its_authority_beyond() -> None:
    ctrl = make_controller("ftrasmc", TUNED)
    axis = ctrl.attitude.axes[0]
    a, c = axis.accel_max, axis.c
    assert a == pytest.approx(0.5 * TUNED.limits.torque_max_nm[0] / TUNED.vehicle.inertia_kgm2[0])
    knee = 2.0 * a / (c * c)
    _, s = axis.law(0.5 * knee, 0.1, 0.0)
    assert s == pytest.approx(0.1 + c * 0.5 * knee)  # the paper's s = e' + c e
    for e in (knee * (1 + 1e-9), 0.3, 1.0):
        _, s = axis.law(e, 0.0, 0.0)
        assert s == pytest.approx((2.0 * a * e) ** 0.5)  # on s = 0, e' = -sqrt(2 A e): stops with deceleration A
    assert axis.law(knee, 0.0, 0.0)[1] == pytest.approx(c * knee)  # continuous at the knee
