"""The paper's robust adaptive sliding-mode controller (RASMC), position and attitude loops.

Implements ``shared/docs/paper-math.md`` Sec. 3-4 (paper Eq. 22-49) with the paper's typos
fixed: the pitch law uses ``- c theta'`` and ``Iyy`` (Eq. 39), the yaw adaptive law uses
``psi'`` (Eq. 40), and the altitude virtual control carries ``+ g`` (Eq. 47). Per axis, with
``e = ref - state`` and the sliding surface ``s = e' + c e``:

    position:  u = ref'' + c e' + (k_hat/m) v + sigma_hat tanh(s/b) + h s   (+ g on z)
    attitude:  U = I (ref'' + c e' + a s + (k_hat/I) w + sigma_hat tanh(s/b) - coupling)
    adaptive:  k_hat' = gamma v s / m  (or w s / I),   sigma_hat' = lambda |s|

``k_hat`` estimates the drag coefficient (kx, ky, kz / k1, k2, k3) and ``sigma_hat`` the
bound of the lumped disturbance and fault on that axis. The paper's ``sigma_hat' = lambda|s|``
only ever grows, so with sensor noise it drifts; here every estimate is projected onto a
configured interval, and an optional dead zone pauses adaptation while ``|s|`` is within the
noise. Integration is forward Euler at the loop's own rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rasmc_offboard.core.config import bounds
from rasmc_offboard.core.controllers.base import (
    CommandFilter,
    LoopClock,
    ThrustLimits,
    clip_torques,
    thrust_vector_to_attitude,
    wrap_pi,
)
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState

Vec3 = tuple[float, float, float]
NONNEG = bounds(ge=0.0)
POSITIVE = bounds(gt=0.0)


@dataclass(frozen=True)
class RasmcPositionGains:
    """Paper Sec. 4: c = 1.5, h = 1.5, b = 0.5, gamma = (0.4, 2, 0.5), lambda = (1.2, 1.2, 1.5)."""

    c: Vec3 = field(default=(1.5, 1.5, 1.5), metadata=POSITIVE)
    h: Vec3 = field(default=(1.5, 1.5, 1.5), metadata=NONNEG)
    b: Vec3 = field(default=(0.5, 0.5, 0.5), metadata=POSITIVE)
    gamma: Vec3 = field(default=(0.4, 2.0, 0.5), metadata=NONNEG)
    lam: Vec3 = field(default=(1.2, 1.2, 1.5), metadata=NONNEG)
    drag_initial: Vec3 = field(default=(0.0, 0.0, 0.0), metadata=NONNEG)
    drag_max: Vec3 = field(default=(1.0, 1.0, 1.0), metadata=NONNEG)
    sigma_initial: Vec3 = field(default=(0.0, 0.0, 0.0), metadata=NONNEG)
    sigma_max: Vec3 = field(default=(10.0, 10.0, 10.0), metadata=NONNEG)
    deadzone: float = field(default=0.0, metadata=NONNEG)


@dataclass(frozen=True)
class RasmcAttitudeGains:
    """Paper Sec. 4: c = 1.5, a = 2, b = 0.5, gamma = (0.05, 0.01, 0.01), lambda = 0.01."""

    c: Vec3 = field(default=(1.5, 1.5, 1.5), metadata=POSITIVE)
    a: Vec3 = field(default=(2.0, 2.0, 2.0), metadata=NONNEG)
    b: Vec3 = field(default=(0.5, 0.5, 0.5), metadata=POSITIVE)
    gamma: Vec3 = field(default=(0.05, 0.01, 0.01), metadata=NONNEG)
    lam: Vec3 = field(default=(0.01, 0.01, 0.01), metadata=NONNEG)
    drag_initial: Vec3 = field(default=(0.0, 0.0, 0.0), metadata=NONNEG)
    drag_max: Vec3 = field(default=(1.0, 1.0, 1.0), metadata=NONNEG)
    sigma_initial: Vec3 = field(default=(0.0, 0.0, 0.0), metadata=NONNEG)
    sigma_max: Vec3 = field(default=(10.0, 10.0, 10.0), metadata=NONNEG)
    deadzone: float = field(default=0.0, metadata=NONNEG)


@dataclass(frozen=True)
class RasmcGains:
    position: RasmcPositionGains = field(default_factory=RasmcPositionGains)
    attitude: RasmcAttitudeGains = field(default_factory=RasmcAttitudeGains)


class _AdaptiveAxis:
    """One axis's sliding surface and its two estimates (drag ``k_hat``, bound ``sigma_hat``)."""

    __slots__ = ("b", "c", "deadzone", "gain", "gamma", "k_hat", "k_init", "k_max", "lam", "scale",
                 "sigma_hat", "sigma_init", "sigma_max")

    def __init__(self, c: float, gain: float, b: float, gamma: float, lam: float, k_init: float,
                 k_max: float, sigma_init: float, sigma_max: float, deadzone: float, scale: float) -> None:
        self.c, self.gain, self.b, self.gamma, self.lam = c, gain, b, gamma, lam
        self.k_init, self.k_max = min(k_init, k_max), k_max
        self.sigma_init, self.sigma_max = min(sigma_init, sigma_max), sigma_max
        self.deadzone = deadzone
        self.scale = scale  # 1/m or 1/I: how the drag coefficient enters this axis
        self.k_hat = self.k_init
        self.sigma_hat = self.sigma_init

    def reset(self) -> None:
        self.k_hat, self.sigma_hat = self.k_init, self.sigma_init

    def law(self, e: float, e_dot: float, rate: float) -> tuple[float, float]:
        """``(c e' + gain s + (k_hat * scale) rate + sigma_hat tanh(s/b), s)`` with current estimates."""
        s = e_dot + self.c * e
        u = self.c * e_dot + self.gain * s + self.k_hat * self.scale * rate + self.sigma_hat * math.tanh(s / self.b)
        return u, s

    def adapt(self, s: float, rate: float, dt: float) -> None:
        if abs(s) <= self.deadzone:
            return
        k = self.k_hat + dt * self.gamma * self.scale * rate * s
        self.k_hat = 0.0 if k < 0.0 else self.k_max if k > self.k_max else k
        sigma = self.sigma_hat + dt * self.lam * abs(s)
        self.sigma_hat = self.sigma_max if sigma > self.sigma_max else sigma


