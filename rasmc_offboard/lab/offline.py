"""The offline experiment: a controller against a plant in one process, no network.

Multi-rate like the real vehicle: physics at ``physics_dt_s``, the attitude loop at
``attitude_hz``, the position loop at ``position_hz``, each command held between its
updates (zero-order hold). Deterministic: the same inputs give the same record.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from rasmc_offboard.core.controllers.base import control_input
from rasmc_offboard.core.controllers.factory import make_controller
from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.scenario import Scenario
from rasmc_offboard.core.trajectories import make_trajectory
from rasmc_offboard.core.types import VehicleState
from rasmc_offboard.lab.flight_record import FlightRecord
from sim_bridge.plant import Plant, make_plant

Progress = Callable[[float], None]
Sensor = Callable[[VehicleState], VehicleState]


@dataclass
class OfflineResult:
    record: FlightRecord
    wall_s: float
    dt_s: float


def steps_per(rate_hz: float, dt_s: float) -> int:
    return max(1, round(1.0 / (rate_hz * dt_s)))


def plant_name(plant: Plant) -> str:
    """What a record calls a plant object: its ``kind`` if it has one, else its class name."""
    return str(getattr(plant, "kind", type(plant).__name__))


def run_offline(scenario: Scenario, profile: Profile, controller: str, plant: str | Plant | None = None,
                progress: Progress | None = None, *, sensor: Sensor | None = None,
                estimates: bool = True) -> OfflineResult:
    """Fly ``scenario`` with ``controller`` on ``plant``: a registered kind (default: the scenario's),
    built by ``make_plant`` from the profile and scenario, or any object implementing the ``Plant``
    protocol, flown as it is (reset to the scenario's start first).

    Optional, for campaigns: ``sensor`` maps each measured state to what the controller sees
    (e.g. a delay line for latency); ``estimates=False`` records no per-step adaptive estimates
    (a campaign needs only the errors, and recording them is a quarter of a run's cost).
    """
    if plant is None or isinstance(plant, str):
        plant = make_plant(plant or scenario.plant, profile, scenario)
    plant.reset(scenario.initial.position_m, scenario.initial.yaw_rad)
    ctrl = make_controller(controller, profile)
    ctrl.reset()
    trajectory = make_trajectory(scenario.trajectory)
    dt = profile.loops.physics_dt_s
    att_steps = steps_per(profile.loops.attitude_hz, dt)
    pos_every = max(1, steps_per(profile.loops.position_hz, dt) // att_steps)
    total = round(scenario.duration_s / (att_steps * dt))
    record = FlightRecord(scenario.name, controller, plant_name(plant))
    target = None
    started = time.perf_counter()
    for k in range(total + 1):
        t = plant.t
        state = plant.measured_state()
        if sensor is not None:
            state = sensor(state)
        ref = trajectory(t)
        if target is None or k % pos_every == 0:
            target = ctrl.position.update(t, state, ref)
        torques = ctrl.attitude.update(t, state, target)
        record.append(t, plant.true_state(), ref, target, torques, ctrl.estimates() if estimates else {})
        if k == total:
            break
        plant.advance(control_input(target, torques), att_steps)
        if progress is not None and k % 200 == 0:
            progress(k / total)
    record.truth = plant.truth()
    if progress is not None:
        progress(1.0)
    return OfflineResult(record, time.perf_counter() - started, dt)
