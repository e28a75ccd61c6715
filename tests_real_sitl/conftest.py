"""Real ArduCopter and PX4 SITL for the opt-in suite (``make test-real-sitl``, ``docs/real-sitl.md``).

The binaries come from environment variables; a missing one skips its tests with what to build:

- ``ARDUPILOT_DIR``: an ArduPilot tree with ``build/sitl/bin/arducopter`` and
  ``Tools/autotest/default_params/copter.parm``;
- ``PX4_DIR``: a PX4 tree with ``build/px4_sitl_default/bin/px4`` (SIH).

Each test starts its own SITL, fresh parameters, on the autopilot's instance-0 ports. Several
suites (or other users of those ports) on one machine must each run in their own network
namespace; PX4 also keeps ``/tmp/px4-sock-0`` and ``/tmp/px4_lock-0``, so give it a private
``/tmp`` as well (``docs/real-sitl.md`` shows the ``unshare`` line).
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests_real_sitl.pilot import Pilot

ROOT = Path(__file__).resolve().parent.parent
BUILD_TOOLS = "../shared/tools/real-sitl"  # where this project's machines keep the SITL build scripts

# Bench parameters: no RC, no ground-station failsafe, no arming checks; SET_ATTITUDE_TARGET thrust is throttle.
ARDUCOPTER_BENCH = {"FS_THR_ENABLE": 0, "ARMING_CHECK": 0, "GUID_OPTIONS": 8}
PX4_BENCH = {"NAV_RCL_ACT": 0, "NAV_DLL_ACT": 0, "COM_RCL_EXCEPT": 4, "COM_RC_IN_MODE": 4,
             "CBRK_SUPPLY_CHK": 894281, "COM_DISARM_PRFLT": -1}
HOME = "-35.363261,149.165230,584,353"


def _missing(what: str, variable: str, expected: Path | None, script: str, default_dest: str) -> str:
    where = f"{variable} is not set" if expected is None else f"{expected} does not exist"
    return (f"{what} not found ({where}). Build it with {BUILD_TOOLS}/{script} MIRRORS {default_dest} "
            f"and run with {variable}={default_dest} (docs/real-sitl.md)")


def arducopter_dir() -> Path:
    raw = os.environ.get("ARDUPILOT_DIR")
    binary = Path(raw) / "build/sitl/bin/arducopter" if raw else None
    if binary is None or not binary.is_file():
        pytest.skip(_missing("ArduCopter SITL", "ARDUPILOT_DIR", binary, "build-arducopter.sh", "/tmp/ardupilot"))
    return Path(raw)  # type: ignore[arg-type]


def px4_dir() -> Path:
    raw = os.environ.get("PX4_DIR")
    binary = Path(raw) / "build/px4_sitl_default/bin/px4" if raw else None
    if binary is None or not binary.is_file():
        pytest.skip(_missing("PX4 SITL (SIH)", "PX4_DIR", binary, "build-px4-sih.sh", "/tmp/px4/PX4-Autopilot"))
    return Path(raw)  # type: ignore[arg-type]


class Sitl:
    """A running SITL process; ``pilot_url`` for the pilot's script, ``node_url`` for ``rasmc-offboard fly``."""

    def __init__(self, autopilot: str, proc: subprocess.Popen, workdir: Path, pilot_url: str, node_url: str) -> None:
        self.autopilot = autopilot
        self.proc = proc
        self.workdir = workdir
        self.pilot_url = pilot_url
        self.node_url = node_url

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def start_arducopter(workdir: Path, params: dict[str, float]) -> Sitl:
    ap = arducopter_dir()
    bench = workdir / "bench.parm"
    bench.write_text("".join(f"{k} {v}\n" for k, v in {**ARDUCOPTER_BENCH, **params}.items()))
    defaults = f"{ap}/Tools/autotest/default_params/copter.parm,{bench}"
    out = (workdir / "sitl.out").open("w")
    proc = subprocess.Popen([str(ap / "build/sitl/bin/arducopter"), "--model", "+", "--speedup", "1", "--wipe",
                             "--defaults", defaults, "-I0", "--home", HOME], cwd=workdir, stdout=out,
                            stderr=subprocess.STDOUT, start_new_session=True)
    # SERIAL0 (5760): the pilot, whose connection lets SITL boot; SERIAL1 (5762): the node
    return Sitl("ardupilot", proc, workdir, "tcp:127.0.0.1:5760", "tcp://127.0.0.1:5762")


def start_px4(workdir: Path, params: dict[str, float]) -> Sitl:
    build = px4_dir() / "build/px4_sitl_default"
    log = workdir / "sitl.log"
    env = dict(os.environ, PX4_SIMULATOR="sihsim", PX4_SIM_MODEL="sihsim_quadx", HEADLESS="1")
    proc = subprocess.Popen([str(build / "bin/px4"), "-d", str(build / "etc")], cwd=workdir, env=env,
                            stdout=log.open("w"), stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)
    sitl = Sitl("px4", proc, workdir, "udpout:127.0.0.1:18570", "udpin://0.0.0.0:14540")
    deadline = time.monotonic() + 60
    while "Startup script returned successfully" not in log.read_text(errors="replace"):
        if proc.poll() is not None or time.monotonic() > deadline:
            sitl.stop()
            raise RuntimeError(f"PX4 did not start: {log.read_text(errors='replace')[-2000:]}")
        time.sleep(0.5)
    for name, value in {**PX4_BENCH, **params}.items():
        subprocess.run([str(build / "bin/px4-param"), "set", name, str(value)], check=True, cwd=workdir,
                       capture_output=True, timeout=20)
    return sitl


@pytest.fixture
def sitl_params() -> dict[str, float]:
    """Extra SITL parameters at boot; a test overrides it (``@pytest.mark.parametrize`` or a local fixture)."""
    return {}


def _flying(sitl: Sitl, autopilot: str) -> Iterator[tuple[Sitl, Pilot]]:
    """A started SITL and a pilot on it, both stopped afterwards whatever the test did."""
    try:
        pilot = Pilot(sitl.pilot_url, autopilot)
        try:
            yield sitl, pilot
        finally:
            pilot.close()
    finally:
        sitl.stop()


@pytest.fixture
def arducopter(tmp_path: Path, sitl_params: dict[str, float]) -> Iterator[tuple[Sitl, Pilot]]:
    yield from _flying(start_arducopter(tmp_path, sitl_params), "ardupilot")


@pytest.fixture
def px4(tmp_path: Path, sitl_params: dict[str, float]) -> Iterator[tuple[Sitl, Pilot]]:
    yield from _flying(start_px4(tmp_path, sitl_params), "px4")
