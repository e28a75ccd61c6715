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


def _lagged(commanded, dt: float, lag: float, delay: float):
    """``commanded`` (rows: time) through a first-order ``lag`` behind a pure ``delay``, from rest."""
    import numpy as np

    measured = np.zeros_like(commanded)
    d = round(delay / dt)
    for k in range(1, len(commanded)):
        measured[k] = measured[k - 1] + dt / (lag + dt) * (commanded[max(k - 1 - d, 0)] - measured[k - 1])
    return measured


def test_a_fit_is_believed_by_what_it_explains_not_by_the_size_of_the_commands() -> None:
    """Real ArduCopter's hover commands vary 3-5 mrad and fit its response well; the node's gate was a 0.01 rad
    standard deviation of the commands, so it flew those flights, and the bridge's F450 hovers of the quieter
    controllers, on the slow guess from parameters. Pooling roll and pitch also counted a trim as excitation."""
    import numpy as np

    from rasmc_offboard.onboard.attitude_response import believable, fit

    dt, lag, delay = 0.02, 0.14, 0.10
    t = np.arange(0.0, 2.5, dt)
    rng = np.random.default_rng(1)
    small = np.column_stack([0.004 * np.sin(2.3 * t), 0.003 * np.sin(3.7 * t + 1.0)])  # a quiet hover's
    quiet = fit(t, small, _lagged(small, dt, lag, delay) + rng.normal(0.0, 0.0002, small.shape))
    assert believable(quiet) and quiet is not None
    assert quiet.effective_s == pytest.approx(lag + delay, abs=0.021) and quiet.explained > 0.9

    # commands that jump every step: the 3 mrad of tilt they move lies under 6 mrad of sensor noise
    jumpy = rng.normal(0.0, 0.01, (len(t), 2))
    noisy = fit(t, jumpy, _lagged(jumpy, dt, lag, delay) + rng.normal(0.0, 0.006, jumpy.shape))
    assert noisy is not None and noisy.explained < 0.25 and not believable(noisy)

    trim = np.column_stack([np.full_like(t, 0.05), np.zeros_like(t)]) + rng.normal(0.0, 1e-4, (len(t), 2))
    assert fit(t, trim, _lagged(trim, dt, lag, delay)) is None  # a held roll of 0.05 rad: nothing to learn


def test_attitude_response_fit_recovers_lag_and_delay() -> None:
    import numpy as np

    from rasmc_offboard.onboard.attitude_response import fit

    dt, lag, delay = 0.02, 0.14, 0.10
    t = np.arange(0.0, 6.0, dt)
    rng = np.random.default_rng(0)
    commanded = np.column_stack([0.1 * np.sin(2.0 * t) + 0.05 * np.sign(np.sin(5.0 * t)), 0.05 * np.sin(3.1 * t)])
    measured = _lagged(commanded, dt, lag, delay) + rng.normal(0.0, 0.002, commanded.shape)
    response = fit(t, commanded, measured)
    assert response is not None and response.source == "fitted"
    assert response.lag_s == pytest.approx(lag, abs=0.021) and response.delay_s == pytest.approx(delay, abs=0.021)
    assert fit(t, np.zeros_like(commanded), measured) is None  # nothing commanded: nothing to learn

    # Against a real-time autopilot some position steps come a period late (PX4 SIH: up to a third of them
    # in the first seconds): the node then held its command for two periods, and the fit must see that.
    late = rng.random(len(t)) < 0.25
    late[:2] = False
    kept = np.flatnonzero(~late)
    held = np.maximum.accumulate(np.where(late, 0, np.arange(len(t))))
    measured = _lagged(commanded[held], dt, lag, delay)
    response = fit(t[kept], commanded[kept], measured[kept])
    assert response is not None
    assert response.effective_s == pytest.approx(lag + delay, abs=0.021)


def _scanning_guard(max_rad: float, min_hz: float, window_s: float):
    """The guard as it was before its running extremes: the whole window scanned every sample."""
    from collections import deque

    from rasmc_offboard.core.safety import _crossings

    samples: deque = deque()
    min_crossings = math.ceil(2.0 * min_hz * window_s)

    def update(t: float, roll: float, pitch: float) -> str | None:
        samples.append((t, roll, pitch))
        while samples[0][0] < t - window_s:
            samples.popleft()
        if t - samples[0][0] < 0.95 * window_s:
            return None
        for axis, name in ((1, "roll"), (2, "pitch")):
            values = [s[axis] for s in samples]
            swing = max(values) - min(values)
            if swing > max_rad:
                crossings = _crossings(values, sum(values) / len(values), swing / 4.0)
                if crossings >= min_crossings:
                    return f"{name} oscillation {swing:.2f} rad peak to peak at {crossings / (2.0 * window_s):.1f} Hz"
        return None

    return update


@pytest.mark.parametrize("seed", range(6))
def test_the_running_extremes_decide_exactly_as_scanning_the_window_did(seed: int) -> None:
    """Random walks with bursts of oscillation, repeated samples and uneven ticks: the guard fires at the
    same sample with the same swing and rate as the full scan of every window."""
    rng = random.Random(seed)
    guard, scan = OscillationGuard(0.4, 0.4, 2.0), _scanning_guard(0.4, 0.4, 2.0)
    t, roll, pitch = 0.0, 0.0, 0.0
    for _ in range(4000):
        t += rng.choice((0.005, 0.005, 0.01, 0.02))
        burst = 0.35 * math.sin(2 * math.pi * 0.9 * t) if (t // 5.0) % 3 == 2 else 0.0
        roll = roll * 0.99 + rng.gauss(0.0, 0.01) if rng.random() > 0.05 else roll  # sometimes repeated
        pitch = 0.98 * pitch + rng.gauss(0.0, 0.02)
        got, want = guard.update(t, roll + burst, pitch), scan(t, roll + burst, pitch)
        assert (got is None) == (want is None), (t, got, want)
        if got is not None:
            assert got.startswith(want), (got, want)
            return
    pytest.fail("no burst tripped the guard: the test exercised only the quiet case")
