"""``rasmc-offboard sitl``: the bridge as a subprocess, the node flying it with ``--auto``, one JSON.

The bridge runs in lockstep unless ``realtime``; the node attaches to it over ordinary
MAVLink (``docs/lockstep.md``), so the same node code flies SITL and the real vehicle. The
result is the metrics schema of ``sim`` plus ``link``, ``failsafe``, ``pilot_override``,
``vehicle_final`` and ``logs``.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rasmc_offboard.fly import run_fly
from rasmc_offboard.node import FlyOptions
from rasmc_offboard.profile import load_profile, resolve_profile_path
from rasmc_offboard.report import build_report
from rasmc_offboard.scenario import load_scenario, resolve_scenario_path

BRIDGE_STOP_TIMEOUT_S = 10.0
API_PORT_BASE = 14540
# The bridge gives up waiting for a lockstep answer after this long and advances with the last
# setpoint held: long enough that a loaded machine's stall does not change the run, shorter than
# the node's own lockstep telemetry timeout (node.LOCKSTEP_TELEMETRY_TIMEOUT_S).
LOCKSTEP_TIMEOUT_S = 1.5


@dataclass
class SitlOptions:
    scenario: str
    controller: str = "rasmc"
    plant: str | None = None
    config: str | None = None
    instance: int = 0
    realtime: bool = False
    setpoint: str = "actuator"
    autopilot: str = "px4"
    out_dir: Path = Path("out/sitl")


def bridge_command(opts: SitlOptions, plant: str, config: Path, status: Path) -> list[str]:
    return [sys.executable, "-m", "sim_bridge", "--plant", plant,
            "--scenario", str(resolve_scenario_path(opts.scenario)), "--config", str(config),
            "--instance", str(opts.instance), "--autopilot", opts.autopilot,
            # Torque setpoints need a PX4 that still acts on them: 1.13 was the last.
            *(["--px4-version", "1.13"] if opts.setpoint == "actuator" else []),
            # The bench's ArduCopter reads attitude-target thrust as thrust (../shared/tools/real-sitl companion.parm).
            *(["--param", "GUID_OPTIONS=8"] if opts.autopilot == "ardupilot" else []),
            *(["--realtime"] if opts.realtime else ["--lockstep", "--lockstep-timeout", str(LOCKSTEP_TIMEOUT_S)]),
            "--status-json", str(status)]


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(BRIDGE_STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def vehicle_final(status: dict[str, Any]) -> dict[str, Any]:
    vehicle = status.get("vehicle", status)
    return {key: vehicle.get(key) for key in ("mode", "armed", "landed", "crashed",
                                                "offboard_requests_after_override")}


def run_sitl(opts: SitlOptions) -> tuple[dict[str, Any], int]:
    from rasmc_offboard.experiment import DEFAULT_PROFILE

    scenario = load_scenario(opts.scenario)
    plant = opts.plant or scenario.plant
    config = resolve_profile_path(opts.config or DEFAULT_PROFILE[plant])
    profile = load_profile(str(config))
    out = Path(opts.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    status_path = out / f"bridge-status-{opts.instance}.json"
    status_path.unlink(missing_ok=True)
    bridge_log = open(out / f"bridge-{opts.instance}.log", "wb")  # noqa: SIM115
    proc = subprocess.Popen(bridge_command(opts, plant, config, status_path), stdout=bridge_log,
                            stderr=subprocess.STDOUT)
    started = time.monotonic()
    try:
        fly_opts = FlyOptions(url=f"udpin://127.0.0.1:{API_PORT_BASE + opts.instance}", profile=profile,
                              scenario=scenario, controller=opts.controller, autopilot=opts.autopilot,
                              setpoint=opts.setpoint, log_dir=out / "logs", auto=True)
        summary, code = run_fly(fly_opts)
    finally:
        _stop(proc)
        bridge_log.close()
    status = json.loads(status_path.read_text()) if status_path.exists() else {}
    result, _, _ = build_report(summary["logs"]["flight_log"])
    result.update({"wall_s": time.monotonic() - started, "scenario": scenario.name, "controller": opts.controller,
                   "plant": plant, "profile": profile.name, "setpoint": opts.setpoint, "lockstep": not opts.realtime})
    for key in ("link", "failsafe", "pilot_override", "logs", "outcome", "hover_thrust"):
        result[key] = summary[key]
    result["vehicle_final"] = vehicle_final(status)
    result["bridge"] = status
    return result, code
