"""The vehicle profile: what the companion computer believes about the aircraft.

One YAML file (``config/paper.yaml``, ``config/f450.yaml``) holds the nominal vehicle
model the controllers are built on, the loop rates, the safety limits, every controller's
gains, and, for simulation, the true plant parameters (``plant.paper`` / ``plant.f450``).
The plant sections are plain data here so that one schema validates the whole file; only
``sim_bridge`` acts on them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from rasmc_offboard.core import config
from rasmc_offboard.core.config import bounds, resolve_profile_path
from rasmc_offboard.core.controllers.adrc import AdrcGains
from rasmc_offboard.core.controllers.ftrasmc import FtRasmcGains
from rasmc_offboard.core.controllers.lqr import LqrGains
from rasmc_offboard.core.controllers.pid import PidGains
from rasmc_offboard.core.controllers.rasmc import RasmcGains
from rasmc_offboard.core.plant_params import F450Params, PaperPlantParams, RotorpyParams
from rasmc_offboard.core.safety import SafetyConfig

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Vehicle:
    """Nominal rigid-body model (paper Eq. 20 symbols in brackets)."""

    mass_kg: float = field(metadata=bounds(gt=0.0))  # m
    inertia_kgm2: Vec3 = field(metadata=bounds(gt=0.0))  # Ixx, Iyy, Izz
    drag_translational_ns_m: Vec3 = field(metadata=bounds(ge=0.0))  # kx, ky, kz
    drag_rotational_nms_rad: Vec3 = field(metadata=bounds(ge=0.0))  # k1, k2, k3
    gravity_mps2: float = field(default=9.81, metadata=bounds(gt=0.0))  # g
    hover_thrust_normalised: float = field(default=0.5, metadata=bounds(gt=0.0, lt=1.0))
    # Quad-X geometry for the motor-fault estimate (ftrasmc); absent on the paper's model, which has no motors.
    arm_length_m: float | None = field(default=None, metadata=bounds(gt=0.0))
    rotor_torque_ratio_m: float | None = field(default=None, metadata=bounds(gt=0.0))  # yaw torque / thrust


@dataclass(frozen=True)
class Loops:
    """Loop rates (paper Sec. 4.2: 50 Hz position, 200 Hz attitude) and the physics step."""

    position_hz: float = field(default=50.0, metadata=bounds(gt=0.0, le=1000.0))
    attitude_hz: float = field(default=200.0, metadata=bounds(gt=0.0, le=2000.0))
    physics_dt_s: float = field(default=0.001, metadata=bounds(gt=0.0, le=0.01))

    def check(self) -> list[tuple[str, str]]:
        problems = []
        if self.attitude_hz < self.position_hz:
            problems.append(("attitude_hz", "must be at least position_hz (the inner loop is the fast one)"))
        for name, hz in (("position_hz", self.position_hz), ("attitude_hz", self.attitude_hz)):
            ratio = 1.0 / (hz * self.physics_dt_s)
            if abs(ratio - round(ratio)) > 1e-6:
                problems.append((name, f"its period must be a whole number of physics steps "
                                       f"({self.physics_dt_s:g} s); got {ratio:.3f} steps"))
        return problems


@dataclass(frozen=True)
class Limits:
    """What any controller may command; the same for all four (a fair comparison)."""

    tilt_max_rad: float = field(default=0.6, metadata=bounds(gt=0.0, lt=1.5))
    thrust_min_n: float = field(default=0.0, metadata=bounds(ge=0.0))
    thrust_max_n: float = field(default=30.0, metadata=bounds(gt=0.0))
    torque_max_nm: Vec3 = field(default=(10.0, 10.0, 10.0), metadata=bounds(gt=0.0))
    vertical_accel_min_mps2: float = field(default=1.0, metadata=bounds(gt=0.0))

    def check(self) -> list[tuple[str, str]]:
        if self.thrust_min_n >= self.thrust_max_n:
            return [("thrust_min_n", "must be below thrust_max_n")]
        return []


@dataclass(frozen=True)
class CommandFilter:
    """Second-order filter giving the attitude loop phi_d, phi_d', phi_d'' (the paper is silent)."""

    natural_frequency_rad_s: float = field(default=40.0, metadata=bounds(gt=0.0))
    damping: float = field(default=1.0, metadata=bounds(gt=0.0))


