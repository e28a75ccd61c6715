"""The paper's reduced quadrotor model, Eq. 20, with actuator faults (Eq. 19) and disturbances.

Small-angle kinematics as in the paper (Euler-angle rates equal body rates), no rotor
gyroscopic term (the paper sets Omega = 0), linear drag on each axis. Integrated with
classical RK4 at a fixed step; the scenario's time-varying disturbance and fault bias are
evaluated at each stage time, so the integrator keeps its order under the paper's
sin(3 pi t) forcing.

The stepping kernel is ``kernels.paper_advance``, compiled (``compiled.py``): it runs 1,000 times
per simulated second, about 1.4 us a step against about 20 us in pure Python. Only the simulator
needs it; the onboard node never imports this module.
"""

from __future__ import annotations

import math

import numpy as np

from rasmc_offboard.core.plant_params import PaperPlantParams
from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.scenario import Scenario
from rasmc_offboard.core.types import ControlInput, VehicleState
from sim_bridge.compiled import kernel
from sim_bridge.jit import without_blas_search
from sim_bridge.perturbations import Perturbations
from sim_bridge.white_noise import WhiteNoise

AXES = ("x", "y", "z", "phi", "theta", "psi")

_advance = kernel("paper_advance")  # compiled ahead of time, or Numba's JIT (``compiled.py``)


def paper_params_from_profile(profile: Profile) -> PaperPlantParams:
    """The profile's ``plant.paper`` section, or else the nominal vehicle itself (no model error)."""
    if profile.plant.paper is not None:
        return profile.plant.paper
    v = profile.vehicle
    return PaperPlantParams(v.mass_kg, v.inertia_kgm2, v.drag_translational_ns_m, v.drag_rotational_nms_rad,
                            v.gravity_mps2)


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
        self._noise = WhiteNoise(self._noise_sigma, np.random.default_rng(seed)) \
            if self._noise_sigma is not None else None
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
        if self._noise is None:
            return self.true_state()
        return self._noise.added_to(self._s.tolist())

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
