"""The MAVLink link over real sockets and a pty, against pymavlink peers; 127.0.0.1 only.

Every socket binds port 0 (the kernel picks a free one), so the tests run side by side under
pytest-xdist. No test measures time: waits are for an event, with a generous cap.
"""

from __future__ import annotations

import asyncio
import functools
import os
import random
import socket
import stat
import termios
import time
from collections.abc import Awaitable, Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from rasmc_offboard.core.config import InputError
from rasmc_offboard.onboard.link import (
    Endpoint,
    LinkClosed,
    LinkError,
    MavlinkLink,
    SourceFilter,
    load_signing_key,
    parse_url,
)

LOCAL = "127.0.0.1"
KEY = bytes(range(1, 33))
CAP_S = 10.0  # upper bound for any single wait; reached only when something is broken


def async_test(fn: Callable[..., Awaitable[None]]) -> Callable[..., None]:
    @functools.wraps(fn)
    def run(*args: Any, **kwargs: Any) -> None:
        asyncio.run(asyncio.wait_for(fn(*args, **kwargs), 25.0))
    return run


def packer(sysid: int = 1, compid: int = 1, key: bytes | None = None, timestamp: int | None = None) -> Any:
    """A pymavlink MAVLink 2 encoder standing in for the autopilot (or an intruder)."""
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = timestamp if timestamp is not None else int((time.time() - 1420070400) * 1e5)
    return mav


def heartbeat(mav: Any, marker: int = 0) -> bytes:
    """A packed HEARTBEAT whose custom_mode carries ``marker``, to tell frames apart."""
    frame = mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, 1, marker, 3).pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return frame


def udp_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((LOCAL, 0))
    sock.setblocking(False)
    return sock


async def recv_marker(link: MavlinkLink) -> int:
    msg = await link.recv(timeout=CAP_S)
    assert msg is not None, "no accepted message arrived"
    assert msg.get_type() == "HEARTBEAT"
    return msg.custom_mode


async def udpin_link(**kwargs: Any) -> tuple[MavlinkLink, tuple[str, int]]:
    link = await MavlinkLink.open(f"udpin://{LOCAL}:0", **kwargs)
    addr = link.local_address()
    assert addr is not None
    return link, (LOCAL, addr[1])


def key_file(tmp_path: Path, content: bytes, mode: int = 0o600) -> str:
    path = tmp_path / "mavlink.key"
    path.write_bytes(content)
    path.chmod(mode)
    return str(path)


@pytest.fixture
def mavutil_v2(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[..., Any]]:
    """mavutil connections on the common dialect, speaking MAVLink 2 from their first frame (it
    starts with 1 otherwise). mavutil keeps its dialect in module globals: they are put back."""
    monkeypatch.setenv("MAVLINK20", "1")
    monkeypatch.setattr(mavutil, "mavlink", mavutil.mavlink)
    monkeypatch.setattr(mavutil, "current_dialect", mavutil.current_dialect)
    opened: list[Any] = []

    def connect(device: str, **kwargs: Any) -> Any:
        conn = mavutil.mavlink_connection(device, dialect="common", **kwargs)
        opened.append(conn)
        return conn

    yield connect
    for conn in opened:
        conn.close()


# -- URLs --------------------------------------------------------------------------------------

@pytest.mark.parametrize(("url", "expected"), [
    ("udpin://0.0.0.0:14540", Endpoint("udpin", host="0.0.0.0", port=14540)),
    ("udpin://127.0.0.1:0", Endpoint("udpin", host="127.0.0.1", port=0)),
    ("UDPOUT://127.0.0.1:14580", Endpoint("udpout", host="127.0.0.1", port=14580)),
    ("tcp://localhost:5760", Endpoint("tcp", host="localhost", port=5760)),
    ("udpin://[::1]:14540", Endpoint("udpin", host="::1", port=14540)),
    ("serial:///dev/ttyAMA0:921600", Endpoint("serial", device="/dev/ttyAMA0", baud=921600)),
    ("serial:///dev/serial/by-id/usb-Holybro:57600", Endpoint("serial", device="/dev/serial/by-id/usb-Holybro",
                                                              baud=57600)),
])
def test_parse_url_accepts_the_documented_forms(url: str, expected: Endpoint) -> None:
    assert parse_url(url) == expected
    assert parse_url(str(expected)) == expected


