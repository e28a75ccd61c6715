"""A node that dies in control (SIGKILL, a segfault, the OOM killer): nothing of the node can hand back,
so what follows is the autopilot's own failsafe, and the bridge must do what the real one did.

Flown on real SITL with no RC (``tests_real_sitl``, docs/real-sitl-results.md): PX4 took its offboard-loss
action, whose manual fallbacks need an RC, so without one its RC-loss action ``NAV_RCL_ACT``: AUTO.RTL
(2, PX4's default) within 1.8 s, or, with it disabled (0), nothing at all: it stayed in OFFBOARD.
ArduCopter stayed in GUIDED_NOGPS, level, at its altitude. Against the bridge through the relay of
``safety_harness.py``; lockstep detaches after 4 ticks of 1.5 s unanswered, then the bridge runs in real
time. Instances 214-219 (N shares a port with N +- 40: 174-179 and 254-259 belong to no test).
"""

from __future__ import annotations

import io
import json
import os
import pty
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink
from safety_harness import NODE_WRAPPER, ROOT
from test_safety_e2e import hover

from rasmc_offboard.core import modes
from rasmc_offboard.core.progress import StatusLine
from rasmc_offboard.onboard.autopilot_setup import dead_node_warning
from rasmc_offboard.onboard.flight_log import read_flight_log
from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient

KILLED_AFTER_S = 3.0  # of control
LINGER_S = 10.0  # the lockstep's 6 s to detach, then 4 s of the autopilot on its own
KILL_IN_CONTROL = f"""
import os, signal
from rasmc_offboard.onboard.node import OffboardNode
_step = OffboardNode._control_step
def _control_step(self, time_boot_ms, state):
    first = self.__dict__.setdefault("_first_control_ms", time_boot_ms)
    if time_boot_ms - first >= {KILLED_AFTER_S * 1000.0}:
        os.kill(os.getpid(), signal.SIGKILL)
    return _step(self, time_boot_ms, state)
OffboardNode._control_step = _control_step
"""


def _modes_after_loss(flight) -> list[str]:
    """The bridge's mode changes after the node's last setpoint, in order."""
    events = flight.status["events"]
    last = max(i for i, e in enumerate(events) if "mode OFFBOARD" in e or "mode GUIDED_NOGPS" in e)
    return [e.split(" ", 2)[2] for e in events[last + 1:] if e.split(" ", 2)[1] == "mode"]


@pytest.mark.parametrize(("instance", "bridge_args", "then"), [
    (214, (), "AUTO.RTL (offboard loss)"),
    (215, ("--param", "NAV_RCL_ACT=0"), None),
], ids=["px4_default_returns", "px4_rc_loss_disabled_stays_in_offboard"])
def test_px4_takes_its_rc_loss_action_when_the_node_dies(node_flights, instance: int,
                                                         bridge_args: tuple[str, ...], then: str | None) -> None:
    flight = node_flights.fly(instance, hover(20.0), bug=KILL_IN_CONTROL, bridge_args=bridge_args,
                              linger_s=LINGER_S)
    assert flight.code == -signal.SIGKILL, flight.output[-2000:]
    assert flight.vehicle["armed"] and not flight.vehicle["crashed"]
    assert _modes_after_loss(flight) == ([then] if then else []), flight.status["events"][-12:]
    assert flight.vehicle["failsafes"] == 1  # one loss, one failsafe (not one per tick while it lasts)
    said = flight.bridge_events("said: Failsafe activated")
    assert len(said) == (1 if then else 0), said
    warned = "warning: if this node dies in OFFBOARD, PX4 has no failsafe to take without an RC"
    if then is None:
        (none,) = flight.bridge_events("offboard loss: no failsafe action")
        assert "staying in OFFBOARD" in none
        # ... which the node said before the flight, read from the parameters (on stderr, in the log)
        assert warned in flight.output
        (warning,) = [e["what"] for e in flight.events("warning") if "dies" in e["what"]]
        assert "NAV_RCL_ACT 0" in warning and "set COM_OBL_RC_ACT to 4 (Land) or 5 (Hold)" in warning
    else:
        assert warned not in flight.output and not [e for e in flight.events("warning") if "dies" in e["what"]]


def test_the_warning_is_in_the_summary_of_a_flight_that_ends(node_flights) -> None:
    flight = node_flights.fly(218, hover(2.0), bridge_args=("--param", "NAV_RCL_ACT=0", "--param",
                                                            "COM_OBL_RC_ACT=1"))
    assert flight.code == 0, flight.output[-2000:]
    (warning,) = flight.summary["warnings"]
    assert warning.startswith("if this node dies in OFFBOARD") and "COM_OBL_RC_ACT 1 needs one" in warning