@dataclass(frozen=True)
class Controllers:
    rasmc: RasmcGains = field(default_factory=RasmcGains)
    ftrasmc: FtRasmcGains = field(default_factory=FtRasmcGains)
    adrc: AdrcGains = field(default_factory=AdrcGains)
    lqr: LqrGains = field(default_factory=LqrGains)
    pid: PidGains = field(default_factory=PidGains)


@dataclass(frozen=True)
class Plants:
    """True plant parameters for simulation; ``paper`` defaults to the nominal vehicle."""

    paper: PaperPlantParams | None = None
    f450: F450Params | None = None
    rotorpy: RotorpyParams | None = None


@dataclass(frozen=True)
class NodeConfig:
    """How the offboard node talks to the autopilot."""

    target_system: int = field(default=1, metadata=bounds(ge=1, le=255))
    target_component: int = field(default=1, metadata=bounds(ge=0, le=255))
    source_system: int = field(default=1, metadata=bounds(ge=1, le=255))
    source_component: int = field(default=191, metadata=bounds(ge=1, le=255))  # MAV_COMP_ID_ONBOARD_COMPUTER
    signing_key_file: str | None = None
    takeoff_altitude_m: float = field(default=2.0, metadata=bounds(gt=0.0))  # --auto only
    connect_timeout_s: float = field(default=30.0, metadata=bounds(gt=0.0))
    # attitude setpoints: the position loop acts on the state predicted over part of the autopilot's attitude
    # response (onboard/delay_predictor.py). Off by default: on the real autopilots it helped FT-RASMC on
    # ArduCopter, cost LQR there and rang once on PX4 SIH
    # (docs/behind-the-autopilot.md, "Predicting over the autopilot's response")
    attitude_prediction: bool = False
    # attitude and rate setpoints: the reference's horizontal acceleration (the controllers' feed-forward) is
    # taken the identified attitude response ahead, so that it arrives when the reference needs it
    # (ControlTick._led). "auto": where it was measured to help, PX4 (control_tick.FEEDFORWARD_LEAD_AUTO); true, false
    feedforward_lead: Literal["auto", True, False] = "auto"


@dataclass(frozen=True)
class Profile:
    name: str
    vehicle: Vehicle
    loops: Loops = field(default_factory=Loops)
    limits: Limits = field(default_factory=Limits)
    command_filter: CommandFilter = field(default_factory=CommandFilter)
    controllers: Controllers = field(default_factory=Controllers)
    plant: Plants = field(default_factory=Plants)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    node: NodeConfig = field(default_factory=NodeConfig)
    description: str = ""

    def check(self) -> list[tuple[str, str]]:
        weight = self.vehicle.mass_kg * self.vehicle.gravity_mps2
        if self.limits.thrust_max_n <= weight:
            return [("limits.thrust_max_n", f"must exceed the vehicle's weight ({weight:.2f} N) or it cannot hover")]
        return []


CONFIG_DIR = config.shipped_config_dir()


def _merged(base: Any, override: Any) -> Any:
    if isinstance(base, dict) and isinstance(override, dict):
        out = dict(base)
        for key, value in override.items():
            out[key] = _merged(base.get(key), value) if key in base else value
        return out
    return override


def profile_data(path: Path, seen: tuple[Path, ...] = ()) -> Any:
    """The YAML mapping of a profile, with ``base: NAME`` resolved by a deep merge (lists replace)."""
    data = config.read_yaml(path)
    if not isinstance(data, dict) or "base" not in data:
        return data
    base_name = data.pop("base")
    if not isinstance(base_name, str):
        problem = config.ConfigProblem("base", f"expected a profile name, got {base_name!r}")
        raise config.ConfigError(str(path), [problem])
    base_path = resolve_profile_path(base_name)
    if not base_path.is_absolute() and not base_path.exists():
        base_path = path.parent / base_path
    if base_path.resolve() in seen:
        raise config.ConfigError(str(path), [config.ConfigProblem("base", f"'{base_name}' includes itself")])
    if not base_path.exists():
        raise config.ConfigError(str(path), [config.ConfigProblem("base", f"no such profile '{base_name}'")])
    return _merged(profile_data(base_path, (*seen, path.resolve())), data)


def load_profile(name_or_path: str) -> Profile:
    """Load a shipped profile by name or a YAML file; ``base: paper`` inherits and overrides."""
    path = resolve_profile_path(name_or_path)
    return config.build(Profile, profile_data(path), str(path))
