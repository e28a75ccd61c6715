"""The autopilot's own position controller on a scenario's trajectory: the bar the node is measured against.

Streams SET_POSITION_TARGET_LOCAL_NED at 50 Hz (position, velocity and acceleration feed-forward, yaw)
to a real PX4 (OFFBOARD) or ArduCopter (GUIDED) SITL that is already running, after the autopilot's
own takeoff to the scenario's start height, and prints the tracking error of LOCAL_POSITION_NED
against the reference (the same metric as the node's flight log: max and RMS from 5 s on).

  python scripts/autopilot_position_baseline.py --connect udpin://127.0.0.1:14540 --autopilot px4 \\
      --scenario prototype_circle [--json out.json]

Bench use only (it arms and flies the vehicle); only ever point it at a simulator on loopback.
"""

from __future__ import annotations

import argparse
import json
import math
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import frames, modes
from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.core.trajectories import make_trajectory

RATE_HZ = 50.0
SETTLE_S = 5.0
# position + velocity + acceleration + yaw used; yaw rate ignored (MAVLink POSITION_TARGET_TYPEMASK)
TYPE_MASK = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE


def connect(url: str) -> mavutil.mavfile:
    kind, _, rest = url.partition("://")
    conn = mavutil.mavlink_connection(f"{kind}:{rest}", source_system=1, source_component=191, dialect="common")
    conn.wait_heartbeat(timeout=60)
    return conn


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--connect", required=True)
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), required=True)
    p.add_argument("--scenario", required=True)
    p.add_argument("--json")
    args = p.parse_args()
    scn = load_scenario(args.scenario)
    ref_at = make_trajectory(scn.trajectory)
    conn = connect(args.connect)
    state: dict[str, object] = {"mode": "UNKNOWN", "armed": False, "pos": None, "home_alt": None}

    def pump(timeout: float = 0.01) -> None:
        msg = conn.recv_match(blocking=True, timeout=timeout)
        while msg is not None:
            kind = msg.get_type()
            if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                state["mode"] = modes.mode_name(args.autopilot, msg.base_mode, msg.custom_mode)
                state["armed"] = bool(msg.base_mode & 128)
            elif kind == "LOCAL_POSITION_NED":
                state["pos"] = (msg.time_boot_ms / 1000.0, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
            elif kind == "HOME_POSITION":
                state["home_alt"] = msg.altitude / 1000.0
            msg = conn.recv_match(blocking=False)

    def until(cond, what: str, resend=None, every: float = 1.0, timeout: float = 120.0) -> None:
        t0, last = time.monotonic(), -math.inf
        while not cond():
            if time.monotonic() - t0 > timeout:
                raise SystemExit(f"timed out: {what} ({state})")
            if resend is not None and time.monotonic() - last > every:
                resend()
                last = time.monotonic()
            pump()

    def command(cmd: int, *params: float) -> None:
        conn.mav.command_long_send(1, 1, cmd, 0, *params, *([0.0] * (7 - len(params))))

    def select(name: str) -> None:
        until(lambda: state["mode"] == name, name,
              lambda: command(mavlink.MAV_CMD_DO_SET_MODE, *modes.do_set_mode_params(args.autopilot, name)))

    command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 1e6 / RATE_HZ)
    until(lambda: state["pos"] is not None, "position")
    ground = state["pos"][3]  # type: ignore[index]
    start = scn.initial.position_m
    if args.autopilot == "ardupilot":
        select("GUIDED")
    until(lambda: state["armed"], "armed", lambda: command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), every=2.0)
    if args.autopilot == "px4":
        until(lambda: state["home_alt"] is not None, "home",
              lambda: command(mavlink.MAV_CMD_REQUEST_MESSAGE, float(mavlink.MAVLINK_MSG_ID_HOME_POSITION)))
    alt = start[2] + (state["home_alt"] if args.autopilot == "px4" else 0.0)  # type: ignore[operator]
    until(lambda: -(state["pos"][3] - ground) > start[2] - 0.25, "takeoff",  # type: ignore[index]
          lambda: command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, alt), every=5.0)
    time.sleep(3.0)
    pump()
    _, n0, e0, _, _, _, _ = state["pos"]  # type: ignore[misc]
    origin = (e0 - start[0], n0 - start[1], -ground)  # paper frame (x east, y north, z up), as the node does
    yaw0 = 0.0  # north

    def send(t: float) -> None:
        r = ref_at(min(t, scn.duration_s))
        n, e, d = frames.enu_to_ned((r.x + origin[0], r.y + origin[1], r.z + origin[2]))
        vn, ve, vd = frames.enu_to_ned((r.vx, r.vy, r.vz))
        an, ae, ad = frames.enu_to_ned((r.ax, r.ay, r.az))
        conn.mav.set_position_target_local_ned_send(int(t * 1000), 1, 1, mavlink.MAV_FRAME_LOCAL_NED, TYPE_MASK,
                                                    n, e, d, vn, ve, vd, an, ae, ad, yaw0, 0.0)

    t_start = time.monotonic()
    for _ in range(int(RATE_HZ)):  # a fresh stream first, then the mode
        send(0.0)
        pump(1.0 / RATE_HZ)
    select("OFFBOARD" if args.autopilot == "px4" else "GUIDED")
    t_start = time.monotonic()
    errors: list[float] = []
    next_send = t_start
    while (t := time.monotonic() - t_start) < scn.duration_s:
        send(t)
        next_send += 1.0 / RATE_HZ
        while time.monotonic() < next_send:
            pump(max(0.0, next_send - time.monotonic()))
        if t >= SETTLE_S and state["pos"] is not None:
            _, n, e, d, _, _, _ = state["pos"]  # type: ignore[misc]
            r = ref_at(t)
            rn, re_, rd = frames.enu_to_ned((r.x + origin[0], r.y + origin[1], r.z + origin[2]))
            errors.append(math.dist((n, e, d), (rn, re_, rd)))
    select(modes.hold_mode(args.autopilot))
    result = {"autopilot": args.autopilot, "scenario": scn.name, "controller": "autopilot position controller",
              "samples": len(errors), "pos_err_max_m": max(errors),
              "pos_err_rms_m": math.sqrt(sum(x * x for x in errors) / len(errors))}
    print(json.dumps(result))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