@pytest.mark.parametrize(("com_obl_rc_act", "nav_rcl_act", "rc", "action"), [
    (0, 2, False, "AUTO.RTL"), (0, 0, False, None), (1, 3, False, "AUTO.LAND"), (2, 1, False, "AUTO.LOITER"),
    (0, 0, True, "POSCTL"), (1, 0, True, "ALTCTL"), (2, 0, True, "STABILIZED"),
    (4, 0, False, "AUTO.LAND"), (5, 0, False, "AUTO.LOITER"), (3, 0, False, "AUTO.RTL"),
    (6, 0, False, "terminate"), (7, 0, False, "disarm"), (0, 6, False, "disarm"), (0, 4, False, None),
])
def test_px4s_offboard_loss_action_follows_its_failsafe_source(com_obl_rc_act: int, nav_rcl_act: int, rc: bool,
                                                               action: str | None) -> None:
    """``checkModeFallback`` (commander/failsafe/failsafe.cpp): the manual fallbacks need an RC."""
    assert modes.px4_offboard_loss_action(com_obl_rc_act, nav_rcl_act, rc) == action
    warning = dead_node_warning(float(com_obl_rc_act), float(nav_rcl_act))
    assert (warning is not None) == (modes.px4_offboard_loss_action(com_obl_rc_act, nav_rcl_act, False) is None)


def test_px4_with_an_rc_takes_position_mode_when_the_node_dies(node_flights) -> None:
    """COM_OBL_RC_ACT 0 is Position mode when a pilot's RC is there to fly it (the bridge has one only in a
    scenario with a pilot switch, here long after the flight)."""
    with_rc = hover(20.0) + "pilot_switch: {t_s: 60.0, mode: POSCTL}\n"
    flight = node_flights.fly(216, hover(20.0), bridge_scenario=with_rc, bug=KILL_IN_CONTROL, linger_s=LINGER_S)
    assert flight.code == -signal.SIGKILL, flight.output[-2000:]
    assert _modes_after_loss(flight) == ["POSCTL (offboard loss)"], flight.status["events"][-12:]
    assert flight.vehicle["armed"] and not flight.vehicle["crashed"]


def test_ardupilot_levels_out_and_holds_its_altitude_when_the_node_dies(node_flights) -> None:
    """No mode change: GUID_TIMEOUT after the last attitude target ArduCopter holds level at zero climb rate
    (and drifts with the wind, which this hover has none of)."""
    flight = node_flights.fly(217, hover(20.0), bug=KILL_IN_CONTROL, bridge_args=("--autopilot", "ardupilot"),
                              node_args=("--autopilot", "ardupilot", "--setpoint", "attitude"),
                              setup=lambda relay: relay.set_param("GUID_OPTIONS", 8.0), linger_s=LINGER_S)
    assert flight.code == -signal.SIGKILL, flight.output[-2000:]
    assert _modes_after_loss(flight) == [], flight.status["events"][-12:]
    vehicle = flight.vehicle
    assert vehicle["mode"] == "GUIDED_NOGPS" and vehicle["armed"] and not vehicle["crashed"]
    assert vehicle["failsafes"] == 0
    assert vehicle["position_enu_m"][2] == pytest.approx(1.5, abs=0.3)  # where the node left it


def test_a_warning_is_printed_with_q_too_and_above_a_live_status() -> None:
    quiet = io.StringIO()
    StatusLine(enabled=False, stream=quiet).note("rasmc-offboard fly: warning: w")
    assert quiet.getvalue() == "rasmc-offboard fly: warning: w\n"  # -q silences the status, not a warning
    master, slave = pty.openpty()
    with os.fdopen(slave, "w") as stream, os.fdopen(master, "rb", buffering=0) as terminal:
        line = StatusLine(stream=stream)
        line.show("waiting_healthy | mode AUTO.LOITER")
        line.note("rasmc-offboard fly: warning: w")
        line.show("waiting_healthy | mode AUTO.LOITER")
        shown = _read_terminal_until(terminal, "warning: w\r\n\r\x1b[Kwaiting_healthy | mode AUTO.LOITER")
    # the status is cleared first, the warning stays on its own line, the status is drawn again under it
    assert shown.endswith("\r\x1b[Krasmc-offboard fly: warning: w\r\n\r\x1b[Kwaiting_healthy | mode AUTO.LOITER")


def _read_terminal_until(terminal: io.RawIOBase, ending: str, timeout_s: float = 5.0) -> str:
    """What a terminal shows once ``ending`` has arrived: the kernel hands a pty's output to its master in
    pieces (CI read only the first write in one ``read``), so read until it is all there or ``timeout_s``."""
    shown = b""
    while not shown.decode(errors="replace").endswith(ending):
        ready, _, _ = select.select([terminal], [], [], timeout_s)
        if not ready:
            break
        shown += terminal.read(4096)
    return shown.decode()


