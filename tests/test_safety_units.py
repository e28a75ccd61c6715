"""Safety behaviours that need no flight: the adaptive laws' projection, driven until it binds."""

from __future__ import annotations

import dataclasses

import pytest

from rasmc_offboard.core.controllers.factory import make_controller
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.types import AttitudeTarget, Reference, VehicleState

TUNED = load_profile("paper_tuned")
DRAG_MAX, SIGMA_MAX, DRAG_START = 0.2, 0.5, 0.1


def fast_adaptation():
    """paper_tuned with small bounds and fast laws, so that a few seconds of error reach every bound."""
    rasmc = TUNED.controllers.rasmc
    bounds = {"drag_initial": (DRAG_START,) * 3, "drag_max": (DRAG_MAX,) * 3, "sigma_max": (SIGMA_MAX,) * 3,
              "lam": (1.0,) * 3, "deadzone": 0.0}
    gains = dataclasses.replace(rasmc, position=dataclasses.replace(rasmc.position, gamma=(0.5,) * 3, **bounds),
                                attitude=dataclasses.replace(rasmc.attitude, gamma=(1.0,) * 3, **bounds))
    profile = dataclasses.replace(TUNED, controllers=dataclasses.replace(TUNED.controllers, rasmc=gains))
    return make_controller("rasmc", profile)


def check_bounds(history: list[dict[str, float]], drag: list[str], sigma: list[str]) -> None:
    """Inside the bounds all along, and each estimate passed through the inside on its way (it adapted)."""
    for names, top in ((drag, DRAG_MAX), (sigma, SIGMA_MAX)):
        for name in names:
            values = [est[name] for est in history]
            assert min(values) >= 0.0 and max(values) <= top, (name, min(values), max(values))
            assert any(0.0 < v < top and v != DRAG_START for v in values), name


@pytest.mark.parametrize(("speed", "bound"), [(1.0, DRAG_MAX), (-1.0, 0.0)])
def test_position_loop_estimates_stop_at_their_bounds(speed: float, bound: float) -> None:
    """``k' = gamma v s / m``: moving at ``speed`` while asked to go at 1 m/s faster keeps ``s = 1``, so the
    drag estimate runs up (``v s > 0``) to ``drag_max`` or down (``v s < 0``) to 0; ``sigma' = lambda |s|`` runs
    up to ``sigma_max``. Each must stop there, exactly, and stay."""
    ctrl = fast_adaptation()
    state = VehicleState(z=5.0, vx=speed, vy=speed, vz=speed)
    ref = Reference(z=5.0, vx=speed + 1.0, vy=speed + 1.0, vz=speed + 1.0)
    history = []
    for k in range(500):  # 10 s at 50 Hz
        ctrl.position.update(k * 0.02, state, ref)
        history.append(ctrl.position.estimates())
    drag, sigma = ["kx", "ky", "kz"], ["sigma_x", "sigma_y", "sigma_z"]
    check_bounds(history, drag, sigma)
    final = history[-1]
    assert [final[n] for n in drag] == [bound] * 3
    assert [final[n] for n in sigma] == [SIGMA_MAX] * 3


@pytest.mark.parametrize(("rate", "angle", "bound"), [(0.1, -0.5, DRAG_MAX), (0.5, 0.0, 0.0)])
def test_attitude_loop_estimates_stop_at_their_bounds(rate: float, angle: float, bound: float) -> None:
    """``k' = gamma w s / I`` with ``s = e' + c e``: tilted ``angle`` from a level command while turning at
    ``rate`` gives ``w s > 0`` (the drag estimate runs up to ``drag_max``); level and turning gives ``w s < 0``
    (down to 0). ``sigma`` runs up to ``sigma_max`` either way."""
    ctrl = fast_adaptation()
    state = VehicleState(z=5.0, phi=angle, theta=angle, psi=angle, p=rate, q=rate, r=rate)
    target = AttitudeTarget(10.0, 0.0, 0.0, 0.0)
    history = []
    for k in range(2000):  # 10 s at 200 Hz
        ctrl.attitude.update(k * 0.005, state, target)
        history.append(ctrl.attitude.estimates())
    drag, sigma = ["k1", "k2", "k3"], ["sigma_phi", "sigma_theta", "sigma_psi"]
    check_bounds(history, drag, sigma)
    final = history[-1]
    assert [final[n] for n in drag] == [bound] * 3
    assert [final[n] for n in sigma] == [SIGMA_MAX] * 3
