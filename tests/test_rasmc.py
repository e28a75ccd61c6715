"""RASMC (paper Eq. 22-49): tracking on the nominal plant, adaptive laws, bounded adaptation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rasmc_offboard.core.controllers.base import control_input
from rasmc_offboard.core.controllers.factory import make_controller
from rasmc_offboard.core.plant_params import SensorNoise
from rasmc_offboard.core.profile import Profile, load_profile
from rasmc_offboard.core.scenario import Initial, Phase, Scenario, Trajectory, load_scenario
from rasmc_offboard.core.types import AttitudeTarget
from rasmc_offboard.lab.offline import run_offline
from sim_bridge.paper_plant import PaperPlant, paper_params_from_profile

TUNED = load_profile("paper_tuned")
PAPER = load_profile("paper")


def test_holds_hover_on_the_nominal_plant() -> None:
    scn = Scenario(name="hover", duration_s=10.0, trajectory=Trajectory(kind="hover", center_m=(0, 0, 2)),
                   initial=Initial(position_m=(0, 0, 2)))
    rec = run_offline(scn, TUNED, "rasmc", "paper").record
    s = np.asarray(rec.state)
    assert np.abs(s[:, :3] - (0, 0, 2)).max() < 1e-3
    assert np.abs(s[:, 6:8]).max() < 1e-3


def test_tracks_a_circle_from_its_start_point() -> None:
    scn = Scenario(name="circle", duration_s=12.0,
                   trajectory=Trajectory(kind="circle", center_m=(0, 0, 2.5), radius_m=1.0, omega_rad_s=0.5),
                   initial=Initial(position_m=(1.0, 0.0, 2.5)), phases=[Phase("steady", 6.0, 12.0)])
    rec = run_offline(scn, TUNED, "rasmc", "paper").record
    t = np.asarray(rec.t)
    err = np.linalg.norm(np.asarray(rec.reference)[:, :3] - np.asarray(rec.state)[:, :3], axis=1)
    assert err[t >= 6.0].max() < 0.02
    assert err.max() < 0.3


def _helix(profile: Profile) -> dict[str, np.ndarray]:
    return run_offline(load_scenario("paper_helix"), profile, "rasmc", "paper").record.arrays()


def _phase_max(a: dict[str, np.ndarray], t0: float, t1: float) -> float:
    err = np.linalg.norm(a["reference"][:, :3] - a["state"][:, :3], axis=1)
    return float(err[(a["t"] >= t0) & (a["t"] < t1)].max())


def test_papers_printed_gains_fly_the_helix_without_limits() -> None:
    """README "Results": the printed gains, no limits the paper lacks, stay within 5-7 cm after the start."""
    a = _helix(PAPER)
    assert _phase_max(a, 5.0, 10.0) < 0.055  # measured 0.048 m
    assert _phase_max(a, 10.0, 20.0) < 0.07  # measured 0.064 m
    cmd = a["attitude_cmd"]
    tilt = np.arccos(np.cos(cmd[:, 0]) * np.cos(cmd[:, 1]))
    lim = PAPER.limits
    # The profile's limits are there for the schema only: the flight never reaches one.
    assert tilt.max() < 0.9 * lim.tilt_max_rad
    assert a["thrust_n"].max() < 0.5 * lim.thrust_max_n
    assert (np.abs(a["torques_nm"]).max(axis=0) < 0.5 * np.asarray(lim.torque_max_nm)).all()


def test_papers_printed_gains_diverge_when_the_torque_saturates() -> None:
    """paper_limited (torque 50 N m): saturated in the start transient, the slow surface never recovers."""
    limited = load_profile("paper_limited")
    a = _helix(limited)
    saturated = np.abs(a["torques_nm"]) >= np.asarray(limited.limits.torque_max_nm) - 1e-9
    assert saturated[a["t"] < 0.5].any()
    assert _phase_max(a, 10.0, 20.0) > 10.0  # measured 205 m
    # The torque limit alone is the cause: with it lifted, the other limits of paper_limited do no harm.
    lifted = dataclasses.replace(limited, limits=dataclasses.replace(limited.limits,
                                                                     torque_max_nm=PAPER.limits.torque_max_nm))
    assert _phase_max(_helix(lifted), 10.0, 20.0) < 0.07
    # A faster reaching gain does not save it (measured fault-phase max 29, 30, 2.4 m).
    for a_gain in (5.0, 10.0, 20.0):
        rasmc = limited.controllers.rasmc
        gains = dataclasses.replace(rasmc, attitude=dataclasses.replace(rasmc.attitude, a=(a_gain,) * 3))
        faster = dataclasses.replace(limited, controllers=dataclasses.replace(limited.controllers, rasmc=gains))
        assert _phase_max(_helix(faster), 10.0, 20.0) > 1.0


def _roll_excitation(profile, true_k1: float, seconds: float) -> list[float]:
    """Fly a roll sinusoid on a plant whose roll drag is ``true_k1``; return the k1 estimate over time."""
    params = dataclasses.replace(paper_params_from_profile(profile),
                                 drag_rotational_nms_rad=(true_k1, 0.0135, 1.6e-4))
    plant = PaperPlant(params, profile.loops.physics_dt_s)
    plant.reset((0, 0, 5), 0.0)
    ctrl = make_controller("rasmc", profile)
    weight = profile.vehicle.mass_kg * profile.vehicle.gravity_mps2
    history = []
    for _ in range(int(seconds * profile.loops.attitude_hz)):
        t = plant.t
        target = AttitudeTarget(weight, 0.3 * math.sin(2.0 * t), 0.0, 0.0)
        torques = ctrl.attitude.update(t, plant.true_state(), target)
        plant.advance(control_input(target, torques), 5)
        history.append(ctrl.attitude.estimates()["k1"])
    return history


def test_drag_adaptation_moves_towards_the_true_value_under_excitation() -> None:
    """Paper Eq. 31's k1 law, the paper's attitude gains, a faster gamma, a roll sinusoid: k1_hat -> k1."""
    rasmc = PAPER.controllers.rasmc
    gains = dataclasses.replace(rasmc, attitude=dataclasses.replace(
        rasmc.attitude, gamma=(20.0, 0.01, 0.01), lam=(0.0, 0.0, 0.0), drag_max=(5.0, 1.0, 1.0)))
    profile = dataclasses.replace(PAPER, controllers=dataclasses.replace(PAPER.controllers, rasmc=gains))
    history = _roll_excitation(profile, true_k1=0.5, seconds=20.0)
    assert history[0] == 0.0
    assert abs(history[-1] - 0.5) < 0.1 * 0.5  # within 10 % of the true value
    errors = [abs(h - 0.5) for h in history[::400]]
    assert errors[1] < errors[0] and errors[-1] <= errors[1]


def _noisy_hover(deadzone: float, seconds: float = 30.0) -> tuple[np.ndarray, float]:
    rasmc = TUNED.controllers.rasmc
    gains = dataclasses.replace(rasmc, position=dataclasses.replace(rasmc.position, deadzone=deadzone,
                                                                    sigma_max=(3.0, 3.0, 3.0)))
    profile = dataclasses.replace(TUNED, controllers=dataclasses.replace(TUNED.controllers, rasmc=gains))
    noise = SensorNoise(position_m=0.01, velocity_mps=0.02, attitude_rad=0.002, rate_rad_s=0.01)
    plant = PaperPlant(dataclasses.replace(paper_params_from_profile(profile), sensor_noise=noise),
                       profile.loops.physics_dt_s, noise=True, seed=7)
    plant.reset((0, 0, 2), 0.0)
    scn = Scenario(name="h", duration_s=seconds, trajectory=Trajectory(kind="hover", center_m=(0, 0, 2)))
    ctrl = make_controller("rasmc", profile)
    from rasmc_offboard.core.trajectories import make_trajectory

    ref = make_trajectory(scn.trajectory)
    sigma = []
    target = None
    for k in range(int(seconds * 200)):
        t = plant.t
        st = plant.measured_state()
        if k % 4 == 0:
            target = ctrl.position.update(t, st, ref(t))
        torques = ctrl.attitude.update(t, st, target)
        plant.advance(control_input(target, torques), 5)
        est = ctrl.estimates()
        sigma.append([est["sigma_x"], est["sigma_y"], est["sigma_z"]])
    return np.asarray(sigma), float(np.abs(np.asarray(plant.true_state().as_tuple()[:3]) - (0, 0, 2)).max())


def test_adaptation_stays_bounded_under_noise() -> None:
    sigma, _ = _noisy_hover(deadzone=0.0)
    assert sigma.max() <= 3.0  # projection holds
    assert sigma[-1].max() > sigma[len(sigma) // 2].max() > 0.0  # the paper's law drifts up on noise alone
    sigma_dz, error = _noisy_hover(deadzone=0.1)
    assert sigma_dz.max() < 0.2 * sigma.max()  # the dead zone stops the drift
    assert error < 0.1


def test_reset_restores_the_initial_estimates() -> None:
    ctrl = make_controller("rasmc", TUNED)
    from rasmc_offboard.core.types import Reference, VehicleState

    ctrl.position.update(0.0, VehicleState(vx=1.0), Reference(x=1.0))
    assert ctrl.estimates()["sigma_x"] > 0.0
    ctrl.reset()
    assert ctrl.estimates()["sigma_x"] == pytest.approx(0.0)
