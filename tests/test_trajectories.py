"""Analytic derivatives of every trajectory agree with finite differences of its position."""

from __future__ import annotations

import pytest

from rasmc_offboard.core.scenario import Trajectory, Waypoint
from rasmc_offboard.core.trajectories import make_trajectory

SPECS = [
    Trajectory(kind="helix", center_m=(0, 0, 2), radius_m=3, omega_rad_s=1, climb_mps=0.5, yaw_rad=0.5),
    Trajectory(kind="circle", center_m=(0, 0, 2.5), radius_m=1, omega_rad_s=0.8),
    Trajectory(kind="figure_eight", center_m=(1, 2, 3), radius_m=2, omega_rad_s=0.6),
    Trajectory(kind="waypoints", waypoints=[Waypoint(0, (0, 0, 1)), Waypoint(2, (1, 2, 3), 0.5),
                                            Waypoint(5, (-1, 0, 2), -0.5)]),
]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.kind)
def test_derivatives_match_finite_differences(spec: Trajectory) -> None:
    ref = make_trajectory(spec)
    h = 1e-5
    for t in (0.3, 1.1, 2.7, 4.2):
        a, b, c = ref(t - h), ref(t), ref(t + h)
        for p, v, acc in (("x", "vx", "ax"), ("y", "vy", "ay"), ("z", "vz", "az")):
            assert getattr(b, v) == pytest.approx((getattr(c, p) - getattr(a, p)) / (2 * h), abs=1e-6)
            assert getattr(b, acc) == pytest.approx((getattr(c, v) - getattr(a, v)) / (2 * h), abs=1e-5)
        assert b.psi_rate == pytest.approx((c.psi - a.psi) / (2 * h), abs=1e-6)


def test_helix_is_the_papers() -> None:
    ref = make_trajectory(SPECS[0])
    r = ref(0.0)
    assert (r.x, r.y, r.z, r.psi) == (3.0, 0.0, 2.0, 0.5)
    r = ref(2.0)
    assert r.z == pytest.approx(3.0)


def test_waypoints_stop_at_each_point_and_hold_at_the_ends() -> None:
    ref = make_trajectory(SPECS[3])
    mid = ref(2.0)
    assert (mid.x, mid.y, mid.z) == pytest.approx((1, 2, 3))
    assert (mid.vx, mid.vy, mid.vz) == pytest.approx((0, 0, 0), abs=1e-12)
    end = ref(9.0)
    assert (end.x, end.y, end.z, end.psi) == pytest.approx((-1, 0, 2, -0.5))


def test_step_jumps_at_its_time() -> None:
    ref = make_trajectory(Trajectory(kind="step", center_m=(0, 0, 2), step_m=(1, 0, 0), step_time_s=1.0))
    assert ref(0.99).x == 0.0 and ref(1.0).x == 1.0
