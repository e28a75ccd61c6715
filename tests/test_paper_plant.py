"""The paper plant (Eq. 20): equilibria, signs in the paper's z-up frame, faults, energy, integration."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.scenario import ActuatorFault, Disturbance, Scenario, Signal, Trajectory
from rasmc_offboard.core.types import ControlInput
from sim_bridge.paper_plant import PaperPlant, paper_params_from_profile
from sim_bridge.plant import PlantConfigError, make_plant

PROFILE = load_profile("paper")
WEIGHT = PROFILE.vehicle.mass_kg * PROFILE.vehicle.gravity_mps2


def plant(scenario: Scenario | None = None, dt: float = 0.001) -> PaperPlant:
    p = PaperPlant(paper_params_from_profile(PROFILE), dt, scenario)
    p.reset((0.0, 0.0, 10.0), 0.0)
    return p


def scenario(**events) -> Scenario:
    return Scenario(name="t", duration_s=10.0, trajectory=Trajectory(kind="hover"), **events)


def test_hover_is_an_equilibrium() -> None:
    p = plant()
    p.advance(ControlInput(WEIGHT), 3000)
    s = p.true_state()
    assert p.t == pytest.approx(3.0)
    assert np.allclose(s.as_tuple(), (0, 0, 10, 0, 0, 0, 0, 0, 0, 0, 0, 0), atol=1e-12)


def test_free_fall_matches_linear_drag_solution() -> None:
    p = plant()
    p.advance(ControlInput(0.0), 1000)
    c = PROFILE.vehicle.drag_translational_ns_m[2] / PROFILE.vehicle.mass_kg
    g = PROFILE.vehicle.gravity_mps2
    vz = -g / c * (1 - math.exp(-c * 1.0))
    z = 10.0 - g / c * (1.0 - (1 - math.exp(-c * 1.0)) / c)
    s = p.true_state()
    assert s.vz == pytest.approx(vz, rel=1e-9)
    assert s.z == pytest.approx(z, rel=1e-9)


def test_signs_in_the_paper_frame() -> None:
    """Eq. 20 at yaw 0: +roll tilts thrust towards -y, +pitch towards +x (z up, body FLU).

    In NED/FRD (PX4) the same physical roll-right is +roll towards +y east; frames.py converts.
    """
    for angle_index, axis, sign in ((6, 4, -1.0), (7, 3, +1.0)):
        p = plant()
        state = p._s.copy()
        state[angle_index] = 0.1
        p._s = state
        p.advance(ControlInput(WEIGHT), 1)
        derivative = p.true_state().as_tuple()[axis]
        assert sign * derivative > 0, (angle_index, derivative)


def test_torques_accelerate_the_right_axes() -> None:
    for index, name in enumerate(("p", "q", "r")):
        p = plant()
        torques = [0.0, 0.0, 0.0]
        torques[index] = 1.25
        p.advance(ControlInput(WEIGHT, *torques), 10)
        s = p.true_state()
        rate = getattr(s, name)
        assert rate == pytest.approx(0.01, rel=2e-2)


def test_kinetic_energy_decays_without_gravity() -> None:
    params = dataclasses.replace(paper_params_from_profile(PROFILE), gravity_mps2=1e-9)
    p = PaperPlant(params, 0.001)
    p.reset((0.0, 0.0, 0.0), 0.0)
    state = p._s.copy()
    state[3:6] = (2.0, -1.0, 0.5)
    state[9:12] = (0.3, -0.2, 0.4)
    p._s = state
    energies = []
    for _ in range(20):
        s = p.true_state()
        ixx, iyy, izz = params.inertia_kgm2
        energies.append(0.5 * params.mass_kg * (s.vx**2 + s.vy**2 + s.vz**2)
                        + 0.5 * (ixx * s.p**2 + iyy * s.q**2 + izz * s.r**2))
        p.advance(ControlInput(0.0), 100)
    assert all(b < a for a, b in itertools.pairwise(energies))


def test_rk4_is_fourth_order() -> None:
    """Halving the step cuts the error ~16x against a fine reference on a nonlinear tilted manoeuvre."""
    def final(dt: float) -> np.ndarray:
        p = plant(dt=dt)
        state = p._s.copy()
        state[9:12] = (1.0, -0.7, 0.5)
        p._s = state
        p.advance(ControlInput(WEIGHT * 1.1, 0.3, -0.2, 0.1), round(1.0 / dt))
        return np.asarray(p.true_state().as_tuple())

    ref = final(0.0005 / 8)
    e1 = np.abs(final(0.02) - ref).max()
    e2 = np.abs(final(0.01) - ref).max()
    assert 10 < e1 / e2 < 22


def test_disturbance_and_fault_timeline() -> None:
    scn = scenario(disturbances=[Disturbance(start_s=1.0, end_s=2.0, signal=Signal(offset=0.5), axes=("x",))],
                   actuator_faults=[ActuatorFault(start_s=3.0, effectiveness=0.5, inputs=("thrust",))])
    p = plant(scn)
    p.advance(ControlInput(WEIGHT), 1000)
    assert p.true_state().vx == pytest.approx(0.0, abs=1e-4)  # only the last RK4 stage sees t = 1 s
    p.advance(ControlInput(WEIGHT), 1000)
    assert p.true_state().vx > 0.49  # 0.5 m/s^2 for 1 s, minus a little drag
    p.advance(ControlInput(WEIGHT), 1000)
    vx = p.true_state().vx
    p.advance(ControlInput(WEIGHT), 10)
    assert p.applied_input().thrust_n == pytest.approx(WEIGHT * 0.5)
    assert p.true_state().vz < 0.0 and p.true_state().vx < vx  # half thrust: it falls; drag slows x
    truth = p.truth()
    assert truth["sigma_x"] == pytest.approx(0.5, rel=1e-6)
    assert truth["sigma_z"] == pytest.approx(WEIGHT * 0.5 / PROFILE.vehicle.mass_kg, rel=1e-3)


def test_no_events_before_the_origin_is_set() -> None:
    scn = scenario(disturbances=[Disturbance(start_s=0.0, signal=Signal(offset=1.0))])
    p = plant(scn)
    p.perturbations.origin_s = None
    p.advance(ControlInput(WEIGHT), 500)
    assert p.true_state().vx == 0.0
    p.perturbations.origin_s = p.t
    p.advance(ControlInput(WEIGHT), 500)
    assert p.true_state().vx > 0.4


def test_motor_faults_need_the_f450() -> None:
    from rasmc_offboard.core.scenario import MotorFault

    with pytest.raises(PlantConfigError, match="f450"):
        make_plant("paper", PROFILE, scenario(motor_faults=[MotorFault(start_s=1.0)]))
