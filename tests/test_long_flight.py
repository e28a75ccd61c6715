"""The long-flight verdicts (``lab/long_flight.py``) say what their rules say, on records made to order."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState
from rasmc_offboard.lab.flight_record import FlightRecord
from rasmc_offboard.lab.long_flight import (
    GROWTH_LIMIT,
    long_scenario,
    scenario_dict,
    summarise,
)

MINUTES = 6


def record(roll_amplitude, estimate) -> FlightRecord:
    """A hover whose roll swings by ``roll_amplitude(t)`` about a level command, with one estimate."""
    rec = FlightRecord("long", "test", "f450")
    for t in np.arange(0.0, 60.0 * MINUTES, 0.1):
        roll = roll_amplitude(t) * math.sin(2.0 * math.pi * 0.8 * t)
        rec.append(float(t), VehicleState(0, 0, 2.5, 0, 0, 0, roll, 0, 0, 0, 0, 0), Reference(0, 0, 2.5),
                   AttitudeTarget(14.7, 0.0, 0.0, 0.0), BodyTorques(0, 0, 0), {"sigma_x": estimate(t)})
    return rec


def test_a_steady_flight_is_neither_growing_nor_drifting() -> None:
    scn = long_scenario(MINUTES)
    wandering = lambda t: 1.0 + 0.3 * math.sin(0.05 * t)  # noqa: E731 (follows a slow wind: bounded)
    steady = summarise("c", "offline", record(lambda t: 0.05, wandering), scn, 1.0)
    assert not steady["growing"] and steady["growth"] < GROWTH_LIMIT
    assert steady["bounded"] and steady["estimates"]["sigma_x"]["bounded"]


def test_a_swing_that_grows_and_a_bound_that_ratchets_are_flagged() -> None:
    scn = long_scenario(MINUTES)
    bad = summarise("c", "offline", record(lambda t: 0.02 + 0.0003 * t, lambda t: 0.01 * t), scn, 1.0)
    assert bad["growing"] and bad["growth"] > GROWTH_LIMIT
    assert not bad["bounded"] and not bad["estimates"]["sigma_x"]["bounded"]


def test_the_long_scenario_is_the_prototype_circle_per_minute_and_reads_back(tmp_path: Path) -> None:
    scn = long_scenario(10)
    assert scn.duration_s == 600.0 and len(scn.phases) == 10
    assert scn.phases[0].start_s == 5.0 and scn.phases[-1].end_s == 600.0
    base = load_scenario("prototype_circle")
    assert scn.wind == base.wind and scn.sensor_noise and scn.trajectory == base.trajectory
    path = tmp_path / "long.yaml"
    path.write_text(yaml.safe_dump(scenario_dict(scn), sort_keys=False))
    assert load_scenario(str(path)) == scn
