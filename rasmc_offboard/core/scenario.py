"""Scenario files: what is flown, on which plant, and what goes wrong when.

A scenario (``config/scenarios/*.yaml``) names a trajectory, the plant, the duration, the
phases the metrics are reported over, and timed events: the paper's disturbances ``d_i``
and actuator faults ``U = beta U_a + f`` (paper Eq. 19-20), per-motor faults and wind for
the F450 plant, and link / pilot events for the SITL bridge. Scenario time 0 is the start
of the trajectory (in SITL: when the vehicle first enters OFFBOARD).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from rasmc_offboard.core import config
from rasmc_offboard.core.config import bounds

Vec3 = tuple[float, float, float]
Axis = Literal["x", "y", "z", "roll", "pitch", "yaw"]
Input = Literal["thrust", "roll", "pitch", "yaw"]
ALL_AXES: tuple[Axis, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
ALL_INPUTS: tuple[Input, ...] = ("thrust", "roll", "pitch", "yaw")
# The shipped plants (``sim_bridge/plant.py`` builds them): what ``--plant`` and a scenario's ``plant`` may name.
PlantKind = Literal["paper", "f450", "rotorpy"]
PLANT_KINDS: tuple[PlantKind, ...] = ("paper", "f450", "rotorpy")
DEFAULT_PROFILE: dict[PlantKind, str] = {"paper": "paper", "f450": "f450", "rotorpy": "rotorpy_hummingbird"}


@dataclass(frozen=True)
class Signal:
    """``offset + amplitude * sin(2 pi frequency_hz t + phase_rad)``; the paper's sin(3 pi t) is 1.5 Hz."""

    offset: float = 0.0
    amplitude: float = 0.0
    frequency_hz: float = field(default=0.0, metadata=bounds(ge=0.0))
    phase_rad: float = 0.0

    def at(self, t: float) -> float:
        return self.offset + self.amplitude * math.sin(2.0 * math.pi * self.frequency_hz * t + self.phase_rad)


@dataclass(frozen=True)
class Window:
    start_s: float = field(metadata=bounds(ge=0.0))
    end_s: float | None = None

    def active(self, t: float) -> bool:
        return t >= self.start_s and (self.end_s is None or t < self.end_s)

    def check(self) -> list[tuple[str, str]]:
        if self.end_s is not None and self.end_s <= self.start_s:
            return [("end_s", "must be after start_s")]
        return []


@dataclass(frozen=True)
class Disturbance(Window):
    """The paper's d_i: an acceleration (m/s^2 or rad/s^2) added to the chosen axes."""

    signal: Signal = field(default_factory=Signal)
    axes: tuple[Axis, ...] = ALL_AXES


@dataclass(frozen=True)
class ActuatorFault(Window):
    """Paper Eq. 19 on the commanded inputs: ``U_r = effectiveness * U_r^a + bias(t)``."""

    effectiveness: float = field(default=1.0, metadata=bounds(gt=0.0, le=1.0))
    bias: Signal = field(default_factory=Signal)
    inputs: tuple[Input, ...] = ALL_INPUTS


@dataclass(frozen=True)
class MotorFault(Window):
    """One rotor of a quad X, by PX4 numbering 1-4 (front-right, rear-left, front-left, rear-right): loss of
    effectiveness (its thrust and yaw reaction scaled), thrust bias, stuck at its speed, or off. Each plant
    with rotors maps the number to its own rotor by position (``docs/plants.md``)."""

    motor: int = field(default=1, metadata=bounds(ge=1, le=4))
    kind: Literal["loss", "bias", "stuck", "off"] = "loss"
    effectiveness: float = field(default=1.0, metadata=bounds(ge=0.0, le=1.0))
    bias_n: float = 0.0


@dataclass(frozen=True)
class Gust:
    """A 1-cosine gust (the shape of MIL-F-8785C's discrete gust) adding ``peak_mps`` at its middle."""

    start_s: float = field(metadata=bounds(ge=0.0))
    duration_s: float = field(metadata=bounds(gt=0.0))
    peak_mps: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Wind:
    """Wind velocity in the inertial frame (ENU, m/s): the air the vehicle flies in. Each plant's own
    aerodynamics acts on the air-relative velocity (F450: its drag; rotorpy: its drag and rotor aerodynamics);
    the paper plant has no air model and ignores it."""

    steady_mps: Vec3 = (0.0, 0.0, 0.0)
    gusts: list[Gust] = field(default_factory=list)
    turbulence_std_mps: float = field(default=0.0, metadata=bounds(ge=0.0))
    turbulence_time_constant_s: float = field(default=1.0, metadata=bounds(gt=0.0))


