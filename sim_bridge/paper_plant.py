"""The paper's reduced quadrotor model, Eq. 20, with actuator faults (Eq. 19) and disturbances.

Small-angle kinematics as in the paper (Euler-angle rates equal body rates), no rotor
gyroscopic term (the paper sets Omega = 0), linear drag on each axis. Integrated with
classical RK4 at a fixed step; the scenario's time-varying disturbance and fault bias are
evaluated at each stage time, so the integrator keeps its order under the paper's
sin(3 pi t) forcing.

The stepping kernel is compiled with Numba: it runs 1,000 times per simulated second, and
compiled it costs about 1 us a step against about 20 us in pure Python, which is what makes
the offline runner, lockstep SITL and campaigns fast. Only the simulator needs Numba; the
onboard node never imports this module.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rasmc_offboard.core.plant_params import PaperPlantParams
from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.scenario import Scenario
from rasmc_offboard.core.types import ControlInput, VehicleState
from sim_bridge.jit import without_blas_search
from sim_bridge.perturbations import Perturbations

AXES = ("x", "y", "z", "phi", "theta", "psi")


def paper_params_from_profile(profile: Profile) -> PaperPlantParams:
    """The profile's ``plant.paper`` section, or else the nominal vehicle itself (no model error)."""
    if profile.plant.paper is not None:
        return profile.plant.paper
    v = profile.vehicle
    return PaperPlantParams(v.mass_kg, v.inertia_kgm2, v.drag_translational_ns_m, v.drag_rotational_nms_rad,
                            v.gravity_mps2)


@njit(cache=True)
def _forcing(t: float, u: np.ndarray, origin: float, dist: np.ndarray, faults: np.ndarray,
             applied: np.ndarray, accel: np.ndarray) -> None:
    """Fill ``applied`` (U after Eq. 19 faults) and ``accel`` (the d_i) at plant time ``t``."""
    applied[:] = u
    accel[:] = 0.0
    if math.isnan(origin):
        return
    ts = t - origin
    for row in dist:
        if row[0] <= ts < row[1]:
            value = row[2] + row[3] * math.sin(row[4] * ts + row[5])
            for i in range(6):
                accel[i] += row[6 + i] * value
    for row in faults:
        if row[0] <= ts < row[1]:
            bias = row[3] + row[4] * math.sin(row[5] * ts + row[6])
            for i in range(4):
                if row[7 + i] != 0.0:
                    applied[i] = row[2] * applied[i] + bias


