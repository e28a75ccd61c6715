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

The stepping kernel is compiled with Numba, as the paper plant's: in pure Python a step cost
22-29 us, which held lockstep SITL of the F450 scenarios near real time. The kernel is the
pure-Python stepping written out once more in scalars (``tests/f450_reference.py`` keeps that
version, and a test holds the two to 1e-12); only the wind, which draws from NumPy's generator,
is sampled in Python, once per step and only when there is wind.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rasmc_offboard.core.frames import euler_from_quat
from rasmc_offboard.core.plant_params import F450Params
from rasmc_offboard.core.scenario import MotorFault, Scenario, Wind
from rasmc_offboard.core.types import ControlInput, VehicleState
from sim_bridge.jit import without_blas_search
from sim_bridge.mixer import THRUST_TOL_N, Mixer
from sim_bridge.paper_plant import _forcing
from sim_bridge.perturbations import Perturbations
from sim_bridge.wind import WindField

AXES = ("x", "y", "z", "phi", "theta", "psi")

FAULT_KINDS = {"loss": 0.0, "bias": 1.0, "stuck": 2.0, "off": 3.0}


def _fault_rows(faults: list[MotorFault]) -> np.ndarray:
    """Motor faults for the kernel: ``start, end (inf when open), motor, kind, effectiveness, bias_n``."""
    rows = [[f.start_s, math.inf if f.end_s is None else f.end_s, float(f.motor), FAULT_KINDS[f.kind],
             f.effectiveness, f.bias_n] for f in faults]
    return np.asarray(rows, dtype=float).reshape(-1, 6)


@njit(cache=True)
def _effects_at(rows: np.ndarray, ts: float, b: float, lag: float, out: np.ndarray) -> None:
    """``perturbations.motor_effects`` compiled: per motor ``(b scale, thrust offset, speed gain, lag)`` at scenario
    time ``ts`` (NaN: before the origin, all healthy)."""
    for i in range(4):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = 1.0, 0.0, 1.0, 1.0
    if not math.isnan(ts):
        for row in rows:
            if not (ts >= row[0] and ts < row[1]):
                continue
            i = int(row[2]) - 1
            kind = row[3]
            if kind == 0.0:
                out[i, 0] *= row[4]
            elif kind == 1.0:
                out[i, 1] += row[5]
            elif kind == 2.0:
                out[i, 3] = 0.0
            else:
                out[i, 0], out[i, 1], out[i, 2] = 0.0, 0.0, 0.0
    for i in range(4):
        out[i, 0] = out[i, 0] * b
        out[i, 3] = lag if out[i, 3] != 0.0 else 0.0


@njit(cache=True)
def _yaw_share(share: float, d: np.ndarray, e: np.ndarray, lo: float, hi: float, slack: float) -> float:
    """``Mixer._yaw_share`` compiled; NaN for None. ``slack`` is ``THRUST_TOL_N``, passed in: numba's cache
    would keep an imported constant's value from when it compiled."""
    lo, hi = lo - slack, hi + slack
    a_lo, a_hi = 0.0, 1.0
    for i in range(4):
        f = share + d[i]
        ei = e[i]
        if ei > 0.0:
            a_lo, a_hi = max(a_lo, (lo - f) / ei), min(a_hi, (hi - f) / ei)
        elif ei < 0.0:
            a_lo, a_hi = max(a_lo, (hi - f) / ei), min(a_hi, (lo - f) / ei)
        elif not (lo <= f <= hi):
            return math.nan
    return a_hi if a_lo <= a_hi else math.nan


@njit(cache=True)
def _speed_commands(u: np.ndarray, inv: np.ndarray, lo: float, hi: float, ib: float, slack: float,
                    out: np.ndarray) -> None:
    """``Mixer.allocate`` then ``sqrt(F / b)`` per rotor, compiled (the same operations in the same order)."""
    roll, pitch, yaw = u[1], u[2], u[3]
    d = np.empty(4)
    e = np.empty(4)
    for i in range(4):
        d[i] = inv[i, 1] * roll + inv[i, 2] * pitch
        e[i] = inv[i, 3] * yaw
    share = inv[0, 0] * u[0]
    alpha = _yaw_share(share, d, e, lo, hi, slack)
    if math.isnan(alpha):
        low, high = d.min(), d.max()
        if high - low > hi - lo:
            scale = (hi - lo) / (high - low)
            for i in range(4):
                d[i] = d[i] * scale
            share = lo - low * scale
        else:
            share = min(max(share, lo - low), hi - high)
        alpha = _yaw_share(share, d, e, lo, hi, slack)
        if math.isnan(alpha):
            alpha = 0.0
    for i in range(4):
        f = min(max(share + d[i] + alpha * e[i], lo), hi)
        out[i] = math.sqrt(f * ib) if f > 0.0 else 0.0


