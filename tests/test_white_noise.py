"""The plants' sensor noise, drawn in blocks, is the same numbers as one draw per sample (bit for bit).

Every noisy lockstep flight and every table of docs/results.md with sensor noise depends on the order in
which the noise is drawn; the blocks only make a sample cheaper (the bridge takes four or five a tick).
"""

from __future__ import annotations

import numpy as np
import pytest

from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.core.types import ControlInput, VehicleState
from sim_bridge.plant import make_plant
from sim_bridge.white_noise import WhiteNoise

SAMPLES = 2 * WhiteNoise.BLOCK + 300  # across two block boundaries


def sigma_of(plant) -> np.ndarray:
    n = plant.noise
    return np.repeat([n.position_m, n.velocity_mps, n.attitude_rad, n.rate_rad_s], 3)


@pytest.mark.parametrize(("kind", "config", "noise_rng"), [
    ("f450", "f450", lambda seed: np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0])),
    ("paper", "paper_tuned", np.random.default_rng),
])
def test_measured_state_is_the_truth_plus_one_standard_normal_draw_per_sample(kind, config, noise_rng) -> None:
    profile, scenario = load_profile(config), load_scenario("motor_loss_30" if kind == "f450" else "hover")
    plant = make_plant(kind, profile, scenario, noise=True, seed=7)
    plant.reset((0.0, 0.0, 2.5), 0.2)
    weight = profile.vehicle.mass_kg * profile.vehicle.gravity_mps2
    reference, sigma = noise_rng(7), sigma_of(plant)
    for i in range(SAMPLES):
        if i % 5 == 0:
            plant.advance(ControlInput(weight * 1.01, 0.001, 0.0, 0.0), 2)
        truth = plant.true_state()
        expected = VehicleState(*(np.asarray(truth.as_tuple()) + reference.standard_normal(12) * sigma).tolist())
        assert plant.measured_state() == expected, i


def test_zero_sigma_components_stay_exact_and_others_have_their_std() -> None:
    sigma = (0.0, 0.1, 0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3)
    noise = WhiteNoise(sigma, np.random.default_rng(3))
    truth = tuple(float(k) for k in range(12))
    samples = np.array([noise.added_to(truth).as_tuple() for _ in range(4000)]) - truth
    assert samples.std(axis=0) == pytest.approx(sigma, abs=0.012)
    assert not samples[:, 0].any() and not samples[:, 10].any()