class RasmcPosition:
    """Position loop, paper Eq. 41-49: virtual controls u_x, u_y, u_z, then thrust and attitude."""

    AXES = ("x", "y", "z")

    def __init__(self, gains: RasmcPositionGains, mass_kg: float, gravity: float, limits: ThrustLimits,
                 rate_hz: float) -> None:
        g = gains
        self.axes = [_AdaptiveAxis(g.c[i], g.h[i], g.b[i], g.gamma[i], g.lam[i], g.drag_initial[i], g.drag_max[i],
                                   g.sigma_initial[i], g.sigma_max[i], g.deadzone, 1.0 / mass_kg)
                     for i in range(3)]
        self.gravity = gravity
        self.limits = limits
        self.clock = LoopClock(rate_hz)
        self.surface = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        self.clock.reset()
        for axis in self.axes:
            axis.reset()

    def update(self, t: float, st: VehicleState, ref: Reference) -> AttitudeTarget:
        dt = self.clock.step(t)
        ax, ay, az = self.axes
        lx, sx = ax.law(ref.x - st.x, ref.vx - st.vx, st.vx)
        ly, sy = ay.law(ref.y - st.y, ref.vy - st.vy, st.vy)
        lz, sz = az.law(ref.z - st.z, ref.vz - st.vz, st.vz)
        target = thrust_vector_to_attitude(ref.ax + lx, ref.ay + ly, self.gravity + ref.az + lz, ref.psi, self.limits)
        ax.adapt(sx, st.vx, dt)
        ay.adapt(sy, st.vy, dt)
        az.adapt(sz, st.vz, dt)
        self.surface = [sx, sy, sz]
        return target

    def horizontal_velocity_gain(self) -> float:
        """``c + h``: ``u = c e' + h (e' + c e)``. The switching term ``sigma_hat tanh(s/b)`` adds up to
        ``sigma_max / b`` more; slowing widens ``b`` by the same factor, but the paper's bound only grows."""
        return max(a.c + a.gain for a in self.axes[:2])

    def scale_horizontal(self, r: float) -> None:
        for axis in self.axes[:2]:
            axis.c, axis.gain, axis.b = axis.c * r, axis.gain * r, axis.b / r  # b / r: sigma / b times r too

    def estimates(self) -> dict[str, float]:
        out = {f"k{n}": a.k_hat for n, a in zip(self.AXES, self.axes)}
        out.update({f"sigma_{n}": a.sigma_hat for n, a in zip(self.AXES, self.axes)})
        return out


class RasmcAttitude:
    """Attitude loop, paper Eq. 22-40, on command-filtered references."""

    AXES = ("phi", "theta", "psi")

    def __init__(self, gains: RasmcAttitudeGains, inertia: Vec3, torque_max: Vec3, command_filter: CommandFilter,
                 rate_hz: float) -> None:
        g = gains
        self.axes = [_AdaptiveAxis(g.c[i], g.a[i], g.b[i], g.gamma[i], g.lam[i], g.drag_initial[i], g.drag_max[i],
                                   g.sigma_initial[i], g.sigma_max[i], g.deadzone, 1.0 / inertia[i])
                     for i in range(3)]
        ixx, iyy, izz = inertia
        self.inertia = inertia
        self.coupling = ((iyy - izz) / ixx, (izz - ixx) / iyy, (ixx - iyy) / izz)
        self.torque_max = torque_max
        self.filter = command_filter
        self.clock = LoopClock(rate_hz)

    def reset(self) -> None:
        self.clock.reset()
        self.filter.reset()
        for axis in self.axes:
            axis.reset()

    def update(self, t: float, st: VehicleState, target: AttitudeTarget) -> BodyTorques:
        dt = self.clock.step(t)
        f = self.filter
        f.update(target.roll, target.pitch, target.yaw, (st.phi, st.theta, st.psi))
        ar, ap, ay = self.axes
        cr, cp, cy = self.coupling
        ixx, iyy, izz = self.inertia
        p, q, r = st.p, st.q, st.r
        lr, sr = ar.law(f.angle[0] - st.phi, f.rate[0] - p, p)
        lp, sp = ap.law(f.angle[1] - st.theta, f.rate[1] - q, q)
        ly, sy = ay.law(wrap_pi(f.angle[2] - st.psi), f.rate[2] - r, r)
        torques = clip_torques(ixx * (f.acc[0] + lr - cr * q * r), iyy * (f.acc[1] + lp - cp * p * r),
                               izz * (f.acc[2] + ly - cy * p * q), self.torque_max)
        ar.adapt(sr, p, dt)
        ap.adapt(sp, q, dt)
        ay.adapt(sy, r, dt)
        return torques

    def estimates(self) -> dict[str, float]:
        out = {f"k{i + 1}": a.k_hat for i, a in enumerate(self.axes)}
        out.update({f"sigma_{n}": a.sigma_hat for n, a in zip(self.AXES, self.axes)})
        return out
