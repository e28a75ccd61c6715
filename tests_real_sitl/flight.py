"""The node as users run it (``rasmc-offboard fly``), its flight log, short scenarios, a link we can cut."""

from __future__ import annotations

import json
import math
import resource
import selectors
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml

from rasmc_offboard.onboard import exit_codes
from tests_real_sitl.pilot import Pilot

NODE = Path(sys.executable).with_name("rasmc-offboard")
START_HEIGHT_M = 2.5


def scenario(tmp: Path, name: str, kind: str, duration_s: float) -> Path:
    """A short scenario at ``START_HEIGHT_M``: ``hover`` at its start, or the prototype's ``circle`` (r 1 m, 1 m/s)."""
    if kind == "hover":
        trajectory = {"kind": "hover", "center_m": [0.0, 0.0, START_HEIGHT_M]}
        start = [0.0, 0.0, START_HEIGHT_M]
    else:
        trajectory = {"kind": "circle", "center_m": [0.0, 0.0, START_HEIGHT_M], "radius_m": 1.0,
                      "omega_rad_s": 1.0, "yaw_rad": 0.0}
        start = [1.0, 0.0, START_HEIGHT_M]
    data = {"name": name, "description": f"real-SITL suite: {kind} {duration_s:g} s at {START_HEIGHT_M} m",
            "plant": "f450", "duration_s": duration_s, "trajectory": trajectory,
            "initial": {"position_m": start, "yaw_rad": 0.0},
            "phases": [{"name": "transient", "start_s": 0.0, "end_s": 5.0},
                       {"name": "tracking", "start_s": 5.0, "end_s": duration_s}]}
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


class Node:
    """``rasmc-offboard fly`` in a subprocess; its stdout summary and its JSONL flight log."""

    def __init__(self, tmp: Path, url: str, autopilot: str, scenario_path: Path, *extra: str,
                 controller: str = "rasmc", max_file_bytes: int | None = None) -> None:
        """``max_file_bytes``: a file-size limit on the node's process, a full disk as its writes see one."""
        self.log_dir = tmp / "node-logs"
        self.args = [str(NODE), "fly", "--connect", url, "--config", "f450", "--autopilot", autopilot,
                     "--scenario", str(scenario_path), "--controller", controller, "--log-dir", str(self.log_dir),
                     *extra]
        self.out_path = tmp / "node.out"
        self.err_path = tmp / "node.err"
        limit = None if max_file_bytes is None else (
            lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (max_file_bytes, max_file_bytes)))
        self.proc = subprocess.Popen(self.args, stdout=self.out_path.open("w"), stderr=self.err_path.open("w"),
                                     preexec_fn=limit)
        self.started = time.monotonic()

    def wait(self, timeout_s: float) -> int:
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(f"node still running after {timeout_s} s; events: {self.event_names()}") from None

    def terminate(self) -> None:
        self.proc.send_signal(signal.SIGTERM)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    @property
    def summary(self) -> dict:
        text = self.out_path.read_text()
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            return {"unparsed_stdout": text[-2000:], "stderr": self.err_path.read_text()[-2000:]}

    def lines(self) -> list[dict]:
        logs = sorted(self.log_dir.glob("*.jsonl"))
        if not logs:
            return []
        out = []
        for line in logs[-1].read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                break  # the last line may be half-written while the node runs
        return out

    def events(self, name: str | None = None) -> list[dict]:
        return [ln for ln in self.lines() if ln.get("kind") == "event" and (name is None or ln.get("event") == name)]

    def event_names(self) -> list[str]:
        return [e.get("event", "?") for e in self.events()]

    def steps(self) -> list[dict]:
        return [ln for ln in self.lines() if ln.get("kind") == "step"]

    def wait_event(self, name: str, timeout_s: float) -> dict:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            found = self.events(name)
            if found:
                return found[0]
            if self.proc.poll() is not None:
                break
            time.sleep(0.2)
        raise AssertionError(f"no {name!r} event within {timeout_s} s; events {self.event_names()}; "
                             f"summary {self.summary if self.proc.poll() is not None else 'running'}")


