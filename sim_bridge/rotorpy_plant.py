"""rotorpy's ``Multirotor`` behind the ``Plant`` protocol: a third-party plant, as anyone would plug one in.

rotorpy (https://github.com/spencerfolk/rotorpy, extra ``rotorpy``) brings its own airframes, rotor
dynamics (first-order motor lag), aerodynamics (parasitic drag, rotor drag, induced inflow, translational
lift) and integrator (``scipy.integrate.solve_ivp``, RK45). What this adapter maps (``docs/plants.md``):

- **Frames**: rotorpy's world is z up and its body is x forward, z up (FLU), quaternions scipy-style
  ``[x, y, z, w]`` body to world; taken as our ENU / FLU as they are (no sign changes; the tests check it).
- **Input**: ``U`` (after the scenario's Eq. 19 actuator faults) goes through our quad-X ``Mixer`` (the F450's
  saturation policy) to four rotor thrusts, then to ``cmd_motor_speeds`` ``sqrt(F / k_eta)``. rotorpy's
  rotors are matched to PX4's numbering by their position and spin (``px4_order``), not by index.
- **Wind**: the scenario's air (``sim_bridge/wind.py``) is handed to rotorpy through its own wind-profile
  interface (``update(t, position)``, what ``rotorpy.simulate`` calls), or any rotorpy wind profile is
  given instead (``wind=``); rotorpy's aerodynamics turns the air-relative velocity into forces.
- **Rotor faults**: a ``MotorFault`` scales (or offsets) that rotor's thrust ``k_eta w^2`` and its yaw
  reaction in rotorpy's body wrench (``_FaultedMultirotor``); ``stuck`` holds its speed command, ``off``
  commands it to stop. rotorpy's rotor aerodynamics is left as it is.
- The wind is held over each ``advance`` (one attitude period), as the command is.
"""

from __future__ import annotations

import importlib
import math
from typing import Any

import numpy as np

from rasmc_offboard.core.frames import euler_from_quat
from rasmc_offboard.core.plant_params import RotorpyParams
from rasmc_offboard.core.scenario import Scenario, Wind
from rasmc_offboard.core.types import ControlInput, VehicleState
from sim_bridge.mixer import X_LAYOUT, Mixer
from sim_bridge.perturbations import Perturbations, motor_effects
from sim_bridge.plant import PlantConfigError
from sim_bridge.white_noise import WhiteNoise
from sim_bridge.wind import WindField

MISSING = "the rotorpy plant needs rotorpy: pip install 'rasmc-offboard[rotorpy]'"
AXES = ("x", "y", "z", "phi", "theta", "psi")
AERO_KEYS = ("c_Dx", "c_Dy", "c_Dz", "k_d", "k_z", "k_h", "k_flap")


def _rotorpy(module: str) -> Any:
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise PlantConfigError(MISSING) from exc


def airframe_params(params: RotorpyParams) -> dict[str, Any]:
    """rotorpy's ``quad_params`` for the airframe, with the profile's scales applied (a copy)."""
    try:
        base = importlib.import_module(f"rotorpy.vehicles.{params.airframe}_params").quad_params
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.split(".")[0] == "rotorpy" and "." in exc.name:
            raise PlantConfigError(f"rotorpy has no airframe '{params.airframe}' (rotorpy.vehicles."
                                   f"{params.airframe}_params); try hummingbird or px4_sihsim_quadx") from exc
        raise PlantConfigError(MISSING) from exc
    q = dict(base)
    if q["num_rotors"] != 4:
        raise PlantConfigError(f"rotorpy airframe '{params.airframe}' has {q['num_rotors']} rotors; a quad X has 4")
    q["mass"] = base["mass"] * params.mass_scale
    for key, scale in zip(("Ixx", "Iyy", "Izz"), params.inertia_scale, strict=True):
        q[key] = base[key] * scale
    for key in AERO_KEYS:
        q[key] = base.get(key, 0.0) * params.aero_scale
    q["motor_noise_std"] = 0.0
    return q


