"""LQR baseline: Riccati gains on the linearised hover model, with reference feed-forward.

Linearised about hover, each axis is a double integrator in its error ``xi = state - ref``:
``xi'' = v`` with ``v`` the acceleration beyond the reference's (drag and coupling vanish at
hover). The position loop adds the integral of the error as a state (``[int xi, xi, xi']``)
when its weight is positive, so a constant disturbance leaves no steady error; the attitude
loop uses ``[xi, xi']``. ``v = -K x`` minimises ``int x'Qx + r v^2``; then

    position:  u = ref'' + K [int e, e, e']  (+ g on z)   -> the shared thrust-vector conversion
    attitude:  U = I (ref'' + K [e, e'])                   on the shared command filter's references

with ``e = ref - state``. Gains are accelerations per unit error, so the weights carry over
between vehicles; the inertia only scales the torque. The Riccati equation is solved once at
construction with NumPy alone (the onboard install has no SciPy).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rasmc_offboard.core.config import bounds
from rasmc_offboard.core.controllers.base import (
    CommandFilter,
    LoopClock,
    ThrustLimits,
    clamp,
    clip_torques,
    thrust_vector_to_attitude,
    wrap_pi,
)
from rasmc_offboard.core.controllers.pid import specific_thrust
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState

Vec3 = tuple[float, float, float]
NONNEG = bounds(ge=0.0)
POSITIVE = bounds(gt=0.0)
NEWTON_STEPS = 6  # refinement steps after the eigenvector solution; 2-3 reach machine precision


@dataclass(frozen=True)
class LqrGains:
    """Diagonal state weights per axis (x, y, z / roll, pitch, yaw) and the input weight of each loop.

    Position weights are on ``[int e (m s), e (m), e' (m/s)]`` against ``v`` in m/s^2 (a zero
    integral weight drops the integral state); attitude weights on ``[e (rad), e' (rad/s)]``
    against ``v`` in rad/s^2. Defaults: the paper profile's tuning (``config/paper.yaml`` states the
    procedure): a double pole at -3.5 rad/s on position, -30 rad/s on attitude, no integral.
    """

    position_q_integral: Vec3 = field(default=(0.0, 0.0, 0.0), metadata=NONNEG)
    position_q_error: Vec3 = field(default=(150.0625, 150.0625, 150.0625), metadata=POSITIVE)
    position_q_rate: Vec3 = field(default=(24.5, 24.5, 24.5), metadata=NONNEG)
    position_r: float = field(default=1.0, metadata=POSITIVE)
    position_integral_max_mps2: float = field(default=3.0, metadata=NONNEG)
    attitude_q_error: Vec3 = field(default=(810000.0, 810000.0, 810000.0), metadata=POSITIVE)
    attitude_q_rate: Vec3 = field(default=(1800.0, 1800.0, 1800.0), metadata=NONNEG)
    attitude_r: float = field(default=1.0, metadata=POSITIVE)


def solve_care(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Stabilising solution ``P`` of ``A'P + PA - P B R^-1 B'P + Q = 0``, with NumPy alone.

    The stable invariant subspace ``[U1; U2]`` of the Hamiltonian gives ``P = U2 U1^-1``; it exists
    when ``(A, B)`` is stabilisable and ``(A, Q)`` detectable, which is checked by counting the
    stable eigenvalues. Eigenvectors lose accuracy when closed-loop poles repeat (the bandwidth
    weights in the configs put them exactly there: 1e-5 relative error for a triple pole), so the
    result is refined by Newton-Kleinman steps, each a Lyapunov solve, which converge quadratically
    from any stabilising guess.
    """
    n = a.shape[0]
    hamiltonian = np.block([[a, -b @ np.linalg.solve(r, b.T)], [-q, -a.T]])
    values, vectors = np.linalg.eig(hamiltonian)
    scale = max(1.0, float(np.abs(values).max()))
    stable = vectors[:, values.real < -1e-9 * scale]
    if stable.shape[1] != n:
        raise ValueError("no stabilising Riccati solution: (A, B) must be stabilisable and (A, Q) detectable")
    u1, u2 = stable[:n], stable[n:]
    p = np.real(np.linalg.solve(u1.T, u2.T).T)
    p = 0.5 * (p + p.T)
    for _ in range(NEWTON_STEPS):
        k = np.linalg.solve(r, b.T @ p)
        refined = _lyapunov(a - b @ k, q + k.T @ r @ k)
        done = np.abs(refined - p).max() <= 1e-14 * np.abs(refined).max()
        p = refined
        if done:
            break
    return p



