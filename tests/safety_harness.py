"""A node flight against the bridge, watched on the wire between them (the safety tests' harness).

``NodeFlights.fly`` (fixture ``node_flights`` in ``conftest.py``) starts a bridge, a ``Relay`` on
the bridge's API port and the node as its own process (``rasmc-offboard fly --auto``), waits for
the node to exit (or kills it at a deadline, so a safety mechanism that never fires fails the
test instead of hanging it) and returns a ``Flight``: the node's exit code and output, every
frame that crossed the relay in each direction, the bridge's final status JSON and the node's flight log.

The relay is the independent observer the safety tests judge by: what the node really sent,
and what the vehicle really received. It can also drop chosen frames (a lost command) and
add frames towards the node (hostile or broken telemetry from the autopilot's own address),
and sign what the bridge sends (the bridge itself does not sign).

A "bug" is Python source run in the node process before the node starts: it plants a fault in
a controller (an exception, a NaN) through the controllers' public interface, to see that the
node's safety net catches what the controller gets wrong.

SITL instances 100-119 belong to the tests that use this harness (instance N: UDP 14540+N,
14580+N; the node listens on 15000+N). Instances 40 apart share a port, so 60-79 and 140-159
must stay unused.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import select
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.onboard.flight_log import LogContents, read_flight_log
from sim_bridge.launcher import BridgeProcess

ROOT = Path(__file__).resolve().parent.parent
NODE_PORT_BASE = 15000
SETPOINTS = ("SET_ATTITUDE_TARGET", "SET_ACTUATOR_CONTROL_TARGET", "SET_POSITION_TARGET_LOCAL_NED")
LOCKSTEP_COMMAND = 31010  # MAV_CMD_USER_1 (docs/lockstep.md)

# Runs the node's command line; records the modules it ever imported; applies a planted bug first.
NODE_WRAPPER = """
import atexit, json, os, sys
modules_file = os.environ.get("RASMC_TEST_MODULES")
if modules_file:
    atexit.register(lambda: open(modules_file, "w").write(json.dumps(sorted(sys.modules))))
