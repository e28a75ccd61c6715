"""Wind velocity for the F450 plant: steady, 1-cosine gusts and Gauss-Markov turbulence (inertial ENU, m/s).

The plant samples the wind once per physics step and holds it over the step (RK4 then sees
one smooth forcing per step). Turbulence is three independent first-order Gauss-Markov
processes, one per inertial axis, all with the scenario's ``turbulence_std_mps`` and
``turbulence_time_constant_s``, discretised exactly: ``n_k+1 = a n_k + std sqrt(1 - a^2) xi_k``
with ``a = exp(-dt / T)``, started from the stationary distribution so that its statistics do
not change over the run. The normal draws come from the generator the plant seeds, in fixed
blocks, so the sequence depends only on the seed and the number of steps taken.

Steady wind and turbulence are the air the vehicle sits in and blow from plant time 0; gusts
are timed events in scenario time and, like every other scenario event, need the origin.
"""

from __future__ import annotations

import math

import numpy as np

from rasmc_offboard.core.scenario import Wind

BLOCK = 3 * 4096  # normal draws fetched at a time (3 axes x 4096 steps)


class WindField:
    __slots__ = ("_a", "_draws", "_gain", "_gusts", "_i", "_n", "_rng", "_std", "_steady", "calm")

    def __init__(self, wind: Wind, dt: float, rng: np.random.Generator) -> None:
        self._steady = wind.steady_mps
        self._gusts = [(g.start_s, g.start_s + g.duration_s, 2.0 * math.pi / g.duration_s, g.peak_mps)
                       for g in wind.gusts]
        self._std = wind.turbulence_std_mps
        self._a = math.exp(-dt / wind.turbulence_time_constant_s)
        self._gain = self._std * math.sqrt(1.0 - self._a * self._a)
        self.calm = not any(self._steady) and not self._gusts and self._std == 0.0
        self.reset(rng)

    def reset(self, rng: np.random.Generator) -> None:
        """Back to a fresh stationary turbulence state drawn from ``rng``."""
        self._rng = rng
        self._draws: list[float] = []
        self._i = 0
        self._n = [self._std * self._normal() for _ in range(3)] if self._std > 0.0 else [0.0, 0.0, 0.0]

    def _normal(self) -> float:
        if self._i == len(self._draws):
            self._draws = self._rng.standard_normal(BLOCK).tolist()
            self._i = 0
        self._i += 1
        return self._draws[self._i - 1]

    def step(self, ts: float | None) -> tuple[float, float, float]:
        """The wind for the physics step starting now (scenario time ``ts``, None before the origin);
        advances the turbulence by one step."""
        wx, wy, wz = self._steady
        if self._std > 0.0:
            n, a, k = self._n, self._a, self._gain
            wx += n[0]
            wy += n[1]
            wz += n[2]
            n[0] = a * n[0] + k * self._normal()
            n[1] = a * n[1] + k * self._normal()
            n[2] = a * n[2] + k * self._normal()
        if ts is not None:
            for start, end, w, (px, py, pz) in self._gusts:
                if start <= ts < end:
                    shape = 0.5 * (1.0 - math.cos(w * (ts - start)))
                    wx += shape * px
                    wy += shape * py
                    wz += shape * pz
        return wx, wy, wz
