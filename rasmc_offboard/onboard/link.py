"""The MAVLink link of the offboard node: pymavlink's parser and encoder on asyncio transports.

``mavutil.mavlink_connection`` blocks, so this module drives pymavlink's ``MAVLink`` object
(``robust_parsing`` on) from ``rasmc_offboard.onboard.transports``. What it adds on top:

- **Source filter.** Only frames from the configured autopilot (``target_system``,
  ``target_component``) reach ``recv``; valid frames from anyone else are counted in
  ``foreign_dropped``. A ``udpin`` link replies to the sender of the last *accepted* frame, so a
  stray or hostile datagram cannot redirect the setpoints.
- **Resynchronisation.** Garbage, bad CRC, bad signatures, unknown message ids and truncated
  frames are counted in ``rejected_frames`` and never raise. pymavlink drops a whole claimed frame
  length after a bad CRC, which can swallow the good frame that follows garbage; here the scan
  restarts one byte after the start of any frame whose CRC did not check, and a frame cut short by
  the end of its UDP datagram is given up at once (no later datagram can complete it).
- **Signing** (MAVLink 2), optional, with a key file; see ``load_signing_key``. When on, every
  outgoing frame is signed and unsigned or badly signed frames are rejected. The signature is
  checked before the replay timestamp is recorded (pymavlink records it first, so one forged frame
  with a far-future timestamp would lock the real sender out), and the outgoing timestamp follows
  the clock rather than only counting frames.
- **Reading only what is read** (``read_only``): a node that reads nine message types need not
  decode the twenty others PX4 streams on its onboard link. A UDP datagram that is an exact run of
  frames has the frames of other types cut out before pymavlink sees it (counted in
  ``unread_skipped``, kept in the tlog); they are dropped unverified, as nothing acts on them.
  Every frame that reaches ``recv`` is still CRC (and signature) checked.
- **.tlog** of every frame in (accepted, foreign or skipped) and out, in pymavlink's format.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import functools
import hashlib
import hmac
import importlib
import os
import re
import stat
import struct
import time
import types
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any, BinaryIO, Literal
from urllib.parse import urlsplit

from rasmc_offboard.core.config import InputError
from rasmc_offboard.onboard.transports import (
    Address,
    SerialTransport,
    TcpTransport,
    Transport,
    UdpTransport,
    baud_constant,
)

_FORMS = ("udpin://HOST:PORT (listen, e.g. udpin://0.0.0.0:14540), udpout://HOST:PORT, tcp://HOST:PORT, "
          "serial:///dev/DEVICE:BAUD (e.g. serial:///dev/ttyAMA0:921600)")
_MAGICS = (0xFD, 0xFE)  # MAVLink 2, MAVLink 1 start bytes
_SIGNING_EPOCH = 1420070400  # 2015-01-01T00:00:00Z: signing timestamps count 10 us units from here
_NEW_STREAM_SLACK = 6_000_000  # a new signed stream may be up to 60 s behind our clock (as pymavlink, C lib)
RX_QUEUE = 4096  # accepted messages held for recv(); beyond that the oldest go (counted in rx_overflow)
TLOG_FLUSH_S = 0.05  # the tlog reaches the OS this often (plus any event-loop delay): what a SIGKILL can lose


class LinkError(ConnectionError):
    """The link could not be opened, or is gone."""


class LinkClosed(LinkError):  # noqa: N818 (the name in the node interface)
    """The link is closed: by ``close()``, or the TCP peer or serial device went away."""


@dataclass
class LinkStats:
    """Counters since open. Every received frame is counted once, in exactly one of ``frames_in``,
    ``foreign_dropped``, ``unknown_messages``, ``unread_skipped`` and ``rejected_frames`` (a run of
    garbage bytes counts as one)."""

    frames_in: int = 0  # accepted: from an allowed sender, valid CRC (and signature when signing)
    frames_out: int = 0  # handed to the transport
    rejected_frames: int = 0  # garbage, bad CRC, truncated, unknown message id, missing or bad signature
    foreign_dropped: int = 0  # valid frames from senders the source filter does not accept
    # Well-framed MAVLink 2 frames from an accepted sender whose id the dialect lacks (PX4 streams
    # ids 8, 380 and 411 on its onboard link): normal traffic, not garbage; by id in ``unknown_ids``.
    # With signing on they stay in ``rejected_frames``: their signature is not checked.
    unknown_messages: int = 0
    unknown_ids: dict[int, int] = field(default_factory=dict)
    unread_skipped: int = 0  # well-framed frames of types outside ``read_only``, cut out undecoded
    bytes_in: int = 0
    bytes_out: int = 0
    tx_dropped: int = 0  # frames not sent: no peer yet (udpin) or the transport's backlog is full
    rx_overflow: int = 0  # accepted frames discarded unread because recv() fell behind
    tlog_lost: int = 0  # frames that did not reach the tlog after a write error


@dataclass(frozen=True)
class Endpoint:
    scheme: Literal["udpin", "udpout", "tcp", "serial"]
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"serial://{self.device}:{self.baud}"
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}://{host}:{self.port}"


def parse_url(url: str) -> Endpoint:
    """Parse a connection URL in the forms MAVSDK users know; InputError naming the forms otherwise."""

    def bad(why: str) -> InputError:
        return InputError(f"connection URL {url!r}: {why}; accepted forms: {_FORMS}")

    scheme, sep, rest = url.partition("://")
    scheme = scheme.lower()
    if not sep:
        raise bad("no scheme:// (pymavlink's 'udpin:HOST:PORT' is written 'udpin://HOST:PORT' here)")
    if scheme == "serial":
        device, _, baud = rest.rpartition(":")
        if not device.startswith("/") or not baud.isdigit():
            raise bad("a serial URL is serial:// then the absolute device path, ':' and the baud rate")
        if baud_constant(int(baud)) is None:
            raise bad(f"baud rate {baud} is not one this system supports")
        return Endpoint("serial", device=device, baud=int(baud))
    if scheme not in ("udpin", "udpout", "tcp"):
        raise bad(f"unknown scheme {scheme!r}")
    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError:
        raise bad("the port must be a number from 0 to 65535") from None
    if parts.path or parts.query or parts.fragment or parts.username is not None:
        raise bad("expected only HOST:PORT after the scheme")
    if not parts.hostname or port is None:
        raise bad("HOST and PORT are both required")
    if port == 0 and scheme != "udpin":
        raise bad("port 0 (any free port) only makes sense for udpin")
    return Endpoint(scheme, host=parts.hostname, port=port)  # type: ignore[arg-type]


def load_signing_key(path: str) -> bytes:
    """Read a MAVLink 2 signing key: the 32-byte secret as 64 hex digits (surrounding whitespace
    ignored; what ``openssl rand -hex 32`` writes) or as exactly 32 raw bytes.

    MAVProxy (``signing setup PASSPHRASE``) uses the passphrase's SHA-256 as the secret; the key
    file for the same secret is ``printf %s "$PASSPHRASE" | sha256sum | cut -c1-64``.
    Refused (InputError) unless the file is a regular file that neither group nor others may access
    (mode & 0o077 == 0): the key is what makes a command authentic.
    """
    try:  # O_NONBLOCK: a FIFO in the key's place must not hang the start
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise InputError(f"signing key file {path}: {exc.strerror}") from exc
    try:
        st = os.fstat(fd)  # of the file opened, not of whatever the path names a moment later
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"signing key file {path}: not a regular file")
        if st.st_mode & 0o077:
            raise InputError(f"signing key file {path} is accessible by group or others "
                             f"({stat.filemode(st.st_mode)}); run: chmod 600 {path}")
        raw = os.read(fd, 4096)  # one read returns a small regular file whole
    finally:
        os.close(fd)
    text = raw.strip()
    if re.fullmatch(rb"[0-9a-fA-F]{64}", text):
        key = bytes.fromhex(text.decode())
    elif len(raw) == 32 and not re.fullmatch(rb"[0-9a-fA-F]{32}", raw):
        key = raw
    else:
        raise InputError(f"signing key file {path}: expected a 32-byte key as 64 hex digits "
                         f"(e.g. from `openssl rand -hex 32`) or as 32 raw bytes, found {len(raw)} bytes")
    if not any(key):
        raise InputError(f"signing key file {path}: an all-zero key means 'signing off' in MAVLink")
    return key


@dataclass(frozen=True)
class SourceFilter:
    """Which senders' frames the link hands on; valid frames from anyone else count as foreign.

    ``pairs``: (system, component) pairs whose every message is accepted. ``extra``: (system,
    component, message type) for a few messages from someone else, e.g. a GCS heartbeat:
    ``SourceFilter.only(1, 1).allowing(255, 190, "HEARTBEAT")``.
    """

    pairs: frozenset[tuple[int, int]]
    extra: frozenset[tuple[int, int, str]] = field(default_factory=frozenset)

    @classmethod
    def only(cls, system: int, component: int) -> SourceFilter:
        return cls(frozenset({(system, component)}))

    def allowing(self, system: int, component: int, *msg_types: str) -> SourceFilter:
        return replace(self, extra=self.extra | {(system, component, t) for t in msg_types})

    def accepts(self, msg: Any) -> bool:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        return src in self.pairs or (*src, msg.get_type()) in self.extra


def _unknown_frame(frame: bytes | bytearray) -> tuple[int, int, int] | None:
    """(system, component, message id) of a MAVLink 2 frame whose id the dialect lacks, when its
    length byte matches the frame (pymavlink cannot check its CRC without the id's CRC_EXTRA)."""
    if len(frame) < 12 or frame[0] != 0xFD:
        return None
    signed = 13 if frame[2] & 0x01 else 0
    if len(frame) != 10 + frame[1] + 2 + signed:
        return None
    return frame[5], frame[6], int.from_bytes(frame[7:10], "little")


def _signing_now() -> int:
    """Now as a signing timestamp; 0 on a clock set before 2015 (a Pi with no RTC and no NTP yet)."""
    return max(0, int((time.time() - _SIGNING_EPOCH) * 100_000))


@functools.cache
def _mavlink_class(module: types.ModuleType) -> type:
    """The dialect's ``MAVLink`` with signing fixed: signature checked before the replay timestamp is
    recorded, and the outgoing timestamp kept at least at the clock (a receiver judges a new stream
    by it; pymavlink otherwise only adds 1 per frame and falls behind real time)."""

    class LinkMAVLink(module.MAVLink):  # type: ignore[name-defined,misc]
        def send(self, mavmsg: Any, force_mavlink1: bool = False) -> None:
            if self.signing.sign_outgoing:
                self.signing.timestamp = max(self.signing.timestamp, _signing_now())
            super().send(mavmsg, force_mavlink1=force_mavlink1)

        def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
            signing = self.signing
            digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
            if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
                return False
            stream = (msgbuf[-13], srcSystem, srcComponent)
            timestamp = int.from_bytes(msgbuf[-12:-6], "little")
            last = signing.stream_timestamps.get(stream)
            if last is not None:
                fresh = timestamp > last
            else:
                fresh = timestamp + _NEW_STREAM_SLACK >= max(signing.timestamp, _signing_now())
            if not fresh:
                return False
            signing.stream_timestamps[stream] = timestamp
            signing.timestamp = max(signing.timestamp, timestamp)
            return True

    return LinkMAVLink


def _load_dialect(name: str) -> types.ModuleType:
    if not re.fullmatch(r"[A-Za-z0-9_]+", name):
        raise InputError(f"MAVLink dialect {name!r}: expected a name such as common or ardupilotmega")
    try:
        return importlib.import_module(f"pymavlink.dialects.v20.{name}")
    except ImportError:
        raise InputError(f"MAVLink dialect {name!r}: pymavlink has no such dialect "
                         "(e.g. common, ardupilotmega, development)") from None


class TlogWriter:
    """pymavlink's .tlog: per frame an 8-byte big-endian unix time in microseconds (low two bits
    0: the link number in mavutil's convention), then the frame's bytes. MAVExplorer, PlotJuggler
    and ``mavutil.mavlink_connection(path)`` read it. Appends; buffered and flushed to the OS every
    ``TLOG_FLUSH_S``, so a SIGKILL loses at most that much. A write error (card full or pulled)
    ends the tlog but not the link; the frames lost are counted in ``LinkStats.tlog_lost``."""

    def __init__(self, path: str, stats: LinkStats) -> None:
        try:
            self._file: BinaryIO | None = open(path, "ab")  # noqa: SIM115 (lives as long as the link)
        except OSError as exc:
            raise InputError(f"tlog {path}: {exc.strerror}") from exc
        self._stats = stats
        self._pending = 0  # frames written since the last flush
        self._timer = asyncio.get_running_loop().call_later(TLOG_FLUSH_S, self._tick)

    def write(self, frame: bytes | bytearray) -> None:
        if self._file is None:
            self._stats.tlog_lost += 1
            return
        self._pending += 1
        try:
            self._file.write(struct.pack(">Q", (time.time_ns() // 1000) & ~3) + frame)
        except OSError:
            self._fail()

    def _tick(self) -> None:
        if self._file is None:
            return
        if self._pending:
            self._flush()
        self._timer = asyncio.get_running_loop().call_later(TLOG_FLUSH_S, self._tick)

    def _flush(self) -> None:
        assert self._file is not None
        try:
            self._file.flush()
            self._pending = 0
        except OSError:
            self._fail()

    def _fail(self) -> None:
        self._stats.tlog_lost += self._pending
        self._pending = 0
        with contextlib.suppress(OSError):
            self._file.close()  # type: ignore[union-attr]
        self._file = None

    def close(self) -> None:
        self._timer.cancel()
        if self._file is not None:
            self._flush()
        if self._file is not None:
            self._file.close()
            self._file = None


class Inbox:
    """Accepted messages waiting for ``recv``, oldest first (at most ``RX_QUEUE``: beyond that the
    oldest go, counted in ``rx_overflow``), and why the link closed. One task at a time may wait."""

    def __init__(self, stats: LinkStats) -> None:
        self._stats = stats
        self._rx: deque[Any] = deque(maxlen=RX_QUEUE)
        self._waiter: asyncio.Future[None] | None = None
        self.closed: str | None = None  # why, once closed

    def put(self, msg: Any) -> None:
        """Queue without waking the reader (``wake`` once a whole datagram is in)."""
        if len(self._rx) == self._rx.maxlen:
            self._stats.rx_overflow += 1
        self._rx.append(msg)

    def wake(self) -> None:
        if self._waiter is not None and not self._waiter.done():
            self._waiter.set_result(None)

    def close(self, why: str) -> None:
        self.closed = why
        self.wake()

    async def get(self, timeout: float | None) -> Any | None:
        """The next message; None after ``timeout`` seconds without one. Raises LinkClosed once
        closed and every message received before is taken."""
        if self._rx:  # the rest of a datagram already in: no timer to arm (a tick brings two or three)
            return self._rx.popleft()
        try:
            async with asyncio.timeout(timeout):
                while not self._rx:
                    if self.closed is not None:
                        raise LinkClosed(self.closed)
                    if self._waiter is not None:
                        raise RuntimeError("another task is already waiting in recv()")
                    self._waiter = asyncio.get_running_loop().create_future()
                    try:
                        await self._waiter
                    finally:
                        self._waiter = None
        except TimeoutError:
            return None
        return self._rx.popleft()


class MavlinkLink:
    """One MAVLink connection to one autopilot. Open with ``await MavlinkLink.open(url, ...)``.

    ``mav`` is pymavlink's MAVLink object: build messages with ``link.mav.*_encode(...)`` and pass
    them to ``send``; ``link.mav.*_send(...)`` goes through the same path (stats, tlog, signing).
    One task at a time may wait in ``recv``.
    """

    def __init__(self, endpoint: Endpoint, dialect: types.ModuleType, source_system: int,
                 source_component: int, source_filter: SourceFilter, signing_key: bytes | None) -> None:
        self.endpoint = endpoint
        self.source_filter = source_filter
        self.stats = LinkStats()
        self._dialect = dialect
        # pymavlink's send() writes packed frames to this "file".
        self.mav = _mavlink_class(dialect)(types.SimpleNamespace(write=self._write_frame), source_system,
                                           source_component)
        self.mav.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = _signing_now()
        self._bad_types = (dialect.MAVLink_bad_data, dialect.MAVLink_unknown)
        self._unknown_type = dialect.MAVLink_unknown
        self._tlog: TlogWriter | None = None
        self._read_ids: frozenset[int] | None = None  # ``read_only``: None decodes every frame
        self._inbox = Inbox(self.stats)
        self._transport: Transport | None = None

    @classmethod
    async def open(cls, url: str, *, source_system: int = 1, source_component: int = 191, target_system: int = 1,
                   target_component: int = 1, signing_key_file: str | None = None, tlog_path: str | None = None,
                   dialect: str = "common", source_filter: SourceFilter | None = None) -> MavlinkLink:
        """Open the link. InputError for a bad URL, id, dialect, key file or tlog path; LinkError when
        the socket or device cannot be opened. ``source_filter`` replaces the (target_system,
        target_component) filter."""
        endpoint = parse_url(url)
        for name, value, low in (("source_system", source_system, 1), ("source_component", source_component, 0),
                                 ("target_system", target_system, 1), ("target_component", target_component, 0)):
            if not low <= value <= 255:
                raise InputError(f"{name} = {value}: a MAVLink id is {low}..255")
        module = _load_dialect(dialect)
        key = load_signing_key(signing_key_file) if signing_key_file is not None else None
        link = cls(endpoint, module, source_system, source_component,
                   source_filter or SourceFilter.only(target_system, target_component), key)
        if tlog_path is not None:
            link._tlog = TlogWriter(tlog_path, link.stats)
        try:
            link._transport = await link._open_transport()
        except OSError as exc:
            if link._tlog is not None:
                link._tlog.close()
            taken = " (another node or a ground station listens there: one node per vehicle)" \
                if exc.errno == errno.EADDRINUSE else ""
            raise LinkError(f"cannot open {endpoint}: {exc.strerror or exc}{taken}") from exc
        return link

    async def _open_transport(self) -> Transport:
        ep = self.endpoint
        if ep.scheme == "udpin":
            return await UdpTransport.listen(ep.host, ep.port, self)
        if ep.scheme == "udpout":
            return await UdpTransport.connect(ep.host, ep.port, self)
        if ep.scheme == "tcp":
            return await TcpTransport.connect(ep.host, ep.port, self)
        return SerialTransport.open(ep.device, ep.baud, self)

    async def __aenter__(self) -> MavlinkLink:
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.close()

    # -- receiving -----------------------------------------------------------------------------

    def read_only(self, msg_types: Iterable[str]) -> None:
        """Decode only frames of these message types (names as ``get_type()`` gives them); other
        frames in UDP datagrams are cut out undecoded. InputError for a name the dialect lacks."""
        ids = {name: getattr(self._dialect, f"MAVLINK_MSG_ID_{name}", None) for name in msg_types}
        if missing := sorted(name for name, msgid in ids.items() if msgid is None):
            raise InputError(f"read_only: the {self._dialect.__name__} dialect has no message {', '.join(missing)}")
        self._read_ids = frozenset(ids.values())  # type: ignore[arg-type]

    async def recv(self, timeout: float | None = None) -> Any | None:
        """The next accepted message, in arrival order; None after ``timeout`` seconds without one.
        Raises LinkClosed once the link is closed and every message received before is taken."""
        return await self._inbox.get(timeout)

    def data_received(self, data: bytes, addr: Address | None) -> bool:
        """Transport callback: parse, count, filter and queue; True when a frame was accepted."""
        self.stats.bytes_in += len(data)
        read = self._read_ids
        frames = self._exact_run(data) if read is not None and addr is not None and not self.mav.buf_len() else None
        if frames is None:
            accepted = self._parse(data, addr)
        else:
            accepted = False
            for frame, msgid in frames:  # in order, so the tlog keeps the datagram's order
                if msgid in read:  # type: ignore[operator]
                    accepted = self._parse(frame, addr) or accepted
                else:
                    self.stats.unread_skipped += 1
                    self._log(frame)
        if accepted:
            self._inbox.wake()
        return accepted

    @staticmethod
    def _exact_run(datagram: bytes) -> list[tuple[bytes, int]] | None:
        """The datagram's frames and their message ids when it is an exact run of frames (each
        starting with a magic byte, the last ending at its end); None otherwise, for the parser to
        sort out. A frame's length and id are not vouched for until its CRC is checked, which is why
        only an exact run is cut up: a damaged length byte nearly always leaves the run ragged (when it
        does not, a good frame beside the damaged one may be lost with it, as on a byte stream)."""
        frames = []
        start, size = 0, len(datagram)
        while start < size:
            magic = datagram[start]
            if magic == 0xFD and start + 10 <= size:
                msgid = int.from_bytes(datagram[start + 7:start + 10], "little")
                end = start + 12 + datagram[start + 1] + (13 if datagram[start + 2] & 0x01 else 0)
            elif magic == 0xFE and start + 6 <= size:
                msgid, end = datagram[start + 5], start + 8 + datagram[start + 1]
            else:
                return None
            if end > size:
                return None
            frames.append((datagram[start:end], msgid))
            start = end
        return frames

    def _parse(self, data: bytes, addr: Address | None) -> bool:
        """Feed ``data`` to pymavlink; count, filter and queue what comes out. True when a frame was accepted."""
        mav = self.mav
        accepted = False
        while True:
            msg = mav.parse_char(data)
            data = b""
            if msg is None:
                if addr is None or not mav.buf_len():
                    break
                # A frame cut short by the end of its datagram: no later datagram completes it.
                self.stats.rejected_frames += 1
                data = self._rescan(b"")
            elif isinstance(msg, self._unknown_type) and self.mav.signing.secret_key is None \
                    and (known := _unknown_frame(msg.get_msgbuf())) is not None \
                    and (known[0], known[1]) in self.source_filter.pairs:
                self.stats.unknown_messages += 1
                self.stats.unknown_ids[known[2]] = self.stats.unknown_ids.get(known[2], 0) + 1
                self._log(msg.get_msgbuf())
            elif isinstance(msg, self._bad_types):
                self.stats.rejected_frames += 1
                frame = bytes(msg.get_msgbuf())
                if frame[0] in _MAGICS and not self._crc_ok(frame):
                    # Its length byte is not vouched for, so the next frame may start inside it.
                    data = self._rescan(frame)
            elif self.source_filter.accepts(msg):
                self.stats.frames_in += 1
                self._log(msg.get_msgbuf())
                self._inbox.put(msg)
                accepted = True
            else:
                self.stats.foreign_dropped += 1
                self._log(msg.get_msgbuf())
        return accepted

    def _rescan(self, candidate: bytes) -> bytes:
        """Empty the parser and return what it must be fed again: ``candidate`` plus the unparsed
        bytes, less the first byte, so the scan resumes right after a false start."""
        mav = self.mav
        rest = (candidate + bytes(mav.buf[mav.buf_index:]))[1:]
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = self._dialect.HEADER_LEN_V1 + 2
        return rest

    def _crc_ok(self, frame: bytes) -> bool:
        """True when ``frame`` is exactly one frame of a known message with a valid CRC (so it was
        rejected for its signature or payload, and its length can be trusted)."""
        if frame[0] == 0xFD and len(frame) >= 12:
            header, msgid = 10, frame[7] | frame[8] << 8 | frame[9] << 16
            signature = 13 if frame[2] & self._dialect.MAVLINK_IFLAG_SIGNED else 0
        elif frame[0] == 0xFE and len(frame) >= 8:
            header, msgid, signature = 6, frame[5], 0
        else:
            return False
        end = header + frame[1]
        msgtype = self._dialect.mavlink_map.get(msgid)
        if msgtype is None or len(frame) != end + 2 + signature:
            return False
        crc = self._dialect.x25crc(frame[1:end])
        crc.accumulate(bytes([msgtype.crc_extra]))
        return crc.crc == int.from_bytes(frame[end:end + 2], "little")

    def connection_lost(self, exc: Exception | None) -> None:
        """Transport callback: the TCP peer or the serial device is gone."""
        self._inbox.close(f"{self.endpoint}: " + (f"lost ({exc})" if exc else "closed by the other end"))

    # -- sending -------------------------------------------------------------------------------

    def send(self, msg: Any) -> None:
        """Pack (sign when signing), write without blocking, log. A frame the transport cannot take
        now (udpin before any peer, a full backlog) is dropped and counted in ``tx_dropped``.
        Raises LinkClosed when the link is closed."""
        self.mav.send(msg)

    def _write_frame(self, frame: bytes) -> None:
        closed = self._inbox.closed
        if closed is not None or self._transport is None:
            raise LinkClosed(closed or "link not open")
        if not self._transport.write(frame):
            if self._inbox.closed is not None:  # the write found the device gone
                raise LinkClosed(self._inbox.closed)
            self.stats.tx_dropped += 1
            return
        self.stats.frames_out += 1
        self.stats.bytes_out += len(frame)
        self._log(frame)

    def _log(self, frame: bytes | bytearray) -> None:
        if self._tlog is not None:
            self._tlog.write(frame)

    # -- the rest ------------------------------------------------------------------------------

    def peer(self) -> Address | None:
        """Where frames go: udpin the last sender of an accepted frame (None before one), udpout and
        tcp the remote address, serial (device, baud)."""
        return self._transport.remote() if self._transport is not None else None

    def local_address(self) -> Address | None:
        """The bound socket address (read the port of udpin://HOST:0 here); None for serial."""
        return self._transport.local() if self._transport is not None else None

    @property
    def signing(self) -> bool:
        return self.mav.signing.secret_key is not None

    async def close(self) -> None:
        """Close the transport and the tlog (flushed); a waiting ``recv`` raises LinkClosed."""
        if self._transport is None:
            return
        transport, self._transport = self._transport, None
        self._inbox.close(self._inbox.closed or f"{self.endpoint}: closed")
        try:
            await transport.close()
        finally:
            if self._tlog is not None:
                self._tlog.close()
                self._tlog = None