@dataclass(frozen=True)
class Waypoint:
    t_s: float = field(metadata=bounds(ge=0.0))
    position_m: Vec3 = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class Trajectory:
    """The reference. ``center_m`` is the centre (circle, helix, figure-eight) or the hover point.

    helix: ``center + (r cos wt, r sin wt, climb t)`` (paper Sec. 4: r 3, w 1, centre z 2, climb 0.5).
    circle: the helix without climb. figure_eight: ``(r sin wt, r/2 sin 2wt)``. step: hover at
    ``center`` then at ``center + step_m`` from ``step_time_s``. waypoints: minimum-jerk segments.
    """

    kind: Literal["helix", "circle", "hover", "step", "figure_eight", "waypoints"]
    center_m: Vec3 = (0.0, 0.0, 0.0)
    radius_m: float = field(default=1.0, metadata=bounds(ge=0.0))
    omega_rad_s: float = 1.0
    climb_mps: float = 0.0
    yaw_rad: float = 0.0
    step_m: Vec3 = (0.0, 0.0, 0.0)
    step_time_s: float = field(default=1.0, metadata=bounds(ge=0.0))
    waypoints: list[Waypoint] = field(default_factory=list)

    def check(self) -> list[tuple[str, str]]:
        if self.kind != "waypoints":
            return []
        if len(self.waypoints) < 2:
            return [("waypoints", "needs at least two waypoints")]
        times = [w.t_s for w in self.waypoints]
        if any(b <= a for a, b in itertools.pairwise(times)):
            return [("waypoints", "t_s must increase strictly from one waypoint to the next")]
        return []


@dataclass(frozen=True)
class Phase:
    name: str
    start_s: float = field(metadata=bounds(ge=0.0))
    end_s: float = field(metadata=bounds(gt=0.0))

    def check(self) -> list[tuple[str, str]]:
        return [("end_s", "must be after start_s")] if self.end_s <= self.start_s else []


@dataclass(frozen=True)
class Initial:
    """Where the vehicle starts, at rest (the paper does not say: we start at the origin)."""

    position_m: Vec3 = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class PilotSwitch:
    """The pilot flips the RC mode switch (bridge): leaves OFFBOARD for ``mode`` at ``t_s``."""

    t_s: float = field(metadata=bounds(ge=0.0))
    mode: Literal["POSCTL", "ALTCTL", "AUTO.LOITER", "AUTO.LAND", "STABILIZED", "MANUAL"] = "POSCTL"


@dataclass(frozen=True)
class Link:
    """Link faults the bridge applies to its telemetry towards the node."""

    telemetry_dropouts: list[Window] = field(default_factory=list)
    latency_ms: float = field(default=0.0, metadata=bounds(ge=0.0))
    jitter_ms: float = field(default=0.0, metadata=bounds(ge=0.0))
    packet_loss: float = field(default=0.0, metadata=bounds(ge=0.0, lt=1.0))


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float = field(metadata=bounds(gt=0.0))
    trajectory: Trajectory
    plant: PlantKind = "paper"
    description: str = ""
    initial: Initial = field(default_factory=Initial)
    phases: list[Phase] = field(default_factory=list)
    disturbances: list[Disturbance] = field(default_factory=list)
    actuator_faults: list[ActuatorFault] = field(default_factory=list)
    motor_faults: list[MotorFault] = field(default_factory=list)
    wind: Wind = field(default_factory=Wind)
    sensor_noise: bool = False
    link: Link = field(default_factory=Link)
    pilot_switch: PilotSwitch | None = None
    seed: int = 0

    def check(self) -> list[tuple[str, str]]:
        problems = []
        for i, phase in enumerate(self.phases):
            if phase.end_s > self.duration_s + 1e-9:
                problems.append((f"phases[{i}].end_s", f"is past duration_s ({self.duration_s:g})"))
        names = [p.name for p in self.phases]
        if len(set(names)) != len(names):
            problems.append(("phases", "phase names must be unique"))
        return problems

    def first_event_s(self) -> float:
        """When the first disturbance or fault starts (the end of the transient window)."""
        starts = [e.start_s for e in (*self.disturbances, *self.actuator_faults, *self.motor_faults)]
        starts += [g.start_s for g in self.wind.gusts]
        return min(starts, default=self.duration_s)


SCENARIO_DIR = config.shipped_config_dir() / "scenarios"


def resolve_scenario_path(name_or_path: str) -> Path:
    """A shipped scenario name (``paper_helix``) or a path to a YAML file."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.is_file():
        return path
    return SCENARIO_DIR / f"{name_or_path}.yaml"


def shipped_scenarios() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def load_scenario(name_or_path: str) -> Scenario:
    path = resolve_scenario_path(name_or_path)
    if not path.exists() and path.parent == SCENARIO_DIR:
        raise config.ConfigError(str(path), [config.ConfigProblem(
            "", f"no such scenario '{name_or_path}'; shipped: {', '.join(shipped_scenarios())}")])
    return config.load(Scenario, path)
