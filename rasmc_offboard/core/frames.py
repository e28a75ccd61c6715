"""The one place where the paper's frames meet MAVLink's.

Paper (``types.py``): inertial ENU with z up (x east, y north), body FLU (x forward, y left,
z up), ZYX Euler angles (roll ``phi``, pitch ``theta``, yaw ``psi`` measured from east,
counter-clockwise). MAVLink (PX4, ArduPilot): local NED (x north, y east, z down), body FRD,
ZYX Euler angles with yaw measured from north, clockwise; quaternions ``w, x, y, z``
(Hamilton) rotating body FRD into NED; thrust normalised to ``0..1`` along body -z (FRD).

The two attitude descriptions are the same rotation, exactly (not a small-angle step):
``R_enu_flu = A R_ned_frd B`` with ``A = Rx(pi) Rz(-pi/2)`` and ``B = Rx(pi)``, which gives
``Rz(pi/2 - psi_ned) Ry(-theta_ned) Rx(phi_ned)``. Hence ``phi_ned = phi``,
``theta_ned = -theta``, ``psi_ned = pi/2 - psi`` (wrapped), and body vectors (rates, torques)
map as ``(x, -y, -z)``.

Nothing here imports ``sim_bridge``: the companion node uses this module too.
"""

from __future__ import annotations

import math

from rasmc_offboard.core.types import VehicleState

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

_TWO_PI = 2.0 * math.pi


def wrap_pi(angle: float) -> float:
    """``angle`` in ``[-pi, pi)``."""
    return (angle + math.pi) % _TWO_PI - math.pi


def euler_to_body_rates(phi: float, theta: float, dphi: float, dtheta: float, dpsi: float) -> Vec3:
    """ZYX Euler-angle rates to body rates (p, q, r) at roll ``phi`` and pitch ``theta`` (any one frame pair)."""
    sph, cph = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    return dphi - sth * dpsi, cph * dtheta + sph * cth * dpsi, -sph * dtheta + cph * cth * dpsi


# --- vectors -----------------------------------------------------------------------------


def enu_to_ned(v: Vec3) -> Vec3:
    """A position, velocity, acceleration or force from inertial ENU to local NED."""
    return (v[1], v[0], -v[2])


def ned_to_enu(v: Vec3) -> Vec3:
    """A position, velocity, acceleration or force from local NED to inertial ENU."""
    return (v[1], v[0], -v[2])


def flu_to_frd(v: Vec3) -> Vec3:
    """A body vector (rates, torques, forces) from FLU to FRD."""
    return (v[0], -v[1], -v[2])


def frd_to_flu(v: Vec3) -> Vec3:
    """A body vector (rates, torques, forces) from FRD to FLU."""
    return (v[0], -v[1], -v[2])


# --- Euler angles ------------------------------------------------------------------------


def euler_enu_to_ned(phi: float, theta: float, psi: float) -> Vec3:
    """Paper ZYX Euler angles (ENU/FLU) to MAVLink ZYX Euler angles (NED/FRD), yaw wrapped."""
    return (phi, -theta, wrap_pi(0.5 * math.pi - psi))


def euler_ned_to_enu(roll: float, pitch: float, yaw: float) -> Vec3:
    """MAVLink ZYX Euler angles (NED/FRD) to the paper's (ENU/FLU), yaw wrapped."""
    return (roll, -pitch, wrap_pi(0.5 * math.pi - yaw))


def yaw_enu_to_ned(psi: float) -> float:
    return wrap_pi(0.5 * math.pi - psi)


def yaw_ned_to_enu(yaw: float) -> float:
    return wrap_pi(0.5 * math.pi - yaw)


# --- quaternions (w, x, y, z; body FRD -> NED) -------------------------------------------


def quat_from_euler(roll: float, pitch: float, yaw: float) -> Quat:
    """The Hamilton quaternion of ZYX Euler angles ``Rz(yaw) Ry(pitch) Rx(roll)`` (any frame pair)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def euler_from_quat(q: Quat) -> Vec3:
    """ZYX Euler angles of a Hamilton quaternion; ``q`` need not be exactly unit length.

    Pitch is clamped to +-pi/2 at the singularity (``asin`` of a value rounded past 1).
    """
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0:
        raise ValueError("zero or non-finite quaternion")
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(1.0 if s > 1.0 else -1.0 if s < -1.0 else s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def quat_ned_from_enu_euler(phi: float, theta: float, psi: float) -> Quat:
    """The MAVLink attitude quaternion (FRD -> NED) of a paper attitude."""
    return quat_from_euler(*euler_enu_to_ned(phi, theta, psi))


def enu_euler_from_quat_ned(q: Quat) -> Vec3:
    """The paper attitude (phi, theta, psi) of a MAVLink attitude quaternion (FRD -> NED)."""
    return euler_ned_to_enu(*euler_from_quat(q))


def quat_norm(q: Quat) -> float:
    return math.sqrt(sum(c * c for c in q))


# --- thrust ------------------------------------------------------------------------------


def thrust_to_normalised(thrust_n: float, full_thrust_n: float) -> float:
    """Collective thrust (N, along body +z FLU, i.e. upwards when level) to MAVLink's ``0..1``.

    MAVLink's normalised thrust acts along body -z FRD (``thrust_body = [0, 0, -T]``): the same
    physical direction, so the sign is positive for lift. The scale ``full_thrust_n`` is the
    thrust at 1.0; with PX4's hover estimate it is ``m g / MPC_THR_HOVER``.
    """
    if not full_thrust_n > 0.0:
        raise ValueError(f"full_thrust_n must be positive, got {full_thrust_n!r}")
    return thrust_n / full_thrust_n


def normalised_to_thrust(thrust: float, full_thrust_n: float) -> float:
    """MAVLink normalised thrust to newtons along body +z FLU (see ``thrust_to_normalised``)."""
    if not full_thrust_n > 0.0:
        raise ValueError(f"full_thrust_n must be positive, got {full_thrust_n!r}")
    return thrust * full_thrust_n


def full_thrust_from_hover(mass_kg: float, gravity: float, hover_thrust: float) -> float:
    """The thrust at normalised 1.0 implied by a hover thrust (PX4's ``MPC_THR_HOVER``)."""
    if not 0.0 < hover_thrust <= 1.0:
        raise ValueError(f"hover thrust must be in (0, 1], got {hover_thrust!r}")
    return mass_kg * gravity / hover_thrust


def thrust_body_frd(thrust: float) -> Vec3:
    """The ``thrust_body`` vector MAVLink uses for a normalised collective thrust."""
    return (0.0, 0.0, -thrust)


# --- whole states ------------------------------------------------------------------------


def state_from_ned(position_ned: Vec3, velocity_ned: Vec3, euler_ned: Vec3, rates_frd: Vec3) -> VehicleState:
    """A paper-frame state from what MAVLink telemetry carries (LOCAL_POSITION_NED, ATTITUDE)."""
    x, y, z = ned_to_enu(position_ned)
    vx, vy, vz = ned_to_enu(velocity_ned)
    phi, theta, psi = euler_ned_to_enu(*euler_ned)
    p, q, r = frd_to_flu(rates_frd)
    return VehicleState(x, y, z, vx, vy, vz, phi, theta, psi, p, q, r)


def state_to_ned(s: VehicleState) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """``(position_ned, velocity_ned, euler_ned, rates_frd)`` of a paper-frame state."""
    return (enu_to_ned((s.x, s.y, s.z)), enu_to_ned((s.vx, s.vy, s.vz)),
            euler_enu_to_ned(s.phi, s.theta, s.psi), flu_to_frd((s.p, s.q, s.r)))
