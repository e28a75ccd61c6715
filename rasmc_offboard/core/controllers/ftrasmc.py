"""Fault-tolerant RASMC: the paper's sliding surfaces and drag laws, plus an observer of the fault.

Derivation, stability argument and sources: ``docs/ft-rasmc.md``. Per axis, with every gain an
acceleration per unit error (so the numbers carry across airframes), ``e = ref - y``,
``s = e' + phi(e)`` with ``phi(e) = c e`` (the paper's surface) up to a knee and a braking parabola
beyond it (``_FtAxis.law``), the plant ``y'' = u - kappa y' + d`` (``kappa`` = drag / mass or /
inertia, ``d`` the lumped disturbance and fault, m/s^2 or rad/s^2):

    u = ref'' + phi'(e) e' + gain s + kappa_hat y' - d_hat + sigma_hat tanh(s / b)
    kappa_hat' = gamma (y' s - leak_k (kappa_hat - kappa_0))        (paper's drag law + leakage)
    sigma_hat' = lambda (|s| - leak_s sigma_hat)                    (paper's bound law + leakage)

``d_hat`` is the third state of an extended state observer (``adrc.Eso``) driven by the input the
vehicle really gets after the shared limits, less the modelled drag, so ``d_hat`` converges to
the constant part of ``d`` and a constant fault or wind leaves no steady error. Leakage lets the
bounds decrease when the disturbance does. While an axis's command is clipped (tilt, thrust or
torque limit) its adaptation stops; the observer keeps running, since it sees the clipped input.

The attitude loop also turns its torque-disturbance estimate and the position loop's thrust
disturbance, through the inverse of the quad-X allocation, into each motor's thrust deficit and
effectiveness (``MotorFaultEstimator``), reported by ``estimates()`` for the flight log.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from rasmc_offboard.core.config import bounds
from rasmc_offboard.core.controllers.adrc import Eso
from rasmc_offboard.core.controllers.allocation import QuadXAllocation
from rasmc_offboard.core.controllers.base import (
    CommandFilter,
    DualLoop,
    LoopClock,
    ThrustLimits,
    clip_torques,
    thrust_vector_to_attitude,
    wrap_pi,
)
from rasmc_offboard.core.controllers.noise_schedule import NoiseScheduledBandwidth, PositionNoise
from rasmc_offboard.core.controllers.pid import specific_thrust
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState

Vec3 = tuple[float, float, float]
NONNEG = bounds(ge=0.0)
POSITIVE = bounds(gt=0.0)
SATURATED = 1e-9  # relative change of a command by a limit above which the axis counts as saturated


@dataclass(frozen=True)
class FtRasmcPositionGains:
    """Per axis x, y, z; every gain per unit mass. Defaults: the paper airframe's (``config/paper_tuned.yaml``)."""

    c: Vec3 = field(default=(3.5, 3.5, 3.5), metadata=POSITIVE)  # surface s = e' + c e, 1/s
    h: Vec3 = field(default=(3.5, 3.5, 3.5), metadata=NONNEG)  # reaching gain, 1/s
    b: Vec3 = field(default=(0.5, 0.5, 0.5), metadata=POSITIVE)  # boundary layer of tanh(s/b), m/s
    observer_bandwidth_rad_s: Vec3 = field(default=(40.0, 40.0, 40.0), metadata=POSITIVE)  # the ceiling if scheduled
    # > 0: the observer is as fast as the measured position noise allows (noise_schedule.py), keeping the
    # noise of its disturbance estimate within this many m/s^2, between the floor and the bandwidth above
    observer_noise_budget_mps2: float = field(default=0.0, metadata=NONNEG)
    observer_bandwidth_min_rad_s: float = field(default=2.0, metadata=POSITIVE)
    noise_time_constant_s: float = field(default=2.0, metadata=POSITIVE)  # of the noise estimate
    gamma: Vec3 = field(default=(0.02, 0.02, 0.02), metadata=NONNEG)  # drag/mass adaptation, 1/m^2
    drag_leak: float = field(default=0.2, metadata=NONNEG)  # (m/s)^2: leakage towards the nominal drag
    drag_max_per_s: Vec3 = field(default=(0.1, 0.1, 0.1), metadata=NONNEG)  # projection on drag / mass
    lam: Vec3 = field(default=(0.3, 0.3, 0.3), metadata=NONNEG)  # bound adaptation, 1/s
    sigma_leak: float = field(default=1.0, metadata=NONNEG)  # m/s per m/s^2: leakage of the bound
    sigma_max: Vec3 = field(default=(2.0, 2.0, 2.0), metadata=NONNEG)  # m/s^2
    lag_lumped_max_rad: float = field(default=0.05, metadata=NONNEG)  # inner-loop lag the observer may lump
    lag_phase_in_s: float = field(default=0.5, metadata=POSITIVE)  # ... phased in after a saturation
    # behind an autopilot's attitude loop (``lump_attitude_loop``): the time constant over which the
    # observers lump what that loop delivers apart from the commanded thrust vector through its response;
    # 0: they do not
    delivery_gap_time_constant_s: float = field(default=2.0, metadata=NONNEG)
    # the time constant over which the measured velocity's bias against the observer's (the derivative of the
    # measured position) is estimated and taken out (``_unbiased_velocity``); 0: it is not
    velocity_bias_time_constant_s: float = field(default=2.0, metadata=NONNEG)
    surface_authority: float = field(default=0.5, metadata=bounds(ge=0.0, lt=1.0))  # 0: the paper's surface


