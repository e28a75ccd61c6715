"""The node as systemd runs it: sd_notify (READY, WATCHDOG, STOPPING) and the unit file's checks.

The flight test plays systemd's part: its own ``NOTIFY_SOCKET`` (a datagram socket in tmp_path),
``WATCHDOG_USEC``, and ``WATCHDOG_PID`` set to the main pid the way systemd does (a shell that
exports its own pid and then execs the node keeps that pid). SITL instances 30-39 belong to
this file (instance N uses UDP 14540+N, 14580+N and 18570+N; see tests/test_sitl_e2e.py).
"""

from __future__ import annotations

import itertools
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from rasmc_offboard.onboard.flight_log import read_flight_log
from rasmc_offboard.onboard.sd_notify import SystemdNotifier, socket_address, watchdog_interval_s
from sim_bridge.launcher import BridgeProcess

ROOT = Path(__file__).resolve().parent.parent
UNIT = ROOT / "systemd" / "rasmc-offboard.service"
CHECK_UNIT = ROOT / "scripts" / "check_unit.sh"
WATCHDOG_USEC = 500_000
STALL_S = 0.8  # longer than WATCHDOG_USEC: systemd would have killed a node stalled this long
# Climb to 2 m and hold for longer than the test lasts (lockstep runs many times faster than real time).
HOLD = "name: hold\nduration_s: 600.0\ntrajectory: {kind: hover, center_m: [0.0, 0.0, 2.0]}\n"


