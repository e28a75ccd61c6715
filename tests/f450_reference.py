"""The F450 plant as it was in pure Python, before its kernel was compiled: the reference the compiled
``sim_bridge.f450_plant.F450Plant`` must reproduce (``tests/test_f450_plant.py``,
``test_the_compiled_plant_matches_the_pure_python_one``). Test code only; not imported by the package.

A realistic F450: full rigid body, X mixer, rotor limits and lag, per-motor faults, wind drag, noise.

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

The stepping is written out in pure-Python scalars (no NumPy on 17-element vectors, no
compiled kernel); ``rasmc-offboard bench`` (``plant_step_us``) measures what a step costs.
"""

from __future__ import annotations

import math

import numpy as np

from rasmc_offboard.core.frames import euler_from_quat
from rasmc_offboard.core.plant_params import F450Params
from rasmc_offboard.core.scenario import MotorFault, Scenario, Wind
from rasmc_offboard.core.types import ControlInput, VehicleState
from sim_bridge.mixer import Mixer
from sim_bridge.perturbations import Perturbations
from sim_bridge.wind import WindField

AXES = ("x", "y", "z", "phi", "theta", "psi")

# Per-motor fault effect: (thrust scale, thrust offset N, speed-command gain, lag on?)
Effect = tuple[float, float, float, bool]
HEALTHY: Effect = (1.0, 0.0, 1.0, True)


def _motor_effects(faults: list[MotorFault], ts: float | None) -> tuple[Effect, ...]:
    """What the motor faults active at scenario time ``ts`` do to each of the four motors."""
    effects = [HEALTHY] * 4
    if ts is None:
        return tuple(effects)
    for f in faults:
        if not f.active(ts):
            continue
        scale, offset, gain, lag = effects[f.motor - 1]
        if f.kind == "loss":
            scale *= f.effectiveness
        elif f.kind == "bias":
            offset += f.bias_n
        elif f.kind == "stuck":
            lag = False
        else:  # off
            scale, offset, gain = 0.0, 0.0, 0.0
        effects[f.motor - 1] = (scale, offset, gain, lag)
    return tuple(effects)