@dataclass(frozen=True)
class FtRasmcAttitudeGains:
    """Per axis roll, pitch, yaw; every gain per unit inertia."""

    c: Vec3 = field(default=(25.0, 25.0, 25.0), metadata=POSITIVE)
    a: Vec3 = field(default=(40.0, 40.0, 40.0), metadata=NONNEG)
    b: Vec3 = field(default=(0.5, 0.5, 0.5), metadata=POSITIVE)  # rad/s
    observer_bandwidth_rad_s: Vec3 = field(default=(50.0, 50.0, 50.0), metadata=POSITIVE)
    gamma: Vec3 = field(default=(0.02, 0.02, 0.02), metadata=NONNEG)  # 1/rad^2
    drag_leak: float = field(default=0.2, metadata=NONNEG)  # (rad/s)^2
    drag_max_per_s: Vec3 = field(default=(0.1, 0.1, 0.1), metadata=NONNEG)  # projection on drag / inertia
    lam: Vec3 = field(default=(0.3, 0.3, 0.3), metadata=NONNEG)
    sigma_leak: float = field(default=1.0, metadata=NONNEG)
    sigma_max: Vec3 = field(default=(4.0, 4.0, 4.0), metadata=NONNEG)  # rad/s^2
    fault_time_constant_s: float = field(default=0.1, metadata=POSITIVE)  # motor-estimate smoothing
    surface_authority: float = field(default=0.5, metadata=bounds(ge=0.0, lt=1.0))  # 0: the paper's surface


@dataclass(frozen=True)
class FtRasmcGains:
    position: FtRasmcPositionGains = field(default_factory=FtRasmcPositionGains)
    attitude: FtRasmcAttitudeGains = field(default_factory=FtRasmcAttitudeGains)


