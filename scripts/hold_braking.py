"""PX4's Hold entered at speed, on the bridge against real PX4 SIH's: how far, how long, how far past.

The real one is the ``hold_braking`` segment recorded in ``tests/data/real_sitl/px4_sih.json`` (a 3 m/s
velocity stream in OFFBOARD for 5 s, then AUTO.LOITER; summarised by ``record_real_sitl.summarise``); the
bridge's is the same manoeuvre flown by the reference client in lockstep on the F450 plant (a position
setpoint 2.6 m ahead for 5 s, then Hold answered with holds), instance 88, 127.0.0.1. Printed: the speed
at Hold, the distance and time to fall below 0.1 m/s, how far past where it ended it went:

    python scripts/hold_braking.py
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink
from record_real_sitl import summarise

from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient

ROOT = Path(__file__).resolve().parent.parent
RATE_HZ = 50.0
PX4_OFFBOARD = 393216


def bridge_braking(instance: int = 88) -> str:
    with BridgeProcess(["--instance", str(instance), "--lockstep", "--no-gcs", "--plant", "f450",
                        "--config", str(ROOT / "config" / "f450.yaml")]):
        c = LockstepClient(instance)
        try:
            tick = c.takeoff(RATE_HZ)
            ahead = lambda t: c.answer_position(t, t.position_ned[0] + 2.6, 0.0, -2.5)  # noqa: E731
            tick = c.fly(tick, 1.2, ahead, RATE_HZ)
            c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0)
            tick = c.fly(c.fly_until_mode(tick, PX4_OFFBOARD, ahead, RATE_HZ), 5.0, ahead, RATE_HZ)
            tick = c.next_tick()
            x0, speed, t0 = tick.position_ned[0], math.hypot(*tick.velocity_ned[:2]), tick.time_boot_ms
            c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 3)  # AUTO.LOITER
            stop, farthest = None, 0.0
            for _ in range(round(12 * RATE_HZ)):
                c.answer_hold(tick)
                tick = c.next_tick()
                farthest = max(farthest, tick.position_ned[0] - x0)
                if stop is None and math.hypot(*tick.velocity_ned[:2]) < 0.1:
                    stop = ((tick.time_boot_ms - t0) / 1000.0, tick.position_ned[0] - x0)
        finally:
            c.close()
    end = tick.position_ned[0] - x0
    return (f"bridge, f450 plant: from {speed:.2f} m/s, below 0.1 m/s after {stop[0]:.2f} s and {stop[1]:.2f} m; "
            f"ended {end:.2f} m on, {farthest - end:.2f} m past that at most")


def main() -> None:
    real = summarise(json.loads((ROOT / "tests/data/real_sitl/px4_sih.json").read_text()))["hold_braking"]
    print(f"real PX4 SIH (recorded): from {real['speed_at_hold_mps']:.2f} m/s, below 0.1 m/s after "
          f"{real['time_to_0.1mps_s']:.2f} s and {real['distance_m']:.2f} m")
    print(bridge_braking())


if __name__ == "__main__":
    main()
