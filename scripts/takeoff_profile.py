"""PX4's takeoff on the bridge against real PX4 SIH's: how fast it climbs, how long it takes, overshoot.

The real one is the ``takeoff`` segment recorded in ``tests/data/real_sitl/px4_sih.json`` (AUTO.TAKEOFF
to ``MIS_TAKEOFF_ALT`` 2.5 m, then Hold); the bridge's is a NAV_TAKEOFF flown by the reference client in
lockstep (answering with holds) on each plant, instance 88, 127.0.0.1. Printed per trace: the climb
(start to end of the segment or of 12 s), the peak climb rate, the time from lift-off (15 cm up: SIH's
height estimate creeps 9 cm before the climb) to 90 % of the climb, and how far the vehicle rose above
where it ended (``px4_takeoff.ClimbProfile``). The bridge flies PX4's rules (``sim_bridge/px4_takeoff.py``):

    python scripts/takeoff_profile.py
"""

from __future__ import annotations

import json
from pathlib import Path

from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient
from sim_bridge.px4_takeoff import ClimbProfile

ROOT = Path(__file__).resolve().parent.parent
RATE_HZ = 50.0


def braking(trace: list[tuple[float, float, float]]) -> str:
    """Hold's stop: from the last sample climbing at 0.6 m/s or more to the next below 0.1 m/s."""
    i = max(k for k, (*_, v) in enumerate(trace) if v >= 0.6)
    j = next(k for k in range(i, len(trace)) if trace[k][2] < 0.1)
    return (f"braked from {trace[i][2]:.2f} m/s to below 0.1 m/s in {trace[j][0] - trace[i][0]:.2f} s and "
            f"{trace[j][1] - trace[i][1]:.2f} m")


def describe(name: str, trace: list[tuple[float, float, float]]) -> str:
    p = ClimbProfile.of(trace)
    return (f"{name}: climbed {p.climb_m:.2f} m, peak rate {p.peak_rate_mps:.2f} m/s, lift-off to 90 % "
            f"{p.liftoff_to_90_s:.2f} s, {p.above_end_m:.2f} m above where it ended; {braking(trace)}")


def real_trace() -> list[tuple[float, float, float]]:
    segment = json.loads((ROOT / "tests/data/real_sitl/px4_sih.json").read_text())["segments"]["takeoff"]
    rows = segment["position"]  # [t, x, y, z, vx, vy, vz], NED
    return [(r[0] - rows[0][0], -r[3], -r[6]) for r in rows]


def bridge_trace(plant: str, config: str, instance: int = 88) -> list[tuple[float, float, float]]:
    with BridgeProcess(["--instance", str(instance), "--lockstep", "--no-gcs", "--plant", plant,
                        "--config", str(ROOT / "config" / f"{config}.yaml")]):
        c = LockstepClient(instance)
        try:
            return c.climb_trace(RATE_HZ, 12.0)
        finally:
            c.close()


def main() -> None:
    print(describe("real PX4 SIH (recorded)", real_trace()))
    for plant, config in (("f450", "f450"), ("paper", "paper_tuned")):
        print(describe(f"bridge, {plant} plant", bridge_trace(plant, config)))


if __name__ == "__main__":
    main()