class _FtAxis:
    """One axis: surface, drag estimate ``kappa_hat``, bound ``sigma_hat`` and the disturbance observer."""

    __slots__ = ("accel_max", "b", "c", "gain", "gamma", "kappa0", "kappa_hat", "kappa_leak", "kappa_max", "lam",
                 "observer", "sigma_hat", "sigma_leak", "sigma_max")

    def __init__(self, c: float, gain: float, b: float, observer: Eso, gamma: float, kappa_leak: float,
                 kappa0: float, kappa_max: float, lam: float, sigma_leak: float, sigma_max: float) -> None:
        self.c, self.gain, self.b, self.observer = c, gain, b, observer
        self.gamma, self.kappa_leak, self.kappa_max = gamma, kappa_leak, kappa_max
        self.kappa0 = min(kappa0, kappa_max)
        self.lam, self.sigma_leak, self.sigma_max = lam, sigma_leak, sigma_max
        self.kappa_hat = self.kappa0
        self.sigma_hat = 0.0
        self.accel_max = 0.0  # set by the loop from its limits

    def reset(self) -> None:
        self.kappa_hat, self.sigma_hat = self.kappa0, 0.0
        self.observer.reset()

    def law(self, e: float, e_dot: float, rate: float) -> tuple[float, float]:
        """``(phi'(e) e' + gain s + kappa_hat rate - d_hat + sigma_hat tanh(s/b), s)``, ``s = e' + phi(e)``.

        ``phi(e) = c e`` (the paper's surface) while ``|e| <= knee = 2 A / c^2``; beyond, the parabola
        ``sign(e) sqrt(2 A |e|)`` (continuous at the knee), on which braking needs only ``A``, the share
        of the channel's authority set aside for it. With ``A = 0`` the surface is the paper's everywhere.
        """
        a, c = self.accel_max, self.c
        if a > 0.0 and abs(e) > 2.0 * a / (c * c):
            root = math.sqrt(2.0 * a * abs(e))
            phi, slope = math.copysign(root, e), a / root
        else:
            phi, slope = c * e, c
        s = e_dot + phi
        u = (slope * e_dot + self.gain * s + self.kappa_hat * rate - self.observer.z3
             + self.sigma_hat * math.tanh(s / self.b))
        return u, s

    def observe(self, applied: float, rate: float) -> None:
        """Hold for the observer the acceleration the vehicle gets from here on, less the modelled drag."""
        self.observer.hold(applied - self.kappa_hat * rate)

    def adapt(self, s: float, rate: float, dt: float, frozen: bool) -> None:
        if frozen:
            return
        k = self.kappa_hat + dt * self.gamma * (rate * s - self.kappa_leak * (self.kappa_hat - self.kappa0))
        self.kappa_hat = 0.0 if k < 0.0 else self.kappa_max if k > self.kappa_max else k
        sigma = self.sigma_hat + dt * self.lam * (abs(s) - self.sigma_leak * self.sigma_hat)
        self.sigma_hat = 0.0 if sigma < 0.0 else self.sigma_max if sigma > self.sigma_max else sigma


def _saturated(requested: float, applied: float) -> bool:
    return abs(requested - applied) > SATURATED * max(1.0, abs(requested))


