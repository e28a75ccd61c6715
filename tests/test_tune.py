"""``rasmc-offboard tune``: one objective, a seeded search that is the same on any executor, and a
written profile that loads and records how it was made."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from rasmc_offboard.cli import main
from rasmc_offboard.core.config import InputError
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.lab import metrics
from rasmc_offboard.lab.offline import run_offline
from rasmc_offboard.lab.tune import (
    MAX_WEIGHT,
    TuneSpec,
    candidate_profile,
    candidate_values,
    parse_param,
    run_tune,
)


@pytest.fixture(scope="module")
def step(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A 4 s step of 0.5 m on the F450: short, and the gains matter."""
    path = tmp_path_factory.mktemp("tune") / "step.yaml"
    path.write_text(yaml.safe_dump({
        "name": "step", "description": "0.5 m step", "plant": "f450", "duration_s": 4.0,
        "trajectory": {"kind": "hover", "center_m": [0.0, 0.0, 2.5]},
        "initial": {"position_m": [0.5, 0.0, 2.5]},
        "phases": [{"name": "approach", "start_s": 0.0, "end_s": 2.0},
                   {"name": "hold", "start_s": 2.0, "end_s": 4.0}]}))
    return str(path)


def spec_for(step: str, seed: int = 0) -> TuneSpec:
    return TuneSpec("lqr", "f450", (step,), (parse_param("position_q_error=10:100"),
                                             parse_param("position_q_rate=4:30")), seed=seed)


def test_params_parse_and_bad_ones_say_what_is_expected() -> None:
    assert parse_param("position.c=1:4").key == "position.c"
    assert parse_param("position.c[2]=1:4").index == (2,)
    assert parse_param("position.c[0,1]=1:4").label == "position.c[0,1]"
    for bad, says in (("position.c", "KEY=LOW:HIGH"), ("position.c=4:1", "LOW <= HIGH"), ("c=0:1", "positive"),
                      ("c=a:1", "numbers")):
        with pytest.raises(InputError, match=says):
            parse_param(bad)


def test_an_unknown_gain_is_refused_with_the_controllers_gains(step: str) -> None:
    with pytest.raises(InputError, match=r"has no gain 'position\.c'.*position_q_error"):
        TuneSpec("lqr", "f450", (step,), (parse_param("position.c=1:4"),))
    with pytest.raises(InputError, match="not a vector"):
        TuneSpec("lqr", "f450", (step,), (parse_param("position_r[0]=1:4"),))
    with pytest.raises(InputError, match="not a vector"):
        TuneSpec("lqr", "f450", (step,), (parse_param("position_q_error[1,3]=1:4"),))


def test_axes_given_together_take_one_value_and_the_others_keep_theirs(step: str) -> None:
    from rasmc_offboard.lab.tune import candidate_gains
    spec = TuneSpec("pid", "f450", (step,), (parse_param("attitude.rate_p[0,1]=10:60"),))
    gains = candidate_gains(spec, {"attitude.rate_p[0,1]": 42.0})
    assert gains["attitude"]["rate_p"] == [42.0, 42.0, 4.0]


def test_candidate_zero_is_the_profile_and_its_score_is_the_stated_objective(step: str) -> None:
    spec = spec_for(step)
    assert candidate_values(spec, 0) is None
    assert candidate_profile(spec, None) == load_profile("f450")
    (start,) = [r for r in run_tune(spec, 1, workers=1)[0]]
    scenario = load_scenario(step)
    flown = run_offline(scenario, load_profile("f450"), "lqr")
    phases = metrics.compute(flown.record, scenario, flown.dt_s, flown.wall_s)["phases"].values()
    expected = sum(p["pos_err_rms_m"] + MAX_WEIGHT * p["pos_err_max_m"] for p in phases) / 2
    assert start["objective"] == pytest.approx(expected)


def test_the_search_is_the_same_on_any_worker_count_and_a_prefix_of_a_longer_one(step: str) -> None:
    spec = spec_for(step)
    one, _ = run_tune(spec, 4, workers=1)
    two, _ = run_tune(spec, 6, workers=2)
    by_candidate = {r["candidate"]: r for r in two}
    for r in one:
        assert by_candidate[r["candidate"]]["values"] == r["values"]
        assert by_candidate[r["candidate"]]["objective"] == pytest.approx(r["objective"], rel=1e-12)
    assert [r["objective"] for r in two] == sorted(r["objective"] for r in two)
    assert candidate_values(spec_for(step, seed=1), 1) != candidate_values(spec, 1)
    assert len({r["objective"] for r in two}) > 3  # the gains change the flight


def test_tune_writes_a_profile_that_loads_flies_and_records_its_command(step: str, tmp_path: Path,
                                                                      capsys: pytest.CaptureFixture) -> None:
    out, data = tmp_path / "lqr_step.yaml", tmp_path / "tune.json"
    argv = ["tune", "--controller", "lqr", "--config", "f450", "--scenario", step, "--param",
            "position_q_error=10:100", "--param", "position_q_rate=4:30", "--samples", "6", "--workers", "1",
            "--write", str(out), "--json", str(data)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "objective: mean over every phase" in printed and "best: candidate" in printed
    text = out.read_text()
    assert text.startswith("# Tuned by rasmc-offboard tune. Objective: mean over every phase")
    assert "# lqr: rasmc-offboard tune --controller lqr --config f450" in text
    tuned = load_profile(str(out))
    summary = json.loads(data.read_text())
    best = summary["best"]
    assert best["objective"] <= summary["start"]["objective"]
    if best["values"] is not None:
        assert tuned.controllers.lqr.position_q_error == (best["values"]["position_q_error"],) * 3
    assert tuned.vehicle == load_profile("f450").vehicle  # base: f450, only the gains differ


def test_tune_with_a_bad_param_exits_2_with_one_line(step: str, capsys: pytest.CaptureFixture) -> None:
    assert main(["tune", "--controller", "lqr", "--config", "f450", "--scenario", step, "--param", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rasmc-offboard tune: --param 'nope'")


def test_a_second_controller_joins_the_profile_the_first_one_wrote(step: str, tmp_path: Path) -> None:
    out = tmp_path / "f450_step.yaml"
    common = ["--config", "f450", "--scenario", step, "--samples", "2", "--workers", "1", "--write", str(out)]
    assert main(["tune", "--controller", "lqr", "--param", "position_q_error=10:100", *common]) == 0
    assert main(["tune", "--controller", "adrc", "--param", "position_bandwidth_rad_s=1.5:3", *common]) == 0
    assert main(["tune", "--controller", "lqr", "--param", "position_q_rate=4:30", *common]) == 0  # replaces its own
    text = out.read_text()
    assert [line.split(":")[0] for line in text.splitlines() if line.startswith("# ") and ": rasmc" in line] == \
        ["# adrc", "# lqr"]
    assert "position_q_rate=4:30" in text and "position_q_error=10:100" not in text
    assert set(yaml.safe_load(text)["controllers"]) == {"lqr", "adrc"}
    load_profile(str(out))
    other = ["tune", "--controller", "pid", "--config", "paper", "--scenario", step, "--param",
             "position.velocity_p=1:3", "--samples", "1", "--workers", "1", "--write", str(out)]
    assert main(other) == 2  # another base: refused, the file kept
    assert out.read_text() == text


def test_a_diverged_candidates_infinite_score_is_written_as_null() -> None:
    import math

    from rasmc_offboard.cli import _clean
    assert json.loads(json.dumps(_clean({"objective": math.inf, "x": [math.nan, 1.0]}), allow_nan=False)) == \
        {"objective": None, "x": [None, 1.0]}
