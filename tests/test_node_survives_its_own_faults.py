"""Faults in the node's own process, not the vehicle's: a flight log that cannot be written (a full
SD card), a loop of the node that dies, a terminal that hangs up (its SIGHUP: tests/test_exit_codes.py).
Flown against the bridge through the relay of ``safety_harness.py`` and judged by what crossed the
wire. Instances 212-213 (instance N shares a port with N +- 40: 172-173 and 252-253 belong to no test).

A full disk is a file-size limit (``RLIMIT_FSIZE``) planted in the node's process: its writes then
fail as on a full card (EFBIG instead of ENOSPC, the same ``OSError`` path), with nothing mounted.
"""

from __future__ import annotations

import contextlib
import json
import os
import pty

from test_safety_e2e import PX4_HOLD, assert_handed_back_by_the_node, control_start_s, hover, stamp_s

from rasmc_offboard.core.progress import StatusLine
from rasmc_offboard.onboard import exit_codes

LOG_LIMIT_BYTES = 150_000  # reached a few seconds into control: the whole flight logs about 300 kB
DISK_FULL = f"""
import resource
resource.setrlimit(resource.RLIMIT_FSIZE, ({LOG_LIMIT_BYTES}, {LOG_LIMIT_BYTES}))
"""


def _summary(output: str) -> dict:
    """The summary ``fly`` prints on stdout (the flight log could not take it)."""
    return json.loads(output[output.index("\n{") + 1:output.rindex("}") + 1])


def test_a_full_disk_stops_the_flight_log_not_the_flight(node_flights) -> None:
    """As PX4's logger does: the record stops, the flight goes on to its end, and the exit code and
    one line say the record is incomplete (before, the node's receive loop died on the write, its
    setpoints stopped, and it never exited: the signal handler's log write failed the same way)."""
    flight = node_flights.fly(212, hover(10.0), bug=DISK_FULL)
    assert flight.code == exit_codes.ERROR, flight.output[-2000:]
    assert "stopped at row" in flight.output and "File too large (the flight went on" in flight.output
    # the vehicle was flown to the end, brought to rest and landed by the node's --auto, not failsafed
    assert flight.vehicle["landed"] and not flight.vehicle["armed"] and not flight.vehicle["crashed"]
    assert flight.vehicle["failsafes"] == 0, flight.status["events"]
    assert stamp_s(flight.setpoints()[-1]) - control_start_s(flight) >= 10.0
    summary = _summary(flight.output)
    assert summary["outcome"]["reason"] == "done"
    assert summary["failsafe"]["triggered"] is False
    logs = summary["logs"]
    assert logs["flight_log_error"] == "File too large" and logs["flight_log_rows_lost"] > 100
    assert logs["tlog_frames_lost"] > 0
    # what reached the card stays readable: the header, the start, some of the control steps
    assert flight.log_path.stat().st_size <= LOG_LIMIT_BYTES
    assert flight.log is not None and flight.log.header["scenario"] == "hover_short"
    assert len(flight.log.steps) > 0


HEARTBEAT_LOOP_DIES = """
import asyncio
from rasmc_offboard.onboard.mission_state import Phase
from rasmc_offboard.onboard.node import OffboardNode
_heartbeat_loop = OffboardNode.heartbeat_loop
async def heartbeat_loop(self):
    beating = asyncio.ensure_future(_heartbeat_loop(self))
    while self.phase != Phase.IN_CONTROL:
        await asyncio.sleep(0.01)
    await asyncio.sleep(0.3)
    beating.cancel()
    raise RuntimeError("a bug planted in the heartbeat loop")
OffboardNode.heartbeat_loop = heartbeat_loop
"""


def test_a_loop_of_the_node_that_dies_hands_back(node_flights) -> None:
    """A background loop that raises is a bug like one in the control path: failsafe, Hold, exit 3
    (before, the loop died unseen and the node flew on)."""
    flight = node_flights.fly(213, hover(10.0), bug=HEARTBEAT_LOOP_DIES, node_args=("--setpoint", "actuator"))
    assert_handed_back_by_the_node(flight, PX4_HOLD, "AUTO.LOITER")
    (failsafe,) = flight.events("failsafe")
    assert "heartbeat_loop" in failsafe["reason"] and "RuntimeError" in failsafe["reason"], failsafe


def test_a_terminal_that_hung_up_ends_the_status_line_not_the_node() -> None:
    """Writes to a terminal whose other end closed fail with EIO (what the node's stderr becomes when its
    SSH session drops, before ``fly`` sends it to /dev/null): the status line stops, nothing is raised."""
    master, slave = pty.openpty()
    stream = os.fdopen(slave, "w")
    line = StatusLine(stream=stream)
    assert line.tty
    line.show("in_control t=1.0s | mode OFFBOARD armed")
    os.close(master)
    line.show("in_control t=1.2s | mode OFFBOARD armed")
    line.show("handing_back t=1.4s | mode AUTO.LOITER armed", final=True)
    assert not line.enabled
    with contextlib.suppress(OSError):
        stream.close()