class FtRasmcPosition:
    """Position loop: the paper's Eq. 41-47 surfaces plus the observer's ``-d_hat``, then Eq. 48-49."""

    AXES = ("x", "y", "z")

    def __init__(self, gains: FtRasmcPositionGains, mass_kg: float, drag_ns_m: Vec3, gravity: float,
                 limits: ThrustLimits, rate_hz: float) -> None:
        g, dt = gains, 1.0 / rate_hz
        self.axes = [_FtAxis(g.c[i], g.h[i], g.b[i], Eso(g.observer_bandwidth_rad_s[i], 1.0, dt), g.gamma[i],
                             g.drag_leak, drag_ns_m[i] / mass_kg, g.drag_max_per_s[i], g.lam[i], g.sigma_leak,
                             g.sigma_max[i])
                     for i in range(3)]
        self.mass = mass_kg
        self.gravity = gravity
        self.limits = limits
        horizontal = gravity * math.tan(limits.tilt_max_rad)
        vertical = min(limits.thrust_max_n / mass_kg - gravity, gravity - limits.vertical_accel_min_mps2)
        for axis, authority in zip(self.axes, (horizontal, horizontal, vertical), strict=True):
            axis.accel_max = g.surface_authority * max(0.0, authority)
        self.clock = LoopClock(rate_hz)
        self.noise = [PositionNoise(g.noise_time_constant_s, dt) for _ in range(3)]
        self.schedules = ([NoiseScheduledBandwidth(g.observer_noise_budget_mps2, g.observer_bandwidth_min_rad_s,
                                                   g.observer_bandwidth_rad_s[i], dt) for i in range(3)]
                          if g.observer_noise_budget_mps2 > 0.0 else None)
        self.saturated = (False, False, False)
        self.thrust_n = mass_kg * gravity
        self.lag_max = gains.lag_lumped_max_rad
        self.lag_phase_in = gains.lag_phase_in_s
        self._linear_s = 0.0
        self._command = AttitudeTarget(self.thrust_n, 0.0, 0.0, 0.0)
        self._last_thrust_vector: tuple[float, float, float] | None = None
        self._measured_at: float | None = None  # the time ``measure`` last saw the measured state
        self.gap_time_constant = gains.delivery_gap_time_constant_s
        self._response_s: float | None = None  # ``lump_attitude_loop``; None: the loop is the node's own
        self._expected: list[float] | None = None  # the commanded thrust vector through that response
        self._gap = [0.0, 0.0, 0.0]  # the slow part of delivered minus expected
        self._design_bandwidth = gains.observer_bandwidth_rad_s
        self._horizontal_bandwidth_max = math.inf  # ``limit_horizontal_observers``
        self.bias_time_constant = gains.velocity_bias_time_constant_s
        self._velocity_bias = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        self.clock.reset()
        self._measured_at = None
        self.saturated = (False, False, False)
        self.thrust_n = self.mass * self.gravity
        self._command = AttitudeTarget(self.thrust_n, 0.0, 0.0, 0.0)
        self._last_thrust_vector = None
        self._linear_s = 0.0
        self._expected = None
        self._gap = [0.0, 0.0, 0.0]
        self._velocity_bias = [0.0, 0.0, 0.0]
        for axis, noise in zip(self.axes, self.noise, strict=True):
            axis.reset()
            noise.reset()

    def update(self, t: float, st: VehicleState, ref: Reference) -> AttitudeTarget:
        dt = self.clock.step(t)
        ax, ay, az = self.axes
        if self._measured_at != t:
            self._schedule_observers(t, st)
        self._observe_thrust(st)
        ax.observer.update(st.x, st.vx, dt)
        ay.observer.update(st.y, st.vy, dt)
        az.observer.update(st.z, st.vz, dt)
        st = self._unbiased_velocity(st, dt)
        lx, sx = ax.law(ref.x - st.x, ref.vx - st.vx, st.vx)
        ly, sy = ay.law(ref.y - st.y, ref.vy - st.vy, st.vy)
        lz, sz = az.law(ref.z - st.z, ref.vz - st.vz, st.vz)
        requested = (ref.ax + lx, ref.ay + ly, self.gravity + ref.az + lz)
        target = thrust_vector_to_attitude(*requested, ref.psi, self.limits)
        applied = specific_thrust(target, self.mass)
        self.saturated = tuple(_saturated(r, a) for r, a in zip(requested, applied, strict=True))  # type: ignore[assignment]
        self._linear_s = 0.0 if any(self.saturated) else self._linear_s + dt
        self.thrust_n = target.thrust_n
        self._command = target
        self._last_thrust_vector = None  # the new thrust from now on: no average with the old one
        self._observe_thrust(st, new_command=(applied, dt))
        for axis, s, rate, frozen in zip(self.axes, (sx, sy, sz), (st.vx, st.vy, st.vz), self.saturated, strict=True):
            axis.adapt(s, rate, dt, frozen)
        return target

    def _unbiased_velocity(self, st: VehicleState, dt: float) -> VehicleState:
        """``st`` with the slow part of its velocity taken from its position (through the observers).

        An autopilot's estimator can report a velocity that is not the derivative of the position it
        reports (its GPS fusion moves the position without the velocity): over 20 s, PX4 SIH's 0.06-0.27
        m/s, ArduCopter SITL's 0.02-0.03. The law then holds ``e = bias (c + h) / (c h)`` (10-19 cm on SIH's
        circles; LQR's integral removes it), and the observers, which see the position, cannot help. So the
        measured velocity keeps its fast part and loses its mean against the observers' velocity (a
        complementary filter over ``velocity_bias_time_constant_s``); the drag laws see the same velocity."""
        if self.bias_time_constant <= 0.0:
            return st
        k = min(1.0, dt / self.bias_time_constant)
        bias = self._velocity_bias
        for i, (axis, v) in enumerate(zip(self.axes, (st.vx, st.vy, st.vz), strict=True)):
            bias[i] += k * (v - axis.observer.z2 - bias[i])
        return replace(st, vx=st.vx - bias[0], vy=st.vy - bias[1], vz=st.vz - bias[2])

    def measure(self, t: float, st: VehicleState) -> None:
        """The measured state before ``update`` is handed a predicted one (``onboard/delay_predictor.py``):
        the noise is measured on the vehicle, not on the prediction (whose steps follow the commands)."""
        self._schedule_observers(t, st)
        self._measured_at = t

    def _schedule_observers(self, t: float, st: VehicleState) -> None:
        """Measure each axis's position noise; if scheduled, set its observer's bandwidth from it."""
        for i, (noise, y, v) in enumerate(zip(self.noise, (st.x, st.y, st.z), (st.vx, st.vy, st.vz), strict=True)):
            measured = noise.update(t, y, v)
            if self.schedules is not None:
                self.axes[i].observer.set_bandwidth(self._capped(i, self.schedules[i].bandwidth(measured)))

    def limit_horizontal_observers(self, bandwidth_rad_s: float) -> None:
        """At most ``bandwidth_rad_s`` on x and y (each call replaces the last): with the delay predicted
        (``onboard/delay_predictor.py``) the observers see the predicted vehicle, which differs from the
        real one by the inner loop's unpredicted lag; faster, they feed that difference back as a
        disturbance (measured on paper_helix, README)."""
        self._horizontal_bandwidth_max = bandwidth_rad_s
        for i in (0, 1):
            if self.schedules is None:
                self.axes[i].observer.set_bandwidth(self._capped(i, self._design_bandwidth[i]))

    def _capped(self, axis: int, bandwidth: float) -> float:
        return min(bandwidth, self._horizontal_bandwidth_max) if axis < 2 else bandwidth

    def _observe_thrust(self, st: VehicleState, new_command: tuple[Vec3, float] | None = None) -> None:
        """Hold for the observers the specific thrust the vehicle gets: the thrust command along the
        *measured* attitude, averaged with the previous one over the period.

        With the commanded attitude instead, the attitude loop's lag (large while the torque saturates)
        would be estimated as an external disturbance and fed back: a loop through the inner loop's lag.
        Behind an autopilot's attitude loop the slow gap of ``lump_attitude_loop`` is added, followed once
        per new command (``new_command``: its specific thrust and the step it was made over).
        """
        cmd, lag = self._command, self.lag_max * min(1.0, self._linear_s / self.lag_phase_in)
        phi = st.phi + max(-lag, min(lag, cmd.roll - st.phi))
        theta = st.theta + max(-lag, min(lag, cmd.pitch - st.theta))
        now = specific_thrust(AttitudeTarget(self.thrust_n, phi, theta, st.psi), self.mass)
        if new_command is not None and self._response_s is not None:
            self._follow_delivery(new_command[0], now, new_command[1])
        last = self._last_thrust_vector or now
        self._last_thrust_vector = now
        mean = [0.5 * (a + b) + gap for a, b, gap in zip(now, last, self._gap, strict=True)]
        mean[2] -= self.gravity
        for axis, u, rate in zip(self.axes, mean, (st.vx, st.vy, st.vz), strict=True):
            axis.observe(u, rate)

    def lump_attitude_loop(self, response_s: float) -> None:
        """The attitude loop is an autopilot's, answering in about ``response_s``: from now on the observers
        also lump the slow part of what it delivers apart from the command through that response.

        Behind that loop a tilt that swings (a fast disturbance, a torque fault) is delivered late, and
        the thrust times the late tilt has a mean the command's has not: on paper_helix's fault phase
        0.4 m/s^2 sideways, which the observers, fed the measured attitude, took for the vehicle's own
        input and left as a 4.5 cm steady error. Against the command itself they would also lump the
        loop's lag along the trajectory; against the command through the response only what that
        response does not explain, filtered by ``delivery_gap_time_constant_s``."""
        if self.gap_time_constant > 0.0:
            self._response_s = max(0.0, response_s)
            self._expected, self._gap = None, [0.0, 0.0, 0.0]  # the gap to the model it replaces is stale

    def _follow_delivery(self, commanded: Vec3, delivered: Vec3, dt: float) -> None:
        """The commanded thrust vector through a first-order response, and the low-passed gap between it
        and ``delivered``, the thrust along the measured attitude (linear filters: the command's mean passes
        unchanged)."""
        expected = self._expected or commanded
        k = min(1.0, dt / self._response_s) if self._response_s else 1.0
        self._expected = [e + k * (c - e) for e, c in zip(expected, commanded, strict=True)]
        k = min(1.0, dt / self.gap_time_constant)
        self._gap = [g + k * (e - d - g) for g, e, d in zip(self._gap, self._expected, delivered, strict=True)]

    def vertical_disturbance_mps2(self) -> float:
        return self.axes[2].observer.z3

    def horizontal_velocity_gain(self) -> float:
        """``c + h`` on the paper's surface (the braking parabola beyond the knee is slower still)."""
        return max(a.c + a.gain for a in self.axes[:2])

    def scale_horizontal(self, r: float) -> None:
        for axis in self.axes[:2]:  # the observers keep their bandwidth: they see the measured attitude
            axis.c, axis.gain, axis.b = axis.c * r, axis.gain * r, axis.b / r  # b / r: sigma / b times r too

    def estimates(self) -> dict[str, float]:
        out = {f"k{n}": a.kappa_hat * self.mass for n, a in zip(self.AXES, self.axes)}
        out.update({f"sigma_{n}": a.sigma_hat for n, a in zip(self.AXES, self.axes)})
        out.update({f"dist_{n}": a.observer.z3 for n, a in zip(self.AXES, self.axes)})
        out.update({f"observer_bw_{n}": a.observer.bandwidth for n, a in zip(self.AXES, self.axes)})
        out.update({f"delivery_gap_{n}": gap for n, gap in zip(self.AXES, self._gap)})
        out.update({f"velocity_bias_{n}": bias for n, bias in zip(self.AXES, self._velocity_bias)})
        out.update({f"pos_noise_{n}_m": noise.estimate or 0.0 for n, noise in zip(self.AXES, self.noise)})  # 0: not yet
        return out


