"""The one plant interface, and the factory that builds a plant from a profile and a scenario.

A plant integrates with fixed-step RK4 (the step from ``profile.loops.physics_dt_s``) and
takes the paper's input ``U = [U1, U2, U3, U4]`` (collective thrust N, body torques N m). What
the plant does with ``U`` is its own business: the paper plant applies it directly (Eq. 20),
the F450 allocates it to four motors through its mixer, with rotor limits and motor lag.
"""

from __future__ import annotations

from typing import Protocol

from rasmc_offboard.core.config import InputError
from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.scenario import Scenario
from rasmc_offboard.core.types import ControlInput, VehicleState
from sim_bridge.perturbations import Perturbations


class Plant(Protocol):
    dt: float
    t: float
    perturbations: Perturbations

    def reset(self, position: tuple[float, float, float], yaw: float) -> None:
        """At rest at ``position`` (paper frame), level, heading ``yaw``; time back to 0."""

    def advance(self, u: ControlInput, steps: int = 1) -> None:
        """Integrate ``steps`` physics steps with ``u`` held (zero-order hold)."""

    def true_state(self) -> VehicleState: ...

    def measured_state(self) -> VehicleState:
        """The state estimate a controller gets: the true state plus the configured sensor noise."""

    def applied_input(self) -> ControlInput:
        """``U`` as it really acted on the body in the last step (after faults, limits, lag)."""

    def truth(self) -> dict[str, float]:
        """True values of what RASMC estimates: drag coefficients, and the largest lumped
        disturbance seen so far per axis (the bound ``sigma`` of paper Assumption 1)."""

    def thrust_max_n(self) -> float:
        """The largest collective thrust the plant can produce (for normalised thrust)."""


class PlantConfigError(InputError):
    """A plant cannot be built from this profile and scenario; the message says why."""


def make_plant(kind: str, profile: Profile, scenario: Scenario | None = None, *, noise: bool | None = None,
               seed: int | None = None) -> Plant:
    """``kind`` is ``paper`` or ``f450``. Sensor noise is on when the scenario asks for it."""
    use_noise = scenario.sensor_noise if noise is None and scenario is not None else bool(noise)
    rng_seed = seed if seed is not None else (scenario.seed if scenario else 0)
    dt = profile.loops.physics_dt_s
    if kind == "paper":
        from sim_bridge.paper_plant import PaperPlant, paper_params_from_profile

        if scenario is not None and scenario.motor_faults:
            raise PlantConfigError("motor_faults act through a mixer: run this scenario on the f450 plant")
        return PaperPlant(paper_params_from_profile(profile), dt, scenario, noise=use_noise, seed=rng_seed)
    if kind == "f450":
        from sim_bridge.f450_plant import F450Plant

        if profile.plant.f450 is None:
            raise PlantConfigError(f"profile '{profile.name}' has no plant.f450 section; use config/f450.yaml")
        return F450Plant(profile.plant.f450, dt, scenario, noise=use_noise, seed=rng_seed)
    raise PlantConfigError(f"unknown plant '{kind}'; expected paper or f450")
