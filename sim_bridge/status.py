"""``--status-json``: the bridge's counters and the vehicle's state, as one JSON document.

Written atomically (temporary file, then rename) about once a wall-clock second and on exit,
so a reader never sees half a file; the one-line summary printed on exit says the same.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from sim_bridge.bridge import Bridge


def status(bridge: Bridge) -> dict[str, Any]:
    ap = bridge.ap
    eps = {ep.name: ep.counters for ep in bridge.endpoints}
    frames = {
        "in": sum(c.frames_in for c in eps.values()),
        "out": sum(c.frames_out for c in eps.values()),
        "rejected": sum(c.rejected for c in eps.values()),
        "unknown": sum(c.unknown for c in eps.values()),
        "send_errors": sum(c.send_errors for c in eps.values()),
        "dropped_by_link_faults": bridge.faults.dropped,
        "per_link": {name: vars(c) for name, c in eps.items()},
    }
    h = bridge.handlers.counters
    lock = bridge.lockstep.stats
    st = ap.plant.true_state()
    wall = bridge.wall_s
    return {
        "instance": bridge.opts.instance,
        "plant": bridge.opts.plant,
        "autopilot": bridge.opts.autopilot,
        "scenario": bridge.scenario.name,
        "time_mode": bridge.opts.time_mode,
        "sim_time_s": round(ap.t, 6),
        "wall_time_s": round(wall, 3),
        "real_time_factor": round(ap.t / wall, 3) if wall > 0 else None,
        "frames": frames,
        "setpoints": ap.counters.setpoints,
        "setpoints_rejected": ap.counters.setpoints_rejected,
        "setpoints_ignored": ap.counters.setpoints_ignored,
        "commands": h.commands,
        "commands_rejected": h.commands_rejected,
        "foreign_target": h.foreign_target,
        "unhandled_messages": h.unhandled,
        "params_set": h.params_set,
        "lockstep": {"attached": bridge.lockstep.attached, **vars(lock)},
        "setpoint_response_ms": bridge.response.summary(),
        "pacing_overruns": bridge.overruns,
        "vehicle": {
            "mode": ap.mode.name,
            "armed": ap.armed,
            "landed": ap.on_ground,
            "crashed": ap.crashed,
            "pilot_override": ap.pilot_override,
            "offboard_requests_after_override": ap.counters.offboard_requests_after_override,
            "failsafes": ap.counters.failsafes,
            "failures_injected": ap.counters.failures_injected,
            "motor_faults": {str(k): v for k, v in sorted(ap.motor_fault.items())},
            "scenario_time_s": None if ap.origin_s is None else round(ap.t - ap.origin_s, 6),
            "position_enu_m": [round(v, 4) for v in (st.x, st.y, st.z)],
        },
        "events": ap.counters.events[-50:],
    }


def write_status(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, path)


def summary_line(data: dict[str, Any]) -> str:
    v, f = data["vehicle"], data["frames"]
    return (f"rasmc-sim-bridge: sim {data['sim_time_s']:.3f} s in {data['wall_time_s']:.3f} s wall; "
            f"frames in {f['in']} out {f['out']} rejected {f['rejected']} unknown {f['unknown']}; "
            f"setpoints {data['setpoints']} (rejected {data['setpoints_rejected']}); "
            f"commands {data['commands']}; mode {v['mode']} armed {v['armed']} landed {v['landed']} "
            f"crashed {v['crashed']}; offboard requests after override {v['offboard_requests_after_override']}")
