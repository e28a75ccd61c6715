"""Hostile input is counted and dropped, and changes nothing: a lockstep flight under a stream of
junk ends bit-for-bit where the same flight without it ends."""

from __future__ import annotations

import json
import math
import random
import socket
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
