"""The noise-scheduled position observer (``noise_schedule.py``, docs/ft-rasmc.md Sec. 3): what it measures,
what it picks, and what that buys FT-RASMC on a noisy paper_helix."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rasmc_offboard.core.controllers.adrc import Eso
from rasmc_offboard.core.controllers.noise_schedule import NoiseScheduledBandwidth, PositionNoise, eso_noise_gain
from rasmc_offboard.core.profile import Profile, load_profile
from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.lab.campaign import NOISE_REFERENCE, Sensor
from rasmc_offboard.lab.offline import run_offline

DT = 0.02  # the position loop's period on the paper profiles
TUNED = load_profile("paper_tuned")


@pytest.mark.parametrize("bandwidth", [5.0, 10.0, 40.0])
def test_the_noise_gain_is_what_the_observer_does_with_white_noise(bandwidth: float) -> None:
    eso = Eso(bandwidth, 1.0, DT)
    noise = np.random.default_rng(1).standard_normal(60_000)
    z3 = []
    for n in noise:
        eso.update(float(n), 0.0, DT)
        z3.append(eso.z3)
    measured = float(np.std(z3[1000:]))
    assert measured == pytest.approx(eso_noise_gain(bandwidth, DT), rel=0.05)


def _measured_noise(sigma_p: float, sigma_v: float) -> float:
    """paper_helix-like motion: a 1 m/s circle plus the paper's 2 sin(3 pi t) acceleration, measured with noise."""
    rng = np.random.default_rng(2)
    estimate = PositionNoise(2.0, DT)
    result = None
    for k in range(1500):
        t = k * DT
        w = 3.0 * math.pi
        y = math.sin(t) + 2.0 / (w * w) * (t * w - math.sin(w * t))  # y'' = -sin t + 2 sin(w t)
        v = math.cos(t) + 2.0 / w * (1.0 - math.cos(w * t))
        result = estimate.update(t, y + sigma_p * rng.standard_normal(), v + sigma_v * rng.standard_normal())
    assert result is not None
    return result


def test_the_position_noise_is_measured_and_not_the_motion() -> None:
    assert _measured_noise(0.0, 0.0) < 1e-4  # the motion and the disturbance leave ~1e-5 m
    expected = math.sqrt(0.005**2 + (DT * 0.02) ** 2 / 4)
    assert _measured_noise(0.005, 0.02) == pytest.approx(expected, rel=0.1)
    assert _measured_noise(0.001, 0.0) == pytest.approx(0.001, rel=0.1)


def test_a_telemetry_gap_is_not_read_as_noise() -> None:
    estimate = PositionNoise(2.0, DT)
    for k in range(100):
        estimate.update(k * DT, 0.5 * k * DT, 0.5)
    after_gap = estimate.update(100 * DT + 1.0, 0.5 * (100 * DT + 1.0), 0.5)  # 1 s of silence, moving on
    assert after_gap is not None and after_gap < 1e-9


def test_the_bandwidth_is_the_fastest_the_budget_allows() -> None:
    schedule = NoiseScheduledBandwidth(0.03, 2.0, 40.0, DT)
    assert schedule.bandwidth(None) == 2.0  # nothing measured yet: the floor
    assert schedule.bandwidth(0.0) == 40.0
    assert schedule.bandwidth(1.0) == 2.0
    for noise in (0.0005, 0.0015, 0.005):
        w = schedule.bandwidth(noise)
        assert 2.0 < w < 40.0
        assert eso_noise_gain(w, DT) * noise == pytest.approx(0.03, rel=0.02)
    assert schedule.bandwidth(0.0015) == pytest.approx(10.0, rel=0.05)


def _with_budget(profile: Profile, budget: float) -> Profile:
    g = profile.controllers.ftrasmc
    position = dataclasses.replace(g.position, observer_noise_budget_mps2=budget)
    return dataclasses.replace(profile, controllers=dataclasses.replace(
        profile.controllers, ftrasmc=dataclasses.replace(g, position=position)))


def _helix(profile: Profile, noise_scale: float) -> tuple[float, dict[str, np.ndarray]]:
    n = NOISE_REFERENCE
    sigma = [v * noise_scale for v in (n.position_m, n.velocity_mps, n.attitude_rad, n.rate_rad_s) for _ in range(3)]
    flown = run_offline(load_scenario("paper_helix"), profile, "ftrasmc", "paper",
                        sensor=Sensor(sigma, 0, np.random.default_rng(3)))
    a = flown.record.arrays()
    error = np.linalg.norm(a["reference"][:, :3] - a["state"][:, :3], axis=1)
    return float(error[a["t"] >= 2.0].max()), {k: np.asarray(v) for k, v in flown.record.estimates.items()}


def test_ftrasmc_slows_its_position_observer_for_noise_and_only_then() -> None:
    """5 mm of position noise: the scheduled observer settles near 6 rad/s and the helix is flown; the same
    observer fixed at its 40 rad/s ceiling is off by more than the campaign's 0.3 m. Without noise it stays
    at the ceiling, so the noise-free benchmark is flown as before."""
    worst, estimates = _helix(TUNED, 1.0)
    assert worst < 0.15  # measured 0.08 m
    bandwidth = estimates["observer_bw_x"][-1]
    assert 4.0 < bandwidth < 9.0
    assert estimates["pos_noise_x_m"][-1] == pytest.approx(0.005, rel=0.15)
    fixed, _ = _helix(_with_budget(TUNED, 0.0), 1.0)
    assert fixed > 0.3  # measured 1.6 m
    _, quiet = _helix(TUNED, 0.0)
    bw = quiet["observer_bw_x"]
    assert np.all(bw[:4] == 2.0)  # the first position tick: nothing measured yet, the floor
    assert np.all(bw[4:] == 40.0)
