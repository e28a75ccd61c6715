"""The benchmark's plumbing at tiny sizes: it returns numbers, skips what it is told. It times nothing here."""

from __future__ import annotations

import socket

import pytest

from rasmc_offboard import cli
from rasmc_offboard.core.controllers.factory import CONTROLLERS
from rasmc_offboard.lab import bench

SLOW = ("offline", "sitl", "latency", "backends", "campaign", "vectorised", "memory", "bridge")


def test_fast_sections_return_numbers_and_skipped_ones_are_null() -> None:
    results = bench.run_benchmarks(quick=True, skip=SLOW)
    assert set(results["controller_step_us"]) == set(CONTROLLERS)
    assert all(v > 0.0 for v in results["controller_step_us"].values())
    assert all(v > 0.0 for v in results["plant_step_us"].values())
    for key in ("offline_rtf", "sitl_lockstep_rtf", "latency_ms", "campaign_1000_wall_s",
                "campaign_1000_vectorised_wall_s", "node_peak_rss_mb", "bridge"):
        assert results[key] is None
    assert results["skipped"] == list(SLOW)


def test_a_tiny_campaign_reports_its_wall_time() -> None:
    assert bench.campaign_wall_s(runs=1, workers=1) > 0.0


def test_an_unknown_section_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bench", "--skip", "campaign,nope"]) == 2
    assert "unknown section(s) nope" in capsys.readouterr().err


def test_each_figure_is_printed_beside_its_goal(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bench", "--quick", "--skip", ",".join(SLOW)]) == 0
    out = capsys.readouterr().out
    measured = bench.run_benchmarks(quick=True, skip=SLOW)
    (rasmc,) = [g for g in measured["goals"] if g["figure"] == "controller_step_us.rasmc"]
    assert rasmc["pass"] == (rasmc["measured"] <= 20.0)
    lines = {line.split("`")[1]: line for line in out.splitlines() if line.count("`") == 2}
    assert "<= 20 us" in lines["controller_step_us.rasmc"] and lines["controller_step_us.rasmc"].endswith(
        ("| pass |", "| **miss** |"))
    assert "skipped" in lines["sitl_lockstep_rtf"] and ">= 10 x real time" in lines["sitl_lockstep_rtf"]
    assert ">= 15 x real time" in lines["sitl_lockstep_rtf_f450"]


def test_a_miss_is_a_miss() -> None:
    results = {"controller_step_us": {"rasmc": 25.0}, "sitl_lockstep_rtf": 12.0, "offline_rtf": None}
    by_figure = {g["figure"]: g for g in bench.goals(results)}
    assert by_figure["controller_step_us.rasmc"]["pass"] is False
    assert by_figure["sitl_lockstep_rtf"]["pass"] is True
    assert by_figure["offline_rtf"]["pass"] is None


def test_the_instance_base_is_checked(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bench", "--instance-base", "395"]) == 2
    assert "--instance-base 395: expected 0..392" in capsys.readouterr().err


def test_a_base_whose_ports_are_taken_is_refused_before_anything_runs(capsys: pytest.CaptureFixture[str]) -> None:
    base = 350  # its instances 350-358 belong to no test
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", 14540 + base + 3 + 40))  # the memory flight's bridge port, as a second bench holds it
        assert cli.main(["bench", "--instance-base", str(base), "--quick", "--skip", ",".join(SLOW)]) == 2
    err = capsys.readouterr().err
    assert f"instance {base + 3}: UDP port 127.0.0.1:{14580 + base + 3} is in use" in err
    assert "choose another --instance-base" in err
    bench.check_instance_base(base)  # free again


def test_the_lockstep_figure_times_the_whole_command_as_its_own_process() -> None:
    """``sitl_lockstep_rtf`` is the simulated time over the command's wall time from process start to exit,
    which holds ``run_sitl``'s own (bridge start to report) and Python's start-up and imports besides."""
    detail = bench.sitl_lockstep(instance=276, flights=1)
    (flight,) = detail["flights"]
    assert flight["whole_s"] > flight["wall_s"] > 0.0
    assert flight["rtf"] == pytest.approx(flight["sim_s"] / flight["whole_s"])
    assert flight["rtf_run_sitl"] == pytest.approx(flight["sim_s"] / flight["wall_s"])
    assert flight["sim_s"] > 40.0  # takeoff, the 20 s helix, the landing: the bridge's clock, not a constant
    assert detail["rtf"] == flight["rtf"] == detail["rtf_min"] == detail["rtf_max"]