def test_px4_says_when_the_onboard_computer_stops_and_comes_back() -> None:
    """``Connection to mission computer lost`` COM_OBC_LOSS_T (5 s) after the last MAV_TYPE_ONBOARD_CONTROLLER
    HEARTBEAT, as SIH said after the node was killed; ``Onboard controller regained`` at the next. Wall clock,
    as a ground station's timeout: a lockstep flight runs faster than the node beats."""
    with BridgeProcess(["--instance", "219", "--lockstep", "--no-gcs"]):
        c = LockstepClient(219)
        try:
            tick = c.takeoff(50.0)

            def beat() -> None:
                c.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

            beat()
            tick = c.fly(tick, 0.5, c.answer_hold, 50.0)
            started = time.monotonic()
            while time.monotonic() - started < 4.0:  # quiet for 4 s: not yet
                tick = c.fly(tick, 0.1, c.answer_hold, 50.0)
                time.sleep(0.05)
            assert "Connection to mission computer lost" not in c.statustext
            while time.monotonic() - started < 6.5:
                tick = c.fly(tick, 0.1, c.answer_hold, 50.0)
                time.sleep(0.05)
            assert c.statustext.count("Connection to mission computer lost") == 1
            beat()
            tick = c.fly(tick, 0.5, c.answer_hold, 50.0)
            assert c.statustext[-1] == "Onboard controller regained"
        finally:
            c.close()


def _fly(args: list[str], bug: str, log_dir: Path, timeout_s: float) -> tuple[int, str]:
    """``fly`` against instance 122's bridge in real time; stopped with SIGTERM at ``timeout_s``."""
    cmd = [sys.executable, "-c", NODE_WRAPPER, "fly", "--connect", "udpin://127.0.0.1:14662", "--config",
           str(ROOT / "config/paper_tuned.yaml"), "--log-dir", str(log_dir), *args]
    node = subprocess.Popen(cmd, env=dict(os.environ, RASMC_TEST_BUG=bug), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        return node.wait(timeout_s), node.communicate()[0]
    except subprocess.TimeoutExpired:
        node.terminate()
        output = node.communicate()[0]
        return node.returncode, output


def test_a_restarted_node_hands_an_orphaned_vehicle_to_hold_before_it_streams(tmp_path: Path) -> None:
    """systemd restarts a node that died (RestartSec 5 s) while PX4, with no RC and NAV_RCL_ACT 0, stayed in
    OFFBOARD. The new node finds the vehicle armed in its mode: before, it streamed its level-at-hover proof
    of life into it, which PX4 flew with nothing watching, and left it there at SIGTERM. Now it asks Hold
    first (instance 122: N +- 40 belong to no test)."""
    scenario = tmp_path / "hover.yaml"
    scenario.write_text(hover(30.0))
    status = tmp_path / "status.json"
    bridge = ["--instance", "122", "--no-gcs", "--config", str(ROOT / "config/paper_tuned.yaml"), "--scenario",
              str(scenario), "--status-json", str(status), "--realtime", "--param", "NAV_RCL_ACT=0"]
    with BridgeProcess(bridge):
        first, _ = _fly(["--scenario", str(scenario), "--auto"], KILL_IN_CONTROL, tmp_path / "first", 60.0)
        time.sleep(5.0)
        restarted, output = _fly(["--scenario", str(scenario)], "", tmp_path / "restarted", 8.0)
    assert first == -signal.SIGKILL
    events = json.loads(status.read_text())["events"]
    stayed = [i for i, e in enumerate(events) if "staying in OFFBOARD" in e]
    held = [i for i, e in enumerate(events) if "mode AUTO.LOITER (commanded)" in e]
    assert stayed and held and held[-1] > stayed[-1], events[-10:]  # the new node's Hold, after the loss
    log = read_flight_log(next((tmp_path / "restarted").glob("*.jsonl")))
    at = {(e["event"], e.get("to")): i for i, e in reversed(list(enumerate(log.events)))}  # each one's first
    found, handed, streaming = at["found_in_node_mode", None], at["handed_back", None], at["phase", "proof_of_life"]
    assert found < handed < streaming  # Hold confirmed before the stream began, which PX4 then ignores
    assert log.events[handed]["mode"] == "AUTO.LOITER"
    assert "warning: the vehicle was armed in OFFBOARD when the node started" in output
    assert restarted == 128 + signal.SIGTERM, output[-2000:]
