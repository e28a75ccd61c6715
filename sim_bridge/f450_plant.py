"""A realistic F450: full rigid body, X mixer, rotor limits and lag, per-motor faults, wind drag, noise.

Paper frame throughout (inertial ENU z up, body FLU). State: position, inertial velocity, the
body-to-inertial attitude quaternion ``(w, x, y, z)``, body rates ``(p, q, r)`` and the four
rotor speeds, all integrated together by classical RK4 at the fixed step ``dt``; the
quaternion is renormalised after every step.

- Rotation: Euler's equations ``I w' = tau - w x I w - k_rot w`` (no small-angle step), so
  ``true_state`` reports the ZYX Euler angles of the quaternion and the body rates, which
  differ from the Euler-angle rates once the vehicle is tilted. No rotor gyroscopic term
  (the paper also drops it; the profile has no rotor inertia).
- Rotors: the commanded ``U`` (after the scenario's paper-style actuator faults, exactly as
  on the paper plant) goes through ``Mixer.allocate`` to per-motor thrusts within the rotor
  speed range, then to commanded speeds ``sqrt(F / b)``; each rotor speed follows its command
  with the first-order lag ``w' = (w_cmd - w) / tau``. Rotor ``i`` pushes ``F_i = b w_i^2``
  and reacts ``k F_i`` in yaw; motor faults then act on that rotor: ``loss`` scales its
  thrust (and so its yaw reaction) by ``effectiveness``, ``bias`` adds ``bias_n`` (thrust
  never negative), ``stuck`` freezes its speed where it was when the fault began, ``off``
  removes its thrust at once and spins it down. Motor faults switch at step boundaries.
- Translation: thrust along body +z, gravity, drag on the air-relative velocity
  ``v_rel = v - wind``: ``-(k_lin v_rel + k_quad |v_rel| v_rel)``, ``k_lin`` per inertial axis
  (so that ``kx, ky, kz`` mean what they mean in paper Eq. 20), plus the scenario's ``d_i``
  as accelerations; the rotational ``d_phi, d_theta, d_psi`` are added to ``p', q', r'``.

The stepping kernel is ``kernels.f450_advance``, compiled as the paper plant's (``compiled.py``): in
pure Python a step cost 22-29 us, which held lockstep SITL of the F450 scenarios near real time. The
kernel is the pure-Python stepping written out once more in scalars (``tests/f450_reference.py`` keeps that
version, and a test holds the two to 1e-12); only the wind, which draws from NumPy's generator,
is sampled in Python, once per step and only when there is wind.
"""

from __future__ import annotations

import math

import numpy as np

from rasmc_offboard.core.frames import euler_from_quat
from rasmc_offboard.core.plant_params import F450Params
from rasmc_offboard.core.scenario import MotorFault, Scenario, Wind
from rasmc_offboard.core.types import ControlInput, VehicleState
from sim_bridge.compiled import kernel
from sim_bridge.jit import without_blas_search
from sim_bridge.mixer import THRUST_TOL_N, Mixer
from sim_bridge.perturbations import Perturbations
from sim_bridge.white_noise import WhiteNoise
from sim_bridge.wind import WindField

AXES = ("x", "y", "z", "phi", "theta", "psi")

_advance = kernel("f450_advance")  # compiled ahead of time, or Numba's JIT (``compiled.py``)

FAULT_KINDS = {"loss": 0.0, "bias": 1.0, "stuck": 2.0, "off": 3.0}


def _fault_rows(faults: list[MotorFault]) -> np.ndarray:
    """Motor faults for the kernel: ``start, end (inf when open), motor, kind, effectiveness, bias_n``."""
    rows = [[f.start_s, math.inf if f.end_s is None else f.end_s, float(f.motor), FAULT_KINDS[f.kind],
             f.effectiveness, f.bias_n] for f in faults]
    return np.asarray(rows, dtype=float).reshape(-1, 6)