@pytest.mark.parametrize("url", [
    "udpin:0.0.0.0:14540",  # pymavlink's spelling
    "udp://127.0.0.1:14540",
    "http://127.0.0.1:80",
    "udpin://127.0.0.1",
    "udpin://:14540",
    "udpin://127.0.0.1:70000",
    "udpin://127.0.0.1:port",
    "udpout://127.0.0.1:0",
    "tcp://127.0.0.1:5760/path",
    "serial:///dev/ttyAMA0",
    "serial://ttyAMA0:921600",
    "serial:///dev/ttyAMA0:12345",
    "serial:///dev/ttyAMA0:0",
    "",
])
def test_parse_url_rejects_anything_else_and_names_the_forms(url: str) -> None:
    with pytest.raises(InputError) as err:
        parse_url(url)
    for form in ("udpin://", "udpout://", "tcp://", "serial:///dev/"):
        assert form in str(err.value)


# -- transports --------------------------------------------------------------------------------

@async_test
async def test_udpin_round_trip_with_a_mavutil_peer(mavutil_v2: Callable[..., Any]) -> None:
    link, addr = await udpin_link()
    async with link:
        assert link.peer() is None
        link.send(link.mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID,
                                            0, 0, 0))
        assert link.stats.tx_dropped == 1  # nobody to send to yet

        peer = mavutil_v2(f"udpout:{LOCAL}:{addr[1]}", source_system=1, source_component=1)
        peer.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, 1, 393216, 4)
        msg = await link.recv(timeout=CAP_S)
        assert msg is not None and msg.get_type() == "HEARTBEAT" and msg.custom_mode == 393216
        assert (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 1)
        assert link.peer() == (LOCAL, peer.port.getsockname()[1])

        link.send(link.mav.set_attitude_target_encode(1234, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5))
        reply = peer.recv_match(type="SET_ATTITUDE_TARGET", blocking=True, timeout=CAP_S)
        assert reply is not None and reply.thrust == pytest.approx(0.5) and reply.time_boot_ms == 1234
        assert (reply.get_srcSystem(), reply.get_srcComponent()) == (1, 191)
        s = link.stats
        assert (s.frames_in, s.frames_out, s.rejected_frames, s.foreign_dropped) == (1, 1, 0, 0)
        assert s.bytes_in == len(msg.get_msgbuf()) and s.bytes_out == len(reply.get_msgbuf())


@async_test
async def test_udpout_sends_from_an_ephemeral_port_and_hears_replies(mavutil_v2: Callable[..., Any]) -> None:
    peer = mavutil_v2(f"udpin:{LOCAL}:0", source_system=1, source_component=1)
    port = peer.port.getsockname()[1]
    async with await MavlinkLink.open(f"udpout://{LOCAL}:{port}", source_component=191) as link:
        assert link.peer() == (LOCAL, port)
        link.send(link.mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID,
                                            0, 0, 0))
        hb = peer.recv_match(type="HEARTBEAT", blocking=True, timeout=CAP_S)
        assert hb is not None and hb.get_srcComponent() == 191
        peer.mav.command_ack_send(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, mavlink2.MAV_RESULT_ACCEPTED)
        ack = await link.recv(timeout=CAP_S)
        assert ack is not None and ack.get_type() == "COMMAND_ACK"
        assert ack.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM


