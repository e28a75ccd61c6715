"""UDP MAVLink endpoints with PX4 SITL's port layout, and the framing that survives bad input.

PX4 SITL instance ``i`` has an API ("onboard") link bound to ``14580+i`` that sends to
``14540+i``, and a GCS link sending from ``18570+i`` to ``14550``. Each endpoint sends its
streams to that default address and to every peer it has heard a valid frame from in the
last ``PEER_TIMEOUT_S`` (so ``udpout`` clients work too, and several clients at once).

By default sockets are bound to the loopback interface and only loopback peers are ever
learned: the bridge is a simulator and sends nowhere else. Bound to another address (asked
for explicitly, ``rasmc-sim-bridge --bind``), an endpoint also learns peers from other hosts,
so a ground station elsewhere on the network can connect by sending first.

Every datagram is parsed on its own (a frame cut short at the end of a datagram is counted
as truncated, never glued to the next datagram): good frames are returned, bad prefixes,
bad CRCs, bad lengths and truncations are counted as ``rejected``, frames of messages the
dialect does not know as ``unknown``. Nothing a peer sends can raise out of ``receive``.
"""

from __future__ import annotations

import ipaddress
import math
import socket
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

LOOPBACK = ("127.0.0.1", "::1")
PEER_TIMEOUT_S = 10.0
GCS_HEARTBEAT_TIMEOUT_S = 2.5  # PX4 telemetry_status HEARTBEAT_TIMEOUT_US
MAX_DATAGRAM = 65535


@dataclass
class LinkCounters:
    datagrams_in: int = 0
    frames_in: int = 0
    frames_out: int = 0
    rejected: int = 0
    unknown: int = 0
    send_errors: int = 0


class Endpoint:
    """One UDP socket speaking MAVLink 2 as system 1, component 1 (the autopilot)."""

    def __init__(self, name: str, bind_port: int, default_port: int, *, sysid: int = 1, compid: int = 1,
                 bind_host: str = "127.0.0.1") -> None:
        self.name = name
        self.remote_peers = not ipaddress.ip_address(bind_host).is_loopback  # bound beyond it on purpose
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            self.sock.bind((bind_host, bind_port))
        except OSError as exc:
            self.sock.close()
            raise OSError(f"{name} link: cannot bind UDP {bind_host}:{bind_port}: {exc.strerror}") from exc
        self.sock.setblocking(False)
        self.default_peer = ("127.0.0.1", default_port)
        self.peers: dict[tuple[str, int], float] = {}
        self.gcs_heard_at = -math.inf  # monotonic time of the last HEARTBEAT of MAV_TYPE_GCS on this link
        self.counters = LinkCounters()
        # No file: frames are packed with ``encode`` and sent here, never through pymavlink's send().
        self._encoder = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._parser = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._parser.robust_parsing = True

    def fileno(self) -> int:
        return self.sock.fileno()

    def close(self) -> None:
        self.sock.close()

    def encode(self, msg: mavlink.MAVLink_message) -> bytes:
        return bytes(msg.pack(self._encoder))

    def heard_heartbeat(self, mav_type: int) -> None:
        if mav_type == mavlink.MAV_TYPE_GCS:
            self.gcs_heard_at = time.monotonic()

    def gcs_connected(self) -> bool:
        """A ground station's HEARTBEAT came within PX4's ``HEARTBEAT_TIMEOUT_US`` (2.5 s, wall clock: a
        ground station beats in real time while a lockstep flight runs faster). PX4 sends STATUSTEXT only
        on such a link (``streams/STATUSTEXT.hpp``: ``is_gcs_connected()``)."""
        return time.monotonic() - self.gcs_heard_at <= GCS_HEARTBEAT_TIMEOUT_S

    def destinations(self) -> list[tuple[str, int]]:
        now = time.monotonic()
        stale = [p for p, seen in self.peers.items() if now - seen > PEER_TIMEOUT_S]
        for p in stale:
            del self.peers[p]
        return [self.default_peer, *(p for p in self.peers if p != self.default_peer)]

    def send_frame(self, frame: bytes, to: tuple[str, int] | None = None) -> None:
        """Send an encoded frame to one peer, or to all of them."""
        for dest in (to,) if to is not None else self.destinations():
            if dest[0] not in LOOPBACK and not self.remote_peers:
                continue
            try:
                self.sock.sendto(frame, dest)
                self.counters.frames_out += 1
            except OSError:  # nobody listening (ECONNREFUSED from an earlier ICMP), buffer full
                self.counters.send_errors += 1

    def receive(self) -> list[tuple[mavlink.MAVLink_message, tuple[str, int]]]:
        """Drain the socket: every good frame with its sender; everything else counted."""
        out: list[tuple[mavlink.MAVLink_message, tuple[str, int]]] = []
        while True:
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                self.counters.send_errors += 1  # a queued ICMP error from an earlier send
                continue
            self.counters.datagrams_in += 1
            good = self._parse(data)
            if good and (addr[0] in LOOPBACK or self.remote_peers):
                self.peers[(addr[0], addr[1])] = time.monotonic()
            out.extend((m, (addr[0], addr[1])) for m in good)

    def _parse(self, data: bytes) -> list[mavlink.MAVLink_message]:
        parser = self._parser
        good: list[mavlink.MAVLink_message] = []
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:  # robust parsing returns bad data; anything else is also just bad input
            msgs = []
            self.counters.rejected += 1
        for m in msgs:
            kind = m.get_type()
            if kind == "BAD_DATA":
                self.counters.rejected += 1
            elif kind.startswith("UNKNOWN_"):
                self.counters.unknown += 1
            else:
                self.counters.frames_in += 1
                good.append(m)
        if parser.buf_len() > 0:  # a frame cut short by the end of the datagram
            self.counters.rejected += 1
        parser.buf = bytearray()
        parser.buf_index = 0
        parser.expected_length = mavlink.HEADER_LEN_V1 + 2
        parser.have_prefix_error = False
        return good
