"""The paper's reduced quadrotor model, Eq. 20, with actuator faults (Eq. 19) and disturbances.

Small-angle kinematics as in the paper (Euler-angle rates equal body rates), no rotor
gyroscopic term (the paper sets Omega = 0), linear drag on each axis. Integrated with
classical RK4 at a fixed step; the scenario's time-varying disturbance and fault bias are
evaluated at each stage time, so the integrator keeps its order under the paper's
sin(3 pi t) forcing. The stepping is written out in scalars: this runs 1,000 times per
simulated second, and pure-Python scalar code is several times faster than NumPy on
12-element vectors.
"""

from __future__ import annotations

import math

import numpy as np

from rasmc_offboard.plant_params import PaperPlantParams
from rasmc_offboard.profile import Profile
from rasmc_offboard.scenario import Scenario
from rasmc_offboard.types import ControlInput, VehicleState
from sim_bridge.perturbations import Perturbations

AXES = ("x", "y", "z", "phi", "theta", "psi")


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
        self.noise = params.sensor_noise if noise else None
        self._rng = np.random.default_rng(seed)
        self.t = 0.0
        self._steps = 0  # time is steps * dt, so it does not drift over a long run
        self._s: tuple[float, ...] = (0.0,) * 12
        self._applied = ControlInput()
        self._lumped_max = [0.0] * 6

    def reset(self, position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        self.t = 0.0
        self._steps = 0
        self._s = (*position, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)
        self._applied = ControlInput()
        self._lumped_max = [0.0] * 6

    def thrust_max_n(self) -> float:
        return math.inf

    def true_state(self) -> VehicleState:
        return VehicleState(*self._s)

    def measured_state(self) -> VehicleState:
        if self.noise is None:
            return VehicleState(*self._s)
        n = self.noise
        sigma = (n.position_m,) * 3 + (n.velocity_mps,) * 3 + (n.attitude_rad,) * 3 + (n.rate_rad_s,) * 3
        noisy = np.asarray(self._s) + self._rng.standard_normal(12) * np.asarray(sigma)
        return VehicleState(*(float(v) for v in noisy))

    def applied_input(self) -> ControlInput:
        return self._applied

    def truth(self) -> dict[str, float]:
        p = self.params
        out = dict(zip(("kx", "ky", "kz"), p.drag_translational_ns_m))
        out.update(zip(("k1", "k2", "k3"), p.drag_rotational_nms_rad))
        out.update({f"sigma_{a}": v for a, v in zip(AXES, self._lumped_max)})
        return out

    def _record_lumped(self, u: tuple[float, ...], applied: tuple[float, ...], dist: tuple[float, ...]) -> None:
        """The paper's lumped d-bar per axis: what acts beyond the nominal model for the commanded U."""
        p = self.params
        phi, theta, psi = self._s[6], self._s[7], self._s[8]
        cph, sph, cth, sth, cps, sps = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                        math.cos(psi), math.sin(psi))
        extra_thrust = (applied[0] - u[0]) / p.mass_kg
        ixx, iyy, izz = p.inertia_kgm2
        lumped = ((cph * sth * cps + sph * sps) * extra_thrust + dist[0],
                  (cph * sth * sps - sph * cps) * extra_thrust + dist[1],
                  cph * cth * extra_thrust + dist[2],
                  (applied[1] - u[1]) / ixx + dist[3],
                  (applied[2] - u[2]) / iyy + dist[4],
                  (applied[3] - u[3]) / izz + dist[5])
        m = self._lumped_max
        for i in range(6):
            if abs(lumped[i]) > m[i]:
                m[i] = abs(lumped[i])

    def advance(self, u: ControlInput, steps: int = 1) -> None:
        p = self.params
        m = p.mass_kg
        ixx, iyy, izz = p.inertia_kgm2
        kx, ky, kz = p.drag_translational_ns_m
        k1, k2, k3 = p.drag_rotational_nms_rad
        cx, cy, cz = kx / m, ky / m, kz / m
        c1, c2, c3 = k1 / ixx, k2 / iyy, k3 / izz
        bx, by, bz = (iyy - izz) / ixx, (izz - ixx) / iyy, (ixx - iyy) / izz
        g = p.gravity_mps2
        h = self.dt
        h2 = 0.5 * h
        h6 = h / 6.0
        pert = self.perturbations
        command = u.as_tuple()
        sin, cos = math.sin, math.cos

        def forcing(t: float) -> tuple[float, ...]:
            U1, U2, U3, U4 = pert.inputs(t, command)
            dx, dy, dz, dp, dq, dr = pert.accelerations(t)
            return (U1 / m, dx, dy, dz - g, U2 / ixx + dp, U3 / iyy + dq, U4 / izz + dr)

        def acc(f: tuple[float, ...], vx: float, vy: float, vz: float, ph: float, th: float, ps: float,
                p_: float, q: float, r: float) -> tuple[float, float, float, float, float, float]:
            a, ex, ey, ez, e1, e2, e3 = f
            cph, sph, cth, sth, cps, sps = cos(ph), sin(ph), cos(th), sin(th), cos(ps), sin(ps)
            t1 = cph * sth
            return ((t1 * cps + sph * sps) * a - cx * vx + ex,
                    (t1 * sps - sph * cps) * a - cy * vy + ey,
                    cph * cth * a - cz * vz + ez,
                    bx * q * r - c1 * p_ + e1,
                    by * p_ * r - c2 * q + e2,
                    bz * p_ * q - c3 * r + e3)

        x, y, z, vx, vy, vz, ph, th, ps, p_, q, r = self._s
        n0 = self._steps
        t = n0 * h
        constant = pert.empty
        f0 = f1 = f2 = forcing(t)
        for i in range(steps):
            t = (n0 + i) * h
            if not constant:
                f0, f1, f2 = forcing(t), forcing(t + h2), forcing(t + h)
            a1x, a1y, a1z, a1p, a1q, a1r = acc(f0, vx, vy, vz, ph, th, ps, p_, q, r)
            v2x, v2y, v2z = vx + h2 * a1x, vy + h2 * a1y, vz + h2 * a1z
            p2, q2, r2 = p_ + h2 * a1p, q + h2 * a1q, r + h2 * a1r
            a2x, a2y, a2z, a2p, a2q, a2r = acc(f1, v2x, v2y, v2z, ph + h2 * p_, th + h2 * q, ps + h2 * r, p2, q2, r2)
            v3x, v3y, v3z = vx + h2 * a2x, vy + h2 * a2y, vz + h2 * a2z
            p3, q3, r3 = p_ + h2 * a2p, q + h2 * a2q, r + h2 * a2r
            a3x, a3y, a3z, a3p, a3q, a3r = acc(f1, v3x, v3y, v3z, ph + h2 * p2, th + h2 * q2, ps + h2 * r2, p3, q3, r3)
            v4x, v4y, v4z = vx + h * a3x, vy + h * a3y, vz + h * a3z
            p4, q4, r4 = p_ + h * a3p, q + h * a3q, r + h * a3r
            a4x, a4y, a4z, a4p, a4q, a4r = acc(f2, v4x, v4y, v4z, ph + h * p3, th + h * q3, ps + h * r3, p4, q4, r4)
            x += h6 * (vx + 2.0 * (v2x + v3x) + v4x)
            y += h6 * (vy + 2.0 * (v2y + v3y) + v4y)
            z += h6 * (vz + 2.0 * (v2z + v3z) + v4z)
            ph += h6 * (p_ + 2.0 * (p2 + p3) + p4)
            th += h6 * (q + 2.0 * (q2 + q3) + q4)
            ps += h6 * (r + 2.0 * (r2 + r3) + r4)
            vx += h6 * (a1x + 2.0 * (a2x + a3x) + a4x)
            vy += h6 * (a1y + 2.0 * (a2y + a3y) + a4y)
            vz += h6 * (a1z + 2.0 * (a2z + a3z) + a4z)
            p_ += h6 * (a1p + 2.0 * (a2p + a3p) + a4p)
            q += h6 * (a1q + 2.0 * (a2q + a3q) + a4q)
            r += h6 * (a1r + 2.0 * (a2r + a3r) + a4r)
        applied = pert.inputs(t, command)
        self._record_lumped(command, applied, pert.accelerations(t))
        self._s = (x, y, z, vx, vy, vz, ph, th, ps, p_, q, r)
        self._steps = n0 + steps
        self.t = self._steps * h
        self._applied = ControlInput(*applied)
