"""With the autopilot's attitude loop inside, no position observer feeds its lag back.

In attitude and rate setpoint modes the autopilot's attitude controller (0.15 s lag on the bridge's
PX4 SIH and ArduCopter ATC_INPUT_TC personalities, as measured on the real ones) sits between the
position loop and the vehicle. ADRC's position ESO, driven with the *commanded* thrust direction,
and FT-RASMC's observer, allowed to lump 0.05 rad of inner-loop lag, estimated that lag as a
disturbance and cancelled it through the same lag: on ``motor_loss_30`` both limit-cycled at
0.5-0.8 Hz until the oscillation guard ended the flight (ADRC on both autopilots, FT-RASMC on PX4).
The node now builds them with ``inner_loop="autopilot"``: the observers see the thrust along the
measured attitude only.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rasmc_offboard.core.controllers.factory import make_controller
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.lab.sitl import SitlOptions, run_sitl
from rasmc_offboard.onboard import exit_codes
from rasmc_offboard.onboard.flight_log import read_flight_log

F450 = load_profile("f450")
# Instances whose +-40 neighbours no other test uses (ports are shared 40 apart).
FLIGHTS = [("adrc", "px4", 237), ("adrc", "ardupilot", 238), ("ftrasmc", "px4", 239), ("ftrasmc", "ardupilot", 158)]


def test_the_factory_wires_the_observers_to_the_measured_attitude_only_for_the_autopilots_loop() -> None:
    assert make_controller("adrc", F450).position.observe_measured_attitude is False
    assert make_controller("adrc", F450, "autopilot").position.observe_measured_attitude is True
    assert make_controller("ftrasmc", F450).position.lag_max == pytest.approx(0.05)
    assert make_controller("ftrasmc", F450, "autopilot").position.lag_max == 0.0


@pytest.mark.parametrize(("controller", "autopilot", "instance"), FLIGHTS)
def test_observer_controllers_fly_a_motor_fault_on_attitude_setpoints_without_a_limit_cycle(
        tmp_path: Path, controller: str, autopilot: str, instance: int) -> None:
    result, code = run_sitl(SitlOptions(scenario="motor_loss_30", controller=controller, plant="f450", config="f450",
                                        instance=instance, setpoint="attitude", autopilot=autopilot,
                                        out_dir=tmp_path))
    assert code == exit_codes.DONE, result["outcome"]
    assert not result["failsafe"]["triggered"]
    fault = result["phases"]["fault"]
    assert fault["pos_err_max_m"] < 0.2 and fault["pos_err_rms_m"] < 0.06, fault
    steps = [s for s in read_flight_log(result["log"]).steps if s["t"] is not None and 12.0 <= s["t"] <= 20.0]
    for axis in (6, 7):  # the vehicle's own roll and pitch, after the fault's transient
        swing = max(s["state"][axis] for s in steps) - min(s["state"][axis] for s in steps)
        assert swing < 0.4, (axis, swing)  # measured 0.05-0.30 rad; the guard ends a flight at 0.5
