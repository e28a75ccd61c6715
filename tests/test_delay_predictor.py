"""The state a delay ahead (``onboard/delay_predictor.py``), and the node flying on it.

Offline: on a vehicle whose tilt acts a pure delay late, in a constant disturbance the commands do not
explain, the prediction made ``D`` before is where the vehicle then is. Over the bridge (ArduPilot,
attitude setpoints, lockstep): FT-RASMC tracks the circle closer with the prediction than without.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rasmc_offboard.core.controllers.factory import make_controller
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.types import AttitudeTarget, Reference, VehicleState
from rasmc_offboard.lab.sitl import SitlOptions, run_sitl
from rasmc_offboard.onboard import exit_codes
from rasmc_offboard.onboard.delay_predictor import DelayPredictor
from rasmc_offboard.onboard.flight_log import read_flight_log

MASS, G, DT = 1.5, 9.81, 0.02


def _fly_delayed(delay_s: float, horizon_s: float, disturbance: float, steps: int = 300
                 ) -> list[tuple[float, float, float, float]]:
    """A point mass whose pitch command acts ``delay_s`` late, pushed by ``disturbance`` m/s^2 along x;
    per step: (x, predicted x made ``horizon_s`` earlier, vx, the predicted vx)."""
    p = DelayPredictor(MASS)
    p.horizon_s = horizon_s
    lag = round(delay_s / DT)
    issued: list[AttitudeTarget] = []
    x = v = 0.0
    predictions: dict[int, VehicleState] = {}
    out = []
    for k in range(steps):
        t = k * DT
        st = VehicleState(x=x, vx=v, z=2.0)
        p.observe(t, st)
        predictions[k + round(horizon_s / DT)] = p.predict(t, st)
        if k in predictions and k > 100:
            out.append((x, predictions[k].x, v, predictions[k].vx))
        pitch = 0.2 * math.sin(2.0 * t)
        target = AttitudeTarget(MASS * G / math.cos(pitch), 0.0, pitch, 0.0)
        p.commanded(t, target)
        issued.append(target)
        acting = issued[k - lag].pitch if k >= lag else 0.0
        a = G * math.tan(acting) + disturbance
        x += v * DT + 0.5 * a * DT * DT
        v += a * DT
    return out


def test_on_a_pure_delay_the_prediction_is_where_the_vehicle_then_is() -> None:
    for x, predicted, v, predicted_v in _fly_delayed(0.10, 0.10, disturbance=0.7):
        assert predicted == pytest.approx(x, abs=2e-4) and predicted_v == pytest.approx(v, abs=2e-3)


def test_the_prediction_carries_the_acceleration_the_commands_do_not_explain() -> None:
    """What the disturbance term is for: the commands alone predict ``d D^2 / 2`` short."""
    p = DelayPredictor(MASS)
    p.horizon_s = 0.1
    hover = AttitudeTarget(MASS * G, 0.0, 0.0, 0.0)
    v = 0.0
    for k in range(200):  # hovering level in a 1 m/s^2 push: only the disturbance moves it
        p.observe(k * DT, VehicleState(vx=v))
        p.commanded(k * DT, hover)
        v += 1.0 * DT
    assert p.disturbance[0] == pytest.approx(1.0, abs=1e-3)
    ahead = p.predict(200 * DT, VehicleState(vx=v))
    assert ahead.x == pytest.approx(v * 0.1 + 0.5 * 0.1**2, abs=1e-4) and ahead.vx == pytest.approx(v + 0.1, abs=1e-4)


def test_no_horizon_or_no_command_yet_predicts_nothing() -> None:
    p = DelayPredictor(MASS)
    st = VehicleState(x=1.0, vx=2.0, phi=0.1)
    assert p.predict(0.0, st) == st  # horizon 0
    p.horizon_s = 0.1
    assert p.predict(0.0, st) == st  # nothing commanded yet
    p.commanded(0.0, AttitudeTarget(MASS * G, 0.3, 0.0, 0.0))
    ahead = p.predict(0.0, st)
    assert ahead.phi == 0.3 and ahead.z == st.z and ahead.vz == st.vz  # the command that will act; z measured
    assert ahead.x == pytest.approx(1.0 + 2.0 * 0.1)  # the roll has not acted yet: x carries on


def test_ftrasmc_measures_its_noise_on_the_vehicle_not_on_the_prediction() -> None:
    """The prediction's steps follow the commands, which the noise meter would read as noise."""
    ctrl = make_controller("ftrasmc", load_profile("paper_tuned"), "autopilot")
    pos = ctrl.position
    for k in range(300):
        t, measured = k * DT, VehicleState(x=0.1 * k * DT, vx=0.1, z=2.0)
        ctrl.measure(t, measured)
        jumpy = VehicleState(x=measured.x + 0.003 * (k % 2), vx=0.1, z=2.0)  # 3 mm alternating
        pos.update(t, jumpy, Reference(z=2.0))
    est = pos.estimates()
    assert est["pos_noise_x_m"] < 1e-4 and est["observer_bw_x"] == pytest.approx(40.0)


