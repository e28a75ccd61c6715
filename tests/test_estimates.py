"""Every controller's internal state is observable through ``estimates()``, logged and plotted.

Under a constant disturbance acceleration ``d = 0.5 m/s^2`` on x (and 0.5 rad/s^2 on roll) each
controller's own way of seeing it settles where its method says: an observer at ``+d`` (ADRC's
ESO, FT-RASMC's), an integrator's share of the command at ``-d`` (LQR, PID), RASMC's bound above 0.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rasmc_offboard.core.controllers.factory import CONTROLLERS
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.scenario import Disturbance, Initial, Scenario, Signal, Trajectory
from rasmc_offboard.lab.figures import estimate_groups, write_figures
from rasmc_offboard.lab.offline import run_offline

F450 = load_profile("f450")  # every controller with its integrators and observers on (LQR's integral weight > 0)
D = 0.5
SCENARIO = Scenario(name="hover", duration_s=15.0, trajectory=Trajectory(kind="hover", center_m=(0, 0, 2)),
                    initial=Initial(position_m=(0, 0, 2)),
                    disturbances=[Disturbance(start_s=1.0, signal=Signal(offset=D), axes=("x", "roll"))])
# (estimate, where it settles, tolerance): what each method's state means under the disturbance.
SETTLES = {
    "ftrasmc": [("dist_x", D, 0.01), ("dist_phi", D, 0.01)],
    "adrc": [("eso_x", D, 0.01), ("eso_phi", D, 0.01)],
    # LQR's attitude law has no integral, so the roll disturbance leaves a roll offset that its y
    # integrator takes up (about 0.08 m/s^2): only x is the disturbance's own axis here.
    "lqr": [("pos_int_x", -D, 0.02)],
    "pid": [("vel_int_x", -D, 0.05), ("rate_int_p", -D, 0.05)],
}


@pytest.fixture(scope="module")
def records() -> dict:
    return {name: run_offline(SCENARIO, F450, name, "paper").record for name in CONTROLLERS}


@pytest.mark.parametrize("name", sorted(SETTLES))
def test_each_controllers_state_settles_where_its_method_says(records: dict, name: str) -> None:
    final = {k: v[-1] for k, v in records[name].estimates.items()}
    for estimate, value, tolerance in SETTLES[name]:
        assert final[estimate] == pytest.approx(value, abs=tolerance), (estimate, final[estimate])


def test_rasmc_bounds_rise_under_the_disturbance_and_only_on_its_axes(records: dict) -> None:
    est = records["rasmc"].estimates
    start = records["rasmc"].t.index(next(t for t in records["rasmc"].t if t >= 0.9))
    assert est["sigma_x"][start] == 0.0 < 0.5 < est["sigma_x"][-1]
    assert est["sigma_x"][-1] > 10 * est["sigma_y"][-1]


def test_every_controller_reports_estimates_from_its_first_step(records: dict) -> None:
    for name, rec in records.items():
        assert rec.estimates, name
        assert {len(v) for v in rec.estimates.values()} == {len(rec.t)}, name


def test_estimate_groups_keep_one_unit_per_panel() -> None:
    names = ["kx", "sigma_x", "eso_x", "eso_y", "eso_phi", "pos_int_z", "rate_int_r", "bias_thrust_n",
             "bias_roll_nm", "eff_m1", "eff_m2", "deficit_m1_n"]
    assert estimate_groups(names) == {
        "eso (position loop)": ["eso_x", "eso_y"], "eso (attitude loop)": ["eso_phi"],
        "pos_int (position loop)": ["pos_int_z"], "rate_int (attitude loop)": ["rate_int_r"],
        "bias": ["bias_thrust_n", "bias_roll_nm"], "eff": ["eff_m1", "eff_m2"], "deficit": ["deficit_m1_n"]}


def test_figures_plot_every_controllers_internal_states(records: dict, tmp_path: Path) -> None:
    made = {p.name for p in write_figures(list(records.values()), tmp_path, "pytest")}
    assert {"adrc_estimates.png", "lqr_estimates.png", "pid_estimates.png", "ftrasmc_estimates.png"} <= made
    assert {"rasmc_drag_estimates.png", "rasmc_bounds_estimates.png"} <= made
    assert "rasmc_estimates.png" not in made  # RASMC's states are all on its drag and bounds figures
    assert all((tmp_path / name).stat().st_size > 10_000 for name in made)