exec(os.environ.get("RASMC_TEST_BUG", ""))
from rasmc_offboard.cli import main
sys.exit(main(sys.argv[1:]))
"""


@dataclass(frozen=True, eq=False)
class Frame:
    n: int  # its place in the relay's record
    wall_s: float  # monotonic, when the relay saw it
    up: bool  # node -> bridge
    msg: Any

    @property
    def kind(self) -> str:
        return self.msg.get_type()


def _parser() -> mavlink.MAVLink:
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    return parser


def _parse(parser: mavlink.MAVLink, data: bytes) -> list[Any]:
    try:
        msgs = parser.parse_buffer(data) or []
    except Exception:  # a frame the relay cannot read is still forwarded as it came
        msgs = []
    return [m for m in msgs if m.get_type() != "BAD_DATA"]


class Relay:
    """Bound to the port the bridge sends to; forwards bridge <-> node and records every frame.

    ``drop(msg)``: True to drop a datagram from the node. ``tamper(relay, msg)``: what to send the node
    instead of the bridge's ``msg`` (None: ``msg`` itself), a list of messages (sent as the
    autopilot, system 1 component 1, signed with ``sign_key`` when given) and raw frames (bytes,
    sent as they are). ``sign_key``: sign what the bridge sends (the bridge does not sign).
    """

    def __init__(self, instance: int, *, drop: Callable[[Any], bool] | None = None,
                 tamper: Callable[[Relay, Any], list[Any] | None] | None = None, sign_key: bytes | None = None) -> None:
        self.bridge = ("127.0.0.1", 14580 + instance)
        self.node = ("127.0.0.1", NODE_PORT_BASE + instance)
        self.drop, self.tamper = drop, tamper
        self.frames: list[Frame] = []
        self.dropped: list[Frame] = []  # what ``drop`` took out (not in ``frames``)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 14540 + instance))
        self._up, self._down = _parser(), _parser()
        self._autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.signing = sign_key is not None
        if sign_key is not None:
            self._autopilot.signing.secret_key = sign_key
            self._autopilot.signing.sign_outgoing = True
            self._autopilot.signing.timestamp = int((time.time() - 1420070400) * 100_000)
        self._pilot = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def pilot(self, msg: Any) -> None:
        """Send ``msg`` to the bridge as a ground station would (system 255)."""
        self.sock.sendto(bytes(msg.pack(self._pilot)), self.bridge)

    def wait_for(self, wanted: Callable[[Frame], bool], timeout_s: float = 10.0) -> Frame:
        """The first frame (either way) for which ``wanted`` is true, waiting for it if need be."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            found = next((f for f in list(self.frames) if wanted(f)), None)
            if found is not None:
                return found
            time.sleep(0.01)
        raise TimeoutError(f"no such frame within {timeout_s:g} s")

    def set_param(self, name: str, value: float, param_type: int = mavlink.MAV_PARAM_TYPE_REAL32) -> None:
        """PARAM_SET from a ground station, waiting for the bridge's PARAM_VALUE that confirms it."""
        self.pilot(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, param_type))
        self.wait_for(lambda f: not f.up and f.kind == "PARAM_VALUE" and f.msg.param_id == name)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.sock.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            if not select.select([self.sock], [], [], 0.05)[0]:
                continue
            try:
                data, addr = self.sock.recvfrom(65535)
            except OSError:
                continue
            if addr == self.bridge:
                self._from_bridge(data)
            elif addr == self.node:
                self._from_node(data)

    def _from_bridge(self, data: bytes) -> None:
        now = time.monotonic()
        msgs = _parse(self._down, data)
        self._record(now, False, msgs)
        if self.tamper is None and not self.signing:
            self._send(data, self.node)
            return
        for m in msgs:
            out = self.tamper(self, m) if self.tamper is not None else None
            for item in [m] if out is None else out:
                if isinstance(item, bytes | bytearray):
                    self._send(bytes(item), self.node)
                elif item is m and not self.signing:
                    self._send(bytes(m.get_msgbuf()), self.node)
                else:
                    self._send(self.pack(item), self.node)

    def pack(self, msg: Any) -> bytes:
        """``msg`` as the autopilot would send it (signed when the relay signs)."""
        return bytes(msg.pack(self._autopilot))

    def _from_node(self, data: bytes) -> None:
        now = time.monotonic()
        msgs = _parse(self._up, data)
        if self.drop is not None and any(self.drop(m) for m in msgs):
            self.dropped.extend(Frame(-1, now, True, m) for m in msgs)
            return
        self._record(now, True, msgs)
        self._send(data, self.bridge)

    def _record(self, now: float, up: bool, msgs: list[Any]) -> None:
        self.frames.extend(Frame(len(self.frames) + i, now, up, m) for i, m in enumerate(msgs))

    def _send(self, data: bytes, to: tuple[str, int]) -> None:
        with contextlib.suppress(OSError):  # nobody listening yet
            self.sock.sendto(data, to)


@dataclass
class Flight:
    code: int
    output: str
    frames: list[Frame]
    dropped: list[Frame]
    status: dict[str, Any]
    log: LogContents | None
    log_path: Path | None
    modules: list[str] = field(default_factory=list)

    def sent(self, *kinds: str) -> list[Frame]:
        """What the node sent (that the relay forwarded), of these message types."""
        return [f for f in self.frames if f.up and f.kind in kinds]

    def received(self, *kinds: str) -> list[Frame]:
        """What the bridge sent towards the node, of these message types."""
        return [f for f in self.frames if not f.up and f.kind in kinds]

    def commands(self, command: int) -> list[Frame]:
        return [f for f in self.sent("COMMAND_LONG") if f.msg.command == command]

    def set_mode_commands(self) -> list[tuple[float, ...]]:
        return [(f.msg.param1, f.msg.param2, f.msg.param3) for f in self.commands(mavlink.MAV_CMD_DO_SET_MODE)]

    def setpoints(self) -> list[Frame]:
        return self.sent(*SETPOINTS)

    def events(self, name: str) -> list[dict[str, Any]]:
        return [e for e in self.log.events if e["event"] == name] if self.log is not None else []

    @property
    def summary(self) -> dict[str, Any]:
        (summary,) = self.events("summary")
        return summary

    @property
    def vehicle(self) -> dict[str, Any]:
        return self.status["vehicle"]

    def bridge_events(self, text: str) -> list[str]:
        """The bridge's own event lines (``"<t> mode AUTO.LOITER (commanded)"``) containing ``text``."""
        return [e for e in self.status["events"] if text in e]


