"""Campaigns: draws, the success criterion, and results that do not depend on who flies them.

Short scenarios (4 s) keep this file fast; nothing here measures time.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from rasmc_offboard import cli
from rasmc_offboard.core.plant_params import SensorNoise
from rasmc_offboard.core.safety import Geofence
from rasmc_offboard.core.scenario import Phase, Scenario, Trajectory
from rasmc_offboard.core.types import AttitudeTarget, BodyTorques, Reference, VehicleState
from rasmc_offboard.lab.campaign import (
    ERROR_MAX_M,
    CampaignSpec,
    Sensor,
    draw_run,
    fly_run,
    judge,
    run_campaign,
    summarise,
    wilson_interval,
    worst,
)
from rasmc_offboard.lab.campaign_vector import run_vectorised
from rasmc_offboard.lab.experiment import prepare
from rasmc_offboard.lab.flight_record import FlightRecord
from sim_bridge.paper_plant import paper_params_from_profile
from sim_bridge.plant import make_plant

SHORT = {
    "name": "short_circle", "plant": "paper", "duration_s": 4.0,
    "trajectory": {"kind": "circle", "center_m": [0.0, 0.0, 2.0], "radius_m": 1.0, "omega_rad_s": 0.5},
    "initial": {"position_m": [1.0, 0.0, 2.0]},
    "phases": [{"name": "early", "start_s": 0.5, "end_s": 2.0}, {"name": "late", "start_s": 2.0, "end_s": 4.0}],
    "disturbances": [{"start_s": 1.0, "signal": {"amplitude": 0.5, "frequency_hz": 1.5}, "axes": ["x", "y"]}],
}


@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("scenario") / "short.yaml"
    path.write_text(yaml.safe_dump(SHORT))
    return path


def spec_for(path: Path, plant: str = "paper", controllers: tuple[str, ...] = ("rasmc", "lqr"),
             seed: int = 1) -> CampaignSpec:
    exp = prepare(str(path), plant, "paper_tuned" if plant == "paper" else None)
    return CampaignSpec(exp.scenario, exp.profile, exp.plant, seed, controllers)


def test_results_are_the_same_in_process_on_two_processes_and_on_a_dask_local_cluster(short_scenario: Path) -> None:
    spec = spec_for(short_scenario)
    alone, _ = run_campaign(spec, 6, workers=1)
    pool, _ = run_campaign(spec, 6, workers=2)
    dask, _ = run_campaign(spec, 6, executor="dask", workers=2)
    assert [(r["run"], r["controller"]) for r in alone] == [(k, c) for k in range(6) for c in ("rasmc", "lqr")]
    assert pool == alone
    assert dask == alone
    assert len({json.dumps(r["draw"], sort_keys=True) for r in alone}) == 6  # six different worlds


def test_only_run_reproduces_that_run_of_the_campaign(short_scenario: Path, tmp_path: Path) -> None:
    common = ["campaign", "--scenario", str(short_scenario), "--config", "paper_tuned", "--seed", "3", "--runs", "5",
              "--controllers", "rasmc", "pid"]
    assert cli.main([*common, "--workers", "2", "--json", str(tmp_path / "all.json"), "--out", str(tmp_path)]) == 0
    everything = json.loads((tmp_path / "all.json").read_text())
    assert (tmp_path / "campaign.md").exists() and (tmp_path / "max_error_hist.png").stat().st_size > 0
    worst_rasmc = everything["worst"]["rasmc"][0]
    assert f"--only-run {worst_rasmc['run']}" in worst_rasmc["command"]
    assert cli.main([*common, "--only-run", "4", "--json", str(tmp_path / "one.json")]) == 0
    alone = json.loads((tmp_path / "one.json").read_text())["results"]
    assert alone == [r for r in everything["results"] if r["run"] == 4]
    assert alone[0]["seed"] == [3, 4]


def test_a_draw_depends_on_seed_and_index_only_and_changes_the_true_plant_not_the_controllers_model(
        short_scenario: Path) -> None:
    spec = spec_for(short_scenario)
    a, b, c = draw_run(spec, 2), draw_run(spec, 2), draw_run(spec, 3)
    assert a.summary == b.summary and a.summary != c.summary
    assert draw_run(dataclasses.replace(spec, seed=2), 2).summary != a.summary
    true, nominal = a.profile.plant.paper, spec.profile.vehicle
    assert true is not None and true.mass_kg == pytest.approx(nominal.mass_kg * a.summary["model"]["mass_scale"])
    assert a.profile.vehicle == nominal and a.profile.controllers == spec.profile.controllers
    assert len(a.scenario.actuator_faults) == 1 and a.scenario.actuator_faults[0].start_s == a.summary["fault"]["t_s"]
    assert len(a.scenario.disturbances) == 1 + 4  # the scenario's own d_i, then steady wind and gust on x and y


def test_f450_draws_a_motor_fault_and_adds_wind(short_scenario: Path) -> None:
    spec = spec_for(short_scenario, plant="f450", controllers=("pid",))
    draw = draw_run(spec, 1)
    (fault,) = draw.scenario.motor_faults
    assert draw.summary["fault"]["target"] == f"motor {fault.motor}" and not draw.scenario.actuator_faults
    assert len(draw.scenario.wind.gusts) == 1 and draw.scenario.wind.turbulence_std_mps > 0.0
    result = fly_run(spec, 1, "pid", draw).result
    assert set(result["phases"]) == {"early", "late"} and isinstance(result["success"], bool)


def test_the_sensor_adds_the_plants_own_noise_and_delays_it(short_scenario: Path) -> None:
    spec = spec_for(short_scenario)
    noise = SensorNoise(position_m=0.01, velocity_mps=0.1, attitude_rad=0.02, rate_rad_s=0.05)
    sigma = tuple(v for v in (0.01, 0.1, 0.02, 0.05) for _ in range(3))
    params = dataclasses.replace(paper_params_from_profile(spec.profile), sensor_noise=noise)
    profile = dataclasses.replace(spec.profile, plant=dataclasses.replace(spec.profile.plant, paper=params))
    plant = make_plant("paper", profile, spec.scenario, noise=True, seed=11)
    plant.reset((1.0, 2.0, 3.0), 0.3)
    sensor = Sensor(sigma, 0, np.random.default_rng(11))
    for _ in range(3):
        assert sensor(plant.true_state()) == plant.measured_state()  # same generator, same stream, same sums
    late = Sensor((0.0,) * 12, 2, np.random.default_rng(0))
    assert [late(VehicleState(x=float(k))).x for k in range(6)] == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]


def record(states: list[VehicleState], ref_x: float = 0.0) -> FlightRecord:
    rec = FlightRecord("synthetic", "none", "paper")
    for k, state in enumerate(states):
        rec.append(0.1 * k, state, Reference(x=ref_x), AttitudeTarget(), BodyTorques(), {})
    return rec


SCENARIO = Scenario(name="s", duration_s=1.0, trajectory=Trajectory(kind="hover"), phases=[Phase("all", 0.0, 1.0)])
FENCE = Geofence(radius_m=10.0, max_altitude_m=5.0, min_altitude_m=-1.0)


def verdict_of(states: list[VehicleState], max_error: float) -> dict:
    return judge(record(states), SCENARIO, FENCE, {"all": {"pos_err_max_m": max_error}})


def test_success_needs_no_crash_the_fence_and_an_error_under_the_threshold() -> None:
    calm = [VehicleState(z=1.0)] * 5
    assert verdict_of(calm, 0.29)["success"]
    at_threshold = verdict_of(calm, ERROR_MAX_M)
    assert not at_threshold["success"] and not at_threshold["crashed"] and at_threshold["max_error_m"] == ERROR_MAX_M
    assert verdict_of(calm, math.nan)["max_error_m"] is None  # an empty phase is no evidence of success


@pytest.mark.parametrize(("bad", "reason"), [
    (VehicleState(z=1.0, theta=math.radians(81.0)), "tilt above 80 deg at t = 0.20 s"),
    (VehicleState(z=1.0, phi=math.radians(70.0), theta=math.radians(70.0)), "tilt above 80 deg"),  # 83 deg
    (VehicleState(z=-0.2), "below the ground (z < -0.1 m) at t = 0.20 s"),
    (VehicleState(z=math.nan), "non-finite state at t = 0.20 s"),
])
def test_crashes_are_named_with_their_time(bad: VehicleState, reason: str) -> None:
    out = verdict_of([VehicleState(z=1.0)] * 2 + [bad, VehicleState(z=1.0)], 0.1)
    assert out["crashed"] and not out["success"] and reason in out["crash"]


def test_a_tilt_of_70_degrees_is_no_crash_and_leaving_the_fence_fails() -> None:
    assert not verdict_of([VehicleState(z=1.0, phi=math.radians(70.0))], 0.1)["crashed"]
    out = verdict_of([VehicleState(z=1.0), VehicleState(x=10.5, z=1.0)], 0.1)
    assert not out["crashed"] and not out["success"]
    assert out["geofence"].startswith("geofence: 10.5 m from the start") and out["geofence"].endswith("t = 0.10 s")


def test_summary_counts_a_crash_as_an_infinite_error() -> None:
    runs = [{"controller": "c", "run": k, "success": k < 3, "crashed": k == 4, "geofence": None,
             "max_error_m": [0.1, 0.2, 0.25, 0.5, 80.0][k], "phases": {}} for k in range(5)]
    s = summarise(runs, ["c"])["c"]
    assert s["success"] == 3 and s["crashed"] == 1 and s["error_over_threshold"] == 1
    assert s["max_error_m"] == {"p50": 0.25, "p90": None, "p99": None, "max": None}
    assert [r["run"] for r in worst(runs, "c", 2)] == [4, 3]
    assert wilson_interval(0, 10) == (0.0, pytest.approx(0.2775, abs=1e-4))
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.7225, abs=1e-4)


def test_the_vectorised_variant_agrees_with_the_reference_on_runs_that_keep_flying(short_scenario: Path) -> None:
    spec = spec_for(short_scenario, controllers=("rasmc",))
    reference, _ = run_campaign(spec, 4, workers=1)
    flying = [r for r in reference if not r["crashed"]]
    assert flying, "no run kept flying: the comparison would be empty"
    vectorised = {r["run"]: r for r in run_vectorised(spec, [r["run"] for r in flying])}
    for ref in flying:
        vec = vectorised[ref["run"]]
        assert (vec["success"], vec["crash"], vec["geofence"]) == (ref["success"], ref["crash"], ref["geofence"])
        for phase, values in ref["phases"].items():
            for key, value in values.items():
                assert vec["phases"][phase][key] == pytest.approx(value, rel=1e-9, abs=1e-12), (phase, key)


@pytest.mark.parametrize(("args", "message"), [
    (["--runs", "0"], "--runs must be at least 1"),
    (["--runs", "3", "--executor", "ray"], "Ray would add a second runtime"),
    (["--runs", "3", "--scheduler", "tcp://127.0.0.1:8786"], "--scheduler needs --executor dask"),
    (["--runs", "3", "--only-run", "3"], "--only-run must be a run of this campaign: 0..2"),
    (["--runs", "3", "--workers", "0"], "--workers must be at least 1"),
])
def test_bad_campaign_options_exit_2_with_the_reason(args: list[str], message: str,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["campaign", "--scenario", "hover", "--seed", "1", *args]) == 2
    assert message in capsys.readouterr().err


def test_an_unknown_scenario_and_a_plant_without_its_profile_section_exit_2(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["campaign", "--scenario", "no_such", "--seed", "1", "--runs", "2"]) == 2
    assert "no such scenario" in capsys.readouterr().err
    assert cli.main(["campaign", "--scenario", "hover", "--plant", "f450", "--config", "paper", "--seed", "1",
                     "--runs", "2"]) == 2
    assert "plant.f450" in capsys.readouterr().err