@async_test
async def test_tcp_round_trip_then_a_lost_connection_raises_link_closed() -> None:
    autopilot = packer()
    parser = mavlink2.MAVLink(None)
    got: asyncio.Queue[Any] = asyncio.Queue()
    writers: list[asyncio.StreamWriter] = []

    async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        writers.append(writer)
        writer.write(heartbeat(autopilot, 1) + heartbeat(autopilot, 2))
        while data := await reader.read(4096):
            for msg in parser.parse_buffer(data) or []:
                got.put_nowait(msg)

    server = await asyncio.start_server(serve, LOCAL, 0)
    port = server.sockets[0].getsockname()[1]
    link = await MavlinkLink.open(f"tcp://{LOCAL}:{port}")
    try:
        assert [await recv_marker(link), await recv_marker(link)] == [1, 2]
        link.send(link.mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID,
                                            0, 0, 0))
        msg = await asyncio.wait_for(got.get(), CAP_S)
        assert msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 191
        writers[0].write(heartbeat(autopilot, 3))
        await writers[0].drain()
        writers[0].close()
        assert await recv_marker(link) == 3  # what came before the loss is still delivered
        with pytest.raises(LinkClosed):
            await link.recv(timeout=CAP_S)
        with pytest.raises(LinkClosed):
            link.send(link.mav.heartbeat_encode(0, 0, 0, 0, 0))
    finally:
        await link.close()
        server.close()
        await server.wait_closed()


async def read_fd(fd: int) -> bytes:
    """The next bytes readable on a non-blocking ``fd``, without blocking the loop."""
    loop = asyncio.get_running_loop()
    ready = loop.create_future()
    loop.add_reader(fd, ready.set_result, None)
    try:
        await asyncio.wait_for(ready, CAP_S)
    finally:
        loop.remove_reader(fd)
    return os.read(fd, 4096)


@async_test
async def test_serial_over_a_pty_at_921600_baud() -> None:
    master, slave = os.openpty()
    os.set_blocking(master, False)
    try:
        link = await MavlinkLink.open(f"serial://{os.ttyname(slave)}:921600")
        attrs = termios.tcgetattr(slave)
        assert attrs[4] == attrs[5] == termios.B921600
        assert not attrs[3] & (termios.ICANON | termios.ECHO) and not attrs[1] & termios.OPOST  # raw
        os.close(slave)
        slave = -1
        autopilot = packer()
        os.write(master, b"\x00\x10noise" + heartbeat(autopilot, 7))
        assert await recv_marker(link) == 7
        assert link.stats.rejected_frames == 1
        link.send(link.mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID,
                                            0, 0, 0))
        parser = mavlink2.MAVLink(None)
        msgs = []
        while not msgs:
            msgs = parser.parse_buffer(await read_fd(master)) or []
        assert msgs[0].get_type() == "HEARTBEAT" and msgs[0].get_srcComponent() == 191
        assert link.peer() == (link.endpoint.device, 921600)
        os.close(master)
        master = -1
        with pytest.raises(LinkClosed):
            await link.recv(timeout=CAP_S)
        await link.close()
    finally:
        for fd in (master, slave):
            if fd >= 0:
                os.close(fd)


# -- the source filter -------------------------------------------------------------------------

@async_test
async def test_foreign_frames_are_counted_dropped_and_do_not_redirect_replies() -> None:
    link, addr = await udpin_link()
    async with link:
        stranger, autopilot = udp_socket(), udp_socket()
        loop = asyncio.get_running_loop()
        for sysid, compid in ((2, 1), (1, 2), (255, 190)):
            await loop.sock_sendto(stranger, heartbeat(packer(sysid, compid), 99), addr)
        await loop.sock_sendto(autopilot, heartbeat(packer(1, 1), 5), addr)
        assert await recv_marker(link) == 5
        assert link.stats.foreign_dropped == 3 and link.stats.frames_in == 1
        assert link.peer() == autopilot.getsockname()
        await loop.sock_sendto(stranger, heartbeat(packer(2, 1), 99), addr)
        await loop.sock_sendto(autopilot, heartbeat(packer(1, 1), 6), addr)
        assert await recv_marker(link) == 6
        assert link.peer() == autopilot.getsockname()  # still: the stranger's frames were not accepted
        link.send(link.mav.heartbeat_encode(0, 0, 0, 0, 0))
        data = await asyncio.wait_for(loop.sock_recv(autopilot, 4096), CAP_S)
        assert mavlink2.MAVLink(None).parse_buffer(data)[0].get_srcComponent() == 191
        stranger.close()
        autopilot.close()