@njit(cache=True)
def _deriv(c: np.ndarray, dacc: np.ndarray, fx: np.ndarray, k: np.ndarray, wind: tuple[float, float, float],
           vx: float, vy: float, vz: float, qw: float, qx: float, qy: float, qz: float, p_: float, q: float,
           r: float, w1: float, w2: float, w3: float, w4: float, out: np.ndarray) -> None:
    """The 14 derivatives (velocity, quaternion, body rates, rotor speeds) of ``F450Plant``'s model.

    ``c`` rotor speed commands, ``dacc`` the scenario's d_i, ``fx`` per-motor fault effects, ``k`` the
    constants of ``F450Plant._constants``."""
    im, iix, iiy, iiz, jx, jy, jz, cx, cy, cz, kq, k1, k2, k3, g = k[0:15]
    f1 = fx[0, 0] * w1 * w1 + fx[0, 1]
    f2 = fx[1, 0] * w2 * w2 + fx[1, 1]
    f3 = fx[2, 0] * w3 * w3 + fx[2, 1]
    f4 = fx[3, 0] * w4 * w4 + fx[3, 1]
    if f1 < 0.0:
        f1 = 0.0
    if f2 < 0.0:
        f2 = 0.0
    if f3 < 0.0:
        f3 = 0.0
    if f4 < 0.0:
        f4 = 0.0
    a = (f1 + f2 + f3 + f4) * im
    ux, uy, uz = vx - wind[0], vy - wind[1], vz - wind[2]
    quad = kq * math.sqrt(ux * ux + uy * uy + uz * uz) * im
    out[0] = 2.0 * (qx * qz + qw * qy) * a - (cx + quad) * ux + dacc[0]
    out[1] = 2.0 * (qy * qz - qw * qx) * a - (cy + quad) * uy + dacc[1]
    out[2] = (qw * qw - qx * qx - qy * qy + qz * qz) * a - (cz + quad) * uz - g + dacc[2]
    out[3] = -0.5 * (qx * p_ + qy * q + qz * r)
    out[4] = 0.5 * (qw * p_ + qy * r - qz * q)
    out[5] = 0.5 * (qw * q + qz * p_ - qx * r)
    out[6] = 0.5 * (qw * r + qx * q - qy * p_)
    out[7] = (jx * q * r + k[15] * f1 + k[16] * f2 + k[17] * f3 + k[18] * f4 - k1 * p_) * iix + dacc[3]
    out[8] = (jy * p_ * r + k[19] * f1 + k[20] * f2 + k[21] * f3 + k[22] * f4 - k2 * q) * iiy + dacc[4]
    out[9] = (jz * p_ * q + k[23] * f1 + k[24] * f2 + k[25] * f3 + k[26] * f4 - k3 * r) * iiz + dacc[5]
    out[10] = fx[0, 3] * (fx[0, 2] * c[0] - w1)
    out[11] = fx[1, 3] * (fx[1, 2] * c[1] - w2)
    out[12] = fx[2, 3] * (fx[2, 2] * c[2] - w3)
    out[13] = fx[3, 3] * (fx[3, 2] * c[3] - w4)


@njit(cache=True)
def _stage_forcing(t: float, u: np.ndarray, origin: float, dist: np.ndarray, faults: np.ndarray,
                   inv: np.ndarray, mix: np.ndarray, speeds: np.ndarray, accel: np.ndarray) -> None:
    """Rotor speed commands for the faulted ``U`` (paper Eq. 19) and the d_i at plant time ``t``."""
    applied = np.empty(4)
    _forcing(t, u, origin, dist, faults, applied, accel)
    _speed_commands(applied, inv, mix[0], mix[1], mix[2], mix[4], speeds)