class F450Plant:
    def __init__(self, params: F450Params, dt: float, scenario: Scenario | None = None, *,
                 noise: bool = False, seed: int = 0) -> None:
        self.params = params
        self.dt = dt
        self.perturbations = Perturbations(scenario)
        self._dist, self._faults = self.perturbations.as_arrays()
        self.mixer = Mixer.from_params(params)
        self.noise = params.sensor_noise if noise else None
        n = self.noise  # per-state standard deviations, built once: measured_state runs every control step
        self._noise_sigma = (np.repeat([n.position_m, n.velocity_mps, n.attitude_rad, n.rate_rad_s], 3)
                             if n is not None else None)
        self.seed = seed
        motor_faults = list(scenario.motor_faults) if scenario else []
        self._motor_rows = _fault_rows(motor_faults)
        self._wind = WindField(scenario.wind if scenario else Wind(), dt, np.random.default_rng(0))  # reseeded below
        self._calm = np.zeros((1, 3))  # calm air: zero rows, as many as the longest advance so far
        self._k, self._inv, self._mix = self._constants()
        self._command = np.zeros(4)
        self.reset()
        self._warm_up()

    def _constants(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Kernel constants: ``k`` = 1/m, 1/I, inertia differences, kx..kz / m, k_quad, k1..k3, g, the
        mixer matrix's torque rows, the rotor lag rate; the mixer's inverse; ``lo, hi, 1/b, b``."""
        p = self.params
        im = 1.0 / p.mass_kg
        ixx, iyy, izz = p.inertia_kgm2
        klx, kly, klz = p.drag_linear_ns_m
        _, mx, my, mz = self.mixer.matrix
        k = np.array([im, 1.0 / ixx, 1.0 / iyy, 1.0 / izz, iyy - izz, izz - ixx, ixx - iyy,
                      klx * im, kly * im, klz * im, p.drag_quadratic_ns2_m2, *p.drag_rotational_nms_rad,
                      p.gravity_mps2, *mx, *my, *mz, 1.0 / p.motor_time_constant_s])
        b = p.rotor_thrust_coeff_n_per_rad2_s2
        mix = np.array([self.mixer.thrust_min_n, self.mixer.thrust_max_n, 1.0 / b, b, THRUST_TOL_N])
        return k, np.array(self.mixer.inverse), mix

    def _warm_up(self) -> None:
        """Load (or compile) the kernel now, not mid-flight (without Numba's BLAS search: ``jit.py``)."""
        with without_blas_search():
            _advance(self._s.copy(), 0, self.dt, 0, self._command, self._k, self._inv, self._mix, math.nan,
                     self._dist, self._faults, self._motor_rows, np.zeros((1, 3)), self._effects.copy(),
                     np.zeros(6))

    def reset(self, position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        """At rest, level, heading ``yaw``, the rotors already spinning at hover speed so that the
        vehicle holds still under a hover command. Generators are reseeded: a reset plant repeats
        its run exactly."""
        p = self.params
        noise_seq, wind_seq = np.random.SeedSequence(self.seed).spawn(2)
        self._noise = WhiteNoise(self._noise_sigma, np.random.default_rng(noise_seq)) \
            if self._noise_sigma is not None else None
        self._wind.reset(np.random.default_rng(wind_seq))
        hover = min(max(math.sqrt(p.mass_kg * p.gravity_mps2 / (4.0 * p.rotor_thrust_coeff_n_per_rad2_s2)),
                        p.rotor_speed_min_rad_s), p.rotor_speed_max_rad_s)
        self.t = 0.0
        self._steps = 0
        self._s = np.array([*position, 0.0, 0.0, 0.0, math.cos(0.5 * yaw), 0.0, 0.0,
                            math.sin(0.5 * yaw), 0.0, 0.0, 0.0, hover, hover, hover, hover])
        self._effects = np.array([[self._mix[3], 0.0, 1.0, self._k[27]]] * 4)  # healthy
        self._lumped_max = np.zeros(6)
        self._truth: VehicleState | None = None

    def thrust_max_n(self) -> float:
        return 4.0 * self.mixer.thrust_max_n

    def rest_on_ground(self, ground_z: float) -> None:
        yaw = self.true_state().psi
        self._s[2] = ground_z
        self._s[3:6] = 0.0
        self._s[6:10] = (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))
        self._s[10:13] = 0.0
        self._truth = None

    def quaternion(self) -> tuple[float, float, float, float]:
        """True attitude ``(w, x, y, z)``, body FLU to inertial ENU (for telemetry and checks)."""
        return tuple(self._s[6:10].tolist())  # type: ignore[return-value]

    def rotor_speeds(self) -> tuple[float, float, float, float]:
        """True rotor speeds (rad/s), PX4 motor order."""
        return tuple(self._s[13:17].tolist())  # type: ignore[return-value]

    def true_state(self) -> VehicleState:
        """Built once per state (the bridge asks up to five times per tick; only ``reset`` and ``advance``
        change it)."""
        if self._truth is None:
            s = self._s.tolist()
            self._truth = VehicleState(s[0], s[1], s[2], s[3], s[4], s[5], *euler_from_quat(s[6:10]),
                                       s[10], s[11], s[12])
        return self._truth

    def measured_state(self) -> VehicleState:
        truth = self.true_state()
        return truth if self._noise is None else self._noise.added_to(truth.as_tuple())

    def applied_input(self) -> ControlInput:
        """``U`` the rotors produce at the current rotor speeds under the current motor faults (computed
        when asked: nothing in the loop needs it)."""
        fx = self._effects.tolist()
        return self.mixer.wrench(tuple(max(0.0, e[0] * w * w + e[1])  # type: ignore[arg-type]
                                       for e, w in zip(fx, self._s[13:17].tolist(), strict=True)))

    def truth(self) -> dict[str, float]:
        """True drag coefficients and, as ``sigma_*``, the largest lumped disturbance seen so far.

        The lumped disturbance is what the paper's model (Eq. 20, with this plant's true mass,
        inertia and linear drag, body rates standing in for Euler-angle rates as the paper's
        controller takes them) misses for the commanded ``U``: per physics step, the true
        acceleration at the start of the step minus the model's, i.e. for x
        ``x'' - (R13 U1/m - (kx/m) x')`` and for roll ``p' - ((Iyy-Izz)/Ixx q r + U2/Ixx - (k1/Ixx) p)``.
        It collects actuator and motor faults, mixer saturation, motor lag, wind and quadratic
        drag, and the scenario's ``d_i``; on roll/pitch/yaw it is in body axes.
        """
        p = self.params
        out = dict(zip(("kx", "ky", "kz"), p.drag_linear_ns_m, strict=True))
        out.update(zip(("k1", "k2", "k3"), p.drag_rotational_nms_rad, strict=True))
        out.update({f"sigma_{a}": v for a, v in zip(AXES, self._lumped_max.tolist(), strict=True)})
        return out

    def _winds(self, steps: int) -> np.ndarray:
        """Each step's wind, sampled in Python (the turbulence draws from NumPy's generator)."""
        wind = self._wind
        if wind.calm:
            if len(self._calm) < steps:
                self._calm = np.zeros((steps, 3))
            return self._calm
        origin = self.perturbations.origin_s
        h = self.dt
        return np.array([wind.step(None if origin is None else (self._steps + i) * h - origin)
                         for i in range(steps)])

    def advance(self, u: ControlInput, steps: int = 1) -> None:
        origin = self.perturbations.origin_s
        self._command[:] = u.as_tuple()
        _advance(self._s, self._steps, self.dt, steps, self._command, self._k, self._inv, self._mix,
                 math.nan if origin is None else origin, self._dist, self._faults, self._motor_rows,
                 self._winds(steps), self._effects, self._lumped_max)
        self._steps += steps
        self.t = self._steps * self.dt
        self._truth = None
