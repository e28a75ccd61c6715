"""PX4-style cascaded PID: what a user would otherwise fly, as a baseline and as the SITL autopilot's inner loop.

The cascade follows PX4's multicopter controllers, per axis:

    position P -> velocity PID (+ reference velocity and acceleration feed-forward, anti-windup)
    -> specific thrust -> ``thrust_vector_to_attitude`` (the limits every controller shares)
    -> attitude P -> body-rate PID (anti-windup) -> torque

PX4's rate gains act on *normalised* torque (``-1..1``, one unit being whatever the mixer gives
at full command). Here the rate loop's output is an angular acceleration, multiplied by the
nominal inertia to give a torque, so the gains are PX4's times ``A``, the angular acceleration
one unit of normalised torque gives on PX4's F450 reference airframe (``shared/docs/f450-params.md``):
PX4's allocator scales the roll/pitch columns of a quad X so that a unit command moves each motor
by ``1/sqrt 2`` of its range, i.e. ``2 l F_max = 2 * 0.225 m * 9.5 N = 4.3 N m`` over
``Ixx ~ 0.02 kg m^2`` gives ``A ~ 200 rad/s^2``; yaw's column is scaled to a unit peak, i.e.
``4 (k_m/k_f) F_max = 4 * 0.017 m * 9.5 N = 0.65 N m`` over ``Izz ~ 0.035`` gives ``A ~ 20``.
The rule keeps the closed-loop rate dynamics PX4's defaults give on an F450 whatever the
vehicle's inertia. PX4's velocity gains are already accelerations (``MPC_*_VEL_*_ACC``).

Where this departs from PX4, and why: attitude errors are per Euler axis (PX4 uses a
quaternion error with a yaw weight; the same at the small angles flown here), and the velocity
D term differentiates the error using the reference acceleration (PX4 differentiates the
measured velocity only, which would oppose the acceleration feed-forward on a curved path).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rasmc_offboard.core.config import bounds
from rasmc_offboard.core.controllers.base import LoopClock, ThrustLimits, clamp, thrust_vector_to_attitude, wrap_pi
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState

Vec3 = tuple[float, float, float]
NONNEG = bounds(ge=0.0)
POSITIVE = bounds(gt=0.0)

I_FACTOR_RATE_RAD_S = math.radians(400.0)  # PX4 RateControl: integration fades out towards 400 deg/s error


@dataclass(frozen=True)
class PidPositionGains:
    """PX4 defaults: MPC_XY_P / MPC_Z_P, MPC_XY_VEL_{P,I,D}_ACC, MPC_Z_VEL_{P,I,D}_ACC, velocity limits."""

    position_p: Vec3 = field(default=(0.95, 0.95, 1.0), metadata=NONNEG)  # 1/s
    velocity_p: Vec3 = field(default=(1.8, 1.8, 4.0), metadata=NONNEG)  # 1/s
    velocity_i: Vec3 = field(default=(0.4, 0.4, 2.0), metadata=NONNEG)  # 1/s^2
    velocity_d: Vec3 = field(default=(0.2, 0.2, 0.0), metadata=NONNEG)  # dimensionless
    velocity_d_cutoff_hz: float = field(default=5.0, metadata=POSITIVE)  # PX4 MPC_VELD_LP (up to v1.11)
    velocity_max_xy_mps: float = field(default=12.0, metadata=POSITIVE)  # MPC_XY_VEL_MAX
    velocity_max_up_mps: float = field(default=3.0, metadata=POSITIVE)  # MPC_Z_VEL_MAX_UP
    velocity_max_down_mps: float = field(default=1.5, metadata=POSITIVE)  # MPC_Z_VEL_MAX_DN


@dataclass(frozen=True)
class PidAttitudeGains:
    """PX4 defaults mapped by ``A = (200, 200, 20) rad/s^2`` (module docstring).

    attitude_p: MC_ROLL_P, MC_PITCH_P 6.5, MC_YAW_P 2.8. rate_p = MC_*RATE_P (0.15, 0.15, 0.2) * A,
    rate_i = MC_*RATE_I (0.2, 0.2, 0.1) * A, rate_d = MC_*RATE_D (0.003, 0.003, 0) * A,
    rate_i_max = MC_*R_INT_LIM 0.3 * A, rate_max = MC_*RATE_MAX (220, 220, 200 deg/s).
    """

    attitude_p: Vec3 = field(default=(6.5, 6.5, 2.8), metadata=NONNEG)  # 1/s
    rate_max_rad_s: Vec3 = field(default=(3.84, 3.84, 3.49), metadata=POSITIVE)
    rate_p: Vec3 = field(default=(30.0, 30.0, 4.0), metadata=NONNEG)  # rad/s^2 per rad/s
    rate_i: Vec3 = field(default=(40.0, 40.0, 2.0), metadata=NONNEG)  # rad/s^2 per rad
    rate_d: Vec3 = field(default=(0.6, 0.6, 0.0), metadata=NONNEG)  # rad/s^2 per rad/s^2
    rate_i_max_rad_s2: Vec3 = field(default=(60.0, 60.0, 6.0), metadata=NONNEG)
    rate_d_cutoff_hz: float = field(default=30.0, metadata=POSITIVE)  # PX4 IMU_DGYRO_CUTOFF


@dataclass(frozen=True)
class PidGains:
    position: PidPositionGains = field(default_factory=PidPositionGains)
    attitude: PidAttitudeGains = field(default_factory=PidAttitudeGains)


def specific_thrust(target: AttitudeTarget, mass_kg: float) -> tuple[float, float, float]:
    """The specific thrust (m/s^2, z up) an attitude target asks for: the limited virtual control.

    ``thrust_vector_to_attitude`` may scale the requested vector back (tilt, thrust limits); loops
    with integral or observer states use this to see what was really commanded (anti-windup).
    """
    a = target.thrust_n / mass_kg
    cph, sph = math.cos(target.roll), math.sin(target.roll)
    cth, sth = math.cos(target.pitch), math.sin(target.pitch)
    cps, sps = math.cos(target.yaw), math.sin(target.yaw)
    return (a * (cph * sth * cps + sph * sps), a * (cph * sth * sps - sph * cps), a * cph * cth)


def _lowpass_alpha(cutoff_hz: float, rate_hz: float) -> float:
    """First-order low-pass coefficient, exact for the nominal period."""
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz / rate_hz)


class _Derivative:
    """Low-passed backward difference of a measured signal (PX4 filters its D inputs the same way)."""

    __slots__ = ("alpha", "last", "value")

    def __init__(self, alpha: float) -> None:
        self.alpha = alpha
        self.last: float | None = None
        self.value = 0.0

    def reset(self) -> None:
        self.last = None
        self.value = 0.0

    def update(self, x: float, dt: float) -> float:
        if self.last is not None:
            self.value += self.alpha * ((x - self.last) / dt - self.value)
        self.last = x
        return self.value


class _RateAxis:
    """PX4 RateControl on one body axis, in angular-acceleration units."""

    __slots__ = ("derivative", "i_max", "inertia", "integral", "kd", "ki", "kp", "torque_max")

    def __init__(self, kp: float, ki: float, kd: float, i_max: float, inertia: float, torque_max: float,
                 d_alpha: float) -> None:
        self.kp, self.ki, self.kd, self.i_max = kp, ki, kd, i_max
        self.inertia, self.torque_max = inertia, torque_max
        self.derivative = _Derivative(d_alpha)
        self.integral = 0.0

    def reset(self) -> None:
        self.integral = 0.0
        self.derivative.reset()

    def torque(self, rate_sp: float, rate: float, dt: float) -> float:
        error = rate_sp - rate
        rate_dot = self.derivative.update(rate, dt)
        torque = self.inertia * (self.kp * error + self.integral - self.kd * rate_dot)
        limit = self.torque_max
        # Anti-windup as PX4: no integration further into a saturated output, fade out at large errors,
        # and a hard limit on the integral.
        if (torque >= limit and error > 0.0) or (torque <= -limit and error < 0.0):
            error = 0.0
        fade = error / I_FACTOR_RATE_RAD_S
        fade = 1.0 - fade * fade
        if fade > 0.0:
            self.integral = clamp(self.integral + fade * self.ki * error * dt, -self.i_max, self.i_max)
        return clamp(torque, -limit, limit)


class PidAttitude:
    """PX4 attitude P and rate PID; standalone so the SITL bridge can fly it as the autopilot's inner loop.

    ``update`` takes an attitude setpoint (PX4 ``SET_ATTITUDE_TARGET`` with attitude), ``update_rates``
    body-rate setpoints (the same message with rates). Both share the integrators, so switching
    between them does not bump the output. Only torques come out: the setpoint's collective thrust
    goes to the mixer as it is.
    """

    AXES = ("p", "q", "r")

    def __init__(self, gains: PidGains, inertia: Vec3, torque_max: Vec3, rate_hz: float) -> None:
        g = gains.attitude
        alpha = _lowpass_alpha(g.rate_d_cutoff_hz, rate_hz)
        self.axes = [_RateAxis(g.rate_p[i], g.rate_i[i], g.rate_d[i], g.rate_i_max_rad_s2[i], inertia[i],
                               torque_max[i], alpha) for i in range(3)]
        self.attitude_p = g.attitude_p
        self.rate_max = g.rate_max_rad_s
        self.clock = LoopClock(rate_hz)

    def reset(self) -> None:
        self.clock.reset()
        for axis in self.axes:
            axis.reset()

    def update(self, t: float, st: VehicleState, target: AttitudeTarget) -> BodyTorques:
        kr, kp, ky = self.attitude_p
        mr, mp, my = self.rate_max
        return self.update_rates(t, st, clamp(kr * (target.roll - st.phi), -mr, mr),
                                 clamp(kp * (target.pitch - st.theta), -mp, mp),
                                 clamp(ky * wrap_pi(target.yaw - st.psi), -my, my))

    def update_rates(self, t: float, st: VehicleState, p_sp: float, q_sp: float, r_sp: float) -> BodyTorques:
        dt = self.clock.step(t)
        ar, ap, ay = self.axes
        return BodyTorques(ar.torque(p_sp, st.p, dt), ap.torque(q_sp, st.q, dt), ay.torque(r_sp, st.r, dt))

    def estimates(self) -> dict[str, float]:
        return {f"rate_int_{n}": a.integral for n, a in zip(self.AXES, self.axes)}


class PidPosition:
    """PX4 PositionControl: P on position, PID on velocity, then the shared thrust-vector conversion."""

    AXES = ("x", "y", "z")

    def __init__(self, gains: PidGains, gravity: float, limits: ThrustLimits, rate_hz: float) -> None:
        g = gains.position
        self.kp = g.position_p
        self.kv = g.velocity_p
        self.ki = g.velocity_i
        self.kd = g.velocity_d
        self.vmax_xy, self.vmax_up, self.vmax_down = g.velocity_max_xy_mps, g.velocity_max_up_mps, \
            g.velocity_max_down_mps
        # PX4's tracking anti-windup gain (Rundqwist 1990) for the horizontal integrator.
        self.arw = tuple(2.0 / k if k > 0.0 else 0.0 for k in g.velocity_p[:2])
        alpha = _lowpass_alpha(g.velocity_d_cutoff_hz, rate_hz)
        self.accel = [_Derivative(alpha) for _ in range(3)]
        self.integral = [0.0, 0.0, 0.0]
        self.gravity = gravity
        self.limits = limits
        self.clock = LoopClock(rate_hz)

    def reset(self) -> None:
        self.clock.reset()
        self.integral = [0.0, 0.0, 0.0]
        for d in self.accel:
            d.reset()

    def update(self, t: float, st: VehicleState, ref: Reference) -> AttitudeTarget:
        dt = self.clock.step(t)
        kpx, kpy, kpz = self.kp
        kvx, kvy, kvz = self.kv
        kdx, kdy, kdz = self.kd
        ix, iy, iz = self.integral
        vx_sp = kpx * (ref.x - st.x) + ref.vx
        vy_sp = kpy * (ref.y - st.y) + ref.vy
        speed = math.hypot(vx_sp, vy_sp)
        if speed > self.vmax_xy:
            vx_sp *= self.vmax_xy / speed
            vy_sp *= self.vmax_xy / speed
        # PX4's order (``constrain``): the upward limit wins, so a negative one (its takeoff ramp) means no thrust
        vz_sp = kpz * (ref.z - st.z) + ref.vz
        vz_sp = self.vmax_up if vz_sp > self.vmax_up else max(vz_sp, -self.vmax_down)
        ex, ey, ez = vx_sp - st.vx, vy_sp - st.vy, vz_sp - st.vz
        dx, dy, dz = self.accel
        ax = ref.ax + kvx * ex + ix + kdx * (ref.ax - dx.update(st.vx, dt))
        ay = ref.ay + kvy * ey + iy + kdy * (ref.ay - dy.update(st.vy, dt))
        az = ref.az + kvz * ez + iz + kdz * (ref.az - dz.update(st.vz, dt))
        uz = self.gravity + az
        target = thrust_vector_to_attitude(ax, ay, uz, ref.psi, self.limits)
        px, py, pz = specific_thrust(target, self.limits.mass_kg)
        if ax * ax + ay * ay > px * px + py * py:  # horizontal output saturated: track the produced value
            ex -= self.arw[0] * (ax - px)
            ey -= self.arw[1] * (ay - py)
        if (pz < uz - 1e-9 and ez > 0.0) or (pz > uz + 1e-9 and ez < 0.0):
            ez = 0.0
        kix, kiy, kiz = self.ki
        g = self.gravity
        self.integral = [ix + kix * ex * dt, iy + kiy * ey * dt, clamp(iz + kiz * ez * dt, -g, g)]
        return target

    def reset_integral(self) -> None:
        """PX4 holds its integrators at zero until a takeoff's ramp begins."""
        self.integral = [0.0, 0.0, 0.0]

    def horizontal_velocity_gain(self) -> float:
        return max(self.kv[0], self.kv[1])

    def scale_horizontal(self, r: float) -> None:
        """Position P and velocity P times ``r``, velocity I times ``r^2`` (the integral is already in
        m/s^2, so it carries over); PX4's anti-windup gain follows the velocity P."""
        self.kp = (self.kp[0] * r, self.kp[1] * r, self.kp[2])
        self.kv = (self.kv[0] * r, self.kv[1] * r, self.kv[2])
        self.ki = (self.ki[0] * r * r, self.ki[1] * r * r, self.ki[2])
        self.arw = tuple(2.0 / k if k > 0.0 else 0.0 for k in self.kv[:2])

    def estimates(self) -> dict[str, float]:
        return {f"vel_int_{n}": v for n, v in zip(self.AXES, self.integral)}