@njit(cache=True)
def _advance(s: np.ndarray, n0: int, h: float, steps: int, u: np.ndarray, k: np.ndarray, inv: np.ndarray,
             mix: np.ndarray, origin: float, dist: np.ndarray, faults: np.ndarray, motor_rows: np.ndarray,
             winds: np.ndarray, effects: np.ndarray, lumped_max: np.ndarray) -> None:
    """RK4 for ``steps`` steps in place on ``s`` (17 states), as ``tests/f450_reference.py`` steps them.

    ``winds`` holds each step's wind (zero rows when calm); ``effects`` carries the motor fault effects
    in and out; ``lumped_max`` the largest lumped disturbance per axis."""
    b, lag = mix[3], k[15 + 12]
    h2 = 0.5 * h
    h6 = h / 6.0
    im, iix, iiy, iiz, jx, jy, jz, cx, cy, cz = k[0:10]
    g = k[14]
    ua, up, uq, ur = u[0] * im, u[1] * iix, u[2] * iiy, u[3] * iiz
    gx, gy, gz = jx * iix, jy * iiy, jz * iiz
    rx, ry, rz = k[11] * iix, k[12] * iiy, k[13] * iiz
    ca, cb, cc = np.empty(4), np.empty(4), np.empty(4)
    da, db, dc = np.empty(6), np.empty(6), np.empty(6)
    k1, k2, k3, k4 = np.empty(14), np.empty(14), np.empty(14), np.empty(14)
    constant = dist.shape[0] == 0 and faults.shape[0] == 0
    if constant:
        _stage_forcing(n0 * h, u, origin, dist, faults, inv, mix, ca, da)
        cb[:], cc[:], db[:], dc[:] = ca, ca, da, da
    x, y, z, vx, vy, vz, qw, qx, qy, qz, p_, q, r, w1, w2, w3, w4 = s
    for i in range(steps):
        t = (n0 + i) * h
        ts = t - origin  # NaN before the origin
        wind = (winds[i, 0], winds[i, 1], winds[i, 2])
        if motor_rows.shape[0]:
            _effects_at(motor_rows, ts, b, lag, effects)
        if not constant:  # the end of one step is the start of the next
            if i:
                ca[:], da[:] = cc, dc
            else:
                _stage_forcing(t, u, origin, dist, faults, inv, mix, ca, da)
            _stage_forcing(t + h2, u, origin, dist, faults, inv, mix, cb, db)
            _stage_forcing(t + h, u, origin, dist, faults, inv, mix, cc, dc)
        _deriv(ca, da, effects, k, wind, vx, vy, vz, qw, qx, qy, qz, p_, q, r, w1, w2, w3, w4, k1)
        v2x, v2y, v2z = vx + h2 * k1[0], vy + h2 * k1[1], vz + h2 * k1[2]
        _deriv(cb, db, effects, k, wind, v2x, v2y, v2z, qw + h2 * k1[3], qx + h2 * k1[4], qy + h2 * k1[5],
               qz + h2 * k1[6], p_ + h2 * k1[7], q + h2 * k1[8], r + h2 * k1[9],
               w1 + h2 * k1[10], w2 + h2 * k1[11], w3 + h2 * k1[12], w4 + h2 * k1[13], k2)
        v3x, v3y, v3z = vx + h2 * k2[0], vy + h2 * k2[1], vz + h2 * k2[2]
        _deriv(cb, db, effects, k, wind, v3x, v3y, v3z, qw + h2 * k2[3], qx + h2 * k2[4], qy + h2 * k2[5],
               qz + h2 * k2[6], p_ + h2 * k2[7], q + h2 * k2[8], r + h2 * k2[9],
               w1 + h2 * k2[10], w2 + h2 * k2[11], w3 + h2 * k2[12], w4 + h2 * k2[13], k3)
        v4x, v4y, v4z = vx + h * k3[0], vy + h * k3[1], vz + h * k3[2]
        _deriv(cc, dc, effects, k, wind, v4x, v4y, v4z, qw + h * k3[3], qx + h * k3[4], qy + h * k3[5],
               qz + h * k3[6], p_ + h * k3[7], q + h * k3[8], r + h * k3[9],
               w1 + h * k3[10], w2 + h * k3[11], w3 + h * k3[12], w4 + h * k3[13], k4)
        # Lumped disturbance at the step start: true acceleration minus paper Eq. 20's for the command.
        lumped_max[0] = max(lumped_max[0], abs(k1[0] - 2.0 * (qx * qz + qw * qy) * ua + cx * vx))
        lumped_max[1] = max(lumped_max[1], abs(k1[1] - 2.0 * (qy * qz - qw * qx) * ua + cy * vy))
        lumped_max[2] = max(lumped_max[2], abs(k1[2] - (qw * qw - qx * qx - qy * qy + qz * qz) * ua + g + cz * vz))
        lumped_max[3] = max(lumped_max[3], abs(k1[7] - gx * q * r - up + rx * p_))
        lumped_max[4] = max(lumped_max[4], abs(k1[8] - gy * p_ * r - uq + ry * q))
        lumped_max[5] = max(lumped_max[5], abs(k1[9] - gz * p_ * q - ur + rz * r))
        x += h6 * (vx + 2.0 * (v2x + v3x) + v4x)
        y += h6 * (vy + 2.0 * (v2y + v3y) + v4y)
        z += h6 * (vz + 2.0 * (v2z + v3z) + v4z)
        vx += h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
        vy += h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        vz += h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
        qw += h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
        qx += h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
        qy += h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
        qz += h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
        norm = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * norm, qx * norm, qy * norm, qz * norm
        p_ += h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
        q += h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
        r += h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9])
        w1 += h6 * (k1[10] + 2.0 * (k2[10] + k3[10]) + k4[10])
        w2 += h6 * (k1[11] + 2.0 * (k2[11] + k3[11]) + k4[11])
        w3 += h6 * (k1[12] + 2.0 * (k2[12] + k3[12]) + k4[12])
        w4 += h6 * (k1[13] + 2.0 * (k2[13] + k3[13]) + k4[13])
    s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8] = x, y, z, vx, vy, vz, qw, qx, qy
    s[9], s[10], s[11], s[12], s[13], s[14], s[15], s[16] = qz, p_, q, r, w1, w2, w3, w4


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
        self._rng = np.random.default_rng(noise_seq)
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
        if self._noise_sigma is None:
            return truth
        noisy = np.asarray(truth.as_tuple()) + self._rng.standard_normal(12) * self._noise_sigma
        return VehicleState(*noisy.tolist())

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