def setpoint_values(msg: Any) -> list[float]:
    """Every number a setpoint frame carries that the vehicle would act on."""
    if msg.get_type() == "SET_ATTITUDE_TARGET":
        return [*msg.q, msg.thrust]
    if msg.get_type() == "SET_ACTUATOR_CONTROL_TARGET":
        return list(msg.controls[:4])
    return [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.yaw]


def all_finite(values: list[float]) -> bool:
    return all(math.isfinite(v) for v in values)


def _write(tmp_path: Path, name: str, text_or_name: str) -> str:
    """A YAML given inline is written to a file; a name or path is passed on as it is."""
    if "\n" not in text_or_name:
        return text_or_name
    path = tmp_path / name
    path.write_text(text_or_name)
    return str(path)


class NodeFlights:
    def __init__(self, tmp_path: Path) -> None:
        self.tmp_path = tmp_path

    def fly(self, instance: int, scenario: str, *, profile: str = "paper_tuned", bridge_scenario: str | None = None,
            node_args: tuple[str, ...] = (), bridge_args: tuple[str, ...] = (), realtime: bool = False,
            bug: str = "", setup: Callable[[Relay], None] | None = None, deadline_s: float = 45.0,
            linger_s: float = 0.0, **relay_kw: Any) -> Flight:
        """Fly the node (``--auto``) against a bridge through a relay; see the module docstring.
        ``linger_s``: the bridge flies on that long after the node exited (what the autopilot does then)."""
        tmp = self.tmp_path / f"flight{instance}"
        tmp.mkdir(parents=True, exist_ok=True)
        scenario_path = _write(tmp, "scenario.yaml", scenario)
        bridge_scenario_path = _write(tmp, "bridge-scenario.yaml", bridge_scenario or scenario)
        profile_path = _write(tmp, "profile.yaml", profile)
        if "/" not in profile_path and not profile_path.endswith(".yaml"):
            profile_path = str(ROOT / "config" / f"{profile_path}.yaml")
        status_path = tmp / "status.json"
        clock = ["--realtime"] if realtime else ["--lockstep", "--lockstep-timeout", "1.5"]
        # torque setpoints need a PX4 that still acts on them (1.13, the last): the node refuses newer ones
        version = ["--px4-version", "1.13"] if "actuator" in node_args else []
        bridge_cmd = ["--instance", str(instance), "--no-gcs", "--config", profile_path, "--scenario",
                      bridge_scenario_path, "--status-json", str(status_path), *clock, *version, *bridge_args]
        log_dir, modules_file = tmp / "logs", tmp / "modules.json"
        env = dict(os.environ, RASMC_TEST_BUG=bug, RASMC_TEST_MODULES=str(modules_file), PYTHONUNBUFFERED="1")
        node_cmd = [sys.executable, "-c", NODE_WRAPPER, "fly", "--connect",
                    f"udpin://127.0.0.1:{NODE_PORT_BASE + instance}", "--config", profile_path,
                    "--scenario", scenario_path, "--auto", "--log-dir", str(log_dir), *node_args]
        with BridgeProcess(bridge_cmd):
            relay = Relay(instance, **relay_kw)
            try:
                if setup is not None:
                    setup(relay)
                node = subprocess.Popen(node_cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True)
                try:
                    output, _ = node.communicate(timeout=deadline_s)
                except subprocess.TimeoutExpired:
                    node.kill()
                    output, _ = node.communicate()
                    pytest.fail(f"the node was still running after {deadline_s:g} s (a safety mechanism that never "
                                f"fired?); last output: {output[-2000:]}")
                time.sleep(linger_s)
            finally:
                relay.close()
        logs = sorted(log_dir.glob("*.jsonl"))
        return Flight(code=node.returncode, output=output, frames=relay.frames, dropped=relay.dropped,
                      status=json.loads(status_path.read_text()), log=read_flight_log(logs[0]) if logs else None,
                      log_path=logs[0] if logs else None,
                      modules=json.loads(modules_file.read_text()) if modules_file.exists() else [])
