"""Is an autopilot's attitude response a lag behind a delay, or two lags? Both fits, on the same steps.

On the real PX4 SIH steps recorded in ``tests/data/real_sitl/px4_sih.json`` and on the bridge's PX4
personality flying the same steps (``tests/test_bridge_calibration.py``'s sequence, lockstep, on
127.0.0.1, instance 88): the node's fit (``attitude_response.fit``: a lag behind a delay) and a grid
fit of two lags in series, each with its RMS error:

    python scripts/response_shape.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from rasmc_offboard.onboard.attitude_response import fit
from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the calibration test's step sequence, flown the same way here
from tests.test_bridge_calibration import fly_steps, start_px4  # noqa: E402

TRACE = ROOT / "tests" / "data" / "real_sitl" / "px4_sih.json"
INSTANCE = 88


def two_lags(t: np.ndarray, command: np.ndarray, measured: np.ndarray) -> tuple[float, float, float]:
    """(RMS rad, lag 1 s, lag 2 s) of the best two first-order lags in series, on a 10 ms grid."""
    dt = float(np.median(np.diff(t)))
    best = (np.inf, 0.0, 0.0)
    for lag1 in np.arange(0.02, 0.3, 0.01):
        for lag2 in np.arange(0.0, 0.2, 0.01):
            a1, a2 = dt / (lag1 + dt), dt / (lag2 + dt)
            y1, y2 = np.empty_like(command), np.empty_like(command)
            y1[0] = y2[0] = measured[0]
            for k in range(1, len(command)):
                y1[k] = y1[k - 1] + a1 * (command[k - 1] - y1[k - 1])
                y2[k] = y2[k - 1] + a2 * (y1[k] - y2[k - 1])
            rms = float(np.sqrt(np.mean((y2 - measured) ** 2)))
            if rms < best[0]:
                best = (rms, float(lag1), float(lag2))
    return best


def report(name: str, segment: dict, axis: str) -> None:
    commands, attitude = np.array(segment["commands"]), np.array(segment["attitude"])
    t = attitude[:, 0]
    held = np.searchsorted(commands[:, 0], t, side="right") - 1  # the command in force at each sample
    keep = held >= 0
    column = 1 if axis == "roll" else 2
    command, measured, t = commands[held[keep], column], attitude[keep, 1 + column], t[keep]
    one = fit(t, np.c_[command, command], np.c_[measured, measured])
    rms, lag1, lag2 = two_lags(t, command, measured)
    print(f"{name} {axis}: lag + delay {one.lag_s:.2f} + {one.delay_s:.3f} s, RMS {one.fit_rms_rad * 1e3:.1f} mrad; "
          f"two lags {lag1:.2f} + {lag2:.2f} s, RMS {rms * 1e3:.1f} mrad")


def main() -> None:
    real = json.loads(TRACE.read_text())
    for axis in ("roll", "pitch"):
        report("PX4 SIH", real["segments"][f"{axis}_steps"], axis)
    with BridgeProcess(["--instance", str(INSTANCE), "--lockstep", "--lockstep-timeout", "5", "--no-gcs",
                        "--plant", "f450", "--autopilot", "px4"]):
        client = LockstepClient(INSTANCE)
        try:
            tick, hover = start_px4(client)
            segment = fly_steps(client, tick, "roll", real["step_rad"], 1.0, hover)
        finally:
            client.close()
    report("bridge PX4", segment, "roll")


if __name__ == "__main__":
    main()
