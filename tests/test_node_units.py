"""The node's small parts on their own: telemetry checks, hover thrust, modes, setpoint guard, log."""

from __future__ import annotations

import asyncio
import json
import math
import socket
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import modes
from rasmc_offboard.onboard.autopilot_client import decode_param
from rasmc_offboard.onboard.flight_log import FlightLog, FlightLogError, read_flight_log
from rasmc_offboard.onboard.fly import open_flight_log
from rasmc_offboard.onboard.hover_thrust import HoverThrustEstimator
from rasmc_offboard.onboard.setpoints import Setpoint
from rasmc_offboard.onboard.telemetry import TelemetryFilter


def test_telemetry_rejects_non_finite_reordered_and_out_of_envelope_samples() -> None:
    f = TelemetryFilter()
    assert f.attitude_msg(100, 0.1, 0.0, 0.0, 0, 0, 0)
    assert not f.attitude_msg(100, 0.1, 0.0, 0.0, 0, 0, 0)  # same time again: a replay
    assert not f.attitude_msg(90, 0.1, 0.0, 0.0, 0, 0, 0)  # older: reordered
    assert not f.attitude_msg(110, math.nan, 0.0, 0.0, 0, 0, 0)
    assert not f.attitude_msg(120, 1.5, 0.0, 0.0, 0, 0, 0)  # 86 deg roll
    assert not f.attitude_msg(130, 0.0, 0.0, 0.0, 0, 0, 99.0)
    assert f.state() is None  # no position yet
    assert f.position_msg(100, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0)
    assert not f.position_msg(105, 1e6, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert not f.position_msg(106, 0.0, 0.0, 0.0, math.inf, 0.0, 0.0)
    state = f.state()
    assert state is not None and (state.x, state.y, state.z) == (2.0, 1.0, 3.0)  # NED -> ENU
    assert f.rejected == {"out_of_order": 2, "non_finite": 2, "envelope": 3}
    assert f.attitude_msg(400, 0.0, 0.0, 0.0, 0, 0, 0)
    assert f.state() is None  # position 300 ms older than attitude: stale


def test_hover_thrust_estimate_converges_and_ignores_manoeuvres() -> None:
    true_hover, g = 0.42, 9.81
    est = HoverThrustEstimator(hover=0.5, gravity=g)
    for _ in range(3000):  # 60 s at 50 Hz hovering on the true hover thrust: no acceleration
        est.update(0.02, true_hover, 0.0, 0.0, 0.0)
    assert est.hover == pytest.approx(true_hover, abs=0.01)
    before = est.hover
    est.update(0.02, 0.95, 5.0, 0.0, 0.0)  # saturated, hard climb
    est.update(0.02, 0.5, 0.5, 0.6, 0.0)  # tilted past the gate
    assert est.hover == before
    assert est.normalised(2 * 1.2 * g, 1.2) == pytest.approx(min(1.0, 2 * est.hover))


def test_px4_mode_numbers_round_trip() -> None:
    assert modes.PX4_MODES["OFFBOARD"] == 393216
    assert modes.PX4_MODES["AUTO.LOITER"] == 50593792 and modes.PX4_MODES["AUTO.LAND"] == 100925440
    for name, number in modes.PX4_MODES.items():
        assert modes.mode_name("px4", 1, number) == name
        _, main, sub = modes.do_set_mode_params("px4", name)
        assert (int(main) << 16 | int(sub) << 24) == number
    assert modes.mode_name("ardupilot", 1, 20) == "GUIDED_NOGPS"
    assert modes.mode_name("px4", 0, 393216) == "UNKNOWN"  # custom mode only counts with bit 1 set


def test_px4_integer_parameters_are_unpacked_bytewise() -> None:
    packed = struct.unpack("<f", struct.pack("<i", 1))[0]
    assert decode_param("px4", packed, mavlink.MAV_PARAM_TYPE_INT32) == 1.0
    assert decode_param("ardupilot", 8.0, mavlink.MAV_PARAM_TYPE_INT32) == 8.0
    assert decode_param("px4", 0.5, mavlink.MAV_PARAM_TYPE_REAL32) == 0.5


def test_a_non_finite_setpoint_is_never_sent(tmp_path: Path) -> None:
    """Through a real link to a real socket: the NaN setpoint is replaced by the last good one."""
    from rasmc_offboard.core.profile import load_profile
    from rasmc_offboard.core.scenario import load_scenario
    from rasmc_offboard.onboard.link import MavlinkLink
    from rasmc_offboard.onboard.node import FlyOptions, OffboardNode

    async def run() -> tuple[list[float], int]:
        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(2.0)
        link = await MavlinkLink.open(f"udpout://127.0.0.1:{peer.getsockname()[1]}")
        log = FlightLog(tmp_path / "log.jsonl", {"scenario": "t"})
        node = OffboardNode(FlyOptions(url="udpout://", profile=load_profile("paper_tuned"),
                                       scenario=load_scenario("hover")), link, log)
        node._send(Setpoint("attitude", 0.5, 0.1, 0.0, 0.0), 10, 0.0)
        node._send(Setpoint("attitude", math.nan, 0.1, 0.0, 0.0), 20, 0.0)
        node._send(Setpoint("attitude", 0.6, math.inf, 0.0, 0.0), 30, 0.0)
        parser = mavlink.MAVLink(None)
        thrusts = []
        for _ in range(3):
            data, _ = peer.recvfrom(4096)
            thrusts += [m.thrust for m in parser.parse_buffer(data) or []]
        await link.close()
        log.close()
        peer.close()
        return thrusts, node.stats.nonfinite_setpoints_blocked

    thrusts, blocked = asyncio.run(run())
    assert thrusts == pytest.approx([0.5, 0.5, 0.5]) and all(math.isfinite(t) for t in thrusts)
    assert blocked == 2


def test_flight_log_hands_rows_to_the_os_within_the_flush_interval(tmp_path: Path) -> None:
    now = [0.0]
    path = tmp_path / "f.jsonl"
    log = FlightLog(path, {"scenario": "x"}, flush_interval_s=0.05, clock=lambda: now[0])
    log.step({"t": 0.0})
    assert len(read_flight_log(path).steps) == 0  # still in Python's buffer
    now[0] = 0.06
    log.step({"t": 0.06})
    assert len(read_flight_log(path).steps) == 2  # on disk for another reader (what SIGKILL leaves)
    log.event("phase", 0.06, to="in_control")
    assert read_flight_log(path).events[0]["to"] == "in_control"  # events go out at once
    log.close()


def test_a_cut_flight_log_reads_up_to_its_last_whole_line(tmp_path: Path) -> None:
    path = tmp_path / "f.jsonl"
    log = FlightLog(path, {"scenario": "x"})
    for k in range(5):
        log.step({"t": k * 0.1, "x": [1.0, float("nan")]})
    log.close()
    text = path.read_text()
    path.write_text(text[:-7])  # cut mid-line, as a kill during a write does
    contents = read_flight_log(path)
    assert contents.truncated and len(contents.steps) == 4
    assert contents.steps[0]["x"] == [1.0, None]  # NaN is written as null: the file stays strict JSON
    (tmp_path / "other.txt").write_text("hello\n")
    with pytest.raises(FlightLogError):
        read_flight_log(tmp_path / "other.txt")


def test_a_logged_row_reads_back_to_the_same_doubles_and_is_plain_json(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    values = [float(v) for v in rng.standard_normal(40) * 10.0 ** rng.integers(-9, 4, 40)]
    row = {"t": 0.1 + 0.2, "state": values, "tiny": 5e-324, "big": 1.7976931348623157e308,
           "np": np.float64(-0.1), "array": np.array([0.25, np.inf]), "estimates": {"k1": 0.0, "s": -0.0}}
    log = FlightLog(tmp_path / "f.jsonl", {"scenario": "x"})
    log.step(row)
    log.close()
    step = read_flight_log(tmp_path / "f.jsonl").steps[0]
    assert step["state"] == values and step["t"] == 0.1 + 0.2  # exact: the metrics of report are the flight's
    assert step["tiny"] == 5e-324 and step["big"] == 1.7976931348623157e308
    assert step["np"] == -0.1 and step["array"] == [0.25, None]
    assert math.copysign(1.0, step["estimates"]["s"]) == -1.0
    lines = (tmp_path / "f.jsonl").read_text().splitlines()
    assert [json.loads(line)["kind"] for line in lines] == ["header", "step"]  # any JSON reader: jq, pandas


def test_a_row_a_log_cannot_hold_as_it_is_is_written_as_text_not_raised(tmp_path: Path) -> None:
    log = FlightLog(tmp_path / "f.jsonl", {"scenario": "x"})
    log.event("acks", 1.0, by_command={176: 0, 400: 4}, where=tmp_path)  # an int key, a Path
    log.step({"t": 1.0})
    log.close()
    contents = read_flight_log(tmp_path / "f.jsonl")
    assert contents.events[0]["by_command"] == {"176": 0, "400": 4}  # as the json module writes a key
    assert contents.events[0]["where"] == str(tmp_path) and contents.steps == [{"kind": "step", "t": 1.0}]
    assert log.error is None and log.rows == 3


def test_a_log_name_already_taken_is_never_reused(tmp_path: Path) -> None:
    now = time.time()
    taken = [tmp_path / f"{time.strftime('%Y%m%d-%H%M%S', time.localtime(now + k))}-hover.jsonl" for k in range(3)]
    for path in taken:  # this second's name and the next two: the calls below cannot miss them
        path.write_text("another flight\n")
    first = open_flight_log(tmp_path, "hover", {"scenario": "hover"})
    second = open_flight_log(tmp_path, "hover", {"scenario": "hover"})
    first.close()
    second.close()
    assert first.path not in taken and second.path not in taken and first.path != second.path
    assert first.path.stem.endswith("-hover-2")
    assert read_flight_log(first.path).header["scenario"] == "hover"  # created with its header
    assert all(path.read_text() == "another flight\n" for path in taken)
