"""Hostile input is counted and dropped, and changes nothing: a lockstep flight under a stream of
junk ends bit-for-bit where the same flight without it ends. First the bridge's side (junk at the
vehicle), then the node's (bad telemetry from the autopilot's own address, and forgeries on a
signed link)."""

from __future__ import annotations

import itertools
import json
import math
import random
import socket
import time
from collections import Counter
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient, Tick

RATE_HZ = 50.0


def junk_frames(rng: random.Random) -> list[bytes]:
    """One of each kind of bad input, from a peer that is not the lockstep client."""
    enc = mavlink.MAVLink(None, srcSystem=66, srcComponent=1)
    good = bytearray(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.9).pack(enc))
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    nan_sp = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 7, [math.nan, 0, 0, 0], 0, 0, 0, math.inf).pack(enc)
    nan_pos = mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0b110111111000, math.nan, 0, -5,
                                                                    0, 0, 0, 0, 0, 0, 0, 0).pack(enc)
    unknown = bytearray(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(enc))
    unknown[7:10] = (40000).to_bytes(3, "little")  # a message id no dialect has
    foreign_arm = mavlink.MAVLink_command_long_message(9, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0).pack(enc)
    foreign_sp = mavlink.MAVLink_set_attitude_target_message(0, 9, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.0).pack(enc)
    return [bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300))), bytes(bad_crc), bytes(good[:17]),
            bytes(nan_sp), bytes(nan_pos), bytes(unknown), bytes(foreign_arm), bytes(foreign_sp),
            b"\xfd" * 40, bytes(good[:5]) + bytes(good)]


def flight(instance: int, tmp_path: Path, hostile: bool) -> tuple[Tick, dict]:
    status = tmp_path / f"status{instance}.json"
    rng = random.Random(7)
    args = ["--instance", str(instance), "--lockstep", "--no-gcs", "--status-json", str(status)]
    with BridgeProcess(args), socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
        c = LockstepClient(instance)
        try:
            target = ("127.0.0.1", 14580 + instance)

            def attack() -> None:
                if hostile:
                    for frame in junk_frames(rng):
                        attacker.sendto(frame, target)

            attack()
            tick = c.takeoff(RATE_HZ)
            hover = c.param("MPC_THR_HOVER")

            def answer(t: Tick) -> None:
                attack()
                c.answer_attitude(t, 0.05, -0.03, 0.2, hover)

            tick = c.fly(tick, 1.2, answer, RATE_HZ)
            tick = c.next_tick()
            assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == 0
            tick = c.fly(tick, 2.0, answer, RATE_HZ)
        finally:
            c.close()
    return tick, json.loads(status.read_text())


def test_hostile_input_changes_nothing(tmp_path: Path) -> None:
    clean, clean_status = flight(6, tmp_path, hostile=False)
    attacked, status = flight(7, tmp_path, hostile=True)
    assert attacked == clean  # same state, to the last bit of every float
    assert clean_status["frames"]["rejected"] == 0
    frames = status["frames"]
    assert frames["rejected"] >= 4 * 150  # random bytes, bad CRC, truncations, garbage prefixes
    assert frames["unknown"] >= 150
    assert status["setpoints_rejected"] >= 2 * 150  # the non-finite ones
    assert status["foreign_target"] >= 2 * 150  # arm and setpoints addressed to system 9
    assert status["vehicle"]["mode"] == "OFFBOARD" and status["vehicle"]["armed"]
    assert not status["vehicle"]["crashed"]


# --- hostile telemetry that passes the node's source filter, flown end to end -------------------------
#
# The relay of ``safety_harness.py`` sits on the autopilot's own address and, after each of the bridge's
# lockstep ticks (ATTITUDE, time T ms), sends the node one more frame as system 1 component 1. Each
# must be counted by reason and never used: the flight (every control step the node logged) is the
# same, to the last bit, as the same flight without them. Instances 114-117 (see conftest.py).

HOVER = "name: hostile\nplant: paper\nduration_s: 5.0\ntrajectory: {kind: hover, center_m: [0.0, 0.0, 1.5]}\n"
WINDOW_MS = (500, 4500)  # inject only in this part of the flight (lockstep the whole time)


def _attitude(t_ms: int, roll: float = 0.3, rate: float = 0.0) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_attitude_message(t_ms, roll, -0.2, 1.0, rate, 0.0, 0.0)


def _position(t_ms: int, x: float = 0.5, vx: float = 0.0) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_local_position_ned_message(t_ms, x, 0.3, -1.0, vx, 0.0, 0.0)


# (name, the node's reason for rejecting it, the frame built from the tick's time T)
BAD_VALUES = [
    ("attitude non-finite", "non_finite", lambda t: _attitude(t + 1, roll=math.nan)),
    ("attitude reordered", "out_of_order", lambda t: _attitude(t - 5)),
    ("attitude stale (a replay of T)", "out_of_order", lambda t: _attitude(t)),
    ("attitude tilted 86 deg", "envelope", lambda t: _attitude(t + 1, roll=1.5)),
    ("attitude spinning 30 rad/s", "envelope", lambda t: _attitude(t + 1, rate=30.0)),
    ("position non-finite", "non_finite", lambda t: _position(t + 1, x=math.inf)),
    ("position reordered", "out_of_order", lambda t: _position(t - 5)),
    ("position 6 km away", "envelope", lambda t: _position(t + 1, x=6000.0)),
    ("position at 50 m/s", "envelope", lambda t: _position(t + 1, vx=50.0)),
]


