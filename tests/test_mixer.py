"""The F450 X mixer: PX4 motor geometry, exact round trip inside the limits, and saturation priorities."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.types import ControlInput
from sim_bridge.mixer import Mixer

PARAMS = load_profile("f450").plant.f450
MIXER = Mixer.from_params(PARAMS)
F_MAX = MIXER.thrust_max_n
ARM = PARAMS.arm_length_m / math.sqrt(2.0)
RATIO = PARAMS.rotor_torque_coeff_nm_per_rad2_s2 / PARAMS.rotor_thrust_coeff_n_per_rad2_s2
HOVER = PARAMS.mass_kg * PARAMS.gravity_mps2

thrust = st.floats(0.0, F_MAX, allow_nan=False)


def close(a: ControlInput, b: ControlInput, tol: float = 1e-9) -> bool:
    return all(math.isclose(x, y, rel_tol=tol, abs_tol=tol) for x, y in zip(a.as_tuple(), b.as_tuple(), strict=True))


def test_limits_come_from_rotor_speed() -> None:
    mixer = Mixer.from_params(dataclasses.replace(PARAMS, rotor_speed_min_rad_s=100.0))
    b = PARAMS.rotor_thrust_coeff_n_per_rad2_s2
    limits = (mixer.thrust_min_n, mixer.thrust_max_n)
    assert limits == pytest.approx((b * 100.0**2, b * PARAMS.rotor_speed_max_rad_s**2))
    assert min(mixer.allocate(ControlInput(0.0, 0.0, 0.0, 0.0))) == pytest.approx(b * 100.0**2)


@pytest.mark.parametrize(("motor", "roll", "pitch", "yaw"), [
    (1, -1, -1, -1),  # front-right, CCW: lifts the right side and the nose, reacts clockwise
    (2, +1, +1, -1),  # rear-left, CCW
    (3, +1, -1, +1),  # front-left, CW
    (4, -1, +1, +1),  # rear-right, CW
])
def test_each_motor_pushes_the_px4_way(motor: int, roll: int, pitch: int, yaw: int) -> None:
    """Body FLU, z up: +roll lowers the right side, +pitch lowers the nose, +yaw turns left."""
    thrusts = [0.0] * 4
    thrusts[motor - 1] = 2.0
    u = MIXER.wrench(tuple(thrusts))  # type: ignore[arg-type]
    assert u.thrust_n == pytest.approx(2.0)
    assert u.roll_nm == pytest.approx(roll * 2.0 * ARM)
    assert u.pitch_nm == pytest.approx(pitch * 2.0 * ARM)
    assert u.yaw_nm == pytest.approx(yaw * 2.0 * RATIO)


@given(st.tuples(thrust, thrust, thrust, thrust))
def test_round_trip_inside_the_limits(thrusts: tuple[float, float, float, float]) -> None:
    u = MIXER.wrench(thrusts)
    back = MIXER.allocate(u)
    assert back == pytest.approx(thrusts, abs=1e-9)
    assert close(MIXER.wrench(back), u)


@given(st.floats(-100.0, 100.0), st.floats(-10.0, 10.0), st.floats(-10.0, 10.0), st.floats(-2.0, 2.0))
def test_allocation_never_leaves_the_limits(t: float, roll: float, pitch: float, yaw: float) -> None:
    for f in MIXER.allocate(ControlInput(t, roll, pitch, yaw)):
        assert MIXER.thrust_min_n - 1e-9 <= f <= F_MAX + 1e-9


def test_too_much_thrust_gives_full_thrust() -> None:
    assert MIXER.allocate(ControlInput(100.0, 0.0, 0.0, 0.0)) == pytest.approx((F_MAX,) * 4)
    assert MIXER.allocate(ControlInput(-5.0, 0.0, 0.0, 0.0)) == pytest.approx((MIXER.thrust_min_n,) * 4)


def test_yaw_gives_way_to_roll_and_collective() -> None:
    """At hover, a roll the motors can give and a yaw they cannot: roll and thrust exact, yaw cut."""
    want = ControlInput(HOVER, 1.0, 0.0, 1.0)
    got = MIXER.wrench(MIXER.allocate(want))
    assert got.thrust_n == pytest.approx(HOVER)
    assert got.roll_nm == pytest.approx(1.0)
    assert got.pitch_nm == pytest.approx(0.0, abs=1e-12)
    assert 0.0 < got.yaw_nm < 1.0


def test_collective_moves_only_as_far_as_roll_needs() -> None:
    """Near full thrust a roll request is met by lowering the collective just enough."""
    want = ControlInput(0.95 * 4 * F_MAX, 0.5, 0.0, 0.0)
    f = MIXER.allocate(want)
    got = MIXER.wrench(f)
    assert got.roll_nm == pytest.approx(0.5)
    assert max(f) == pytest.approx(F_MAX)
    assert got.thrust_n == pytest.approx(4 * F_MAX - 0.5 / ARM)  # each motor moves 0.5 / (4 arm)


def test_impossible_roll_pitch_keeps_its_direction() -> None:
    want = ControlInput(HOVER, 6.0, -3.0, 0.0)
    f = MIXER.allocate(want)
    got = MIXER.wrench(f)
    assert got.roll_nm / got.pitch_nm == pytest.approx(-2.0)
    assert 0.0 < got.roll_nm < 6.0
    assert max(f) == pytest.approx(F_MAX) and min(f) == pytest.approx(MIXER.thrust_min_n)


def test_a_motor_at_full_thrust_with_almost_no_yaw_round_trips() -> None:
    """Found by the property test above: 2e-9 N m of yaw, one motor at full thrust and one at zero."""
    thrusts = (0.0, F_MAX, 5.9275, 4.0000001192092896)
    assert MIXER.allocate(MIXER.wrench(thrusts)) == pytest.approx(thrusts, abs=1e-9)