def px4_order(quad: dict[str, Any]) -> list[int]:
    """rotorpy's rotor index for each PX4 motor 1-4, matched by the rotor's quadrant and spin.

    PX4 motor i sits at ``(sx, sy)`` and spins ``spin`` (+1 CCW from above: it reacts a negative yaw
    torque on the body); rotorpy's ``rotor_directions`` is the sign of each rotor's yaw torque."""
    positions = list(quad["rotor_pos"].values())
    order = []
    for sx, sy, spin in X_LAYOUT:
        hits = [i for i, r in enumerate(positions) if np.sign(r[0]) == sx and np.sign(r[1]) == sy
                and np.sign(quad["rotor_directions"][i]) == -spin]
        if len(hits) != 1:
            raise PlantConfigError("the rotorpy airframe is not a quad X with PX4's spin pattern "
                                   "(front-right and rear-left CCW, front-left and rear-right CW)")
        order.append(hits[0])
    return order


def hover_speed(quad: dict[str, Any], gravity: float) -> float:
    return math.sqrt(quad["mass"] * gravity / (4.0 * quad["k_eta"]))


def linear_drag(quad: dict[str, Any], gravity: float) -> tuple[float, float, float, float, float, float]:
    """rotorpy's aerodynamics at hover as paper Eq. 20's linear coefficients ``kx, ky, kz, k1, k2, k3``.

    Rotor drag ``H = -w k_d v`` (in-plane) and induced inflow ``-w k_z v`` (axial), summed over the four
    rotors at hover speed; for rotation, the same forces at the rotors' in-plane speed ``w x r``: roll and
    pitch feel ``k_z w y^2`` per rotor, yaw ``k_d w (x^2 + y^2)``. Parasitic drag is quadratic (zero slope
    at rest) and is left out."""
    w = hover_speed(quad, gravity)
    r = np.asarray(list(quad["rotor_pos"].values()))
    kd, kz = quad.get("k_d", 0.0), quad.get("k_z", 0.0)
    return (4.0 * w * kd, 4.0 * w * kd, 4.0 * w * kz, float(w * kz * (r[:, 1] ** 2).sum()),
            float(w * kz * (r[:, 0] ** 2).sum()), float(w * kd * (r[:, 0] ** 2 + r[:, 1] ** 2).sum()))


class ScenarioWind:
    """The scenario's air as a rotorpy wind profile (``update(t, position)``, rotorpy's WindTemplate)."""

    def __init__(self, wind: Wind, dt: float, perturbations: Perturbations, rng: np.random.Generator) -> None:
        self._field = WindField(wind, dt, rng)
        self._dt = dt
        self._perturbations = perturbations
        self._steps = 0

    def reset(self, rng: np.random.Generator) -> None:
        self._field.reset(rng)
        self._steps = 0

    def update(self, t: float, position: np.ndarray) -> np.ndarray:
        """The wind for the physics step starting at ``t`` (every step up to ``t`` is taken in order)."""
        origin = self._perturbations.origin_s
        out = (0.0, 0.0, 0.0)
        while self._steps * self._dt <= t + 1e-9:
            ts = None if origin is None else self._steps * self._dt - origin
            out = self._field.step(ts)
            self._steps += 1
        return np.asarray(out)


