"""Byte transports under the MAVLink link: UDP (listen or send), TCP client, serial; all on asyncio.

A transport hands what it reads to a ``Sink`` and never blocks the event loop on a write: bytes the
kernel does not take at once wait in a buffer, and a write is refused (``write`` returns False)
while more than ``MAX_BACKLOG`` bytes already wait, because a setpoint queued behind a backlog is
stale by the time it leaves. Refusal is per call, so a stream never carries half a frame.
Serial goes through termios and ``loop.add_reader`` on the device itself, without pyserial.
"""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import os
import termios
from abc import ABC, abstractmethod
from typing import Any, Protocol

Address = tuple[Any, ...]
MAX_BACKLOG = 8192  # bytes waiting for the kernel beyond which a write is refused
_READ_SIZE = 65536


class Sink(Protocol):
    def data_received(self, data: bytes, addr: Address | None) -> bool:
        """Bytes read: one datagram from ``addr``, or a piece of a byte stream (``addr`` None).

        Returns True when they held a frame the link accepted; a UDP listener then replies there.
        """

    def connection_lost(self, exc: Exception | None) -> None:
        """The peer or the device went away (never called for UDP, nor after ``close``)."""


class Transport(ABC):
    @abstractmethod
    def write(self, data: bytes) -> bool:
        """Queue ``data`` without blocking; False when it was not taken (no peer yet, backlog, closed)."""

    @abstractmethod
    def remote(self) -> Address | None:
        """Where writes go, or None when not known yet."""

    def local(self) -> Address | None:
        """The local socket address (an ephemeral port is read from here), None where there is none."""
        return None

    @abstractmethod
    async def close(self) -> None:
        """Stop reading, send what is still buffered where possible, release the socket or device."""


class _DatagramProtocol(asyncio.DatagramProtocol):
    """ICMP errors (nobody listening yet) are left to the default, which ignores them: UDP has no
    connection to lose, and the autopilot may simply not be up yet."""

    def __init__(self, sink: Sink) -> None:
        self.sink = sink
        self.reply_to: Address | None = None
        self.closed = asyncio.get_running_loop().create_future()

    def datagram_received(self, data: bytes, addr: Address) -> None:
        if self.sink.data_received(data, addr):
            self.reply_to = addr

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.closed.done():
            self.closed.set_result(None)


class UdpTransport(Transport):
    """``udpin`` listens and replies to the last sender of an accepted frame (so a stray datagram
    cannot redirect the setpoints); ``udpout`` sends to a fixed address from an ephemeral port and
    only hears replies from that address (the socket is connected)."""

    def __init__(self, transport: asyncio.DatagramTransport, protocol: _DatagramProtocol, connected: bool) -> None:
        self._transport = transport
        self._protocol = protocol
        self._connected = connected

    @classmethod
    async def listen(cls, host: str, port: int, sink: Sink) -> UdpTransport:
        loop = asyncio.get_running_loop()
        transport, protocol = await loop.create_datagram_endpoint(lambda: _DatagramProtocol(sink),
                                                                  local_addr=(host, port))
        return cls(transport, protocol, connected=False)

    @classmethod
    async def connect(cls, host: str, port: int, sink: Sink) -> UdpTransport:
        loop = asyncio.get_running_loop()
        transport, protocol = await loop.create_datagram_endpoint(lambda: _DatagramProtocol(sink),
                                                                  remote_addr=(host, port))
        return cls(transport, protocol, connected=True)

    def write(self, data: bytes) -> bool:
        if self._transport.is_closing() or self._transport.get_write_buffer_size() > MAX_BACKLOG:
            return False
        if self._connected:
            self._transport.sendto(data)
            return True
        if self._protocol.reply_to is None:
            return False
        self._transport.sendto(data, self._protocol.reply_to)
        return True

    def remote(self) -> Address | None:
        return self._transport.get_extra_info("peername") if self._connected else self._protocol.reply_to

    def local(self) -> Address | None:
        return self._transport.get_extra_info("sockname")

    async def close(self) -> None:
        self._transport.close()
        await self._protocol.closed


class _StreamProtocol(asyncio.Protocol):
    def __init__(self, sink: Sink) -> None:
        self.sink = sink
        self.closing = False
        self.closed = asyncio.get_running_loop().create_future()

    def data_received(self, data: bytes) -> None:
        self.sink.data_received(data, None)

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.closed.done():
            self.closed.set_result(None)
        if not self.closing:
            self.sink.connection_lost(exc)


