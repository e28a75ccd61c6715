"""Linear ADRC baseline (Gao 2003): per axis a third-order ESO and a PD on its estimates.

Each axis is modelled as ``y'' = f + b0 u`` with everything but ``b0 u`` lumped into the total
disturbance ``f``: drag, coupling, the paper's ``d_i`` and the actuator faults. The extended state
observer estimates ``(y, y', f)`` from the measured ``y`` alone; the control cancels ``f``:

    u = (ref'' + kp (ref - z1) + kd (ref' - z2) - z3) / b0,   kp = w_c^2, kd = 2 w_c

with all three observer poles at ``-w_o`` (bandwidth parameterisation). ``b0 = 1`` on position,
where ``u`` is the specific thrust of RASMC's virtual control (gravity is known, not lumped), and
``1/I`` on attitude. The references are the same as RASMC's: the trajectory's acceleration on
position, and the shared ``CommandFilter``'s angle, rate and acceleration on attitude.

The observer is discretised exactly for the input held over each period (zero-order hold) in
current-estimator form, with its poles at ``exp(-w_o dt)`` (Miklos & Herbst 2011), so it is stable
for any ``w_o dt``. It is driven with the input the vehicle really gets after the shared tilt,
thrust and torque limits, so saturation does not wind the disturbance estimate up.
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
from rasmc_offboard.core.controllers.pid import specific_thrust
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState

Vec3 = tuple[float, float, float]
POSITIVE = bounds(gt=0.0)


@dataclass(frozen=True)
class AdrcGains:
    """Controller bandwidths ``w_c`` and observer bandwidths ``w_o`` (rad/s), per axis.

    Defaults: the paper profile's tuning (``config/paper.yaml`` states the procedure).
    """

    position_bandwidth_rad_s: Vec3 = field(default=(3.0, 3.0, 3.0), metadata=POSITIVE)
    position_observer_bandwidth_rad_s: Vec3 = field(default=(12.0, 12.0, 12.0), metadata=POSITIVE)
    attitude_bandwidth_rad_s: Vec3 = field(default=(25.0, 25.0, 25.0), metadata=POSITIVE)
    attitude_observer_bandwidth_rad_s: Vec3 = field(default=(100.0, 100.0, 100.0), metadata=POSITIVE)


class Eso:
    """Third-order linear ESO for ``y'' = f + b0 u``: estimates ``z1 = y``, ``z2 = y'``, ``z3 = f``.

    ``update`` first predicts over the elapsed ``dt`` with the input held since the last call
    (exact for a double integrator with constant ``f``), then corrects with the new measurement;
    ``hold`` records the input applied from now on. The gains follow ``dt``, so the poles stay at
    ``exp(-w_o dt)`` when the telemetry timing jitters.
    """

    __slots__ = ("_dt", "_l1", "_l2", "_l3", "b0", "bandwidth", "ready", "u", "z1", "z2", "z3")

    def __init__(self, bandwidth: float, b0: float, nominal_dt: float) -> None:
        self.bandwidth, self.b0 = bandwidth, b0
        self._dt = 0.0
        self._gains(nominal_dt)
        self.ready = False
        self.z1 = self.z2 = self.z3 = self.u = 0.0

    def _gains(self, dt: float) -> None:
        beta = math.exp(-self.bandwidth * dt)
        one = 1.0 - beta
        self._dt = dt
        self._l1 = 1.0 - beta * beta * beta
        self._l2 = 1.5 * one * one * (1.0 + beta) / dt
        self._l3 = one * one * one / (dt * dt)

    def reset(self) -> None:
        self.ready = False
        self.z1 = self.z2 = self.z3 = self.u = 0.0

    def set_bandwidth(self, bandwidth: float) -> None:
        """Move all three poles to ``-bandwidth``; the states carry on (``noise_schedule.py``)."""
        if bandwidth != self.bandwidth:
            self.bandwidth = bandwidth
            self._gains(self._dt)

    def update(self, y: float, rate: float, dt: float) -> None:
        """Predict over ``dt`` and correct with ``y``; the first call starts at ``(y, rate, 0)``."""
        if not self.ready:
            self.z1, self.z2, self.z3, self.ready = y, rate, 0.0, True
            return
        if abs(dt - self._dt) > 1e-9:
            self._gains(dt)
        acc = self.z3 + self.b0 * self.u
        z1 = self.z1 + dt * (self.z2 + 0.5 * dt * acc)
        z2 = self.z2 + dt * acc
        innovation = y - z1
        self.z1 = z1 + self._l1 * innovation
        self.z2 = z2 + self._l2 * innovation
        self.z3 += self._l3 * innovation

    def hold(self, u: float) -> None:
        self.u = u


class _Pd:
    """Bandwidth-parameterised PD gains ``kp = w_c^2, kd = 2 w_c``."""

    __slots__ = ("kd", "kp")

    def __init__(self, bandwidth: float) -> None:
        self.kp, self.kd = bandwidth * bandwidth, 2.0 * bandwidth


class AdrcPosition:
    """Position loop: ESO per inertial axis, virtual control ``u`` (specific thrust, z up), shared limits."""

    AXES = ("x", "y", "z")

    def __init__(self, gains: AdrcGains, gravity: float, limits: ThrustLimits, rate_hz: float,
                 observe_measured_attitude: bool = False) -> None:
        dt = 1.0 / rate_hz
        self.eso = [Eso(w, 1.0, dt) for w in gains.position_observer_bandwidth_rad_s]
        self.pd = [_Pd(w) for w in gains.position_bandwidth_rad_s]
        self.gravity = gravity
        self.limits = limits
        self.clock = LoopClock(rate_hz)
        self.observe_measured_attitude = observe_measured_attitude
        self._thrust_n: float | None = None
        self._attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def reset(self) -> None:
        self.clock.reset()
        self._thrust_n = None
        for eso in self.eso:
            eso.reset()

    def _hold_measured(self, st: VehicleState) -> None:
        """Hold for the observers the specific thrust the vehicle got over the last period: the thrust
        command along the *measured* attitude (mean of the period's two ends), not the commanded one.

        When the autopilot flies the attitude, its lag (0.1-0.2 s on PX4 and ArduCopter) would
        otherwise be estimated as a disturbance and cancelled through that same lag: a limit cycle.
        """
        if self._thrust_n is None:
            return
        mass = self.limits.mass_kg
        before = specific_thrust(AttitudeTarget(self._thrust_n, *self._attitude), mass)
        now = specific_thrust(AttitudeTarget(self._thrust_n, st.phi, st.theta, st.psi), mass)
        ex, ey, ez = self.eso
        ex.hold(0.5 * (before[0] + now[0]))
        ey.hold(0.5 * (before[1] + now[1]))
        ez.hold(0.5 * (before[2] + now[2]) - self.gravity)

    def update(self, t: float, st: VehicleState, ref: Reference) -> AttitudeTarget:
        dt = self.clock.step(t)
        if self.observe_measured_attitude:
            self._hold_measured(st)
        ex, ey, ez = self.eso
        ex.update(st.x, st.vx, dt)
        ey.update(st.y, st.vy, dt)
        ez.update(st.z, st.vz, dt)
        px, py, pz = self.pd
        ux = ref.ax + px.kp * (ref.x - ex.z1) + px.kd * (ref.vx - ex.z2) - ex.z3
        uy = ref.ay + py.kp * (ref.y - ey.z1) + py.kd * (ref.vy - ey.z2) - ey.z3
        uz = self.gravity + ref.az + pz.kp * (ref.z - ez.z1) + pz.kd * (ref.vz - ez.z2) - ez.z3
        target = thrust_vector_to_attitude(ux, uy, uz, ref.psi, self.limits)
        if self.observe_measured_attitude:
            self._thrust_n, self._attitude = target.thrust_n, (st.phi, st.theta, st.psi)
            return target
        sx, sy, sz = specific_thrust(target, self.limits.mass_kg)
        ex.hold(sx)
        ey.hold(sy)
        ez.hold(sz - self.gravity)
        return target

    def horizontal_velocity_gain(self) -> float:
        return max(self.pd[0].kd, self.pd[1].kd)

    def scale_horizontal(self, r: float) -> None:
        for pd in self.pd[:2]:  # the observers keep their bandwidth: they see the measured attitude
            pd.kp, pd.kd = pd.kp * r * r, pd.kd * r

    def estimates(self) -> dict[str, float]:
        return {f"eso_{n}": e.z3 for n, e in zip(self.AXES, self.eso)}


class AdrcAttitude:
    """Attitude loop: ESO per Euler axis with ``b0 = 1/I``, on the shared command filter's references."""

    AXES = ("phi", "theta", "psi")

    def __init__(self, gains: AdrcGains, inertia: Vec3, torque_max: Vec3, command_filter: CommandFilter,
                 rate_hz: float) -> None:
        dt = 1.0 / rate_hz
        self.eso = [Eso(w, 1.0 / i, dt) for w, i in zip(gains.attitude_observer_bandwidth_rad_s, inertia)]
        self.pd = [_Pd(w) for w in gains.attitude_bandwidth_rad_s]
        self.inertia = inertia
        self.torque_max = torque_max
        self.filter = command_filter
        self.clock = LoopClock(rate_hz)

    def reset(self) -> None:
        self.clock.reset()
        self.filter.reset()
        for eso in self.eso:
            eso.reset()

    def update(self, t: float, st: VehicleState, target: AttitudeTarget) -> BodyTorques:
        dt = self.clock.step(t)
        f = self.filter
        f.update(target.roll, target.pitch, target.yaw, (st.phi, st.theta, st.psi))
        er, ep, ey = self.eso
        er.update(st.phi, st.p, dt)
        ep.update(st.theta, st.q, dt)
        # The yaw estimate is continuous; bring the wrapped measurement next to it.
        ey.update(ey.z1 + wrap_pi(st.psi - ey.z1) if ey.ready else st.psi, st.r, dt)
        pr, pp, py = self.pd
        ixx, iyy, izz = self.inertia
        angle, rate, acc = f.angle, f.rate, f.acc
        torques = clip_torques(
            ixx * (acc[0] + pr.kp * (angle[0] - er.z1) + pr.kd * (rate[0] - er.z2) - er.z3),
            iyy * (acc[1] + pp.kp * (angle[1] - ep.z1) + pp.kd * (rate[1] - ep.z2) - ep.z3),
            izz * (acc[2] + py.kp * wrap_pi(angle[2] - ey.z1) + py.kd * (rate[2] - ey.z2) - ey.z3),
            self.torque_max)
        er.hold(torques.roll)
        ep.hold(torques.pitch)
        ey.hold(torques.yaw)
        return torques

    def estimates(self) -> dict[str, float]:
        return {f"eso_{n}": e.z3 for n, e in zip(self.AXES, self.eso)}
