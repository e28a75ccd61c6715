"""An observer bandwidth set by the measured position noise: as fast as the noise allows.

A third-order ESO driven by the measured position (``adrc.Eso``) carries white position noise
into its disturbance estimate ``z3`` with a gain that grows about as ``w_o^2.5``
(``eso_noise_gain``). Fed back, that estimate noise becomes attitude-command noise, and the
command filter's acceleration feed-forward turns it into torque saturation: on the paper plant,
a 40 rad/s position observer that rejects paper_helix's 1.5 Hz disturbance loses 8 of 10
campaign draws to 0.5 mm of position noise. Given a budget for the estimate's noise (m/s^2, one
standard deviation), the bandwidth is the largest that keeps within it for the noise measured
now (``NoiseScheduledBandwidth``), between a floor and the profile's bandwidth as the ceiling.

The noise is measured by ``PositionNoise`` from the residual between the position step and the
trapezoid of the measured velocity, ``r = y_k - y_(k-1) - dt (v_k + v_(k-1)) / 2``. Its variance
is ``2 sigma_p^2 + dt^2 sigma_v^2 / 2``; the motion leaves only ``dt^3 y''' / 12`` (1e-5 m under
paper_helix's disturbance at 50 Hz), so the residual measures the sensor, not the trajectory or
the disturbance the observer is there to follow. Assumption: position and velocity noise are
white and independent, as a motion-capture system's or the campaign's are. An EKF's output is
smoother than that (correlated errors do not show in ``r``); its time-stamp jitter shows as
extra noise and lowers the bandwidth, the safe side.
"""

from __future__ import annotations

import math

import numpy as np

TABLE_POINTS = 64  # bandwidths tabulated between the floor and the ceiling (log-spaced)


def eso_noise_gain(bandwidth_rad_s: float, dt_s: float) -> float:
    """Standard deviation of ``Eso.z3`` per unit of white position noise, at steady state (1/s^2).

    The estimation error of the predict-then-correct ESO obeys ``e+ = (I - L C) A e - L n``; its
    covariance is the fixed point of the discrete Lyapunov equation, solved directly.
    """
    beta = math.exp(-bandwidth_rad_s * dt_s)
    one = 1.0 - beta
    gains = np.array([1.0 - beta**3, 1.5 * one * one * (1.0 + beta) / dt_s, one**3 / (dt_s * dt_s)])
    a = np.array([[1.0, dt_s, 0.5 * dt_s * dt_s], [0.0, 1.0, dt_s], [0.0, 0.0, 1.0]])
    m = (np.eye(3) - np.outer(gains, (1.0, 0.0, 0.0))) @ a
    covariance = np.linalg.solve(np.eye(9) - np.kron(m, m), np.outer(gains, gains).reshape(-1)).reshape(3, 3)
    return math.sqrt(float(covariance[2, 2]))


class NoiseScheduledBandwidth:
    """The largest bandwidth in ``[floor, ceiling]`` whose ``z3`` noise stays within ``budget``."""

    __slots__ = ("_gains", "_widths", "budget", "ceiling", "floor")

    def __init__(self, budget_mps2: float, floor_rad_s: float, ceiling_rad_s: float, dt_s: float) -> None:
        self.budget = budget_mps2
        self.floor, self.ceiling = min(floor_rad_s, ceiling_rad_s), ceiling_rad_s
        widths = np.geomspace(self.floor, self.ceiling, TABLE_POINTS) if self.ceiling > self.floor else \
            np.array([self.ceiling])
        self._widths = widths
        self._gains = np.array([eso_noise_gain(w, dt_s) for w in widths])  # increasing in the bandwidth

    def bandwidth(self, noise_m: float | None) -> float:
        """``None`` (not measured yet) gives the floor; no noise gives the ceiling."""
        if noise_m is None:
            return self.floor
        if noise_m <= 0.0:
            return self.ceiling
        allowed = self.budget / noise_m
        return float(np.interp(allowed, self._gains, self._widths, left=self.floor, right=self.ceiling))


class PositionNoise:
    """Running estimate of the white noise on one measured position (m, one standard deviation).

    An average of ``r^2 / 2`` (module docstring): the plain mean until ``time_constant_s`` worth of
    samples, then exponentially weighted, so a noise that changes (a sensor that degrades) is
    followed. A step over a gap in the telemetry (beyond ``5 x`` the nominal period, or not
    forward) is skipped: the trapezoid does not describe the motion over it.
    """

    __slots__ = ("_last", "_mean_square", "_samples", "nominal_dt", "time_constant")

    def __init__(self, time_constant_s: float, nominal_dt_s: float) -> None:
        self.time_constant = time_constant_s
        self.nominal_dt = nominal_dt_s
        self.reset()

    def reset(self) -> None:
        self._last: tuple[float, float, float] | None = None
        self._mean_square = 0.0
        self._samples = 0

    @property
    def estimate(self) -> float | None:
        """The noise estimate, ``None`` until there is one."""
        return math.sqrt(self._mean_square) if self._samples else None

    def update(self, t: float, position: float, velocity: float) -> float | None:
        """Take one measurement; returns ``estimate``."""
        last, self._last = self._last, (t, position, velocity)
        if last is not None:
            t0, y0, v0 = last
            dt = t - t0
            if 0.0 < dt <= 5.0 * self.nominal_dt:
                r = position - y0 - 0.5 * dt * (velocity + v0)
                self._samples += 1
                weight = max(1.0 / self._samples, 1.0 - math.exp(-dt / self.time_constant))
                self._mean_square += weight * (0.5 * r * r - self._mean_square)
        return self.estimate
