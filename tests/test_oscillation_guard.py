"""The attitude-oscillation guard: a limit cycle ends the flight, a circle's slow tilt does not."""

from __future__ import annotations

import math
import random

import pytest

from rasmc_offboard.core.safety import OscillationGuard


def fly(guard: OscillationGuard, roll, seconds: float = 10.0, hz: float = 50.0, noise: float = 0.0) -> str | None:
    rng = random.Random(1)
    for k in range(int(seconds * hz)):
        t = k / hz
        reason = guard.update(t, roll(t) + rng.gauss(0.0, noise), 0.0)
        if reason:
            return reason
    return None


def test_a_limit_cycle_trips_the_guard() -> None:
    reason = fly(OscillationGuard(0.5, 0.4, 4.0), lambda t: 0.3 * math.sin(2 * math.pi * 0.8 * t), noise=0.01)
    assert reason is not None and reason.startswith("roll oscillation 0.6")


def test_slow_or_small_tilts_and_noisy_transients_do_not() -> None:
    guard = OscillationGuard(0.35, 0.4, 4.0)
    assert fly(guard, lambda t: 0.3 * math.sin(1.0 * t), noise=0.02) is None  # a 1 rad/s circle, noisy
    assert fly(OscillationGuard(0.35, 0.4, 4.0), lambda t: 0.1 * math.sin(2 * math.pi * 2.0 * t)) is None  # small
    transient = lambda t: 0.6 * math.exp(-t) * math.sin(2.0 * t)  # noqa: E731 - one swing and back, then noise
    assert fly(OscillationGuard(0.35, 0.4, 4.0), transient, noise=0.03) is None


def test_attitude_response_fit_recovers_lag_and_delay() -> None:
    import numpy as np

    from rasmc_offboard.onboard.attitude_response import fit

    dt, lag, delay = 0.02, 0.14, 0.10
    t = np.arange(0.0, 6.0, dt)
    rng = np.random.default_rng(0)
    commanded = np.column_stack([0.1 * np.sin(2.0 * t) + 0.05 * np.sign(np.sin(5.0 * t)), 0.05 * np.sin(3.1 * t)])
    measured = np.zeros_like(commanded)
    d = round(delay / dt)
    for k in range(1, len(t)):
        u = commanded[max(k - 1 - d, 0)]
        measured[k] = measured[k - 1] + dt / (lag + dt) * (u - measured[k - 1])
    measured += rng.normal(0.0, 0.002, measured.shape)
    response = fit(t, commanded, measured)
    assert response is not None and response.source == "fitted"
    assert response.lag_s == pytest.approx(lag, abs=0.021) and response.delay_s == pytest.approx(delay, abs=0.021)
    assert fit(t, np.zeros_like(commanded), measured) is None  # nothing commanded: nothing to learn