def _faulted_multirotor(multirotor: type) -> type:
    """rotorpy's ``Multirotor`` with per-rotor thrust scale and offset applied to its body wrench."""

    class _FaultedMultirotor(multirotor):  # type: ignore[misc, valid-type]
        thrust_scale = np.ones(4)
        thrust_offset = np.zeros(4)

        def compute_body_wrench(self, body_rates: np.ndarray, rotor_speeds: np.ndarray,
                                body_airspeed_vector: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            force, moment = super().compute_body_wrench(body_rates, rotor_speeds, body_airspeed_vector)
            if not (self.thrust_scale != 1.0).any() and not self.thrust_offset.any():
                return force, moment
            thrust = self.k_eta * rotor_speeds**2
            change = np.maximum(self.thrust_scale * thrust + self.thrust_offset, 0.0) - thrust
            r = self.rotor_geometry
            force = force + np.array([0.0, 0.0, change.sum()])
            ratio = self.k_m / self.k_eta
            moment = moment + np.array([(r[:, 1] * change).sum(), -(r[:, 0] * change).sum(),
                                        (self.rotor_dir * ratio * change).sum()])
            return force, moment

    return _FaultedMultirotor


class RotorpyPlant:
    """The ``Plant`` protocol over ``rotorpy.vehicles.multirotor.Multirotor`` (module docstring)."""

    kind = "rotorpy"

    def __init__(self, params: RotorpyParams, dt: float, scenario: Scenario | None = None, *,
                 noise: bool = False, seed: int = 0, wind: Any = None) -> None:
        multirotor = _rotorpy("rotorpy.vehicles.multirotor")
        self.params = params
        self.dt = dt
        self.quad = airframe_params(params)
        self.order = px4_order(self.quad)
        self.vehicle = _faulted_multirotor(multirotor.Multirotor)(self.quad, control_abstraction="cmd_motor_speeds",
                                                                  aero=params.aero)
        self.vehicle.thrust_scale, self.vehicle.thrust_offset = np.ones(4), np.zeros(4)
        q, k_eta = self.quad, self.quad["k_eta"]
        arm = float(np.hypot(*np.asarray(q["rotor_pos"]["r1"])[:2]))
        self.mixer = Mixer(arm, q["k_m"] / k_eta, k_eta * q["rotor_speed_min"] ** 2, k_eta * q["rotor_speed_max"] ** 2)
        self.perturbations = Perturbations(scenario)
        self._motor_faults = list(scenario.motor_faults) if scenario else []
        self.noise = params.sensor_noise if noise else None
        n = self.noise
        self._noise_sigma = (np.repeat([n.position_m, n.velocity_mps, n.attitude_rad, n.rate_rad_s], 3)
                             if n is not None else None)
        self.seed = seed
        self._scenario_wind = ScenarioWind(scenario.wind if scenario else Wind(), dt, self.perturbations,
                                           np.random.default_rng(0))  # reseeded in reset
        self.wind = wind if wind is not None else self._scenario_wind
        self._drag = linear_drag(self.quad, params.gravity_mps2)
        self.reset()

    def reset(self, position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        """At rest, level, heading ``yaw``, rotors at hover speed; generators reseeded (a reset repeats its run)."""
        noise_seq, wind_seq = np.random.SeedSequence(self.seed).spawn(2)
        self._noise = WhiteNoise(self._noise_sigma, np.random.default_rng(noise_seq)) \
            if self._noise_sigma is not None else None
        self._scenario_wind.reset(np.random.default_rng(wind_seq))
        hover = hover_speed(self.quad, self.params.gravity_mps2)
        self.t = 0.0
        self._steps = 0
        self.state = {"x": np.asarray(position, dtype=float), "v": np.zeros(3),
                      "q": np.array([0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)]), "w": np.zeros(3),
                      "wind": np.zeros(3), "rotor_speeds": np.full(4, hover)}
        self._stuck: dict[int, float] = {}
        self._lumped_max = np.zeros(6)

    def thrust_max_n(self) -> float:
        return 4.0 * self.mixer.thrust_max_n

    def rest_on_ground(self, ground_z: float) -> None:
        yaw = self.true_state().psi
        s = self.state
        s["x"][2] = ground_z
        s["v"] = np.zeros(3)
        s["q"] = np.array([0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)])
        s["w"] = np.zeros(3)

    def quaternion(self) -> tuple[float, float, float, float]:
        """True attitude ``(w, x, y, z)``, body FLU to inertial ENU."""
        x, y, z, w = self.state["q"].tolist()
        return (w, x, y, z)

    def rotor_speeds(self) -> tuple[float, float, float, float]:
        """True rotor speeds (rad/s), PX4 motor order."""
        speeds = self.state["rotor_speeds"]
        return tuple(float(speeds[i]) for i in self.order)  # type: ignore[return-value]

    def true_state(self) -> VehicleState:
        s = self.state
        return VehicleState(*s["x"].tolist(), *s["v"].tolist(), *euler_from_quat(self.quaternion()), *s["w"].tolist())

    def measured_state(self) -> VehicleState:
        truth = self.true_state()
        return truth if self._noise is None else self._noise.added_to(truth.as_tuple())

    def _apply_motor_faults(self, commands: np.ndarray) -> np.ndarray:
        """Set the faulted rotors' thrust scale and offset in the vehicle; return the speed commands they get."""
        origin = self.perturbations.origin_s
        effects = motor_effects(self._motor_faults, None if origin is None else self.t - origin)
        for motor, (scale, offset, gain, lag) in enumerate(effects):
            i = self.order[motor]
            self.vehicle.thrust_scale[i], self.vehicle.thrust_offset[i] = scale, offset
            if not lag:  # stuck: the speed it had when the fault began
                commands[i] = self._stuck.setdefault(i, float(self.state["rotor_speeds"][i]))
            else:
                self._stuck.pop(i, None)
                commands[i] *= gain
        return commands

    def advance(self, u: ControlInput, steps: int = 1) -> None:
        """Hold ``u`` for ``steps`` physics steps: one rotorpy ``step`` over the whole interval."""
        applied = ControlInput(*self.perturbations.inputs(self.t, u.as_tuple()))
        thrusts = self.mixer.allocate(applied)
        commands = np.zeros(4)
        for motor, f in enumerate(thrusts):
            commands[self.order[motor]] = math.sqrt(f / self.quad["k_eta"]) if f > 0.0 else 0.0
        commands = self._apply_motor_faults(commands)
        self.state["wind"] = np.asarray(self.wind.update(self.t, self.state["x"]), dtype=float)
        self._record_lumped(applied, commands)
        self.state = self.vehicle.step(self.state, {"cmd_motor_speeds": commands}, steps * self.dt)
        self._steps += steps
        self.t = self._steps * self.dt

    def _record_lumped(self, u: ControlInput, commands: np.ndarray) -> None:
        """The largest lumped disturbance so far: rotorpy's acceleration now minus paper Eq. 20's for ``u``."""
        accel = self.vehicle.statedot(self.state, {"cmd_motor_speeds": commands}, self.dt)
        v, w = self.state["v"], self.state["w"]
        qw, qx, qy, qz = self.quaternion()
        m, g = self.quad["mass"], self.params.gravity_mps2
        inertia = (self.quad["Ixx"], self.quad["Iyy"], self.quad["Izz"])
        kx, ky, kz, k1, k2, k3 = self._drag
        a = u.thrust_n / m
        model = (2.0 * (qx * qz + qw * qy) * a - kx / m * v[0], 2.0 * (qy * qz - qw * qx) * a - ky / m * v[1],
                 (qw * qw - qx * qx - qy * qy + qz * qz) * a - g - kz / m * v[2],
                 ((inertia[1] - inertia[2]) * w[1] * w[2] + u.roll_nm - k1 * w[0]) / inertia[0],
                 ((inertia[2] - inertia[0]) * w[0] * w[2] + u.pitch_nm - k2 * w[1]) / inertia[1],
                 ((inertia[0] - inertia[1]) * w[0] * w[1] + u.yaw_nm - k3 * w[2]) / inertia[2])
        true = (*accel["vdot"], *accel["wdot"])
        self._lumped_max = np.maximum(self._lumped_max, np.abs(np.subtract(true, model)))

    def applied_input(self) -> ControlInput:
        """``U`` the rotors' thrust produces now (rotor speeds, faults), without rotorpy's aerodynamic terms."""
        speeds = self.state["rotor_speeds"]
        v = self.vehicle
        thrusts = [max(0.0, v.thrust_scale[i] * self.quad["k_eta"] * speeds[i] ** 2 + v.thrust_offset[i])
                   for i in self.order]
        return self.mixer.wrench(tuple(thrusts))  # type: ignore[arg-type]

    def truth(self) -> dict[str, float]:
        """rotorpy's aerodynamics at hover as linear drag (``linear_drag``) and, as ``sigma_*``, the largest
        lumped disturbance seen at the start of each ``advance``."""
        out = dict(zip(("kx", "ky", "kz", "k1", "k2", "k3"), self._drag, strict=True))
        out.update({f"sigma_{a}": v for a, v in zip(AXES, self._lumped_max.tolist(), strict=True)})
        return out
