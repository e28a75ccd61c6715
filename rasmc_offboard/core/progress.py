"""One-line progress on stderr: a bar for offline runs (terminals only), a live status for `fly`."""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable


def progress_bar(label: str, stream=None) -> Callable[[float], None]:
    out = stream or sys.stderr
    if not out.isatty():
        return lambda fraction: None
    started = time.monotonic()

    def show(fraction: float) -> None:
        filled = int(30 * fraction)
        elapsed = time.monotonic() - started
        out.write(f"\r{label} [{'#' * filled}{'.' * (30 - filled)}] {fraction * 100:5.1f}% {elapsed:5.1f}s")
        if fraction >= 1.0:
            out.write("\n")
        out.flush()

    return show


class StatusLine:
    """A live status on stderr: rewritten in place on a terminal; elsewhere (a pipe, the journal) a
    new line when the status changes, at most every ``PIPE_PERIOD_S``, so a log is not flooded."""

    PIPE_PERIOD_S = 5.0

    def __init__(self, enabled: bool = True, stream=None) -> None:
        self.out = stream or sys.stderr
        self.enabled = enabled
        self.tty = self.out.isatty()
        self._last: object = None
        self._last_t = -math.inf

    def show(self, text: str, key: object = None, final: bool = False) -> None:
        """``key``: what counts as a change (default the text itself). A terminal that hung up (an SSH
        session dropped: EIO) or a closed pipe ends the status, never the flight it reports on."""
        if not self.enabled:
            return
        try:
            self._show(text, key, final)
        except OSError:
            self.enabled = False

    def note(self, text: str) -> None:
        """A line that stays (a warning), above the status on a terminal; printed with ``-q`` too: a warning
        is not progress."""
        try:
            self.out.write(("\r\x1b[K" if self.tty and self.enabled else "") + text + "\n")
            self.out.flush()
        except OSError:
            self.enabled = False

    def _show(self, text: str, key: object, final: bool) -> None:
        if self.tty:
            self.out.write(f"\r\x1b[K{text}" + ("\n" if final else ""))
            self.out.flush()
            return
        now = time.monotonic()
        key = text if key is None else key
        if final or key != self._last or now - self._last_t >= self.PIPE_PERIOD_S:
            self.out.write(text + "\n")
            self.out.flush()
            self._last, self._last_t = key, now


def to_devnull(fds: list[int]) -> None:
    """Point these file descriptors at /dev/null: their reader is gone (a terminal that hung up, a pipe's
    reader that left), and what is still printed must neither fail nor change the exit code."""
    null = os.open(os.devnull, os.O_WRONLY)
    for fd in fds:
        os.dup2(null, fd)
    os.close(null)
