"""systemd's sd_notify protocol, spoken directly: readiness, watchdog pings, status, stopping.

Why no library: the protocol is one ``KEY=VALUE`` datagram on the AF_UNIX socket named by
``$NOTIFY_SOCKET`` (``@name`` is Linux's abstract namespace), which a few lines speak without
a new dependency for the onboard runtime. Outside systemd the variable is unset and every call
is a no-op.

Why the watchdog is throttled here: the node calls ``watchdog()`` on every control tick, so a
stalled loop stops the pings by construction; systemd only needs one per half of
``WATCHDOG_USEC``. Pings go out at most every quarter of it, so with ticks up to a quarter
apart a ping still leaves at least every half.

Nothing here raises into the control loop: a socket that cannot be reached is logged once
and counted (``errors``), and the flight goes on.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable, Mapping

log = logging.getLogger(__name__)

# A ping at most this often (a fraction of WATCHDOG_USEC): see the module docstring.
PING_FRACTION = 0.25


def socket_address(value: str) -> str | None:
    """``$NOTIFY_SOCKET`` as an AF_UNIX address: a path, or ``@name`` for the abstract namespace."""
    if value.startswith("/"):
        return value
    if value.startswith("@") and len(value) > 1:
        return "\0" + value[1:]
    return None  # e.g. systemd 254's vsock: addresses, which this node has no use for


def watchdog_interval_s(environ: Mapping[str, str], pid: int) -> float | None:
    """systemd's watchdog timeout for this process (sd_watchdog_enabled's rules), or None.

    ``WATCHDOG_PID`` names the process systemd watches (its main pid); when it names another
    process the pings are not ours to send. Unset means "whoever reads this".
    """
    usec = environ.get("WATCHDOG_USEC")
    if not usec:
        return None
    watched = environ.get("WATCHDOG_PID")
    try:
        if watched and int(watched) != pid:
            return None
        value = int(usec)
    except ValueError:
        log.warning("sd_notify: ignoring malformed WATCHDOG_USEC=%r / WATCHDOG_PID=%r", usec, watched)
        return None
    return value / 1e6 if value > 0 else None


class SystemdNotifier:
    """One process's messages to systemd; a disabled one (``address`` None) sends nothing."""

    def __init__(self, address: str | None, watchdog_s: float | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.address = address
        self.watchdog_s = watchdog_s if address is not None else None
        self._ping_every_s = self.watchdog_s * PING_FRACTION if self.watchdog_s else None
        self._clock = clock
        self._last_ping: float | None = None
        self._stopping_sent = False
        self._sock: socket.socket | None = None
        self.sent = 0
        self.errors = 0

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] | None = None, pid: int | None = None) -> SystemdNotifier:
        """Read ``NOTIFY_SOCKET``, ``WATCHDOG_USEC`` and ``WATCHDOG_PID`` as systemd sets them."""
        env = os.environ if environ is None else environ
        raw = env.get("NOTIFY_SOCKET")
        if not raw:
            return cls(None)
        address = socket_address(raw)
        if address is None:
            log.warning("sd_notify: NOTIFY_SOCKET=%r is not a path or @abstract name; not notifying", raw)
            return cls(None)
        return cls(address, watchdog_interval_s(env, os.getpid() if pid is None else pid))

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def ready(self, status: str | None = None) -> None:
        """The node is up and talking to the vehicle: systemd starts the service's watchdog now."""
        self._send("READY=1" + (f"\nSTATUS={_one_line(status)}" if status else ""))
        self._last_ping = self._clock()  # READY=1 resets systemd's watchdog timer too

    def watchdog(self) -> None:
        """Call on every control tick: costs one clock read unless a ping is due."""
        if self._ping_every_s is None:
            return
        now = self._clock()
        if self._last_ping is not None and now - self._last_ping < self._ping_every_s:
            return
        self._last_ping = now  # also after a failed send: a broken socket is retried at this pace, not per tick
        self._send("WATCHDOG=1")

    def status(self, text: str) -> None:
        """A one-line state for ``systemctl status``."""
        self._send(f"STATUS={_one_line(text)}")

    def stopping(self, status: str | None = None) -> None:
        """The node is winding down (once): systemd stops watching the watchdog and waits for exit."""
        if self._stopping_sent:
            return
        self._stopping_sent = True
        self._send("STOPPING=1" + (f"\nSTATUS={_one_line(status)}" if status else ""))

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def _send(self, message: str) -> None:
        if self.address is None:
            return
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
                self._sock.setblocking(False)  # a full receive queue must not stall the control loop
            self._sock.sendto(message.encode(), self.address)
            self.sent += 1
        except OSError as exc:
            self.errors += 1
            if self.errors == 1:
                log.warning("sd_notify: cannot send to NOTIFY_SOCKET (%s); further failures only counted", exc)


def _one_line(text: str) -> str:
    """A newline would start a new assignment (``STATUS=x\\nREADY=1``): keep the text on one line."""
    return " ".join(text.splitlines())
