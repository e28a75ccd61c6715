"""The one controller interface, and the pieces every controller shares.

A controller is two loops, each its own object at its own rate (paper Sec. 4.2: position
50 Hz, attitude 200 Hz). The position loop turns a state estimate and a reference into an
``AttitudeTarget`` (collective thrust and roll/pitch/yaw); the attitude loop turns that into
body torques. Both are pure: no I/O, no clock reads; time comes in as an argument (the
telemetry's own timestamp onboard, simulated time offline), so a run is deterministic.

Shared here, so that all four controllers are judged under the same rules:
``thrust_vector_to_attitude`` (the paper's Eq. 48-49 with the tilt and thrust limits the
paper leaves out) and ``CommandFilter`` (the paper uses phi_d', phi_d'' without saying where
they come from).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, ControlInput, Reference, VehicleState


class PositionLoop(Protocol):
    def reset(self) -> None: ...

    def update(self, t: float, state: VehicleState, ref: Reference) -> AttitudeTarget: ...

    def estimates(self) -> dict[str, float]: ...

    def horizontal_velocity_gain(self) -> float:
        """The loop's feedback gain on the horizontal velocity error (1/s): about its crossover."""
        ...

    def scale_horizontal(self, r: float) -> None:
        """Make the horizontal closed loop ``r`` times as fast: every feedback gain on ``e^(n)`` times
        ``r^(order - n)``, integrator states kept so the output does not jump."""
        ...


class AttitudeLoop(Protocol):
    def reset(self) -> None: ...

    def update(self, t: float, state: VehicleState, target: AttitudeTarget) -> BodyTorques: ...

    def estimates(self) -> dict[str, float]: ...


@dataclass
class DualLoop:
    """A position loop and an attitude loop under one name (``rasmc``, ``adrc``, ``lqr``, ``pid``)."""

    name: str
    position: PositionLoop
    attitude: AttitudeLoop
    horizontal_scale: float = 1.0  # what ``fit_inner_loop`` applied: 1.0 is the profile's gains

    def reset(self) -> None:
        self.position.reset()
        self.attitude.reset()

    def estimates(self) -> dict[str, float]:
        return {**self.position.estimates(), **self.attitude.estimates()}

    def measure(self, t: float, state: VehicleState) -> None:
        """The measured state, when the position loop is handed a predicted one (``delay_predictor.py``):
        for a loop that measures something on the real vehicle (FT-RASMC: its position noise)."""
        measure = getattr(self.position, "measure", None)
        if measure is not None:
            measure(t, state)

    def limit_horizontal_observers(self, bandwidth_rad_s: float) -> None:
        """For a position loop with disturbance observers (FT-RASMC): at most this fast on x and y."""
        limit = getattr(self.position, "limit_horizontal_observers", None)
        if limit is not None:
            limit(bandwidth_rad_s)

    def lump_attitude_loop(self, response_s: float) -> None:
        """For a position loop with disturbance observers (FT-RASMC): the attitude loop is an autopilot's."""
        lump = getattr(self.position, "lump_attitude_loop", None)
        if lump is not None:
            lump(response_s)

    def fit_inner_loop(self, response_s: float) -> float:
        """Fit the horizontal position loop to the autopilot's attitude response (lag plus delay): the
        profile's gains slowed by ``inner_loop_scale``, never made faster than the profile's. Each call
        replaces the last (a response measured in flight corrects a guess from the parameters, either
        way); returns the factor now in force."""
        design_gain = self.position.horizontal_velocity_gain() / self.horizontal_scale
        r = inner_loop_scale(design_gain, response_s)
        if r != self.horizontal_scale:
            self.position.scale_horizontal(r / self.horizontal_scale)
            self.horizontal_scale = r
        return r


# A position loop over an inner loop that answers ``tau`` late loses about ``w tau`` of phase at its
# crossover ``w`` (which is about its velocity gain). Flown on the bridge's PX4 personality (0.12 s
# lag + 0.10 s delay, as identified on real PX4 SIH) on the 1 m/s circle: LQR with w tau = 1.24 and
# FT-RASMC with 1.54 ring at 0.5-0.8 Hz until the oscillation guard; at 0.99 and 1.10 they fly.
INNER_LOOP_PHASE_BUDGET_RAD = 1.0


def inner_loop_scale(velocity_gain: float, response_s: float) -> float:
    """The factor ``r <= 1`` that keeps ``r * velocity_gain * response_s`` within the phase budget."""
    product = velocity_gain * response_s
    if not (math.isfinite(product) and product > INNER_LOOP_PHASE_BUDGET_RAD):
        return 1.0
    return INNER_LOOP_PHASE_BUDGET_RAD / product


def control_input(target: AttitudeTarget, torques: BodyTorques) -> ControlInput:
    return ControlInput(target.thrust_n, torques.roll, torques.pitch, torques.yaw)


class LoopClock:
    """The step a loop integrates over, from the time stamps it is called with.

    The first call and any non-increasing or absurd gap fall back to the nominal period, so
    a telemetry hiccup cannot make an integrator take a huge or negative step.
    """

    __slots__ = ("_last", "nominal_dt")

    def __init__(self, rate_hz: float) -> None:
        self.nominal_dt = 1.0 / rate_hz
        self._last: float | None = None

    def reset(self) -> None:
        self._last = None

    def step(self, t: float) -> float:
        last, self._last = self._last, t
        if last is None:
            return self.nominal_dt
        dt = t - last
        if not (0.2 * self.nominal_dt <= dt <= 5.0 * self.nominal_dt):
            return self.nominal_dt
        return dt