@async_test
async def test_a_source_filter_can_admit_a_gcs_heartbeat_only() -> None:
    link, addr = await udpin_link(source_filter=SourceFilter.only(1, 1).allowing(255, 190, "HEARTBEAT"))
    async with link:
        gcs = udp_socket()
        loop = asyncio.get_running_loop()
        mav = packer(255, 190)
        await loop.sock_sendto(gcs, mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav), addr)
        await loop.sock_sendto(gcs, heartbeat(mav, 42), addr)
        assert await recv_marker(link) == 42
        assert link.stats.foreign_dropped == 1
        gcs.close()


# -- hostile input -----------------------------------------------------------------------------

def corrupted_frames(mav: Any) -> list[bytes]:
    """Things a noisy or hostile sender produces, each unusable."""
    bad_crc = bytearray(heartbeat(mav, 900))
    bad_crc[-1] ^= 0xFF
    unknown_id = bytearray(heartbeat(mav, 901))
    unknown_id[7:10] = b"\xcd\xab\x0f"
    return [
        random.Random(4).randbytes(64),
        bytes(bad_crc),
        heartbeat(mav, 902)[:-5],  # truncated
        bytes(unknown_id),
        b"\xfd\xff\x00",  # a header claiming 255 bytes, then nothing
        b"\xfe\x09",  # MAVLink 1 start, cut
    ]


@async_test
async def test_udp_garbage_bad_crc_truncated_and_unknown_frames_are_counted_and_skipped() -> None:
    link, addr = await udpin_link()
    async with link:
        sock, mav = udp_socket(), packer()
        loop = asyncio.get_running_loop()
        bad = corrupted_frames(mav)
        expected = []
        for i, junk in enumerate(bad):
            await loop.sock_sendto(sock, junk, addr)  # alone in a datagram
            await loop.sock_sendto(sock, junk + heartbeat(mav, 10 + i), addr)  # ahead of a good frame
            await loop.sock_sendto(sock, heartbeat(mav, 20 + i) + junk, addr)  # behind one
            expected += [10 + i, 20 + i]
        await loop.sock_sendto(sock, heartbeat(mav, 99), addr)
        got = [await recv_marker(link) for _ in range(len(expected) + 1)]
        assert got == [*expected, 99]
        assert link.stats.frames_in == len(got) and link.stats.foreign_dropped == 0
        assert link.stats.rejected_frames >= 3 * len(bad)
        sock.close()


@async_test
async def test_a_byte_stream_resynchronises_after_any_garbage() -> None:
    """Over TCP: seeded garbage rich in start bytes between good frames; every good frame arrives."""
    rng = random.Random(20240613)
    mav = packer()
    stream = bytearray()
    markers = []
    for i in range(150):
        junk = bytes(rng.choice((0xFD, 0xFE, rng.randrange(256))) for _ in range(rng.randrange(1, 120)))
        stream += junk + heartbeat(mav, i)
        markers.append(i)
        if i % 10 == 0:
            stream += rng.choice(corrupted_frames(mav))
    for j in range(20):  # more than one maximal frame (280 bytes) of good data closes the stream
        stream += heartbeat(mav, 1000 + j)
        markers.append(1000 + j)

    async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        for k in range(0, len(stream), 97):  # arbitrary chunking
            writer.write(bytes(stream[k:k + 97]))
            await writer.drain()
        await reader.read()
        writer.close()

    server = await asyncio.start_server(serve, LOCAL, 0)
    async with await MavlinkLink.open(f"tcp://{LOCAL}:{server.sockets[0].getsockname()[1]}") as link:
        got = []
        while len(got) < len(markers):
            got.append(await recv_marker(link))
        assert got == markers
        assert link.stats.rejected_frames > 150
    server.close()
    await server.wait_closed()


# -- signing -----------------------------------------------------------------------------------

@async_test
async def test_signed_round_trip_with_a_mavutil_peer_holding_the_same_key(
        tmp_path: Path, mavutil_v2: Callable[..., Any]) -> None:
    link, addr = await udpin_link(signing_key_file=key_file(tmp_path, KEY.hex().encode() + b"\n"))
    async with link:
        assert link.signing
        peer = mavutil_v2(f"udpout:{LOCAL}:{addr[1]}", source_system=1, source_component=1)
        peer.setup_signing(KEY, sign_outgoing=True)
        peer.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, 1, 77, 4)
        msg = await link.recv(timeout=CAP_S)
        assert msg is not None and msg.custom_mode == 77 and msg.get_signed()
        link.send(link.mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID,
                                            0, 0, 0))
        reply = peer.recv_match(type="HEARTBEAT", blocking=True, timeout=CAP_S)
        assert reply is not None and reply.get_signed()  # mavutil checked it with the key
        assert peer.mav.signing.goodsig_count == 1 and peer.mav.signing.badsig_count == 0
        assert link.stats.rejected_frames == 0