@pytest.mark.parametrize("profile", ["paper_tuned", "f450"])  # scheduled observers, fixed observers
def test_ftrasmc_limits_only_its_horizontal_observers(profile: str) -> None:
    ctrl = make_controller("ftrasmc", load_profile(profile), "autopilot")
    vertical = ctrl.position.axes[2].observer.bandwidth
    ctrl.limit_horizontal_observers(5.0)
    for k in range(100):
        ctrl.position.update(k * DT, VehicleState(z=2.0), Reference(z=2.0))
    est = ctrl.position.estimates()
    assert est["observer_bw_x"] <= 5.0 and est["observer_bw_y"] <= 5.0
    assert est["observer_bw_z"] == pytest.approx(vertical if profile == "f450" else 40.0)


def test_over_ardupilots_attitude_loop_ftrasmc_tracks_the_circle_closer_with_the_prediction(tmp_path: Path) -> None:
    """Measured on the bridge: 0.048 / 0.023 m (max / RMS) without, 0.031 / 0.014 with; on real ArduCopter
    0.035 / 0.022 and 0.031 / 0.019 (docs/real-sitl-results.md). Both without the led feed-forward (off on
    ArduPilot unless asked for), which alone gives 0.038 / 0.016 here and leaves the prediction nothing to add
    (docs/behind-the-autopilot.md, "The feed-forward, led")."""
    on, off = tmp_path / "on.yaml", tmp_path / "off.yaml"
    on.write_text("base: f450\nname: f450_prediction\nnode: {attitude_prediction: true, feedforward_lead: false}\n")
    off.write_text("base: f450\nname: f450_no_lead\nnode: {feedforward_lead: false}\n")
    tracking = {}
    for name, config in (("with", str(on)), ("without", str(off))):
        result, code = run_sitl(SitlOptions(scenario="prototype_circle", controller="ftrasmc", plant="f450",
                                            config=config, instance=343, autopilot="ardupilot",
                                            setpoint="attitude", out_dir=tmp_path / name))
        assert code == exit_codes.DONE, result["outcome"]
        fits = [e for e in result["events"] if e.get("event") == "position_loop_fit"]
        assert fits and all((e["predicted_s"] > 0.0) == (name == "with") for e in fits)
        logged = [s for s in read_flight_log(result["log"]).steps if "predicted" in s]
        assert bool(logged) == (name == "with")  # x, y, vx, vy ahead and the unexplained acceleration, per step
        tracking[name] = result["phases"]["tracking"]
    assert tracking["with"]["pos_err_rms_m"] < 0.75 * tracking["without"]["pos_err_rms_m"], tracking
    assert tracking["with"]["pos_err_max_m"] < tracking["without"]["pos_err_max_m"], tracking


def test_a_non_finite_command_is_not_predicted_on() -> None:
    """The node sends the last good setpoint instead of a NaN one; the prediction assumes the same."""
    p = DelayPredictor(MASS)
    p.horizon_s = 0.1
    good = AttitudeTarget(MASS * G, 0.0, 0.1, 0.0)
    p.commanded(0.0, good)
    expected = p.predict(0.02, VehicleState(vx=1.0))
    p.commanded(0.02, AttitudeTarget(math.nan, 0.0, 0.1, 0.0))
    assert p.predict(0.02, VehicleState(vx=1.0)) == expected
