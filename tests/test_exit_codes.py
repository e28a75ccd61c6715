"""How `fly`, `sitl`, `report` and `check-config` end, as a script sees them: exit code and stderr.

Every command is a real subprocess; the SITL ones fly the bridge on 127.0.0.1. Instances 200-204:
the other suites share 1-39 (and N and N+40 share a port), the bench takes 290-298.
"""

from __future__ import annotations

import contextlib
import json
import os
import pty
import resource
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rasmc_offboard.onboard import exit_codes
from rasmc_offboard.onboard.flight_log import read_flight_log

CLI = [sys.executable, "-m", "rasmc_offboard.cli"]


def run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


def one_line_error(result: subprocess.CompletedProcess[str], expected: str) -> None:
    assert "Traceback" not in result.stderr, result.stderr
    lines = [ln for ln in result.stderr.splitlines() if ln.startswith("rasmc-offboard")]
    assert len(lines) == 1 and expected in lines[0], result.stderr


def test_the_exit_codes_are_distinct_and_keep_0_and_2() -> None:
    codes = [exit_codes.DONE, exit_codes.ERROR, exit_codes.REFUSED, exit_codes.FAILSAFE, exit_codes.OVERRIDE,
             exit_codes.CRASHED, exit_codes.for_outcome("signal", "SIGINT"),
             exit_codes.for_outcome("signal", "SIGTERM")]
    assert len(set(codes)) == len(codes)
    assert (exit_codes.DONE, exit_codes.REFUSED) == (0, 2)  # the systemd unit depends on these two
    assert codes[-2:] == [130, 143]
    unit = (Path(__file__).parent.parent / "systemd" / "rasmc-offboard.service").read_text()
    assert "RestartPreventExitStatus=2" in unit and "SuccessExitStatus=143" in unit
    assert "exit codes:" in run("fly", "--help").stdout and "3 failsafe" in run("sitl", "--help").stdout


@pytest.mark.parametrize(("url", "said"), [
    ("serial:///dev/nonexistent:57600", "cannot open serial:///dev/nonexistent:57600: No such file or directory"),
    ("tcp://127.0.0.1:1", "cannot open tcp://127.0.0.1:1"),
])
def test_a_link_that_cannot_open_is_one_line_and_exit_1(tmp_path: Path, url: str, said: str) -> None:
    result = run("fly", "--connect", url, "--config", "f450", "--log-dir", str(tmp_path))
    assert result.returncode == exit_codes.ERROR
    one_line_error(result, said)
    assert result.stdout == ""
    assert not list(tmp_path.glob("*.jsonl"))  # no flight, no (empty) flight log left behind


def test_a_port_another_node_holds_is_one_line_that_says_so(tmp_path: Path) -> None:
    """A second node started on the first one's port (a manual run beside the service)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as first:
        first.bind(("127.0.0.1", 0))
        port = first.getsockname()[1]
        result = run("fly", "--connect", f"udpin://127.0.0.1:{port}", "--config", "f450", "--log-dir", str(tmp_path))
    assert result.returncode == exit_codes.ERROR
    one_line_error(result, f"cannot open udpin://127.0.0.1:{port}: Address already in use (another node or a "
                           "ground station listens there: one node per vehicle)")


def test_a_flight_log_that_cannot_be_written_is_refused_before_the_link_opens(tmp_path: Path) -> None:
    """A full disk at the start (a file-size limit below the header's size): no flight without a record."""
    def full_disk() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (64, 64))

    result = subprocess.run([*CLI, "fly", "--connect", "udpin://127.0.0.1:14540", "--config", "f450", "--log-dir",
                             str(tmp_path)], capture_output=True, text=True, timeout=60, preexec_fn=full_disk)
    assert result.returncode == exit_codes.REFUSED
    one_line_error(result, f"--log-dir {tmp_path}: cannot write the flight log: File too large")
    assert list(tmp_path.iterdir()) == []  # neither a cut header nor a tlog left behind


def test_report_on_a_missing_file_or_a_file_that_is_not_a_flight_log(tmp_path: Path) -> None:
    missing = run("report", str(tmp_path / "nothing.jsonl"), "--out", str(tmp_path / "out"))
    assert missing.returncode == exit_codes.REFUSED
    one_line_error(missing, "nothing.jsonl: No such file or directory")
    other = tmp_path / "notes.txt"
    other.write_text("hello\n")
    wrong = run("report", str(other), "--out", str(tmp_path / "out"))
    assert wrong.returncode == exit_codes.REFUSED
    one_line_error(wrong, "notes.txt: not a flight log")
    binary = run("report", sys.executable, "--out", str(tmp_path / "out"))
    assert binary.returncode == exit_codes.REFUSED and "Traceback" not in binary.stderr


