"""``rasmc-offboard sitl``: the bridge as a subprocess, the node flying it with ``--auto``, one JSON.

The bridge runs in lockstep unless ``realtime``; the node attaches to it over ordinary
MAVLink (``docs/lockstep.md``), so the same node code flies SITL and the real vehicle. The
result is the metrics schema of ``sim`` plus ``link``, ``failsafe``, ``pilot_override``,
``vehicle_final`` and ``logs``. The exit code is the node's (``exit_codes``), except that a vehicle
the bridge reports crashed exits ``CRASHED`` whatever the node thought of its flight.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rasmc_offboard.core.config import InputError, resolve_profile_path
from rasmc_offboard.core.scenario import DEFAULT_PROFILE, load_scenario, resolve_scenario_path
from rasmc_offboard.onboard import exit_codes

if TYPE_CHECKING:  # imported when flown: this module stays light (run_sitl_record's docstring)
    from rasmc_offboard.lab.flight_record import FlightRecord

BRIDGE_STOP_TIMEOUT_S = 10.0
API_PORT_BASE = 14540
# The bridge gives up waiting for a lockstep answer after this long and advances with the last
# setpoint held: long enough that a loaded machine's stall does not change the run, shorter than
# the node's own lockstep telemetry timeout (node.LOCKSTEP_TELEMETRY_TIMEOUT_S).
LOCKSTEP_TIMEOUT_S = 1.5
BRIDGE_READY_TIMEOUT_S = 60.0
READY_PREFIX = b"rasmc-sim-bridge ready:"
MAX_INSTANCE = 400  # the bridge's --instance range: ports 14540+N, 14580+N, 18570+N


BRIDGE_PLANTS = ("paper", "f450")  # its simulated autopilot knows their true mass and mixer (sim_bridge/autopilot.py)


class SitlError(RuntimeError):
    """The SITL run itself failed (the bridge did not start or did not answer)."""


def check_instance(instance: int) -> None:
    if not 0 <= instance <= MAX_INSTANCE:
        raise InputError(f"--instance {instance}: expected 0..{MAX_INSTANCE} (UDP ports 14540+N, 14580+N, 18570+N)")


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
    backend: str = "pymavlink"


def _current_cpu() -> int | None:
    """The core the scheduler has this process on now (field 39 of ``/proc/self/stat``); None elsewhere."""
    try:
        stat = Path("/proc/self/stat").read_text()
        return int(stat.rsplit(")", 1)[1].split()[36])
    except (OSError, IndexError, ValueError):
        return None


def one_core(bridge_pid: int) -> int | None:
    """This process and the bridge (every thread of it) on the one core this process is on now;
    the core, or None where affinity cannot be set (not Linux). Called once the bridge is ready: the
    two start-ups run side by side on two cores, the flight on one.

    Lockstep is a ping-pong: the node and the bridge never compute at once. On one core each
    hand-over is a plain task switch; on two, each wakes a sleeping core, which on a virtual machine
    costs an exit to the hypervisor (``scripts/udp_pingpong.py``: 22-30 against 74-190 µs). On
    paper_helix the bridge's CPU is 0.3 s lower and the slowest flights go; the median wall time gained
    depends on the machine's moment (docs/speed.md; ``scripts/sitl_timeline.py --any-core`` compares).
    Taking the core we are on lets the scheduler place two runs side by side apart."""
    core = _current_cpu() if hasattr(os, "sched_setaffinity") else None
    if core is None or core not in os.sched_getaffinity(0):
        return None
    try:
        for task in os.listdir(f"/proc/{bridge_pid}/task"):
            os.sched_setaffinity(int(task), {core})
    except OSError:  # the bridge is gone (it will be reported) or not ours to place
        return None
    os.sched_setaffinity(0, {core})
    return core


@contextmanager
def affinity_restored() -> Iterator[None]:
    """This process's CPU affinity as it was, whatever ``one_core`` did inside."""
    before = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    try:
        yield
    finally:
        if before is not None:
            os.sched_setaffinity(0, before)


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


