"""The benchmark's plumbing at tiny sizes: it returns numbers, skips what it is told. It times nothing here."""

from __future__ import annotations

import pytest

from rasmc_offboard import bench, cli
from rasmc_offboard.controllers.factory import CONTROLLERS

SLOW = ("offline", "sitl", "latency", "campaign", "vectorised", "memory", "bridge")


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