def test_report_says_what_it_skipped_and_when_there_is_nothing_to_measure(tmp_path: Path) -> None:
    log = tmp_path / "flight.jsonl"
    rows = ['{"kind":"header","format":1,"scenario":"hover"}', '{"kind":"event","event":"connected","t":null}',
            "garbage from a bad card", '{"kind":"step","t":NaN}', '[1, 2]']
    log.write_text("\n".join(rows) + "\n")
    result = run("report", str(log), "--out", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    assert "3 line(s) are not flight-log rows" in result.stdout and "read 0 steps" in result.stdout
    assert "no control steps logged" in result.stdout and "event t=None: connected" in result.stdout
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["bad_lines"] == 3 and report["steps"] == 0


def test_check_config_takes_shipped_profile_and_scenario_names() -> None:
    profile, scenario = run("check-config", "f450"), run("check-config", "motor_loss_30")
    assert profile.returncode == 0 and "valid profile" in profile.stdout, profile.stderr
    assert scenario.returncode == 0 and "valid scenario" in scenario.stdout, scenario.stderr
    unknown = run("check-config", "no_such_thing")
    assert unknown.returncode == exit_codes.REFUSED
    one_line_error(unknown, "no_such_thing: no such file, and no shipped profile or scenario of that name")


def test_an_instance_out_of_range_is_refused_before_anything_starts(tmp_path: Path) -> None:
    result = run("sitl", "--scenario", "hover", "--instance", "99999", "--out", str(tmp_path))
    assert result.returncode == exit_codes.REFUSED
    one_line_error(result, "--instance 99999: expected 0..400")
    assert "14540" not in result.stdout and not list(tmp_path.iterdir())


def _quick_timeout_profile(tmp_path: Path) -> str:
    path = tmp_path / "impatient.yaml"
    path.write_text("base: f450\nname: impatient\nnode:\n  connect_timeout_s: 1.5\n")
    return str(path)


def test_a_silent_port_shows_a_live_status_then_a_clear_timeout(tmp_path: Path) -> None:
    args = ["fly", "--connect", "udpin://127.0.0.1:14643", "--config", _quick_timeout_profile(tmp_path),
            "--log-dir", str(tmp_path / "logs")]
    result = run(*args)
    assert result.returncode == exit_codes.ERROR
    assert result.stdout == ""  # no summary full of nulls: there was no flight
    status = [ln for ln in result.stderr.splitlines() if ln.startswith("connecting |")]
    assert status and "mode UNKNOWN" in status[0] and "nothing heard from udpin://127.0.0.1:14643" in status[0]
    one_line_error(result, "no HEARTBEAT from system 1 component 1 on udpin://127.0.0.1:14643 within 1.5 s")
    quiet = run(*args, "-q")
    assert quiet.returncode == exit_codes.ERROR
    assert quiet.stderr.strip().splitlines() == [
        "rasmc-offboard fly: no HEARTBEAT from system 1 component 1 on udpin://127.0.0.1:14643 within 1.5 s"]


def test_a_signal_while_connecting_ends_at_once_with_its_own_code(tmp_path: Path) -> None:
    node = subprocess.Popen([*CLI, "fly", "--connect", "udpin://127.0.0.1:14644", "--config", "f450",
                             "--log-dir", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30.0
        while not list(tmp_path.glob("*.jsonl")) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        node.send_signal(signal.SIGINT)
        asked = time.monotonic()
        _, err = node.communicate(timeout=10)
    finally:
        if node.poll() is None:
            node.kill()
    assert node.returncode == 130 and time.monotonic() - asked < 5.0  # not the 30 s connect timeout
    assert "ended: signal SIGINT" in err and "Traceback" not in err


def _scenario(tmp_path: Path, text: str) -> str:
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return str(path)


def _sitl(tmp_path: Path, instance: int, *args: str) -> tuple[subprocess.CompletedProcess[str], dict]:
    out = tmp_path / "result.json"
    result = run("sitl", "-q", "--instance", str(instance), "--out", str(tmp_path / "out"), "--json", str(out),
                 *args, timeout=300)
    return result, json.loads(out.read_text()) if out.exists() else {}


def test_sitl_after_a_failsafe_exits_3(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, "name: away\nplant: paper\nduration_s: 10\ninitial: {position_m: [0, 0, 0]}\n"
                                   "trajectory:\n  kind: step\n  center_m: [0, 0, 2]\n  step_m: [30, 0, 0]\n"
                                   "  step_time_s: 3\n")
    result, data = _sitl(tmp_path, 200, "--scenario", scenario, "--config", "paper_tuned")
    assert result.returncode == exit_codes.FAILSAFE, result.stderr
    assert data["outcome"]["reason"] == "failsafe" and not data["vehicle_final"]["crashed"]
    assert "exit 3" in result.stdout


def test_sitl_after_a_crash_exits_5_whatever_the_node_thought(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, "name: crash\nplant: f450\nduration_s: 8\ninitial: {position_m: [0, 0, 0]}\n"
                                   "trajectory: {kind: hover, center_m: [0, 0, 2]}\n"
                                   "motor_faults: [{start_s: 4.0, motor: 1, kind: loss, effectiveness: 0.0}]\n")
    result, data = _sitl(tmp_path, 201, "--scenario", scenario)
    assert result.returncode == exit_codes.CRASHED, result.stderr
    assert data["vehicle_final"]["crashed"]
    assert any("crash" in e for e in data["bridge"]["events"])


def test_sitl_interrupted_hands_back_and_exits_130(tmp_path: Path) -> None:
    out = tmp_path / "result.json"
    proc = subprocess.Popen([*CLI, "sitl", "-q", "--scenario", "paper_helix", "--config", "paper_tuned",
                             "--instance", "202", "--out", str(tmp_path / "out"), "--json", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            logs = list((tmp_path / "out" / "logs").glob("*.jsonl"))
            if logs and (steps := read_flight_log(logs[0]).steps) and steps[-1]["t"] >= 2.0:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    data = json.loads(out.read_text())
    assert data["outcome"]["reason"] == "signal"
    assert data["vehicle_final"]["mode"] == "AUTO.LOITER" and not data["vehicle_final"]["crashed"]


def test_sitl_whose_terminal_closes_hands_back_and_exits_129(tmp_path: Path) -> None:
    """The node started from a terminal that goes away (an SSH session over the vehicle's Wi-Fi drops):
    the kernel sends SIGHUP, which used to kill it mid-flight with nothing handed back and the flight log
    cut off; now it hands back to Hold as on SIGTERM, keeps its record, and exits 129. A real
    pseudo-terminal, closed as sshd closes it."""
    out = tmp_path / "result.json"
    pid, terminal = pty.fork()
    if pid == 0:  # the child: a session of its own with the pty as its controlling terminal
        os.execv(sys.executable, [*CLI, "sitl", "--scenario", "paper_helix", "--config", "paper_tuned",
                                  "--instance", "203", "--out", str(tmp_path / "out"), "--json", str(out)])
    shown = b""
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            if select.select([terminal], [], [], 0.05)[0]:
                shown += os.read(terminal, 65536)
            logs = list((tmp_path / "out" / "logs").glob("*.jsonl"))
            if logs and (steps := read_flight_log(logs[0]).steps) and steps[-1]["t"] >= 2.0:
                break
        assert b"| mode " in shown  # the live status went to the terminal (every 0.25 s: lockstep outruns it)
        os.close(terminal)
        code = _wait_exit_code(pid, timeout_s=60.0)
    finally:
        with contextlib.suppress(ProcessLookupError, ChildProcessError):
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
    assert code == 128 + signal.SIGHUP
    data = json.loads(out.read_text())
    assert data["outcome"] == {"reason": "signal", "detail": "SIGHUP", "t_s": data["outcome"]["t_s"]}
    assert data["vehicle_final"]["mode"] == "AUTO.LOITER" and not data["vehicle_final"]["crashed"]
    assert any("mode AUTO.LOITER (commanded)" in e for e in data["bridge"]["events"])
    log = read_flight_log(data["logs"]["flight_log"])
    assert [e["event"] for e in log.events][-1] == "summary" and not log.truncated


def _wait_exit_code(pid: int, timeout_s: float) -> int | None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        time.sleep(0.05)
    return None


def test_a_reader_that_leaves_early_changes_nothing_of_the_flight(tmp_path: Path) -> None:
    """``sitl ... | head -1``: the reader is gone before the summary is printed. The exit code stays the
    flight's, the JSON is still written, and there is no BrokenPipeError traceback (there was)."""
    out = tmp_path / "result.json"
    proc = subprocess.Popen([*CLI, "sitl", "-q", "--scenario", "hover", "--plant", "f450", "--instance", "204",
                             "--out", str(tmp_path / "out"), "--json", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the reader left at once
    try:
        err = proc.stderr.read()
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == exit_codes.DONE, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert json.loads(out.read_text())["outcome"]["reason"] == "done"


def test_any_other_command_whose_reader_leaves_exits_141_without_a_traceback() -> None:
    proc = subprocess.Popen([*CLI, "check-config", "f450"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    proc.stdout.close()
    err = proc.stderr.read()
    proc.wait(timeout=60)
    assert proc.returncode == exit_codes.SIGNAL_BASE + signal.SIGPIPE, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err
