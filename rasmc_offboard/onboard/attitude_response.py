"""The autopilot's attitude response, identified in flight: the part of the plant the position loop sees.

With attitude setpoints the autopilot closes the attitude loop, and the position loop's tilt
command reaches the vehicle late. ``fit`` identifies a first-order lag behind a pure delay from
commanded against measured roll and pitch on the first seconds in control; the node logs it
(``attitude_response``) beside the guess from parameters (``ATC_INPUT_TC``, or ``1 / MC_ROLL_P``
on PX4) and warns when it is slow. Measured on real SITL: PX4 SIH 0.14 s of lag behind a
0.10 s delay; ArduCopter 0.15-0.20 s of ``ATC_INPUT_TC`` shaping behind 0.02 s. Controllers
tuned against a fast inner loop ring at 0.5-1 Hz on PX4's (measured with LQR and RASMC); a lead
on the tilt command was tried and made it worse (the delay, not the lag, dominates), so the
remedy left is a predictor over the delay or gains for the slower loop (README).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LAG_GRID_S = np.arange(0.02, 0.52, 0.02)
MAX_DELAY_S = 0.2
WARN_ABOVE_S = 0.1  # an attitude response slower than this lags the position loop noticeably
# What a fit must have to be believed. Not the size of the commands (until 2026-12-22 their standard deviation,
# at least 0.01 rad): real ArduCopter's hover commands vary 3-5 mrad and fit 0.14 + 0.02 s with 98-99 % of
# the measured variation explained, while on the bridge's F450 hover (3 mrad of attitude noise) whether a
# controller's commands crossed 0.01 decided whether it flew on the identified response or on the slow guess
# (FT-RASMC and LQR did not, ADRC did). The share of the measured variation the fit explains decides instead:
# real SIH and ArduCopter flights 0.96-1.00, the bridge's F450 hover 0.34-0.80 with the sums 0.24-0.26 s (the
# bridge's PX4 answers 0.24 s), PID's commands there, which vary 4x more than the tilt they move, 0.13 (and
# 0.34 s: wrong). ``python scripts/response_refit.py LOG`` prints it for a log.
MIN_EXPLAINED = 0.25
MIN_COMMAND_VARIATION_RAD = 0.001  # below it nothing was commanded (the share above would be noise's)


@dataclass(frozen=True)
class AttitudeResponse:
    """Measured attitude ~ first-order lag ``lag_s`` behind a pure delay ``delay_s`` of the command."""

    lag_s: float
    delay_s: float
    fit_rms_rad: float | None = None  # None: a guess from parameters, not fitted
    source: str = "parameters"
    explained: float | None = None  # the share of the measured tilt's variation the fit explains

    @property
    def effective_s(self) -> float:
        return self.lag_s + self.delay_s


def variation(x: np.ndarray) -> float:
    """The RMS over columns of each column's standard deviation: a constant trim (a roll held against a
    wind) is not excitation, as it was when the columns were pooled."""
    return float(np.sqrt(np.mean(np.var(x, axis=0))))


def fit(t: np.ndarray, commanded: np.ndarray, measured: np.ndarray) -> AttitudeResponse | None:
    """Least-squares lag and delay from samples (rows: time; columns: roll, pitch), with the share of the
    measured variation it explains; None with too few samples or nothing commanded.

    The samples need not be evenly spaced; they are put on an even grid first (``evenly_spaced``)."""
    if len(t) < 50 or variation(commanded) < MIN_COMMAND_VARIATION_RAD:
        return None
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:
        return None
    t, commanded, measured = evenly_spaced(t, commanded, measured, dt)
    spread = variation(measured)
    if not spread > 0.0:
        return None
    # Every candidate lag at once (one row each), so the fit costs a few milliseconds of the control loop.
    alphas = (dt / (LAG_GRID_S + dt))[:, None]
    y = np.empty((len(LAG_GRID_S), *commanded.shape))
    y[:, 0] = measured[0]
    for k in range(1, len(commanded)):
        y[:, k] = y[:, k - 1] + alphas * (commanded[k - 1] - y[:, k - 1])
    best: tuple[float, float, int] | None = None
    for d in range(round(MAX_DELAY_S / dt) + 1):
        shifted = np.concatenate([np.repeat(y[:, :1], d, axis=1), y[:, :len(t) - d]], axis=1)
        errors = np.sqrt(np.mean((shifted - measured) ** 2, axis=(1, 2)))
        i = int(np.argmin(errors))
        if best is None or errors[i] < best[0]:
            best = (float(errors[i]), float(LAG_GRID_S[i]), d)
    assert best is not None
    return AttitudeResponse(best[1], best[2] * dt, best[0], "fitted", 1.0 - (best[0] / spread) ** 2)


def believable(response: AttitudeResponse | None) -> bool:
    """A fit explaining at least ``MIN_EXPLAINED`` of the measured variation (``MIN_EXPLAINED``'s comment)."""
    return response is not None and response.explained is not None and response.explained >= MIN_EXPLAINED


def evenly_spaced(t: np.ndarray, commanded: np.ndarray, measured: np.ndarray,
                  dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The samples on a grid ``dt`` apart from the first: each command held until the next (the autopilot
    flies the last setpoint it has), the measurement interpolated.

    Against a real-time autopilot the node's position steps are not evenly spaced: a telemetry tick that
    comes early is not a step, so the next one is two periods on (on PX4 SIH 5-35 % of the first 2.5 s's
    steps went so). A fit that took them as evenly spaced saw time shortened by that share and found every
    SIH flight's 0.14 s lag + 0.10 s delay as 0.16-0.22 s; the circles fitted to 0.18 s or less rang into
    the oscillation guard (docs/real-sitl-results.md). Evenly spaced samples (lockstep) come back as they are,
    to rounding."""
    grid = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-6)) + 1)
    held = np.searchsorted(t, grid + 1e-6 * dt, side="right") - 1
    interpolated = np.column_stack([np.interp(grid, t, measured[:, j]) for j in range(measured.shape[1])])
    return grid, commanded[held], interpolated


def slow_response_warning(response: AttitudeResponse) -> str | None:
    """The warning a response slower than ``WARN_ABOVE_S`` deserves, or None."""
    if response.effective_s <= WARN_ABOVE_S:
        return None
    return (f"the autopilot's attitude response lags {response.effective_s:.2f} s ({response.source}: "
            f"{response.lag_s:.2f} s lag + {response.delay_s:.2f} s delay); the position loop sees it, and gains "
            "tuned for a faster inner loop can ring")