class MotorFaultEstimator:
    """Each motor's thrust deficit and effectiveness from the estimated disturbance wrench.

    With commanded rotor thrusts ``F = A^-1 W`` and effectiveness ``eta``, the wrench the
    vehicle gets is ``A diag(eta) F``, so a disturbance wrench ``dW`` caused by the motors is a
    thrust deficit ``dF = A^-1 dW`` and ``eta_i = 1 + dF_i / F_i``. Both ``W`` and ``dW`` are
    smoothed by the same first-order filter, so their ratio is not skewed by the filter's lag.
    Any other disturbance (wind, a mass error) shows up here as a motor deficit as well: the
    estimate reads a motor fault only when it is the dominant disturbance (``docs/ft-rasmc.md``).
    """

    __slots__ = ("allocation", "bias", "command", "deficit", "effectiveness", "time_constant")

    def __init__(self, allocation: QuadXAllocation | None, time_constant_s: float) -> None:
        self.allocation = allocation
        self.time_constant = time_constant_s
        self.reset()

    def reset(self) -> None:
        self.bias = [0.0, 0.0, 0.0, 0.0]
        self.command: list[float] | None = None
        self.deficit = (0.0, 0.0, 0.0, 0.0)
        self.effectiveness = (1.0, 1.0, 1.0, 1.0)

    def update(self, dt: float, command: tuple[float, float, float, float], bias: tuple[float, float, float, float]
               ) -> None:
        if self.command is None:
            self.command = list(command)
        alpha = 1.0 - math.exp(-dt / self.time_constant)
        for i in range(4):
            self.command[i] += alpha * (command[i] - self.command[i])
            self.bias[i] += alpha * (bias[i] - self.bias[i])
        if self.allocation is None:
            return
        thrusts = self.allocation.thrusts(*self.command)
        self.deficit = self.allocation.thrusts(*self.bias)
        floor = 0.05 * max(abs(f) for f in thrusts)
        self.effectiveness = tuple(1.0 + d / f if f > floor else eta  # type: ignore[assignment]
                                   for d, f, eta in zip(self.deficit, thrusts, self.effectiveness, strict=True))

    def estimates(self) -> dict[str, float]:
        out = {name: value for name, value in zip(("bias_thrust_n", "bias_roll_nm", "bias_pitch_nm", "bias_yaw_nm"),
                                                  self.bias, strict=True)}
        if self.allocation is not None:
            out.update({f"eff_m{i + 1}": eta for i, eta in enumerate(self.effectiveness)})
            out.update({f"deficit_m{i + 1}_n": d for i, d in enumerate(self.deficit)})
        return out