class F450Plant:
    def __init__(self, params: F450Params, dt: float, scenario: Scenario | None = None, *,
                 noise: bool = False, seed: int = 0) -> None:
        self.params = params
        self.dt = dt
        self.perturbations = Perturbations(scenario)
        self.mixer = Mixer.from_params(params)
        self.noise = params.sensor_noise if noise else None
        self.seed = seed
        self._motor_faults = list(scenario.motor_faults) if scenario else []
        self._last_u: tuple[float, ...] | None = None
        self._last_speeds = (0.0, 0.0, 0.0, 0.0)
        self._wind = WindField(scenario.wind if scenario else Wind(), dt, np.random.default_rng(0))  # reseeded below
        self.reset()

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
        self._s: tuple[float, ...] = (*position, 0.0, 0.0, 0.0, math.cos(0.5 * yaw), 0.0, 0.0,
                                      math.sin(0.5 * yaw), 0.0, 0.0, 0.0, hover, hover, hover, hover)
        self._effects = _motor_effects(self._motor_faults, None)
        self._applied = self._wrench_now()
        self._lumped_max = [0.0] * 6

    def thrust_max_n(self) -> float:
        return 4.0 * self.mixer.thrust_max_n

    def quaternion(self) -> tuple[float, float, float, float]:
        """True attitude ``(w, x, y, z)``, body FLU to inertial ENU (for telemetry and checks)."""
        return self._s[6:10]  # type: ignore[return-value]

    def rotor_speeds(self) -> tuple[float, float, float, float]:
        """True rotor speeds (rad/s), PX4 motor order."""
        return self._s[13:17]  # type: ignore[return-value]

    def true_state(self) -> VehicleState:
        s = self._s
        return VehicleState(s[0], s[1], s[2], s[3], s[4], s[5], *euler_from_quat(s[6:10]),
                            s[10], s[11], s[12])

    def measured_state(self) -> VehicleState:
        truth = self.true_state()
        if self.noise is None:
            return truth
        n = self.noise
        sigma = (n.position_m,) * 3 + (n.velocity_mps,) * 3 + (n.attitude_rad,) * 3 + (n.rate_rad_s,) * 3
        noisy = np.asarray(truth.as_tuple()) + self._rng.standard_normal(12) * np.asarray(sigma)
        return VehicleState(*(float(v) for v in noisy))

    def applied_input(self) -> ControlInput:
        return self._applied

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
        out.update({f"sigma_{a}": v for a, v in zip(AXES, self._lumped_max, strict=True)})
        return out

    def _wrench_now(self) -> ControlInput:
        """``U`` the rotors produce at the current rotor speeds under the current motor faults."""
        b = self.params.rotor_thrust_coeff_n_per_rad2_s2
        return self.mixer.wrench(tuple(max(0.0, e[0] * b * w * w + e[1])  # type: ignore[arg-type]
                                       for e, w in zip(self._effects, self._s[13:17], strict=True)))

    def _speed_commands(self, u: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """Rotor speed commands for ``U`` through the mixer; the last answer is kept, since ``U`` is
        held over many stages and steps."""
        if u == self._last_u:
            return self._last_speeds
        ib = 1.0 / self.params.rotor_thrust_coeff_n_per_rad2_s2
        f1, f2, f3, f4 = self.mixer.allocate(ControlInput(*u))
        sqrt = math.sqrt
        self._last_u = u
        self._last_speeds = (sqrt(f1 * ib) if f1 > 0.0 else 0.0, sqrt(f2 * ib) if f2 > 0.0 else 0.0,
                             sqrt(f3 * ib) if f3 > 0.0 else 0.0, sqrt(f4 * ib) if f4 > 0.0 else 0.0)
        return self._last_speeds

    def advance(self, u: ControlInput, steps: int = 1) -> None:
        p = self.params
        m = p.mass_kg
        im = 1.0 / m
        ixx, iyy, izz = p.inertia_kgm2
        iix, iiy, iiz = 1.0 / ixx, 1.0 / iyy, 1.0 / izz
        jx, jy, jz = iyy - izz, izz - ixx, ixx - iyy
        klx, kly, klz = p.drag_linear_ns_m
        kq = p.drag_quadratic_ns2_m2
        k1, k2, k3 = p.drag_rotational_nms_rad
        cx, cy, cz = klx * im, kly * im, klz * im
        g = p.gravity_mps2
        b = p.rotor_thrust_coeff_n_per_rad2_s2
        lag = 1.0 / p.motor_time_constant_s
        _, (mx1, mx2, mx3, mx4), (my1, my2, my3, my4), (mz1, mz2, mz3, mz4) = self.mixer.matrix
        h = self.dt
        h2 = 0.5 * h
        h6 = h / 6.0
        pert = self.perturbations
        command = u.as_tuple()
        U1, U2, U3, U4 = command
        sqrt = math.sqrt
        wind = self._wind
        faults = self._motor_faults

        def forcing(t: float) -> tuple[float, ...]:
            return (*self._speed_commands(pert.inputs(t, command)), *pert.accelerations(t))

        # Per-step values the derivative reads from this scope: wind, and each motor's fault effect.
        wx = wy = wz = 0.0
        (b1, o1, e1, l1), (b2, o2, e2, l2), (b3, o3, e3, l3), (b4, o4, e4, l4) = (
            (s * b, o, gain, lag if on else 0.0) for s, o, gain, on in self._effects)

        def deriv(f: tuple[float, ...], vx: float, vy: float, vz: float, qw: float, qx: float, qy: float,
                  qz: float, p_: float, q: float, r: float, w1: float, w2: float, w3: float,
                  w4: float) -> tuple[float, ...]:
            c1, c2, c3, c4, dx, dy, dz, dp, dq, dr = f
            f1 = b1 * w1 * w1 + o1
            f2 = b2 * w2 * w2 + o2
            f3 = b3 * w3 * w3 + o3
            f4 = b4 * w4 * w4 + o4
            if f1 < 0.0:
                f1 = 0.0
            if f2 < 0.0:
                f2 = 0.0
            if f3 < 0.0:
                f3 = 0.0
            if f4 < 0.0:
                f4 = 0.0
            a = (f1 + f2 + f3 + f4) * im
            ux, uy, uz = vx - wx, vy - wy, vz - wz
            quad = kq * sqrt(ux * ux + uy * uy + uz * uz) * im
            return (2.0 * (qx * qz + qw * qy) * a - (cx + quad) * ux + dx,
                    2.0 * (qy * qz - qw * qx) * a - (cy + quad) * uy + dy,
                    (qw * qw - qx * qx - qy * qy + qz * qz) * a - (cz + quad) * uz - g + dz,
                    -0.5 * (qx * p_ + qy * q + qz * r),
                    0.5 * (qw * p_ + qy * r - qz * q),
                    0.5 * (qw * q + qz * p_ - qx * r),
                    0.5 * (qw * r + qx * q - qy * p_),
                    (jx * q * r + mx1 * f1 + mx2 * f2 + mx3 * f3 + mx4 * f4 - k1 * p_) * iix + dp,
                    (jy * p_ * r + my1 * f1 + my2 * f2 + my3 * f3 + my4 * f4 - k2 * q) * iiy + dq,
                    (jz * p_ * q + mz1 * f1 + mz2 * f2 + mz3 * f3 + mz4 * f4 - k3 * r) * iiz + dr,
                    l1 * (e1 * c1 - w1), l2 * (e2 * c2 - w2), l3 * (e3 * c3 - w3), l4 * (e4 * c4 - w4))

        x, y, z, vx, vy, vz, qw, qx, qy, qz, p_, q, r, w1, w2, w3, w4 = self._s
        n0 = self._steps
        constant = pert.empty
        fa = fb = fc = forcing(n0 * h)
        # Paper Eq. 20 for the commanded U: specific thrust, torque/I, coupling and damping per inertia.
        ua, up, uq, ur = U1 * im, U2 * iix, U3 * iiy, U4 * iiz
        gx, gy, gz = jx * iix, jy * iiy, jz * iiz
        rx, ry, rz = k1 * iix, k2 * iiy, k3 * iiz
        sig_x, sig_y, sig_z, sig_p, sig_q, sig_r = self._lumped_max
        origin = pert.origin_s
        for i in range(steps):
            t = (n0 + i) * h
            ts = None if origin is None else t - origin
            if not wind.calm:
                wx, wy, wz = wind.step(ts)
            if faults:
                effects = _motor_effects(faults, ts)
                if effects != self._effects:
                    self._effects = effects
                    (b1, o1, e1, l1), (b2, o2, e2, l2), (b3, o3, e3, l3), (b4, o4, e4, l4) = (
                        (s * b, o, gain, lag if on else 0.0) for s, o, gain, on in effects)
            if not constant:  # the end of one step is the start of the next
                fa, fb, fc = (fc if i else forcing(t)), forcing(t + h2), forcing(t + h)
            k1_ = deriv(fa, vx, vy, vz, qw, qx, qy, qz, p_, q, r, w1, w2, w3, w4)
            a1x, a1y, a1z, d1w, d1x, d1y, d1z, a1p, a1q, a1r, n1a, n1b, n1c, n1d = k1_
            v2x, v2y, v2z = vx + h2 * a1x, vy + h2 * a1y, vz + h2 * a1z
            k2_ = deriv(fb, v2x, v2y, v2z, qw + h2 * d1w, qx + h2 * d1x, qy + h2 * d1y, qz + h2 * d1z,
                        p_ + h2 * a1p, q + h2 * a1q, r + h2 * a1r,
                        w1 + h2 * n1a, w2 + h2 * n1b, w3 + h2 * n1c, w4 + h2 * n1d)
            a2x, a2y, a2z, d2w, d2x, d2y, d2z, a2p, a2q, a2r, n2a, n2b, n2c, n2d = k2_
            v3x, v3y, v3z = vx + h2 * a2x, vy + h2 * a2y, vz + h2 * a2z
            k3_ = deriv(fb, v3x, v3y, v3z, qw + h2 * d2w, qx + h2 * d2x, qy + h2 * d2y, qz + h2 * d2z,
                        p_ + h2 * a2p, q + h2 * a2q, r + h2 * a2r,
                        w1 + h2 * n2a, w2 + h2 * n2b, w3 + h2 * n2c, w4 + h2 * n2d)
            a3x, a3y, a3z, d3w, d3x, d3y, d3z, a3p, a3q, a3r, n3a, n3b, n3c, n3d = k3_
            v4x, v4y, v4z = vx + h * a3x, vy + h * a3y, vz + h * a3z
            a4x, a4y, a4z, d4w, d4x, d4y, d4z, a4p, a4q, a4r, n4a, n4b, n4c, n4d = deriv(
                fc, v4x, v4y, v4z, qw + h * d3w, qx + h * d3x, qy + h * d3y, qz + h * d3z,
                p_ + h * a3p, q + h * a3q, r + h * a3r,
                w1 + h * n3a, w2 + h * n3b, w3 + h * n3c, w4 + h * n3d)
            # Lumped disturbance at the step start: true acceleration minus paper Eq. 20's for the command.
            e = abs(a1x - 2.0 * (qx * qz + qw * qy) * ua + cx * vx)
            if e > sig_x:
                sig_x = e
            e = abs(a1y - 2.0 * (qy * qz - qw * qx) * ua + cy * vy)
            if e > sig_y:
                sig_y = e
            e = abs(a1z - (qw * qw - qx * qx - qy * qy + qz * qz) * ua + g + cz * vz)
            if e > sig_z:
                sig_z = e
            e = abs(a1p - gx * q * r - up + rx * p_)
            if e > sig_p:
                sig_p = e
            e = abs(a1q - gy * p_ * r - uq + ry * q)
            if e > sig_q:
                sig_q = e
            e = abs(a1r - gz * p_ * q - ur + rz * r)
            if e > sig_r:
                sig_r = e
            x += h6 * (vx + 2.0 * (v2x + v3x) + v4x)
            y += h6 * (vy + 2.0 * (v2y + v3y) + v4y)
            z += h6 * (vz + 2.0 * (v2z + v3z) + v4z)
            vx += h6 * (a1x + 2.0 * (a2x + a3x) + a4x)
            vy += h6 * (a1y + 2.0 * (a2y + a3y) + a4y)
            vz += h6 * (a1z + 2.0 * (a2z + a3z) + a4z)
            qw += h6 * (d1w + 2.0 * (d2w + d3w) + d4w)
            qx += h6 * (d1x + 2.0 * (d2x + d3x) + d4x)
            qy += h6 * (d1y + 2.0 * (d2y + d3y) + d4y)
            qz += h6 * (d1z + 2.0 * (d2z + d3z) + d4z)
            norm = 1.0 / sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            qw, qx, qy, qz = qw * norm, qx * norm, qy * norm, qz * norm
            p_ += h6 * (a1p + 2.0 * (a2p + a3p) + a4p)
            q += h6 * (a1q + 2.0 * (a2q + a3q) + a4q)
            r += h6 * (a1r + 2.0 * (a2r + a3r) + a4r)
            w1 += h6 * (n1a + 2.0 * (n2a + n3a) + n4a)
            w2 += h6 * (n1b + 2.0 * (n2b + n3b) + n4b)
            w3 += h6 * (n1c + 2.0 * (n2c + n3c) + n4c)
            w4 += h6 * (n1d + 2.0 * (n2d + n3d) + n4d)
        self._s = (x, y, z, vx, vy, vz, qw, qx, qy, qz, p_, q, r, w1, w2, w3, w4)
        self._lumped_max = [sig_x, sig_y, sig_z, sig_p, sig_q, sig_r]
        self._steps = n0 + steps
        self.t = self._steps * h
        self._applied = self._wrench_now()