def bad_values(injected: Counter):
    """Tamper: after each tick in the window, the next kind of bad value from the autopilot's address."""
    turn = itertools.count()

    def tamper(relay, msg):
        if msg.get_type() != "ATTITUDE" or not WINDOW_MS[0] <= msg.time_boot_ms < WINDOW_MS[1]:
            return None
        _, reason, build = BAD_VALUES[next(turn) % len(BAD_VALUES)]
        injected[reason] += 1
        return [msg, build(msg.time_boot_ms)]

    return tamper


def control_steps(flight) -> list[dict]:
    """What the node flew: every control step it logged, without its link counters, up to the end of
    braking. The braking steps after the hand-back request are left out: how many there are before the
    autopilot's mode change shows depends on wall-clock timing (one more or fewer under load)."""
    steps = [{k: v for k, v in step.items() if k != "link"} for step in flight.log.steps]
    braking = [i for i, step in enumerate(steps) if step.get("stopping")]
    return steps[:braking[0] + 1] if braking else steps


def setpoints_sent(flight) -> set[tuple[float, ...]]:
    """The distinct setpoints the node sent while the injection window lasted (all of it in lockstep: the
    landing after the flight runs in real time and differs from run to run)."""
    return {(*f.msg.q, f.msg.thrust) for f in flight.sent("SET_ATTITUDE_TARGET")
            if f.msg.time_boot_ms < WINDOW_MS[1] + 100}


def test_bad_telemetry_from_the_autopilots_address_is_counted_by_reason_and_never_used(node_flights) -> None:
    """Attitude setpoints, heading 1 rad: a setpoint answering a rejected sample may only repeat one."""
    scenario, args = HOVER + "initial: {yaw_rad: 1.0}\n", ("--setpoint", "attitude")
    clean = node_flights.fly(114, scenario, node_args=args)
    injected: Counter = Counter()
    attacked = node_flights.fly(115, scenario, node_args=args, tamper=bad_values(injected))
    for flight in (clean, attacked):
        assert flight.code == 0 and flight.summary["outcome"]["reason"] == "done", flight.output[-2000:]
        assert flight.vehicle["landed"] and not flight.vehicle["crashed"]
    assert sum(injected.values()) > 150 and set(injected) == {"non_finite", "out_of_order", "envelope"}
    assert clean.summary["link"]["telemetry_rejected"] == {}
    assert attacked.summary["link"]["telemetry_rejected"] == dict(injected)  # each counted, by its reason
    assert attacked.summary["link"]["rejected_frames"] == 0  # well-formed frames: the telemetry filter's job
    assert len(control_steps(attacked)) > 200
    assert control_steps(attacked) == control_steps(clean)  # none was used: the same flight, bit for bit
    assert setpoints_sent(attacked) <= setpoints_sent(clean)  # and nothing new went out meanwhile


def _signing_profile(tmp_path: Path, key: bytes) -> str:
    key_file = tmp_path / "signing.key"
    key_file.write_text(key.hex() + "\n")
    key_file.chmod(0o600)
    return f"base: paper_tuned\nname: signed\nnode: {{signing_key_file: {key_file}}}\n"


def forged(injected: Counter):
    """Tamper (signed link): plausible telemetry the node would use if it took it, unsigned, signed with
    another key, and a replay of the autopilot's own signed frame."""
    unsigned = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    wrong_key = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    wrong_key.signing.secret_key = bytes(range(1, 33))
    wrong_key.signing.sign_outgoing = True
    wrong_key.signing.timestamp = int((time.time() - 1420070400) * 100_000) + 1000
    turn = itertools.count()

    def tamper(relay, msg):
        if msg.get_type() != "ATTITUDE" or not WINDOW_MS[0] <= msg.time_boot_ms < WINDOW_MS[1]:
            return None
        genuine, t = relay.pack(msg), msg.time_boot_ms
        kind = ("unsigned attitude", "unsigned position", "wrong key attitude", "wrong key position",
                "replayed")[next(turn) % 5]
        injected[kind] += 1
        if kind == "replayed":
            return [genuine, genuine]
        encoder = unsigned if kind.startswith("unsigned") else wrong_key
        frame = (_attitude(t + 1) if kind.endswith("attitude") else _position(t + 1)).pack(encoder)
        return [genuine, bytes(frame)]

    return tamper


def test_unsigned_and_wrongly_signed_telemetry_is_rejected_on_a_signed_link(node_flights, tmp_path: Path) -> None:
    key = bytes(range(100, 132))
    profile, args = _signing_profile(tmp_path, key), ("--setpoint", "actuator")
    clean = node_flights.fly(116, HOVER, profile=profile, node_args=args, sign_key=key)
    injected: Counter = Counter()
    attacked = node_flights.fly(117, HOVER, profile=profile, node_args=args, sign_key=key, tamper=forged(injected))
    for flight in (clean, attacked):
        assert flight.code == 0 and flight.summary["outcome"]["reason"] == "done", flight.output[-2000:]
        assert flight.vehicle["landed"] and not flight.vehicle["crashed"]
    assert sum(injected.values()) > 500
    assert clean.summary["link"]["rejected_frames"] == 0
    assert attacked.summary["link"]["rejected_frames"] == sum(injected.values())  # every forgery, at the link
    assert attacked.summary["link"]["telemetry_rejected"] == {}  # none got as far as the telemetry filter
    assert len(control_steps(attacked)) > 500
    assert control_steps(attacked) == control_steps(clean)
