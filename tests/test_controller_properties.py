"""Every controller, for any state in the flight envelope: finite commands inside the limits."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rasmc_offboard.core.controllers.factory import CONTROLLERS, make_controller
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.types import Reference, VehicleState

PROFILES = {name: load_profile(name) for name in ("paper_tuned", "f450")}


def bounded(limit: float):
    return st.floats(-limit, limit, allow_nan=False, allow_infinity=False)


envelope_states = st.builds(
    VehicleState, x=bounded(200), y=bounded(200), z=bounded(200), vx=bounded(20), vy=bounded(20), vz=bounded(10),
    phi=bounded(1.4), theta=bounded(1.4), psi=bounded(math.pi), p=bounded(10), q=bounded(10), r=bounded(5))
references = st.builds(
    Reference, x=bounded(200), y=bounded(200), z=bounded(200), vx=bounded(10), vy=bounded(10), vz=bounded(5),
    ax=bounded(10), ay=bounded(10), az=bounded(5), psi=bounded(math.pi))


@pytest.mark.parametrize("profile_name", sorted(PROFILES))
@pytest.mark.parametrize("name", CONTROLLERS)
@settings(max_examples=60, deadline=None)
@given(states=st.lists(st.tuples(envelope_states, references), min_size=1, max_size=6))
def test_commands_are_finite_and_limited(name: str, profile_name: str, states) -> None:
    profile = PROFILES[profile_name]
    ctrl = make_controller(name, profile)
    lim = profile.limits
    for k, (state, ref) in enumerate(states):
        t = k * 0.005
        target = ctrl.position.update(t, state, ref)
        torques = ctrl.attitude.update(t, state, target)
        values = (target.thrust_n, target.roll, target.pitch, target.yaw, torques.roll, torques.pitch, torques.yaw)
        assert all(math.isfinite(v) for v in values), values
        assert lim.thrust_min_n <= target.thrust_n <= lim.thrust_max_n
        tilt = math.acos(max(-1.0, min(1.0, math.cos(target.roll) * math.cos(target.pitch))))
        assert tilt <= lim.tilt_max_rad + 1e-9
        for value, limit in zip((torques.roll, torques.pitch, torques.yaw), lim.torque_max_nm):
            assert abs(value) <= limit + 1e-9
        assert all(math.isfinite(v) for v in ctrl.estimates().values())


@pytest.mark.parametrize("name", CONTROLLERS)
def test_deterministic(name: str) -> None:
    profile = PROFILES["paper_tuned"]
    outputs = []
    for _ in range(2):
        ctrl = make_controller(name, profile)
        trace = []
        for k in range(50):
            state = VehicleState(x=0.01 * k, vx=0.1, phi=0.01 * math.sin(k), psi=0.2)
            target = ctrl.position.update(k * 0.02, state, Reference(x=1.0, z=1.0, psi=0.3))
            torques = ctrl.attitude.update(k * 0.02, state, target)
            trace.append((target.thrust_n, target.roll, torques.roll, torques.yaw))
        outputs.append(trace)
    assert outputs[0] == outputs[1]
