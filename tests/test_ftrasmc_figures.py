"""``paper-figures``: the paper's Figures 3-8 from one command, with onsets and truth lines."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rasmc_offboard import cli
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.lab.offline import run_offline
from rasmc_offboard.lab.paper_figures import onsets, true_lumped_disturbance

NAMES = ("fig3_z_tracking", "fig4_attitude_tracking", "fig5_trajectory_3d", "fig6_position_estimates",
         "fig7_attitude_estimates", "fig8_lumped_disturbance", "error_vs_time")


def test_the_truth_line_is_the_disturbance_the_plant_applies_and_the_observer_follows_it() -> None:
    scenario, profile = load_scenario("paper_helix"), load_profile("paper_tuned")
    assert onsets(scenario) == [(5.0, "disturbance"), (10.0, "fault")]
    record = run_offline(scenario, profile, "ftrasmc", "paper").record
    truth = true_lumped_disturbance(record, scenario, profile)
    t = np.asarray(record.t)
    wave = np.sin(3.0 * math.pi * t)
    # roll: d = sin(3 pi t) from 5 s, plus the 2 sin(3 pi t) N m fault on 1.25 kg m^2 from 10 s
    expected = wave * (t >= 5.0) + 2.0 * wave / 1.25 * (t >= 10.0)
    assert np.abs(truth[:, 3] - expected).max() < 1e-9
    late = t >= 12.0
    estimate = np.asarray(record.estimates["dist_phi"])[late]
    # The 50 rad/s observer follows the 9.4 rad/s wave with its amplitude and a phase lag (about 60 ms).
    assert 0.85 < np.abs(estimate).max() / np.abs(truth[late, 3]).max() < 1.15
    assert np.corrcoef(estimate, truth[late, 3])[0, 1] > 0.8


def test_one_command_writes_every_figure(tmp_path: Path) -> None:
    out = tmp_path / "figs"
    assert cli.main(["paper-figures", "--controllers", "ftrasmc", "adrc", "--out", str(out)]) == 0
    assert sorted(p.stem for p in out.glob("*.png")) == sorted(NAMES)