@async_test
async def test_signing_rejects_unsigned_wrong_key_replayed_and_mavlink1_frames(tmp_path: Path) -> None:
    link, addr = await udpin_link(signing_key_file=key_file(tmp_path, KEY))
    async with link:
        sock = udp_socket()
        loop = asyncio.get_running_loop()
        good = packer(key=KEY)
        v1 = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        far_future = 2**47  # a forged frame trying to push the stream's replay clock out of reach
        for frame in (heartbeat(packer(), 1),
                      heartbeat(packer(key=bytes(32 * [7])), 2),
                      heartbeat(packer(key=bytes(32 * [7]), timestamp=far_future), 3),
                      v1.heartbeat_encode(2, 12, 1, 4, 3).pack(v1, force_mavlink1=True)):
            await loop.sock_sendto(sock, frame, addr)
        genuine = heartbeat(good, 5)
        await loop.sock_sendto(sock, genuine, addr)
        assert await recv_marker(link) == 5
        await loop.sock_sendto(sock, genuine, addr)  # replayed
        await loop.sock_sendto(sock, heartbeat(good, 6), addr)
        assert await recv_marker(link) == 6
        assert link.stats.rejected_frames == 5 and link.stats.frames_in == 2
        sock.close()


@pytest.mark.parametrize(("content", "mode", "complaint"), [
    (KEY.hex().encode(), 0o644, "chmod 600"),
    (KEY.hex().encode(), 0o640, "group or others"),
    (KEY.hex().encode(), 0o604, "group or others"),
    (KEY[:31], 0o600, "32-byte key"),
    (KEY.hex()[:-1].encode(), 0o600, "32-byte key"),
    (KEY.hex()[:32].encode(), 0o600, "32-byte key"),  # 16 bytes in hex, not a 32-byte raw key
    (KEY + b"\n", 0o600, "32-byte key"),
    (bytes(32), 0o600, "all-zero"),
])
def test_bad_key_files_are_refused(tmp_path: Path, content: bytes, mode: int, complaint: str) -> None:
    path = key_file(tmp_path, content, mode)
    with pytest.raises(InputError, match=complaint):
        load_signing_key(path)
    with pytest.raises(InputError, match=complaint):
        asyncio.run(MavlinkLink.open(f"udpin://{LOCAL}:0", signing_key_file=path))


def test_key_files_in_hex_or_raw(tmp_path: Path) -> None:
    assert load_signing_key(key_file(tmp_path, b"  " + KEY.hex().upper().encode() + b"\r\n")) == KEY
    assert load_signing_key(key_file(tmp_path, KEY)) == KEY
    with pytest.raises(InputError, match="No such file"):
        load_signing_key(str(tmp_path / "missing.key"))
    with pytest.raises(InputError, match="not a regular file"):
        os.chmod(tmp_path, stat.S_IRWXU)
        load_signing_key(str(tmp_path))


# -- tlog --------------------------------------------------------------------------------------