def assert_log_stopped(node: Node, code: int) -> None:
    """A flight whose files stopped (``max_file_bytes``): flown to its end, no failsafe, and said so (exit 1)."""
    summary = node.summary
    assert code == exit_codes.ERROR, summary
    assert summary["outcome"]["reason"] == "done" and not summary["failsafe"]["triggered"], summary
    assert summary["logs"]["flight_log_error"] == "File too large", summary["logs"]
    assert summary["logs"]["flight_log_rows_lost"] > 100, summary["logs"]
    assert "stopped at row" in node.err_path.read_text()
    assert node.steps(), "the log keeps what reached it"


def restarted_node(tmp: Path, url: str, autopilot: str, *extra: str, controller: str = "rasmc") -> Node:
    """A second node on the same vehicle, as systemd starts one after the first died: a 15 s hover."""
    again = tmp / "restarted"
    again.mkdir()
    return Node(again, url, autopilot, scenario(again, f"{autopilot}_restarted", "hover", 15.0), *extra,
                controller=controller)


def assert_restarted_node_held(pilot: Pilot, node: Node, found_in: str, hold: str) -> None:
    """It found the vehicle in ``found_in`` and asked ``hold``; stopped, it exits as SIGTERM says and leaves the
    vehicle holding."""
    (found,) = node.events("found_in_node_mode")
    assert found["mode"] == found_in and found["asked"] == hold, found
    node.terminate()
    assert node.wait(15.0) == 128 + signal.SIGTERM, node.summary
    assert pilot.mode == hold


def tracking_errors(steps: list[dict], after_s: float = 0.0) -> list[float]:
    """Position error |state - ref| (m) of each logged control step from scenario time ``after_s``."""
    return [math.dist(s["state"][:3], s["ref"][:3]) for s in steps if s.get("t") is not None and s["t"] >= after_s]


def rms(values: list[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else math.nan


class LinkCutter:
    """A loopback relay between the node and the autopilot that can drop the autopilot's telemetry.

    TCP (ArduCopter): the node connects to ``listen_port``, the relay to the autopilot's port.
    UDP (PX4): the autopilot sends to ``listen_port`` (14540); the relay forwards to the node's
    ``node_port`` and the node's answers back to the autopilot's address. ``cut`` drops the
    autopilot-to-node direction only, so commands still arrive (a one-way telemetry loss).
    """

    def __init__(self, kind: str, listen_port: int, target_port: int) -> None:
        self.kind = kind
        self.cut = False
        self.dropped = 0
        self._stop = threading.Event()
        if kind == "tcp":
            self._server = socket.create_server(("127.0.0.1", listen_port))
        else:
            self._px4 = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._px4.bind(("127.0.0.1", listen_port))
            self._node = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._node.bind(("127.0.0.1", 0))
        self.target_port = target_port
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=3)
        for sock in (self._server,) if self.kind == "tcp" else (self._px4, self._node):
            sock.close()

    def _run(self) -> None:
        if self.kind == "tcp":
            self._run_tcp()
        else:
            self._run_udp()

    def _run_tcp(self) -> None:
        self._server.settimeout(0.2)
        while not self._stop.is_set():
            try:
                node, _ = self._server.accept()
                break
            except TimeoutError:
                continue
        else:
            return
        ap = socket.create_connection(("127.0.0.1", self.target_port))
        sel = selectors.DefaultSelector()
        sel.register(node, selectors.EVENT_READ, ap)
        sel.register(ap, selectors.EVENT_READ, node)
        while not self._stop.is_set():
            for key, _ in sel.select(timeout=0.1):
                data = key.fileobj.recv(65536)  # type: ignore[union-attr]
                if not data:
                    return
                if key.fileobj is ap and self.cut:
                    self.dropped += len(data)
                    continue
                key.data.sendall(data)
        node.close()
        ap.close()

    def _run_udp(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._px4, selectors.EVENT_READ)
        sel.register(self._node, selectors.EVENT_READ)
        px4_addr = None
        while not self._stop.is_set():
            for key, _ in sel.select(timeout=0.1):
                data, addr = key.fileobj.recvfrom(65536)  # type: ignore[union-attr]
                if key.fileobj is self._px4:
                    px4_addr = addr
                    if self.cut:
                        self.dropped += len(data)
                    else:
                        self._node.sendto(data, ("127.0.0.1", self.target_port))
                elif px4_addr is not None:
                    self._px4.sendto(data, px4_addr)
