"""PX4's takeoff on the bridge against real PX4 SIH's: how fast it climbs, how long it takes, overshoot.

The real one is the ``takeoff`` segment recorded in ``tests/data/real_sitl/px4_sih.json`` (AUTO.TAKEOFF
to ``MIS_TAKEOFF_ALT`` 2.5 m, then Hold); the bridge's is a NAV_TAKEOFF flown by the reference client in
lockstep (answering with holds) on each plant, instance 88, 127.0.0.1. Printed per trace: the climb
(start to end of the segment or of 12 s), the peak climb rate, the time from lift-off (15 cm up: SIH's
height estimate creeps 9 cm before the climb) to 90 % of the climb, and how far the vehicle rose above
where it ended. PX4's source (``FlightTaskAuto.cpp``) limits a takeoff below ``MPC_LAND_ALT1`` to
``MPC_TKO_SPEED`` and ``MPC_TKO_SPEED / MPC_TKO_RAMP_T`` (0.5 m/s^2) in its jerk-limited smoothing; the
bridge ramps its reference at ``MPC_TKO_SPEED`` and stops it at the target:

    python scripts/takeoff_profile.py
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient

ROOT = Path(__file__).resolve().parent.parent
RATE_HZ = 50.0


def describe(name: str, trace: list[tuple[float, float, float]]) -> str:
    """``trace``: (t s, height m, climb rate m/s), from the start of the takeoff."""
    start, end = trace[0][1], trace[-1][1]
    climb = end - start
    lift = next(t for t, z, _ in trace if z - start >= 0.15)
    t90 = next(t for t, z, _ in trace if z - start >= 0.9 * climb)
    peak = max(z for _, z, _ in trace)
    return (f"{name}: climbed {climb:.2f} m, peak rate {max(v for *_, v in trace):.2f} m/s, lift-off to 90 % "
            f"{t90 - lift:.2f} s, {peak - end:.2f} m above where it ended")


def real_trace() -> list[tuple[float, float, float]]:
    segment = json.loads((ROOT / "tests/data/real_sitl/px4_sih.json").read_text())["segments"]["takeoff"]
    rows = segment["position"]  # [t, x, y, z, vx, vy, vz], NED
    return [(r[0] - rows[0][0], -r[3], -r[6]) for r in rows]


def bridge_trace(plant: str, config: str, instance: int = 88) -> list[tuple[float, float, float]]:
    with BridgeProcess(["--instance", str(instance), "--lockstep", "--no-gcs", "--plant", plant,
                        "--config", str(ROOT / "config" / f"{config}.yaml")]):
        c = LockstepClient(instance)
        try:
            c.attach(RATE_HZ)
            tick = c.next_tick()
            c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan)
            t0, trace = tick.time_boot_ms, []
            for _ in range(round(12 * RATE_HZ)):
                c.answer_hold(tick)
                tick = c.next_tick()
                trace.append(((tick.time_boot_ms - t0) / 1000.0, -tick.position_ned[2], -tick.velocity_ned[2]))
        finally:
            c.close()
    return trace


def main() -> None:
    print(describe("real PX4 SIH (recorded)", real_trace()))
    for plant, config in (("f450", "f450"), ("paper", "paper_tuned")):
        print(describe(f"bridge, {plant} plant", bridge_trace(plant, config)))


if __name__ == "__main__":
    main()
