"""The one plant interface, and the registry that builds a plant from a profile and a scenario.

Who calls what: the offline runner (``lab/offline.py``, and through it experiments and campaigns) and
the SITL bridge (``sim_bridge/bridge.py``) hold a ``Plant``; each control period they read
``measured_state`` (and ``true_state`` for the record), compute ``U``, and call ``advance``. A plant
is built by ``make_plant(kind, profile, scenario)`` from the registry below, or handed to
``run_offline(..., plant=obj)`` ready made. ``docs/plants.md`` says how to plug in a new one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from rasmc_offboard.core.config import InputError
from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.scenario import PLANT_KINDS, Scenario
from rasmc_offboard.core.types import ControlInput, VehicleState
from sim_bridge.perturbations import Perturbations


class Plant(Protocol):
    """A simulated quadrotor, in the controllers' frames: inertial ENU (z up, m, m/s), body FLU, ZYX Euler
    angles (rad), body rates (rad/s).

    Input: the paper's ``U = [U1, U2, U3, U4]`` (``ControlInput``: collective thrust N along body +z,
    body torques N m about FLU x, y, z). What the plant does with ``U`` is its own business: the paper
    plant applies it directly (Eq. 20), the F450 and rotorpy allocate it to four rotors with limits and
    lag. The scenario's events are plant-neutral (``core/scenario.py``): ``actuator_faults`` act on ``U``
    (paper Eq. 19), ``motor_faults`` on a rotor by PX4 number, ``wind`` is the inertial air velocity,
    ``disturbances`` are accelerations, ``sensor_noise`` switches on the profile's noise; each plant maps
    what its physics has (``Perturbations`` reads the timeline for all of them) and refuses, with a
    ``PlantConfigError``, what it cannot. An optional ``kind`` attribute names the plant in flight records.
    """

    dt: float
    """The physics step (s): ``advance`` moves time in whole steps of it."""
    t: float
    """Plant time (s), 0 at ``reset``."""
    perturbations: Perturbations
    """The scenario's timeline; the bridge sets ``perturbations.origin_s`` when OFFBOARD begins."""

    def reset(self, position: tuple[float, float, float], yaw: float) -> None:
        """At rest at ``position`` (ENU, m), level, heading ``yaw`` (rad, ENU); time back to 0, generators
        reseeded, so a reset plant repeats its run exactly."""

    def rest_on_ground(self, ground_z: float) -> None:
        """A step ended below the ground while the vehicle was on it: back on the ground, level, still,
        heading kept. Unlike ``reset``, rotors, actuator lag, time and generators run on, so thrust that
        ramps up over several steps (PX4's takeoff) lifts off once it suffices."""

    def advance(self, u: ControlInput, steps: int = 1) -> None:
        """Integrate ``steps`` physics steps with ``u`` held (zero-order hold); called once per attitude period."""

    def true_state(self) -> VehicleState:
        """The true state now (for the record, metrics and the crash checks)."""

    def measured_state(self) -> VehicleState:
        """The state estimate a controller gets: the true state plus the configured sensor noise."""

    def applied_input(self) -> ControlInput:
        """``U`` as it really acted on the body in the last step (after faults, limits, lag)."""

    def truth(self) -> dict[str, float]:
        """True values of what RASMC estimates: drag coefficients, and the largest lumped
        disturbance seen so far per axis (the bound ``sigma`` of paper Assumption 1)."""

    def thrust_max_n(self) -> float:
        """The largest collective thrust the plant can produce (N; for normalised thrust)."""


class PlantConfigError(InputError):
    """A plant cannot be built from this profile and scenario; the message says why."""


PlantFactory = Callable[[Profile, "Scenario | None", bool, int], Plant]
"""Builds a plant: ``(profile, scenario, noise, seed) -> Plant``."""

_REGISTRY: dict[str, PlantFactory] = {}


def register_plant(kind: str, factory: PlantFactory) -> None:
    """Make ``make_plant(kind, ...)`` build plants with ``factory`` (in this process: a campaign's worker
    processes import the module that registers it, so register at import time of a module they import)."""
    _REGISTRY[kind] = factory


def plant_kinds() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def make_plant(kind: str, profile: Profile, scenario: Scenario | None = None, *, noise: bool | None = None,
               seed: int | None = None) -> Plant:
    """The registered plant ``kind`` (shipped: paper, f450, rotorpy). Sensor noise is on when the scenario asks."""
    if kind not in _REGISTRY:
        raise PlantConfigError(f"unknown plant '{kind}'; expected {', '.join(_REGISTRY)}")
    use_noise = scenario.sensor_noise if noise is None and scenario is not None else bool(noise)
    rng_seed = seed if seed is not None else (scenario.seed if scenario else 0)
    return _REGISTRY[kind](profile, scenario, use_noise, rng_seed)


def _paper(profile: Profile, scenario: Scenario | None, noise: bool, seed: int) -> Plant:
    from sim_bridge.paper_plant import PaperPlant, paper_params_from_profile

    if scenario is not None and scenario.motor_faults:
        raise PlantConfigError("motor_faults act through a mixer: run this scenario on the f450 or rotorpy plant")
    return PaperPlant(paper_params_from_profile(profile), profile.loops.physics_dt_s, scenario, noise=noise, seed=seed)


def _f450(profile: Profile, scenario: Scenario | None, noise: bool, seed: int) -> Plant:
    from sim_bridge.f450_plant import F450Plant

    if profile.plant.f450 is None:
        raise PlantConfigError(f"profile '{profile.name}' has no plant.f450 section; use config/f450.yaml")
    return F450Plant(profile.plant.f450, profile.loops.physics_dt_s, scenario, noise=noise, seed=seed)


def _rotorpy(profile: Profile, scenario: Scenario | None, noise: bool, seed: int) -> Plant:
    from sim_bridge.rotorpy_plant import RotorpyPlant

    if profile.plant.rotorpy is None:
        raise PlantConfigError(f"profile '{profile.name}' has no plant.rotorpy section; "
                               "use config/rotorpy_hummingbird.yaml")
    if scenario is not None and scenario.disturbances:
        raise PlantConfigError("disturbances (the paper's d_i) are accelerations of paper Eq. 20, which rotorpy's "
                               "model has no input for; use wind, actuator_faults or motor_faults")
    return RotorpyPlant(profile.plant.rotorpy, profile.loops.physics_dt_s, scenario, noise=noise, seed=seed)


for _kind, _factory in zip(PLANT_KINDS, (_paper, _f450, _rotorpy), strict=True):
    register_plant(_kind, _factory)