class TcpTransport(Transport):
    """A TCP client (asyncio sets TCP_NODELAY); a lost connection is reported, not retried."""

    def __init__(self, transport: asyncio.Transport, protocol: _StreamProtocol) -> None:
        self._transport = transport
        self._protocol = protocol

    @classmethod
    async def connect(cls, host: str, port: int, sink: Sink) -> TcpTransport:
        loop = asyncio.get_running_loop()
        transport, protocol = await loop.create_connection(lambda: _StreamProtocol(sink), host, port)
        return cls(transport, protocol)

    def write(self, data: bytes) -> bool:
        if self._transport.is_closing() or self._transport.get_write_buffer_size() > MAX_BACKLOG:
            return False
        self._transport.write(data)
        return True

    def remote(self) -> Address | None:
        return self._transport.get_extra_info("peername")

    def local(self) -> Address | None:
        return self._transport.get_extra_info("sockname")

    async def close(self) -> None:
        self._protocol.closing = True
        self._transport.close()
        await self._protocol.closed


def baud_constant(baud: int) -> int | None:
    """termios' speed constant for ``baud`` (e.g. B921600), None when this platform has none."""
    return getattr(termios, f"B{baud}", None) if baud > 0 else None


class SerialTransport(Transport):
    """A serial device in raw 8N1 mode at a fixed baud rate, no flow control, opened exclusively
    (TIOCEXCL: a second process on the same UART would interleave its bytes with ours)."""

    def __init__(self, fd: int, device: str, baud: int, sink: Sink) -> None:
        self._fd = fd
        self._device = device
        self._baud = baud
        self._sink = sink
        self._out = bytearray()
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(fd, self._read_ready)

    @classmethod
    def open(cls, device: str, baud: int, sink: Sink) -> SerialTransport:
        speed = baud_constant(baud)
        if speed is None:
            raise OSError(f"baud rate {baud} is not supported here")
        fd = os.open(device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            fcntl.ioctl(fd, termios.TIOCEXCL)
            iflag, oflag, cflag, lflag, _, _, cc = termios.tcgetattr(fd)
            iflag &= ~(termios.IGNBRK | termios.BRKINT | termios.PARMRK | termios.ISTRIP | termios.INLCR
                       | termios.IGNCR | termios.ICRNL | termios.IXON | termios.IXOFF | termios.IXANY)
            oflag &= ~termios.OPOST
            lflag &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG | termios.IEXTEN)
            cflag &= ~(termios.CSIZE | termios.PARENB | termios.CSTOPB | termios.CRTSCTS)
            cflag |= termios.CS8 | termios.CREAD | termios.CLOCAL
            cc[termios.VMIN], cc[termios.VTIME] = 1, 0
            termios.tcsetattr(fd, termios.TCSANOW, [iflag, oflag, cflag, lflag, speed, speed, cc])
            # tcsetattr succeeds if any one change took, so read the speed back.
            if termios.tcgetattr(fd)[4:6] != [speed, speed]:
                raise OSError(f"{device} did not accept baud rate {baud}")
            termios.tcflush(fd, termios.TCIOFLUSH)  # bytes from before we opened belong to nobody
        except BaseException:
            os.close(fd)
            raise
        return cls(fd, device, baud, sink)

    def _fail(self, exc: Exception | None) -> None:
        if self._fd >= 0:
            self._release()
            self._sink.connection_lost(exc)

    def _release(self) -> None:
        self._loop.remove_reader(self._fd)
        self._loop.remove_writer(self._fd)
        os.close(self._fd)
        self._fd = -1

    def _read_ready(self) -> None:
        try:
            data = os.read(self._fd, _READ_SIZE)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:  # EIO: USB adapter unplugged, pty master closed
            self._fail(exc)
            return
        if not data:
            self._fail(None)
            return
        self._sink.data_received(data, None)

    def write(self, data: bytes) -> bool:
        if self._fd < 0 or len(self._out) > MAX_BACKLOG:
            return False
        if self._out:
            self._out += data
            return True
        try:
            sent = os.write(self._fd, data)
        except (BlockingIOError, InterruptedError):
            sent = 0
        except OSError as exc:
            self._fail(exc)
            return False
        if sent < len(data):
            self._out += data[sent:]
            self._loop.add_writer(self._fd, self._write_ready)
        return True

    def _write_ready(self) -> None:
        try:
            sent = os.write(self._fd, self._out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            self._fail(exc)
            return
        del self._out[:sent]
        if not self._out:
            self._loop.remove_writer(self._fd)

    def remote(self) -> Address | None:
        return (self._device, self._baud)

    async def close(self) -> None:
        if self._fd < 0:
            return
        if self._out:  # one last non-blocking try; a dead device must not hold up shutdown
            with contextlib.suppress(OSError):
                os.write(self._fd, self._out)
        self._release()
