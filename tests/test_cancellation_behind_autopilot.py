"""Why FT-RASMC loses paper_helix's 1.5 Hz disturbance phase to LQR behind an autopilot's attitude loop.

With attitude setpoints the observer's cancellation ``-d_hat`` reaches the vehicle through the autopilot's
loop, which at 1.5 Hz answers at about -85 degrees on the bridge's PX4 (more than the 0.14 s identified at
the start, 70 degrees, says), and the estimate itself lags about 30: cancelling a disturbance through more
than 60 degrees of lag adds to it (``|1 - E R| > 1``). The same cancellation is what makes the start from the
ground good. Each statement of docs/ft-rasmc.md Sec. 7 on it is checked here on two lockstep flights: the
shipped profile and the ablation without the horizontal cancellation (``config/ablations/``).
"""

from __future__ import annotations

import cmath
import importlib.util
import math
import sys
from pathlib import Path
from types import ModuleType

from rasmc_offboard.lab.sitl import SitlOptions, run_sitl
from rasmc_offboard.onboard import exit_codes

ABLATION = "config/ablations/ftrasmc_no_horizontal_cancellation.yaml"


def _load_script(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, f"scripts/{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


harmonic_response = _load_script("harmonic_response")


def _fly(config: str, instance: int, out: Path) -> dict:
    result, code = run_sitl(SitlOptions(scenario="paper_helix", controller="ftrasmc", plant="paper", config=config,
                                        instance=instance, setpoint="attitude", out_dir=out))
    assert code == exit_codes.DONE, result["outcome"]
    return result


def test_the_cancellation_through_the_autopilots_lag_adds_to_the_fast_disturbance(tmp_path: Path) -> None:
    shipped = _fly("paper_tuned", 163, tmp_path / "shipped")
    ablated = _fly(ABLATION, 164, tmp_path / "ablated")

    harmonic = harmonic_response.analyse(shipped["log"])
    assert harmonic.hz == 1.5 and harmonic.window_s == (5.5, 10.0)
    for axis, response in harmonic.response.items():  # measured -81 to -89 degrees
        assert math.degrees(cmath.phase(response)) < -60.0, (axis, response)
    for axis, residual in harmonic.residual.items():  # measured 1.36-1.39
        assert residual is not None and residual > 1.2, (axis, residual)
    without = harmonic_response.analyse(ablated["log"])
    assert all(abs(e) < 0.05 for e in without.estimate.values() if e is not None)  # the ablation cancels nothing

    # so without it the disturbance phase is lower (measured 0.071 / 0.034 m against 0.102 / 0.044) ...
    for key in ("pos_err_max_m", "pos_err_rms_m"):
        assert ablated["phases"]["disturbance"][key] < shipped["phases"]["disturbance"][key], key
    # ... and the start, whose mismatch is slow, is worse (0.607 / 0.260 against 0.466 / 0.224)
    for key in ("pos_err_max_m", "pos_err_rms_m"):
        assert ablated["phases"]["nominal"][key] > shipped["phases"]["nominal"][key], key
