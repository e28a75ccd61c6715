"""Build a controller (both loops) by name from a vehicle profile."""

from __future__ import annotations

import dataclasses
from typing import Literal

from rasmc_offboard.core.config import InputError
from rasmc_offboard.core.controllers import CONTROLLERS
from rasmc_offboard.core.controllers.adrc import AdrcAttitude, AdrcPosition
from rasmc_offboard.core.controllers.allocation import QuadXAllocation
from rasmc_offboard.core.controllers.base import CommandFilter, DualLoop, ThrustLimits
from rasmc_offboard.core.controllers.ftrasmc import make_ftrasmc
from rasmc_offboard.core.controllers.lqr import LqrAttitude, LqrPosition
from rasmc_offboard.core.controllers.pid import PidAttitude, PidPosition
from rasmc_offboard.core.controllers.rasmc import RasmcAttitude, RasmcPosition
from rasmc_offboard.core.profile import Profile

# Whose attitude loop flies the vehicle: ours (torque setpoints, offline) or the autopilot's.
InnerLoop = Literal["own", "autopilot"]


def thrust_limits(profile: Profile) -> ThrustLimits:
    lim = profile.limits
    return ThrustLimits(profile.vehicle.mass_kg, lim.tilt_max_rad, lim.thrust_min_n, lim.thrust_max_n,
                        lim.vertical_accel_min_mps2)


def command_filter(profile: Profile) -> CommandFilter:
    f = profile.command_filter
    return CommandFilter(f.natural_frequency_rad_s, f.damping, profile.loops.attitude_hz)


def make_controller(name: str, profile: Profile, inner_loop: InnerLoop = "own") -> DualLoop:
    """The controller ``name`` with the profile's gains.

    ``inner_loop="autopilot"`` when the node sends attitude or rate setpoints, so the autopilot's own
    attitude controller (with its 0.1-0.2 s lag) sits between the position loop and the vehicle: the
    position observers (ADRC's, FT-RASMC's) then see the thrust along the *measured* attitude only and
    never lump that lag into their disturbance estimate, which would feed it back as a limit cycle
    (measured on the bridge's PX4 and ArduPilot personalities, ``tests/test_inner_loop.py``).
    """
    v, loops = profile.vehicle, profile.loops
    if name == "rasmc":
        gains = profile.controllers.rasmc
        return DualLoop(
            "rasmc",
            RasmcPosition(gains.position, v.mass_kg, v.gravity_mps2, thrust_limits(profile), loops.position_hz),
            RasmcAttitude(gains.attitude, v.inertia_kgm2, profile.limits.torque_max_nm, command_filter(profile),
                          loops.attitude_hz),
        )
    if name == "ftrasmc":
        allocation = (QuadXAllocation(v.arm_length_m, v.rotor_torque_ratio_m)
                      if v.arm_length_m is not None and v.rotor_torque_ratio_m is not None else None)
        gains = profile.controllers.ftrasmc
        if inner_loop == "autopilot":
            gains = dataclasses.replace(gains, position=dataclasses.replace(gains.position, lag_lumped_max_rad=0.0))
        return make_ftrasmc(gains, v.mass_kg, v.inertia_kgm2, v.drag_translational_ns_m,
                            v.drag_rotational_nms_rad, v.gravity_mps2, thrust_limits(profile),
                            profile.limits.torque_max_nm, command_filter(profile), loops.position_hz,
                            loops.attitude_hz, allocation)
    if name == "adrc":
        gains = profile.controllers.adrc
        return DualLoop(
            "adrc",
            AdrcPosition(gains, v.gravity_mps2, thrust_limits(profile), loops.position_hz,
                         observe_measured_attitude=inner_loop == "autopilot"),
            AdrcAttitude(gains, v.inertia_kgm2, profile.limits.torque_max_nm, command_filter(profile),
                         loops.attitude_hz),
        )
    if name == "lqr":
        gains = profile.controllers.lqr
        return DualLoop(
            "lqr",
            LqrPosition(gains, v.gravity_mps2, thrust_limits(profile), loops.position_hz),
            LqrAttitude(gains, v.inertia_kgm2, profile.limits.torque_max_nm, command_filter(profile)),
        )
    if name == "pid":
        gains = profile.controllers.pid
        return DualLoop(
            "pid",
            PidPosition(gains, v.gravity_mps2, thrust_limits(profile), loops.position_hz),
            PidAttitude(gains, v.inertia_kgm2, profile.limits.torque_max_nm, loops.attitude_hz),
        )
    raise InputError(f"unknown controller '{name}'; expected one of {', '.join(CONTROLLERS)}")