@async_test
async def test_tlog_holds_every_frame_in_and_out_and_mavutil_reads_it(
        tmp_path: Path, mavutil_v2: Callable[..., Any]) -> None:
    tlog = tmp_path / "flight.tlog"
    link, addr = await udpin_link(tlog_path=str(tlog))
    sock, mav = udp_socket(), packer()
    loop = asyncio.get_running_loop()
    frames = [heartbeat(mav, 1), heartbeat(packer(9, 1), 2), b"garbage!", heartbeat(mav, 3)]
    for frame in frames:
        await loop.sock_sendto(sock, frame, addr)
    assert await recv_marker(link) == 1 and await recv_marker(link) == 3
    link.send(link.mav.set_attitude_target_encode(5, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.42))
    out = await asyncio.wait_for(loop.sock_recv(sock, 4096), CAP_S)
    expected_size = sum(8 + len(f) for f in (frames[0], frames[1], frames[3], out))  # not the garbage
    for _ in range(int(CAP_S / 0.01)):  # flushed while the link is still open
        if tlog.stat().st_size >= expected_size:
            break
        await asyncio.sleep(0.01)
    assert tlog.stat().st_size == expected_size
    await link.close()
    sock.close()

    reader = mavutil_v2(str(tlog))
    seen = []
    while (msg := reader.recv_match()) is not None:
        seen.append(msg)
    assert [m.get_type() for m in seen] == ["HEARTBEAT", "HEARTBEAT", "HEARTBEAT", "SET_ATTITUDE_TARGET"]
    assert [m.get_srcSystem() for m in seen] == [1, 9, 1, 1]
    assert seen[3].thrust == pytest.approx(0.42) and seen[3].get_srcComponent() == 191
    assert all(abs(m._timestamp - time.time()) < 600 for m in seen)


@async_test
async def test_a_failing_tlog_costs_the_log_not_the_link() -> None:
    link, addr = await udpin_link(tlog_path="/dev/full")  # every write: ENOSPC
    async with link:
        sock, mav = udp_socket(), packer()
        loop = asyncio.get_running_loop()
        await loop.sock_sendto(sock, heartbeat(mav, 1), addr)
        assert await recv_marker(link) == 1
        for _ in range(int(CAP_S / 0.01)):
            if link.stats.tlog_lost:
                break
            await asyncio.sleep(0.01)
        assert link.stats.tlog_lost == 1
        await loop.sock_sendto(sock, heartbeat(mav, 2), addr)
        assert await recv_marker(link) == 2
        link.send(link.mav.heartbeat_encode(0, 0, 0, 0, 0))
        assert link.stats.frames_out == 1 and link.stats.tlog_lost == 3
        sock.close()


# -- opening, closing, waiting -----------------------------------------------------------------

@async_test
async def test_open_refuses_bad_settings_and_unreachable_endpoints(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="dialect"):
        await MavlinkLink.open(f"udpin://{LOCAL}:0", dialect="nonesuch")
    with pytest.raises(InputError, match="source_system"):
        await MavlinkLink.open(f"udpin://{LOCAL}:0", source_system=0)
    with pytest.raises(InputError, match="target_component"):
        await MavlinkLink.open(f"udpin://{LOCAL}:0", target_component=256)
    with pytest.raises(InputError, match="tlog"):
        await MavlinkLink.open(f"udpin://{LOCAL}:0", tlog_path=str(tmp_path / "no" / "such.tlog"))
    with pytest.raises(LinkError, match="serial:///nonexistent/tty"):
        await MavlinkLink.open("serial:///nonexistent/tty:57600")
    probe = socket.socket()
    probe.bind((LOCAL, 0))
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there now
    with pytest.raises(LinkError, match=f"tcp://{LOCAL}:{port}"):
        await MavlinkLink.open(f"tcp://{LOCAL}:{port}")
    busy, _ = await udpin_link()
    async with busy:
        with pytest.raises(LinkError, match="in use"):
            await MavlinkLink.open(f"udpin://{LOCAL}:{busy.local_address()[1]}")


@async_test
async def test_recv_times_out_with_none_and_close_wakes_a_waiting_recv() -> None:
    link, _ = await udpin_link()
    assert await link.recv(timeout=0) is None
    waiting = asyncio.ensure_future(link.recv())
    await asyncio.sleep(0)
    await link.close()
    with pytest.raises(LinkClosed):
        await waiting
    with pytest.raises(LinkClosed):
        link.send(link.mav.heartbeat_encode(0, 0, 0, 0, 0))
    await link.close()  # twice is harmless


# -- reading only what is read -----------------------------------------------------------------

def attitude(mav: Any, time_boot_ms: int) -> bytes:
    frame = mav.attitude_encode(time_boot_ms, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0).pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return frame


def unknown_id_frame(mav: Any, msgid: int) -> bytes:
    """A well-framed MAVLink 2 frame of an id the common dialect lacks (PX4 streams 380 and 411)."""
    frame = bytearray(heartbeat(mav, 0))
    frame[7:10] = msgid.to_bytes(3, "little")
    return bytes(frame)


