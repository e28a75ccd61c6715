"""Every sign of the paper-frame <-> MAVLink conversion, checked against rotation matrices."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rasmc_offboard.core import frames
from rasmc_offboard.core.types import VehicleState

angle = st.floats(-math.pi, math.pi, allow_nan=False)
tilt = st.floats(-1.4, 1.4, allow_nan=False)  # away from the pitch singularity
coord = st.floats(-1e4, 1e4, allow_nan=False)


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    return rz(yaw) @ ry(pitch) @ rx(roll)


def quat_matrix(q: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


NED_TO_ENU = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])
FLU_TO_FRD = np.diag([1, -1, -1])


def thrust_accel_enu(phi: float, theta: float, psi: float) -> np.ndarray:
    """Direction of body +z (FLU, the lift) in ENU: where collective thrust accelerates the vehicle."""
    return zyx(phi, theta, psi) @ np.array([0.0, 0.0, 1.0])


@given(angle, tilt, angle)
def test_euler_conversion_is_the_same_rotation(phi: float, theta: float, psi: float) -> None:
    roll, pitch, yaw = frames.euler_enu_to_ned(phi, theta, psi)
    r_enu_flu = zyx(phi, theta, psi)
    r_ned_frd = zyx(roll, pitch, yaw)
    np.testing.assert_allclose(NED_TO_ENU @ r_ned_frd @ FLU_TO_FRD, r_enu_flu, atol=1e-9)


@given(angle, tilt, angle)
def test_quaternion_matches_ned_matrix(phi: float, theta: float, psi: float) -> None:
    q = frames.quat_ned_from_enu_euler(phi, theta, psi)
    assert frames.quat_norm(q) == pytest.approx(1.0)
    r_ned_frd = NED_TO_ENU.T @ zyx(phi, theta, psi) @ FLU_TO_FRD.T
    np.testing.assert_allclose(quat_matrix(q), r_ned_frd, atol=1e-9)


@given(angle, tilt, angle)
def test_euler_round_trips(phi: float, theta: float, psi: float) -> None:
    back = frames.euler_ned_to_enu(*frames.euler_enu_to_ned(phi, theta, psi))
    assert back[0] == pytest.approx(phi)
    assert back[1] == pytest.approx(theta)
    assert frames.wrap_pi(back[2] - psi) == pytest.approx(0.0, abs=1e-12)
    via_q = frames.enu_euler_from_quat_ned(frames.quat_ned_from_enu_euler(phi, theta, psi))
    np.testing.assert_allclose(zyx(*via_q), zyx(phi, theta, psi), atol=1e-9)


@given(coord, coord, coord)
def test_vector_round_trips(a: float, b: float, c: float) -> None:
    assert frames.ned_to_enu(frames.enu_to_ned((a, b, c))) == (a, b, c)
    assert frames.frd_to_flu(frames.flu_to_frd((a, b, c))) == (a, b, c)


def test_vector_signs() -> None:
    assert frames.enu_to_ned((1.0, 0.0, 0.0)) == (0.0, 1.0, -0.0)  # east is NED y
    assert frames.enu_to_ned((0.0, 1.0, 0.0)) == (1.0, 0.0, -0.0)  # north is NED x
    assert frames.enu_to_ned((0.0, 0.0, 2.0))[2] == -2.0  # up is negative down
    assert frames.flu_to_frd((0.1, 0.2, 0.3)) == (0.1, -0.2, -0.3)  # rates (p, -q, -r)


def test_yaw_signs() -> None:
    assert frames.yaw_enu_to_ned(0.0) == pytest.approx(math.pi / 2)  # paper yaw 0 faces east
    assert frames.yaw_enu_to_ned(math.pi / 2) == pytest.approx(0.0)  # facing north is PX4 yaw 0
    assert frames.yaw_enu_to_ned(math.pi / 2 + 0.1) == pytest.approx(-0.1)  # CCW: NED yaw falls
    assert -math.pi <= frames.yaw_enu_to_ned(-math.pi) < math.pi
    assert frames.yaw_ned_to_enu(math.pi) == pytest.approx(-math.pi / 2)  # facing south


def test_positive_roll_accelerates_east_at_px4_yaw_zero() -> None:
    phi, theta, psi = frames.euler_ned_to_enu(0.1, 0.0, 0.0)
    a = thrust_accel_enu(phi, theta, psi)
    assert a[0] > 0.09 and abs(a[1]) < 1e-12  # east


def test_positive_pitch_accelerates_south_at_px4_yaw_zero() -> None:
    phi, theta, psi = frames.euler_ned_to_enu(0.0, 0.1, 0.0)
    a = thrust_accel_enu(phi, theta, psi)
    assert a[1] < -0.09 and abs(a[0]) < 1e-12  # south


def test_positive_roll_and_pitch_at_px4_yaw_east() -> None:
    a_roll = thrust_accel_enu(*frames.euler_ned_to_enu(0.1, 0.0, math.pi / 2))
    a_pitch = thrust_accel_enu(*frames.euler_ned_to_enu(0.0, 0.1, math.pi / 2))
    assert a_roll[1] < -0.09  # right of an east-facing vehicle is south
    assert a_pitch[0] < -0.09  # nose up accelerates backwards: west


def test_level_quaternion_at_yaw_zero_ned_is_identity() -> None:
    q = frames.quat_ned_from_enu_euler(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(q, (1.0, 0.0, 0.0, 0.0), atol=1e-12)


def test_hover_thrust_sign_and_scale() -> None:
    full = frames.full_thrust_from_hover(1.2, 9.81, 0.4)
    assert full == pytest.approx(1.2 * 9.81 / 0.4)
    hover = frames.thrust_to_normalised(1.2 * 9.81, full)
    assert hover == pytest.approx(0.4)  # positive: lift
    assert frames.normalised_to_thrust(hover, full) == pytest.approx(1.2 * 9.81)
    assert frames.thrust_body_frd(hover)[2] < 0.0  # thrust_body points along -z FRD: up
    # Up in FRD body (-z) is +z FLU: the same direction as the paper's U1.
    assert frames.frd_to_flu(frames.thrust_body_frd(hover))[2] == pytest.approx(hover)


def test_bad_scales_are_errors() -> None:
    with pytest.raises(ValueError):
        frames.thrust_to_normalised(1.0, 0.0)
    with pytest.raises(ValueError):
        frames.full_thrust_from_hover(1.0, 9.81, 0.0)
    with pytest.raises(ValueError):
        frames.euler_from_quat((0.0, 0.0, 0.0, 0.0))


def test_unnormalised_quaternion_and_gimbal_lock() -> None:
    q = tuple(2.0 * c for c in frames.quat_from_euler(0.2, -0.3, 1.0))
    np.testing.assert_allclose(frames.euler_from_quat(q), (0.2, -0.3, 1.0), atol=1e-12)
    pitch = frames.euler_from_quat(frames.quat_from_euler(0.0, math.pi / 2, 0.0))[1]
    assert pitch == pytest.approx(math.pi / 2)


@given(coord, coord, coord, angle, tilt, angle)
def test_state_round_trip(x: float, y: float, z: float, phi: float, theta: float, psi: float) -> None:
    s = VehicleState(x, y, z, 0.5 * x, -0.5 * y, 0.1 * z, phi, theta, psi, 0.1, -0.2, 0.3)
    back = frames.state_from_ned(*frames.state_to_ned(s))
    for a, b in zip(back.as_tuple()[:8], s.as_tuple()[:8], strict=True):
        assert a == pytest.approx(b)
    assert frames.wrap_pi(back.psi - s.psi) == pytest.approx(0.0, abs=1e-9)
    assert back.as_tuple()[9:] == pytest.approx(s.as_tuple()[9:])