def _lyapunov(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``X`` with ``A'X + XA + Q = 0`` (Kronecker form: the matrices here are at most a few states)."""
    n = a.shape[0]
    eye = np.eye(n)
    x = np.linalg.solve(np.kron(a.T, eye) + np.kron(eye, a.T), -q.reshape(-1)).reshape(n, n)
    return 0.5 * (x + x.T)


def lqr_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``K = R^-1 B' P`` for the continuous-time LQR (``v = -K x``)."""
    return np.linalg.solve(r, b.T @ solve_care(a, b, q, r))


def chain_gain(weights: tuple[float, ...], r: float) -> tuple[float, ...]:
    """LQR gain of the integrator chain ``x1' = x2, ..., xn' = v`` with ``Q = diag(weights)``."""
    n = len(weights)
    a = np.eye(n, k=1)
    b = np.zeros((n, 1))
    b[-1, 0] = 1.0
    k = lqr_gain(a, b, np.diag(weights), np.array([[r]]))
    return tuple(float(v) for v in k[0])


class LqrPosition:
    """Position loop: per inertial axis ``u = ref'' + k_i int e + k_p e + k_d e'``, integral with anti-windup."""

    def __init__(self, gains: LqrGains, gravity: float, limits: ThrustLimits, rate_hz: float) -> None:
        g = gains
        self.k: list[tuple[float, ...]] = [
            chain_gain((qi, qe, qv), g.position_r) if qi > 0.0 else (0.0, *chain_gain((qe, qv), g.position_r))
            for qi, qe, qv in zip(g.position_q_integral, g.position_q_error, g.position_q_rate)]
        self.integral_max = g.position_integral_max_mps2
        self.integral = [0.0, 0.0, 0.0]
        self.gravity = gravity
        self.limits = limits
        self.clock = LoopClock(rate_hz)

    def reset(self) -> None:
        self.clock.reset()
        self.integral = [0.0, 0.0, 0.0]

    def update(self, t: float, st: VehicleState, ref: Reference) -> AttitudeTarget:
        dt = self.clock.step(t)
        (kix, kpx, kdx), (kiy, kpy, kdy), (kiz, kpz, kdz) = self.k
        ix, iy, iz = self.integral
        lim = self.integral_max
        ex, ey, ez = ref.x - st.x, ref.y - st.y, ref.z - st.z
        ux = ref.ax + kix * ix + kpx * ex + kdx * (ref.vx - st.vx)
        uy = ref.ay + kiy * iy + kpy * ey + kdy * (ref.vy - st.vy)
        uz = self.gravity + ref.az + kiz * iz + kpz * ez + kdz * (ref.vz - st.vz)
        target = thrust_vector_to_attitude(ux, uy, uz, ref.psi, self.limits)
        sx, sy, sz = specific_thrust(target, self.limits.mass_kg)
        self.integral = [_integrate(ix, ex, dt, ux - sx, kix, lim), _integrate(iy, ey, dt, uy - sy, kiy, lim),
                         _integrate(iz, ez, dt, uz - sz, kiz, lim)]
        return target

    def horizontal_velocity_gain(self) -> float:
        return max(self.k[0][2], self.k[1][2])

    def scale_horizontal(self, r: float) -> None:
        for i in (0, 1):
            ki, kp, kd = self.k[i]
            self.k[i] = (ki * r**3, kp * r * r, kd * r)
            if ki > 0.0:
                self.integral[i] /= r**3  # the same k_i * integral: no step in the command

    def estimates(self) -> dict[str, float]:
        """The integrator's share of the commanded acceleration per axis (m/s^2, ``k_i int e``): under a
        constant disturbance acceleration ``d`` it settles at ``-d``, LQR's counterpart of ADRC's ``eso_*``.
        Zero on an axis whose integral weight is zero."""
        return {f"pos_int_{n}": k[0] * i for n, k, i in zip(("x", "y", "z"), self.k, self.integral)}


def _integrate(integral: float, error: float, dt: float, clipped: float, ki: float, limit: float) -> float:
    """Conditional integration: hold while the output is limited and the error would push it further;
    the integral's share of the output stays within ``limit``."""
    if ki <= 0.0 or (abs(clipped) > 1e-6 and clipped * error > 0.0):
        return integral
    bound = limit / ki
    return clamp(integral + error * dt, -bound, bound)


class LqrAttitude:
    """Attitude loop: per Euler axis ``U = I (ref'' + k_p e + k_d e')`` on the shared command filter."""

    def __init__(self, gains: LqrGains, inertia: Vec3, torque_max: Vec3, command_filter: CommandFilter) -> None:
        self.k = [chain_gain((qe, qv), gains.attitude_r) for qe, qv in zip(gains.attitude_q_error,
                                                                            gains.attitude_q_rate)]
        self.inertia = inertia
        self.torque_max = torque_max
        self.filter = command_filter  # runs at the attitude rate; the law itself is static

    def reset(self) -> None:
        self.filter.reset()

    def update(self, t: float, st: VehicleState, target: AttitudeTarget) -> BodyTorques:
        f = self.filter
        f.update(target.roll, target.pitch, target.yaw, (st.phi, st.theta, st.psi))
        (kpr, kdr), (kpp, kdp), (kpy, kdy) = self.k
        ixx, iyy, izz = self.inertia
        angle, rate, acc = f.angle, f.rate, f.acc
        return clip_torques(ixx * (acc[0] + kpr * (angle[0] - st.phi) + kdr * (rate[0] - st.p)),
                            iyy * (acc[1] + kpp * (angle[1] - st.theta) + kdp * (rate[1] - st.q)),
                            izz * (acc[2] + kpy * wrap_pi(angle[2] - st.psi) + kdy * (rate[2] - st.r)),
                            self.torque_max)

    def estimates(self) -> dict[str, float]:
        """None: the attitude law is static (its only state is the shared command filter's references)."""
        return {}