@async_test
async def test_read_only_cuts_unread_frames_out_undecoded_and_keeps_them_in_the_tlog(
        tmp_path: Path, mavutil_v2: Callable[..., Any]) -> None:
    tlog = tmp_path / "flight.tlog"
    link, addr = await udpin_link(tlog_path=str(tlog))
    link.read_only({"HEARTBEAT"})
    sock, mav = udp_socket(), packer()
    loop = asyncio.get_running_loop()
    datagram = attitude(mav, 1) + heartbeat(mav, 7) + unknown_id_frame(mav, 380) + attitude(mav, 2) + heartbeat(mav, 8)
    await loop.sock_sendto(sock, datagram, addr)
    assert await recv_marker(link) == 7 and await recv_marker(link) == 8
    assert await link.recv(timeout=0.05) is None  # the ATTITUDEs never reach recv
    stats = link.stats
    assert (stats.frames_in, stats.unread_skipped, stats.unknown_messages, stats.rejected_frames) == (2, 3, 0, 0)
    await link.close()
    sock.close()
    assert tlog.stat().st_size == len(datagram) + 5 * 8  # every frame, each behind its timestamp
    reader = mavutil_v2(str(tlog))
    seen = []
    while (msg := reader.recv_match()) is not None:
        seen.append(msg.get_type())
    assert seen == ["ATTITUDE", "HEARTBEAT", "UNKNOWN_380", "ATTITUDE", "HEARTBEAT"]  # in arrival order


@async_test
async def test_read_only_still_checks_every_frame_it_reads_and_parses_a_ragged_datagram_whole() -> None:
    link, addr = await udpin_link()
    link.read_only({"HEARTBEAT"})
    sock, mav = udp_socket(), packer()
    loop = asyncio.get_running_loop()
    bad_crc = bytearray(heartbeat(mav, 900))
    bad_crc[-1] ^= 0xFF
    # An exact run: the damaged HEARTBEAT is cut out as read, then refused by its CRC.
    await loop.sock_sendto(sock, attitude(mav, 1) + bytes(bad_crc) + heartbeat(mav, 5), addr)
    assert await recv_marker(link) == 5  # not 900
    assert link.stats.rejected_frames >= 1 and (link.stats.frames_in, link.stats.unread_skipped) == (1, 1)
    # Ragged (an ATTITUDE claiming 3 bytes more than it has): nothing is cut, the parser resynchronises.
    short = bytearray(attitude(mav, 2))
    short[1] += 3
    await loop.sock_sendto(sock, bytes(short) + heartbeat(mav, 6) + attitude(mav, 3), addr)
    assert await recv_marker(link) == 6
    assert link.stats.unread_skipped == 1  # unchanged: the ragged datagram went to pymavlink whole
    assert link.stats.frames_in == 3  # its intact ATTITUDE decoded too, as without read_only
    with pytest.raises(InputError, match="no message NOT_A_MESSAGE"):
        link.read_only({"HEARTBEAT", "NOT_A_MESSAGE"})
    await link.close()
    sock.close()


@async_test
async def test_read_only_with_signing_still_refuses_every_read_frame_not_signed_with_the_key(tmp_path: Path) -> None:
    link, addr = await udpin_link(signing_key_file=key_file(tmp_path, KEY))
    link.read_only({"HEARTBEAT"})
    async with link:
        sock, loop = udp_socket(), asyncio.get_running_loop()
        good, forger = packer(key=KEY), packer(key=bytes(32 * [7]))
        # signed frames are longer by 13 bytes (the signature): the run is cut at the right places
        datagram = attitude(good, 1) + heartbeat(forger, 2) + heartbeat(packer(), 3) + heartbeat(good, 4)
        await loop.sock_sendto(sock, datagram, addr)
        assert await recv_marker(link) == 4
        assert link.stats.unread_skipped == 1  # the ATTITUDE, cut undecoded (nothing acts on it)
        assert link.stats.rejected_frames == 2 and link.stats.frames_in == 1  # wrong key, unsigned
        sock.close()