def wrap_pi(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def clamp(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


@dataclass(frozen=True)
class ThrustLimits:
    mass_kg: float
    tilt_max_rad: float
    thrust_min_n: float
    thrust_max_n: float
    vertical_accel_min_mps2: float


def thrust_vector_to_attitude(ux: float, uy: float, uz: float, yaw: float, lim: ThrustLimits) -> AttitudeTarget:
    """Paper Eq. 48-49: the attitude and thrust that produce the virtual control ``u`` (m/s^2, z up).

    ``u`` is the specific thrust the position loop wants (gravity included). What the paper
    leaves out and a real vehicle needs: ``u_z`` is kept above a floor (never command thrust
    downwards), the horizontal part is scaled back to the tilt limit (altitude has priority,
    as in PX4), and the magnitude is clipped to the thrust limits. Angles are computed from
    the limited direction, so thrust clipping never changes where the vehicle points.
    """
    uz = max(uz, lim.vertical_accel_min_mps2)
    horizontal = math.hypot(ux, uy)
    horizontal_max = uz * math.tan(lim.tilt_max_rad)
    if horizontal > horizontal_max:
        scale = horizontal_max / horizontal
        ux *= scale
        uy *= scale
    norm = math.sqrt(ux * ux + uy * uy + uz * uz)
    s_psi, c_psi = math.sin(yaw), math.cos(yaw)
    roll = math.asin(clamp((ux * s_psi - uy * c_psi) / norm, -1.0, 1.0))
    pitch = math.atan2(ux * c_psi + uy * s_psi, uz)
    thrust = clamp(lim.mass_kg * norm, lim.thrust_min_n, lim.thrust_max_n)
    return AttitudeTarget(thrust, roll, pitch, yaw)


def clip_torques(roll: float, pitch: float, yaw: float, limit: tuple[float, float, float]) -> BodyTorques:
    return BodyTorques(clamp(roll, -limit[0], limit[0]), clamp(pitch, -limit[1], limit[1]),
                       clamp(yaw, -limit[2], limit[2]))


def _expm(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring a Taylor series (small matrices, onboard: no SciPy)."""
    norm = float(np.linalg.norm(matrix, 1))
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    scaled = matrix / (2.0**squarings)
    result = np.eye(matrix.shape[0])
    term = np.eye(matrix.shape[0])
    for k in range(1, 20):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


class CommandFilter:
    """Second-order filter ``x'' = wn^2 (u - x) - 2 zeta wn x'`` on three angle commands.

    Gives the attitude loop a smooth reference and its first two derivatives, discretised
    exactly for a command held over one period (zero-order hold). What ``update`` returns is
    consistent with that hold: ``angle``, ``rate`` are the filter at the call time, and ``acc``
    is the *mean* acceleration over the coming period. A torque held for one period can then
    follow the reference exactly; the filter's instantaneous acceleration instead jumps at
    every new command and, fed forward, leaves a tracking error that grows with ``wn dt``
    (measured: 0.011 rad at wn = 80 rad/s, 200 Hz). The yaw command is unwrapped against the
    filter state so a +-pi crossing does not spin the vehicle the long way round.
    """

    __slots__ = ("_a", "_b", "_dt", "_initialised", "_v", "_x", "acc", "angle", "rate")

    def __init__(self, natural_frequency_rad_s: float, damping: float, rate_hz: float) -> None:
        wn, zeta, dt = natural_frequency_rad_s, damping, 1.0 / rate_hz
        augmented = np.zeros((3, 3))
        augmented[0, 1] = 1.0
        augmented[1, 0] = -wn * wn
        augmented[1, 1] = -2.0 * zeta * wn
        augmented[1, 2] = wn * wn
        discrete = _expm(augmented * dt)
        self._a = tuple(tuple(float(v) for v in row[:2]) for row in discrete[:2])
        self._b = tuple(float(v) for v in discrete[:2, 2])
        self._dt = dt
        self._x = [0.0, 0.0, 0.0]
        self._v = [0.0, 0.0, 0.0]
        self.angle = [0.0, 0.0, 0.0]
        self.rate = [0.0, 0.0, 0.0]
        self.acc = [0.0, 0.0, 0.0]
        self._initialised = False

    def reset(self) -> None:
        self._initialised = False

    def update(self, roll: float, pitch: float, yaw: float,
               start: tuple[float, float, float] | None = None) -> None:
        """Take this period's commands; set ``angle``, ``rate``, ``acc`` for this period.

        The first call after ``reset`` starts the filter at rest at ``start`` (the vehicle's
        current attitude, so the reference moves smoothly from where the vehicle is) or,
        without it, at the commands themselves.
        """
        if not self._initialised:
            self._x = list(start) if start is not None else [roll, pitch, yaw]
            self._v = [0.0, 0.0, 0.0]
            self._initialised = True
        yaw = self._x[2] + wrap_pi(yaw - self._x[2])
        (a00, a01), (a10, a11) = self._a
        b0, b1 = self._b
        inv_dt = 1.0 / self._dt
        for i, u in enumerate((roll, pitch, yaw)):
            x, v = self._x[i], self._v[i]
            v_next = a10 * x + a11 * v + b1 * u
            self.angle[i], self.rate[i], self.acc[i] = x, v, (v_next - v) * inv_dt
            self._x[i] = a00 * x + a01 * v + b0 * u
            self._v[i] = v_next