class FtRasmcAttitude:
    """Attitude loop: the paper's Eq. 22-40 surfaces plus the observer's ``-d_hat``, on filtered references."""

    AXES = ("phi", "theta", "psi")

    def __init__(self, gains: FtRasmcAttitudeGains, inertia: Vec3, drag_nms_rad: Vec3, mass_kg: float,
                 torque_max: Vec3, command_filter: CommandFilter, rate_hz: float,
                 allocation: QuadXAllocation | None = None,
                 vertical_disturbance: Callable[[], float] | None = None) -> None:
        g, dt = gains, 1.0 / rate_hz
        self.axes = [_FtAxis(g.c[i], g.a[i], g.b[i], Eso(g.observer_bandwidth_rad_s[i], 1.0, dt), g.gamma[i],
                             g.drag_leak, drag_nms_rad[i] / inertia[i], g.drag_max_per_s[i], g.lam[i], g.sigma_leak,
                             g.sigma_max[i])
                     for i in range(3)]
        for axis, tau, i in zip(self.axes, torque_max, inertia, strict=True):
            axis.accel_max = g.surface_authority * tau / i
        ixx, iyy, izz = inertia
        self.inertia = inertia
        self.mass = mass_kg
        self.coupling = ((iyy - izz) / ixx, (izz - ixx) / iyy, (ixx - iyy) / izz)
        self.torque_max = torque_max
        self.filter = command_filter
        self.clock = LoopClock(rate_hz)
        self.saturated = (False, False, False)
        self.motors = MotorFaultEstimator(allocation, g.fault_time_constant_s)
        self.vertical_disturbance = vertical_disturbance

    def reset(self) -> None:
        self.clock.reset()
        self.filter.reset()
        self.saturated = (False, False, False)
        self.motors.reset()
        for axis in self.axes:
            axis.reset()

    def update(self, t: float, st: VehicleState, target: AttitudeTarget) -> BodyTorques:
        dt = self.clock.step(t)
        f = self.filter
        f.update(target.roll, target.pitch, target.yaw, (st.phi, st.theta, st.psi))
        ar, ap, ay = self.axes
        ar.observer.update(st.phi, st.p, dt)
        ap.observer.update(st.theta, st.q, dt)
        yaw_obs = ay.observer
        yaw_obs.update(yaw_obs.z1 + wrap_pi(st.psi - yaw_obs.z1) if yaw_obs.ready else st.psi, st.r, dt)
        cr, cp, cy = self.coupling
        ixx, iyy, izz = self.inertia
        p, q, r = st.p, st.q, st.r
        coupled = (cr * q * r, cp * p * r, cy * p * q)
        lr, sr = ar.law(f.angle[0] - st.phi, f.rate[0] - p, p)
        lp, sp = ap.law(f.angle[1] - st.theta, f.rate[1] - q, q)
        ly, sy = ay.law(wrap_pi(f.angle[2] - st.psi), f.rate[2] - r, r)
        requested = (ixx * (f.acc[0] + lr - coupled[0]), iyy * (f.acc[1] + lp - coupled[1]),
                     izz * (f.acc[2] + ly - coupled[2]))
        torques = clip_torques(*requested, self.torque_max)
        applied = (torques.roll, torques.pitch, torques.yaw)
        self.saturated = tuple(_saturated(rq, a) for rq, a in zip(requested, applied, strict=True))  # type: ignore[assignment]
        rates = (p, q, r)
        for i, (axis, s) in enumerate(zip(self.axes, (sr, sp, sy), strict=True)):
            axis.observe(applied[i] / self.inertia[i] + coupled[i], rates[i])
            axis.adapt(s, rates[i], dt, self.saturated[i])
        vertical = self.vertical_disturbance() if self.vertical_disturbance is not None else 0.0
        tilt = max(0.1, math.cos(st.phi) * math.cos(st.theta))
        self.motors.update(dt, (target.thrust_n, *applied),
                           (self.mass * vertical / tilt, ixx * ar.observer.z3, iyy * ap.observer.z3,
                            izz * ay.observer.z3))
        return torques

    def estimates(self) -> dict[str, float]:
        out = {f"k{i + 1}": a.kappa_hat * inertia for i, (a, inertia) in enumerate(zip(self.axes, self.inertia))}
        out.update({f"sigma_{n}": a.sigma_hat for n, a in zip(self.AXES, self.axes)})
        out.update({f"dist_{n}": a.observer.z3 for n, a in zip(self.AXES, self.axes)})
        out.update(self.motors.estimates())
        return out


def make_ftrasmc(gains: FtRasmcGains, mass_kg: float, inertia: Vec3, drag_ns_m: Vec3, drag_nms_rad: Vec3,
                 gravity: float, limits: ThrustLimits, torque_max: Vec3, command_filter: CommandFilter,
                 position_hz: float, attitude_hz: float, allocation: QuadXAllocation | None) -> DualLoop:
    """Both loops, the attitude loop reading the position loop's vertical disturbance for the motor estimates."""
    position = FtRasmcPosition(gains.position, mass_kg, drag_ns_m, gravity, limits, position_hz)
    attitude = FtRasmcAttitude(gains.attitude, inertia, drag_nms_rad, mass_kg, torque_max, command_filter,
                               attitude_hz, allocation, position.vertical_disturbance_mps2)
    return DualLoop("ftrasmc", position, attitude)
