"""``rasmc-offboard bench``: speed figures, measured here and printed (a benchmark, not a test).

- ``controller_step_us``: one full position + attitude step per controller, median over many
  steps of a flight (states and references change every call, as in flight).
- ``plant_step_us``: one physics step per plant (RK4 at the profile's step), median of batches.
- ``offline_rtf``: paper_helix with RASMC at 1 kHz physics, simulated seconds per wall second.
"""

from __future__ import annotations

import math
import platform
import statistics
import time
from typing import Any

from rasmc_offboard.controllers.factory import CONTROLLERS, make_controller
from rasmc_offboard.profile import load_profile
from rasmc_offboard.types import ControlInput, Reference, VehicleState


def _states(n: int) -> list[tuple[VehicleState, Reference]]:
    """A deterministic sweep of states and references around a hover (no RNG needed)."""
    out = []
    for i in range(n):
        a = 0.01 * i
        out.append((VehicleState(math.sin(a), math.cos(a), 2.0 + 0.1 * math.sin(3 * a), 0.3 * math.cos(a), 0.2,
                                 0.1 * math.sin(a), 0.05 * math.sin(2 * a), -0.04 * math.cos(a), 0.5,
                                 0.1 * math.cos(a), 0.1 * math.sin(a), 0.02),
                    Reference(3 * math.cos(a), 3 * math.sin(a), 2.0 + 0.5 * a, -3 * math.sin(a), 3 * math.cos(a),
                              0.5, -3 * math.cos(a), -3 * math.sin(a), 0.0, 0.5)))
    return out


def controller_step_us(name: str, profile_name: str = "paper", steps: int = 4000, repeats: int = 5) -> float:
    profile = load_profile(profile_name)
    ctrl = make_controller(name, profile)
    samples = _states(steps)
    dt = 1.0 / profile.loops.attitude_hz
    medians = []
    for _ in range(repeats):
        ctrl.reset()
        started = time.perf_counter_ns()
        for k, (state, ref) in enumerate(samples):
            t = k * dt
            target = ctrl.position.update(t, state, ref)
            ctrl.attitude.update(t, state, target)
        medians.append((time.perf_counter_ns() - started) / steps / 1000.0)
    return statistics.median(medians)


def plant_step_us(kind: str, steps: int = 5000, repeats: int = 5) -> float | None:
    from rasmc_offboard.scenario import load_scenario
    from sim_bridge.plant import PlantConfigError, make_plant

    profile_name = "paper" if kind == "paper" else "f450"
    try:
        profile = load_profile(profile_name)
        plant = make_plant(kind, profile, load_scenario("paper_helix"))
    except (PlantConfigError, FileNotFoundError):
        return None
    weight = profile.vehicle.mass_kg * profile.vehicle.gravity_mps2
    u = ControlInput(weight, 0.001, -0.001, 0.0)
    results = []
    for _ in range(repeats):
        plant.reset((0.0, 0.0, 2.0), 0.0)
        started = time.perf_counter_ns()
        for _ in range(steps // 5):
            plant.advance(u, 5)
        results.append((time.perf_counter_ns() - started) / steps / 1000.0)
    return statistics.median(results)


def offline_rtf(repeats: int = 3) -> float:
    from rasmc_offboard.offline import run_offline
    from rasmc_offboard.scenario import load_scenario

    scenario = load_scenario("paper_helix")
    profile = load_profile("paper_tuned")
    walls = [run_offline(scenario, profile, "rasmc", "paper").wall_s for _ in range(repeats)]
    return scenario.duration_s / statistics.median(walls)


def run_benchmarks(quick: bool = False) -> dict[str, Any]:
    repeats = 2 if quick else 5
    results: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "processor": platform.machine()},
        "controller_step_us": {name: controller_step_us(name, repeats=repeats) for name in _available_controllers()},
        "plant_step_us": {kind: plant_step_us(kind, repeats=repeats) for kind in ("paper", "f450")},
        "offline_rtf": offline_rtf(repeats=1 if quick else 3),
    }
    return results


def _available_controllers() -> list[str]:
    profile = load_profile("paper")
    names = []
    for name in CONTROLLERS:
        try:
            make_controller(name, profile)
        except ValueError:
            continue
        names.append(name)
    return names