def _bridge_failure(proc: subprocess.Popen[bytes], log_path: Path) -> str:
    lines = log_path.read_text(errors="replace").strip().splitlines() if log_path.exists() else []
    why = lines[-1] if lines else "no output"
    state = f"exited {proc.returncode}" if proc.returncode is not None else "did not answer"
    return f"the bridge {state}: {why} (log: {log_path})"


def _wait_ready(proc: subprocess.Popen[bytes], log_path: Path, timeout_s: float = BRIDGE_READY_TIMEOUT_S) -> None:
    """Until the bridge prints its ready line: a bridge that cannot start is an error now, not a 30 s wait."""
    deadline = time.monotonic() + timeout_s
    while READY_PREFIX not in log_path.read_bytes():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise SitlError(_bridge_failure(proc, log_path))
        time.sleep(0.01)


def run_sitl(opts: SitlOptions, quiet: bool = True) -> tuple[dict[str, Any], int]:
    """Fly; the result JSON and the exit code (``run_sitl_record``)."""
    result, code, _ = run_sitl_record(opts, quiet)
    return result, code


def run_sitl_record(opts: SitlOptions, quiet: bool = True) -> tuple[dict[str, Any], int, FlightRecord]:
    """Fly; the result JSON, the exit code and the flight as read back from its log (for figures, without
    reading the log again). Raises ``SitlError`` when there was no flight to report.

    The bridge starts first (0.8-0.9 s: Python, numpy, Numba and its plant's kernel), and this
    process loads the profile, the controllers and pymavlink beside it on the other core: this
    module, the CLI's parser and the scenario's loader import none of them (docs/speed.md)."""
    check_instance(opts.instance)
    scenario = load_scenario(opts.scenario)
    plant = opts.plant or scenario.plant
    if plant not in BRIDGE_PLANTS:
        raise InputError(f"the SITL bridge flies the {' and '.join(BRIDGE_PLANTS)} plants; '{plant}' flies offline "
                         "only (sim, compare, campaign; docs/plants.md)")
    config = resolve_profile_path(opts.config or DEFAULT_PROFILE[plant])
    out = Path(opts.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    status_path = out / f"bridge-status-{opts.instance}.json"
    status_path.unlink(missing_ok=True)
    bridge_log_path = out / f"bridge-{opts.instance}.log"
    bridge_log = open(bridge_log_path, "wb")  # noqa: SIM115
    with affinity_restored():
        # Its own session: a Ctrl-C at the terminal reaches the node, which hands back, then we stop the bridge.
        proc = subprocess.Popen(bridge_command(opts, plant, config, status_path), stdout=bridge_log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        started = time.monotonic()
        summary, core = None, None
        try:
            from rasmc_offboard.core.profile import load_profile
            from rasmc_offboard.onboard.fly import run_fly
            from rasmc_offboard.onboard.node import FlyOptions

            profile = load_profile(str(config))  # a bad one is the same InputError as before; the bridge stops
            _wait_ready(proc, bridge_log_path)
            core = one_core(proc.pid) if not opts.realtime else None
            fly_opts = FlyOptions(url=f"udpin://127.0.0.1:{API_PORT_BASE + opts.instance}", profile=profile,
                                  scenario=scenario, controller=opts.controller, autopilot=opts.autopilot,
                                  setpoint=opts.setpoint, log_dir=out / "logs", auto=True, backend=opts.backend)
            summary, code = run_fly(fly_opts, quiet=quiet)
        finally:
            _stop(proc)
            bridge_log.close()
    if summary is None:
        raise SitlError(_bridge_failure(proc, bridge_log_path))
    from rasmc_offboard.lab.report import build_report

    status = json.loads(status_path.read_text()) if status_path.exists() else {}
    result, record, _ = build_report(summary["logs"]["flight_log"])
    result.update({"wall_s": time.monotonic() - started, "scenario": scenario.name, "controller": opts.controller,
                   "plant": plant, "profile": profile.name, "setpoint": opts.setpoint, "lockstep": not opts.realtime,
                   "backend": opts.backend, "cpu": core})
    for key in ("link", "failsafe", "pilot_override", "logs", "outcome", "hover_thrust"):
        result[key] = summary[key]
    result["vehicle_final"] = vehicle_final(status)
    result["bridge"] = status
    if result["vehicle_final"]["crashed"]:
        code = exit_codes.CRASHED
    return result, code, record