class NotifyListener:
    """A test's ``$NOTIFY_SOCKET``: every datagram, with the monotonic time it arrived."""

    def __init__(self, address: str) -> None:
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(address)
        self.sock.settimeout(0.02)
        self.messages: list[tuple[float, list[str]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(4096)
            except TimeoutError:
                continue
            self.messages.append((time.monotonic(), data.decode().split("\n")))

    def times(self, line: str, after: float = 0.0) -> list[float]:
        return [t for t, lines in list(self.messages) if line in lines and t > after]

    def wait_for(self, line: str, after: float, timeout_s: float) -> float:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            later = self.times(line, after)
            if later:
                return later[0]
            time.sleep(0.01)
        raise TimeoutError(f"no {line} after {after:.3f} within {timeout_s} s; got {self.messages[-5:]}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()


@contextmanager
def listener(address: str) -> Iterator[NotifyListener]:
    sd = NotifyListener(address)
    try:
        yield sd
    finally:
        sd.close()


# --- the notifier on its own -------------------------------------------------------------------

def test_without_notify_socket_nothing_is_sent() -> None:
    notifier = SystemdNotifier.from_environment({"WATCHDOG_USEC": "500000"})
    assert not notifier.enabled and notifier.watchdog_s is None
    notifier.ready("x")
    notifier.watchdog()
    notifier.stopping()
    assert (notifier.sent, notifier.errors) == (0, 0)


def test_addresses_and_watchdog_environment() -> None:
    assert socket_address("/run/systemd/notify") == "/run/systemd/notify"
    assert socket_address("@abstract/name") == "\0abstract/name"
    assert socket_address("vsock:2:1234") is None and socket_address("@") is None
    assert watchdog_interval_s({"WATCHDOG_USEC": "400000"}, 7) == 0.4  # no WATCHDOG_PID: for whoever reads it
    assert watchdog_interval_s({"WATCHDOG_USEC": "400000", "WATCHDOG_PID": "7"}, 7) == 0.4
    assert watchdog_interval_s({"WATCHDOG_USEC": "400000", "WATCHDOG_PID": "8"}, 7) is None  # another process's
    assert watchdog_interval_s({"WATCHDOG_USEC": "0"}, 7) is None
    assert watchdog_interval_s({"WATCHDOG_USEC": "soon"}, 7) is None
    assert watchdog_interval_s({}, 7) is None


def test_messages_reach_a_path_socket(tmp_path: Path) -> None:
    with listener(str(tmp_path / "notify")) as sd:
        notifier = SystemdNotifier.from_environment({"NOTIFY_SOCKET": str(tmp_path / "notify")})
        notifier.ready("link up")
        notifier.status("in_control\nREADY=1")  # a newline must not smuggle in an assignment
        notifier.stopping("done")
        notifier.stopping("twice")
        sd.wait_for("STOPPING=1", 0.0, 5.0)
        assert [lines for _, lines in sd.messages] == [
            ["READY=1", "STATUS=link up"], ["STATUS=in_control READY=1"], ["STOPPING=1", "STATUS=done"]]
        notifier.close()


def test_messages_reach_an_abstract_socket() -> None:
    name = f"rasmc-offboard-test-{os.getpid()}-{time.monotonic_ns()}"
    with listener("\0" + name) as sd:
        notifier = SystemdNotifier.from_environment({"NOTIFY_SOCKET": "@" + name})
        notifier.ready()
        sd.wait_for("READY=1", 0.0, 5.0)
        notifier.close()


def test_watchdog_pings_are_throttled_to_a_quarter_of_the_timeout(tmp_path: Path) -> None:
    now = [100.0]
    with listener(str(tmp_path / "notify")) as sd:
        notifier = SystemdNotifier(str(tmp_path / "notify"), 0.4, clock=lambda: now[0])
        for _ in range(100):  # 1 s of 100 Hz ticks
            notifier.watchdog()
            now[0] += 0.01
        deadline = time.monotonic() + 5.0
        while notifier.sent != len(sd.messages) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert notifier.sent == len(sd.times("WATCHDOG=1")) == 10  # one per 0.1 s: at most every quarter
        notifier.close()


def test_watchdog_of_another_pid_is_not_ours(tmp_path: Path) -> None:
    with listener(str(tmp_path / "notify")):
        env = {"NOTIFY_SOCKET": str(tmp_path / "notify"), "WATCHDOG_USEC": "400000", "WATCHDOG_PID": "1"}
        notifier = SystemdNotifier.from_environment(env, pid=4242)
        notifier.watchdog()
        assert notifier.enabled and notifier.watchdog_s is None and notifier.sent == 0
        notifier.close()


def test_a_broken_socket_never_raises_is_logged_once_and_counted(tmp_path: Path,
                                                                 caplog: pytest.LogCaptureFixture) -> None:
    notifier = SystemdNotifier.from_environment({"NOTIFY_SOCKET": str(tmp_path / "nobody-listens")})
    with caplog.at_level(logging.WARNING, logger="rasmc_offboard.onboard.sd_notify"):
        notifier.ready()
        for _ in range(3):
            notifier.status("x")
        notifier.stopping()
    assert (notifier.sent, notifier.errors) == (0, 5)
    assert len(caplog.records) == 1 and "NOTIFY_SOCKET" in caplog.records[0].getMessage()


def test_a_full_socket_does_not_block(tmp_path: Path) -> None:
    with listener(str(tmp_path / "notify")) as sd:
        sd._stop.set()  # nobody reads any more: the queue fills
        sd._thread.join(2)
        notifier = SystemdNotifier(str(tmp_path / "notify"))
        for _ in range(10_000):
            notifier.status("filling the queue")
        assert notifier.errors > 0 and notifier.sent + notifier.errors == 10_000
        notifier.close()


# --- the unit file -----------------------------------------------------------------------------

needs_systemd_analyze = pytest.mark.skipif(shutil.which("systemd-analyze") is None,
                                           reason="systemd-analyze is not installed")


def check_unit(unit: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["sh", str(CHECK_UNIT), str(unit)], capture_output=True, text=True, timeout=120)


@needs_systemd_analyze
def test_the_unit_verifies_clean_and_scores_at_most_3() -> None:
    result = check_unit(UNIT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "verify systemd/rasmc-offboard.service: clean" in result.stdout.replace(str(ROOT) + "/", "")
    score = float(result.stdout.split("security exposure ")[1].split()[0])
    assert score <= 3.0


@needs_systemd_analyze
def test_the_check_fails_on_a_warning_verify_itself_lets_pass(tmp_path: Path) -> None:
    unit = tmp_path / "rasmc-offboard.service"
    unit.write_text(UNIT.read_text().replace("WatchdogSec=2s", "WatchdogSec=2s\nWatchdogSecs=3"))
    result = check_unit(unit)
    assert result.returncode == 1 and "Unknown key 'WatchdogSecs'" in result.stdout


@needs_systemd_analyze
def test_the_check_fails_when_the_sandbox_is_weakened(tmp_path: Path) -> None:
    unit = tmp_path / "rasmc-offboard.service"
    weak = [line for line in UNIT.read_text().splitlines()
            if not line.startswith(("SystemCall", "Capability", "Protect", "Restrict", "Private"))]
    unit.write_text("\n".join(weak) + "\n")
    result = check_unit(unit)
    assert result.returncode == 1 and "security exposure" in result.stderr and "> 3.0" in result.stderr


def test_the_unit_runs_fly_with_the_promised_paths() -> None:
    text = UNIT.read_text()
    assert "Type=notify" in text and "NotifyAccess=main" in text and "Restart=on-failure" in text
    exec_start = next(line for line in text.splitlines() if line.startswith("ExecStart="))
    assert exec_start.startswith("ExecStart=/opt/rasmc-offboard/bin/rasmc-offboard fly ")
    assert "--log-dir ${LOGS_DIRECTORY}" in exec_start and "--config ${RASMC_CONFIG}" in exec_start
    assert "Environment=RASMC_CONFIG=/etc/rasmc-offboard/config.yaml" in text
    assert "User=rasmc" in text and "SupplementaryGroups=dialout" in text and "LogsDirectory=rasmc-offboard" in text


# --- a flight as systemd runs it ---------------------------------------------------------------

def _gaps(start: float, pings: list[float], end: float) -> list[float]:
    marks = [start, *pings, end]
    return [b - a for a, b in itertools.pairwise(marks)]


def _assert_quiet_while_stopped(sd: NotifyListener, pid: int) -> float:
    """SIGSTOP ``pid`` for STALL_S: no datagram may arrive meanwhile. Returns when it was continued."""
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(0.05)  # what was already on its way lands
        before = len(sd.messages)
        time.sleep(STALL_S - 0.05)
        assert len(sd.messages) == before, sd.messages[before:]
    finally:
        os.kill(pid, signal.SIGCONT)
    return time.monotonic()


def test_fly_under_systemd_notify_and_watchdog(tmp_path: Path) -> None:
    instance, log_dir, scenario = 30, tmp_path / "logs", tmp_path / "hold.yaml"
    scenario.write_text(HOLD)
    env = dict(os.environ, NOTIFY_SOCKET=str(tmp_path / "notify"), WATCHDOG_USEC=str(WATCHDOG_USEC))
    env.pop("WATCHDOG_PID", None)
    command = [sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect", f"udpin://127.0.0.1:{14540 + instance}",
               "--config", "paper_tuned", "--scenario", str(scenario), "--auto", "--log-dir", str(log_dir)]
    with listener(str(tmp_path / "notify")) as sd, open(tmp_path / "node.out", "w") as out:
        # as systemd: WATCHDOG_PID is the main pid, which exec keeps
        node = subprocess.Popen(["sh", "-c", 'WATCHDOG_PID=$$; export WATCHDOG_PID; exec "$@"', "sh", *command],
                                env=env, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT)
        try:
            deadline = time.monotonic() + 30.0
            while not list(log_dir.glob("*.jsonl")) and time.monotonic() < deadline:
                time.sleep(0.02)
            time.sleep(0.5)
            assert node.poll() is None and not sd.times("READY=1")  # no vehicle yet: not ready
            with BridgeProcess(["--instance", str(instance), "--lockstep", "--lockstep-timeout", "1.5",
                                "--config", "config/paper_tuned.yaml", "--scenario", str(scenario)]) as bridge:
                ready = sd.wait_for("READY=1", 0.0, 30.0)
                events = [e["event"] for e in read_flight_log(next(log_dir.glob("*.jsonl"))).events]
                assert "connected" in events and "timing" in events  # logged (and flushed) before READY=1

                while len(sd.times("WATCHDOG=1", after=ready)) < 20 and time.monotonic() < ready + 30.0:
                    time.sleep(0.02)  # arm, take off, hold
                gaps = _gaps(ready, sd.times("WATCHDOG=1", after=ready), time.monotonic())
                assert len(gaps) > 20 and max(gaps) <= WATCHDOG_USEC / 2e6, gaps

                # the control loop starves (no ticks: the bridge paused) and the pings stop, though the node runs
                sd.wait_for("WATCHDOG=1", _assert_quiet_while_stopped(sd, bridge.proc.pid), 5.0)
                # the node itself stalls
                sd.wait_for("WATCHDOG=1", _assert_quiet_while_stopped(sd, node.pid), 5.0)

                node.send_signal(signal.SIGTERM)
                asked = time.monotonic()
                node.wait(30)
                sd.wait_for("STOPPING=1", asked, 5.0)
        finally:
            if node.poll() is None:
                node.kill()
                node.wait()
    assert node.returncode == 143, (tmp_path / "node.out").read_text()  # SIGTERM; SuccessExitStatus=143
    assert sd.times("READY=1") == [ready] and len(sd.times("STOPPING=1")) == 1
    log = read_flight_log(next(log_dir.glob("*.jsonl")))
    assert not log.truncated
    events = {e["event"]: e for e in log.events}
    assert events["finish"]["reason"] == "signal" and events["handed_back"]["mode"] == "AUTO.LOITER"


def service_settings(text: str) -> dict[str, list[str]]:
    """The [Service] section's assignments, each key's values in order (systemd allows repeats)."""
    settings: dict[str, list[str]] = {}
    section = None
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("[") and line.endswith("]"):
            section = line[1:-1]
        elif section == "Service" and "=" in line and not line.startswith("#"):
            key, _, value = line.partition("=")
            settings.setdefault(key, []).append(value)
    return settings


def _fly_exit_code(tmp_path: Path, profile_text: str) -> subprocess.CompletedProcess[str]:
    profile = tmp_path / "profile.yaml"
    profile.write_text(profile_text)
    return subprocess.run([sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect", "udpin://127.0.0.1:0",
                           "--config", str(profile), "--scenario", "hover", "--log-dir", str(tmp_path / "logs")],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)


def test_the_unit_restarts_after_exit_1_but_not_after_exit_2_which_bad_input_returns(tmp_path: Path) -> None:
    settings = service_settings(UNIT.read_text())
    assert settings["Restart"] == ["on-failure"]
    never_restarted = " ".join(settings.get("RestartPreventExitStatus", [])).split()
    assert "2" in never_restarted and "1" not in never_restarted
    # the exit codes that policy is written for: 2 for a configuration that would only fail again ...
    bad = _fly_exit_code(tmp_path, "base: paper_tuned\nname: typo\nsafety: {telemetry_timeout: 0.3}\n")
    assert bad.returncode == 2 and "telemetry_timeout" in bad.stderr, bad.stderr
    # ... and 1 for a vehicle that is not there yet, which a restart may well find
    absent = _fly_exit_code(tmp_path, "base: paper_tuned\nname: impatient\nnode: {connect_timeout_s: 0.5}\n")
    assert absent.returncode == 1 and "no HEARTBEAT" in absent.stderr, absent.stderr
