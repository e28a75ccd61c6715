"""Benchmark of the bridge: cost per physics step, realtime telemetry jitter, lockstep speed.

``bridge_bench()`` returns plain numbers (the ``bench`` CLI prints them):

- ``step_cost_us``: wall time per physics step of the whole bridge loop (plant, autopilot at
  250 Hz, PX4's onboard telemetry encoded and sent), hovering, in process, unpaced.
- ``telemetry_jitter_ms``: for ATTITUDE (100 Hz) and LOCAL_POSITION_NED (30 Hz) as a client on
  the API port receives them from a realtime bridge subprocess, ``|interval - nominal|`` p50/p99.
- ``lockstep_rtf``: simulated / wall seconds of ``paper_helix`` (1 kHz physics) flown in lockstep
  by the reference client at 50 Hz (position + velocity + acceleration setpoints along the helix).
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import frames
from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.core.trajectories import make_trajectory
from sim_bridge.bridge import Bridge, BridgeOptions
from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient, Tick

BENCH_INSTANCE = 190  # ports 14730, 14770, 18760: away from PX4 SITL's usual 0..9


def step_cost_us(sim_s: float = 10.0, instance: int = BENCH_INSTANCE) -> float:
    bridge = Bridge(BridgeOptions(instance=instance, time_mode="speed", speed=math.inf, gcs=False))
    try:
        ap = bridge.ap
        ap.arm(False)
        ap.takeoff(None)
        bridge.run(lambda: False, until_s=3.0)  # warm up (and climb) first
        steps0, wall0 = ap.steps, time.perf_counter()
        bridge.run(lambda: False, until_s=3.0 + sim_s)
        return (time.perf_counter() - wall0) / (ap.steps - steps0) * 1e6
    finally:
        bridge.close()


def _jitter(times: list[float], nominal_s: float) -> dict[str, float]:
    dev = np.abs(np.diff(np.asarray(times)) - nominal_s) * 1e3
    return {"p50": round(float(np.percentile(dev, 50)), 3), "p99": round(float(np.percentile(dev, 99)), 3),
            "samples": len(dev)}


def telemetry_jitter_ms(wall_s: float = 5.0, instance: int = BENCH_INSTANCE + 1) -> dict[str, dict[str, float]]:
    arrivals: dict[int, list[float]] = {30: [], 32: []}
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 14540 + instance))
        sock.settimeout(1.0)
        with BridgeProcess(["--instance", str(instance), "--no-gcs"]):
            end = time.perf_counter() + wall_s
            while time.perf_counter() < end:
                data = sock.recv(65535)
                now = time.perf_counter()
                if len(data) >= 10 and data[0] == 0xFD:
                    msg_id = int.from_bytes(data[7:10], "little")
                    if msg_id in arrivals:
                        arrivals[msg_id].append(now)
    return {"ATTITUDE_100Hz": _jitter(arrivals[30][50:], 0.010),
            "LOCAL_POSITION_NED_30Hz": _jitter(arrivals[32][15:], 0.033)}


def lockstep_rtf(instance: int = BENCH_INSTANCE + 2, rate_hz: float = 50.0) -> dict[str, float]:
    scenario = load_scenario("paper_helix")
    reference = make_trajectory(scenario.trajectory)
    with BridgeProcess(["--instance", str(instance), "--lockstep", "--no-gcs", "--scenario", "paper_helix"]):
        c = LockstepClient(instance)
        try:
            tick = c.takeoff(rate_hz)

            def follow(t: Tick, ts: float) -> None:
                r = reference(ts)
                n, e, d = frames.enu_to_ned((r.x, r.y, r.z))
                vn, ve, vd = frames.enu_to_ned((r.vx, r.vy, r.vz))
                an, ae, ad = frames.enu_to_ned((r.ax, r.ay, r.az))
                c.mav.set_position_target_local_ned_send(t.time_boot_ms, 1, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                         0b100000000000, n, e, d, vn, ve, vd, an, ae, ad,
                                                         frames.yaw_enu_to_ned(r.psi), 0.0)

            tick = c.fly(tick, 1.2, lambda t: follow(t, 0.0), rate_hz)
            tick = c.next_tick()
            if c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) != 0:
                raise RuntimeError("OFFBOARD refused")
            origin_ms, wall0 = tick.time_boot_ms, time.perf_counter()
            while tick.time_boot_ms - origin_ms < scenario.duration_s * 1000:
                follow(tick, (tick.time_boot_ms - origin_ms) / 1000.0)
                tick = c.next_tick()
            wall = time.perf_counter() - wall0
        finally:
            c.close()
    return {"rtf": round(scenario.duration_s / wall, 2), "sim_s": scenario.duration_s, "wall_s": round(wall, 3),
            "tick_hz": rate_hz, "physics_hz": 1000.0}


def bridge_bench(instance_base: int = BENCH_INSTANCE) -> dict:
    """All three numbers, on instances ``instance_base`` .. ``+2``; about 15 s of wall time."""
    return {"step_cost_us": round(step_cost_us(instance=instance_base), 2),
            "telemetry_jitter_ms": telemetry_jitter_ms(instance=instance_base + 1),
            "lockstep_paper_helix": lockstep_rtf(instance=instance_base + 2)}


if __name__ == "__main__":
    import json

    print(json.dumps(bridge_bench(), indent=1))