@njit(cache=True)
def _derivative(s: np.ndarray, applied: np.ndarray, accel: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:
    """Paper Eq. 20. ``p`` = m, Ixx, Iyy, Izz, kx, ky, kz, k1, k2, k3, g."""
    m, ixx, iyy, izz = p[0], p[1], p[2], p[3]
    cph, sph = math.cos(s[6]), math.sin(s[6])
    cth, sth = math.cos(s[7]), math.sin(s[7])
    cps, sps = math.cos(s[8]), math.sin(s[8])
    a = applied[0] / m
    out[0], out[1], out[2] = s[3], s[4], s[5]
    out[3] = (cph * sth * cps + sph * sps) * a - p[4] / m * s[3] + accel[0]
    out[4] = (cph * sth * sps - sph * cps) * a - p[5] / m * s[4] + accel[1]
    out[5] = cph * cth * a - p[10] - p[6] / m * s[5] + accel[2]
    out[6], out[7], out[8] = s[9], s[10], s[11]
    out[9] = (iyy - izz) / ixx * s[10] * s[11] + applied[1] / ixx - p[7] / ixx * s[9] + accel[3]
    out[10] = (izz - ixx) / iyy * s[9] * s[11] + applied[2] / iyy - p[8] / iyy * s[10] + accel[4]
    out[11] = (ixx - iyy) / izz * s[9] * s[10] + applied[3] / izz - p[9] / izz * s[11] + accel[5]


@njit(cache=True)
def _advance(s: np.ndarray, first_step: int, h: float, steps: int, u: np.ndarray, p: np.ndarray, origin: float,
             dist: np.ndarray, faults: np.ndarray, applied_out: np.ndarray, accel_out: np.ndarray,
             lumped_max: np.ndarray) -> None:
    """RK4 for ``steps`` steps in place on ``s``; leaves the last step's inputs and d_i in the outputs
    and raises ``lumped_max`` to the paper's lumped d-bar per axis, checked every step (``_lumped``)."""
    k1, k2, k3, k4 = np.empty(12), np.empty(12), np.empty(12), np.empty(12)
    tmp = np.empty(12)
    applied, accel = np.empty(4), np.empty(6)
    for n in range(steps):
        t = (first_step + n) * h
        _forcing(t, u, origin, dist, faults, applied, accel)
        _derivative(s, applied, accel, p, k1)
        _forcing(t + 0.5 * h, u, origin, dist, faults, applied, accel)
        tmp[:] = s + 0.5 * h * k1
        _derivative(tmp, applied, accel, p, k2)
        tmp[:] = s + 0.5 * h * k2
        _derivative(tmp, applied, accel, p, k3)
        _forcing(t + h, u, origin, dist, faults, applied, accel)
        tmp[:] = s + h * k3
        _derivative(tmp, applied, accel, p, k4)
        s += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        _forcing(t, u, origin, dist, faults, applied_out, accel_out)
        _lumped(s, u, applied_out, accel_out, p, lumped_max)


@njit(cache=True)
def _lumped(s: np.ndarray, u: np.ndarray, applied: np.ndarray, accel: np.ndarray, p: np.ndarray,
            lumped_max: np.ndarray) -> None:
    """The paper's lumped d-bar per axis: what acts beyond the nominal model for the commanded U."""
    cph, sph = math.cos(s[6]), math.sin(s[6])
    cth, sth = math.cos(s[7]), math.sin(s[7])
    cps, sps = math.cos(s[8]), math.sin(s[8])
    thrust = (applied[0] - u[0]) / p[0]
    lumped = np.empty(6)
    lumped[0] = (cph * sth * cps + sph * sps) * thrust + accel[0]
    lumped[1] = (cph * sth * sps - sph * cps) * thrust + accel[1]
    lumped[2] = cph * cth * thrust + accel[2]
    for i in range(3):
        lumped[3 + i] = (applied[1 + i] - u[1 + i]) / p[1 + i] + accel[3 + i]
    for i in range(6):
        lumped_max[i] = max(lumped_max[i], abs(lumped[i]))


class PaperPlant:
    def __init__(self, params: PaperPlantParams, dt: float, scenario: Scenario | None = None, *,
                 noise: bool = False, seed: int = 0) -> None:
        self.params = params
        self.dt = dt
        self.perturbations = Perturbations(scenario)
        self._dist, self._faults = self.perturbations.as_arrays()
        self.noise = params.sensor_noise if noise else None
        n = self.noise  # per-state standard deviations, built once: measured_state runs every control step
        self._noise_sigma = (np.repeat([n.position_m, n.velocity_mps, n.attitude_rad, n.rate_rad_s], 3)
                             if n is not None else None)
        self._rng = np.random.default_rng(seed)
        self._p = np.array([params.mass_kg, *params.inertia_kgm2, *params.drag_translational_ns_m,
                            *params.drag_rotational_nms_rad, params.gravity_mps2])
        self._s = np.zeros(12)
        self._truth: VehicleState | None = None
        self._steps = 0  # time is steps * dt, so it does not drift over a long run
        self._applied = np.zeros(4)
        self._accel = np.zeros(6)
        self._command = np.zeros(4)
        self._lumped_max = np.zeros(6)
        self._warm_up()

    def _warm_up(self) -> None:
        """Load (or compile) the kernel now: the first call costs ~0.4 s, which must not land mid-flight
        (and 0.2-0.3 s more when Numba looks for a BLAS: ``jit.py``)."""
        with without_blas_search():
            _advance(self._s.copy(), 0, self.dt, 0, self._command, self._p, math.nan, self._dist, self._faults,
                     self._applied.copy(), self._accel.copy(), self._lumped_max.copy())

    @property
    def t(self) -> float:
        return self._steps * self.dt

    def reset(self, position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        self._s = np.array([*position, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, 0.0, 0.0, 0.0])
        self._truth = None
        self._steps = 0
        self._applied[:] = 0.0
        self._lumped_max[:] = 0.0

    def thrust_max_n(self) -> float:
        return math.inf

    def rest_on_ground(self, ground_z: float) -> None:
        self._s[2] = ground_z
        self._s[3:8] = 0.0  # velocity, roll, pitch
        self._s[9:12] = 0.0
        self._truth = None

    def true_state(self) -> VehicleState:
        """Built once per state (the bridge asks up to five times per tick; only ``reset`` and ``advance``
        change it)."""
        if self._truth is None:
            self._truth = VehicleState(*self._s.tolist())
        return self._truth

    def measured_state(self) -> VehicleState:
        if self._noise_sigma is None:
            return self.true_state()
        return VehicleState(*(self._s + self._rng.standard_normal(12) * self._noise_sigma).tolist())

    def applied_input(self) -> ControlInput:
        return ControlInput(*self._applied.tolist())

    def truth(self) -> dict[str, float]:
        p = self.params
        out = dict(zip(("kx", "ky", "kz"), p.drag_translational_ns_m))
        out.update(zip(("k1", "k2", "k3"), p.drag_rotational_nms_rad))
        out.update({f"sigma_{a}": float(v) for a, v in zip(AXES, self._lumped_max)})
        return out

    def advance(self, u: ControlInput, steps: int = 1) -> None:
        origin = self.perturbations.origin_s
        self._command[:] = u.as_tuple()
        _advance(self._s, self._steps, self.dt, steps, self._command, self._p,
                 math.nan if origin is None else origin, self._dist, self._faults, self._applied, self._accel,
                 self._lumped_max)
        self._steps += steps
        self._truth = None
