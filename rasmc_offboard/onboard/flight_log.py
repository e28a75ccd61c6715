"""The crash-safe flight log: one JSON object per line, handed to the OS at least every 100 ms.

Why JSON Lines: a line is complete or it is not, so a log cut by SIGKILL or a power loss
reads back up to its last whole line; anything can read it (``jq``, pandas, a text editor).
Rows are written to the OS (not just Python's buffer) whenever ``flush_interval_s`` has
passed since the last flush, so a killed process loses at most that much; an ``fsync`` every
``fsync_interval_s`` bounds what a power cut can take.

A log that cannot be written (a full SD card, a file-size limit) stops, as PX4's logger does, and
never stops the flight: the first failed write closes the file (what reached it stays readable; a
cut last line is noted by the reader), ``error`` says why, later rows are counted in ``rows_lost``.
The node reports it at the end of the flight (``fly``: exit 1, the one-line reason). A value JSON has no
place for (an int key, a Path) is written as text, a NaN or an infinity as null, rather than raise.

Why orjson: a row is written every control step, and the standard library's encoder takes 4-8x as long
for one (about 60 floats: 36-111 µs of a 200 Hz tick against 10-16), and as much again to read a log back
for the report (``scripts/log_codec_bench.py``, docs/speed.md 11). The lines are plain JSON either way,
and the floats the same: the shortest text that reads back to the same double.

Line kinds: one ``header`` (what was flown: scenario, controller, profile, phases), then
``step`` rows (every control step) and ``event`` rows (state transitions, failsafes, faults).
"""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import orjson

FORMAT_VERSION = 1
# NumPy's scalars and arrays as numbers; a NaN or an infinity (JSON has neither) as null; one line a row.
_LINE = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_APPEND_NEWLINE
# What a row should not hold but may (an int key, a Path): keys and values as text, as the standard
# library would have written the key, rather than a log write taking the flight down. Rare: tried only then.
_ANY_LINE = _LINE | orjson.OPT_NON_STR_KEYS


class FlightLog:
    """Append-only writer. ``clock`` is injectable so tests need not sleep."""

    def __init__(self, path: str | Path, header: dict[str, Any], *, flush_interval_s: float = 0.05,
                 fsync_interval_s: float = 1.0, clock=time.monotonic, exclusive: bool = False) -> None:
        """``exclusive``: ``FileExistsError`` if ``path`` exists, instead of replacing it."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: BinaryIO | None = open(self.path, "xb" if exclusive else "wb", buffering=1 << 16)  # noqa: SIM115
        self._clock = clock
        self._flush_interval = flush_interval_s
        self._fsync_interval = fsync_interval_s
        self._last_flush = self._last_fsync = clock()
        self.rows = 0
        self.error: str | None = None  # why the log stopped (the file holds at most ``rows`` rows then)
        self.rows_lost = 0  # rows offered after it stopped
        self._write({"kind": "header", "format": FORMAT_VERSION, "wall_time_unix": time.time(), **header})
        self.flush(sync=True)

    def _write(self, row: dict[str, Any]) -> None:
        if self._file is None:
            if self.error is not None:
                self.rows_lost += 1
            return
        try:
            line = orjson.dumps(row, option=_LINE)
        except TypeError:
            line = orjson.dumps(row, option=_ANY_LINE, default=str)
        try:
            self._file.write(line)
        except OSError as exc:
            self._fail(exc)
            self.rows_lost += 1
            return
        self.rows += 1
        now = self._clock()
        if now - self._last_flush >= self._flush_interval:
            self.flush(sync=now - self._last_fsync >= self._fsync_interval)

    def step(self, row: dict[str, Any]) -> None:
        self._write({"kind": "step", **row})

    def event(self, name: str, t: float | None, **fields: Any) -> None:
        """Events are rare and matter: each is handed to the OS at once."""
        self._write({"kind": "event", "event": name, "t": t, **fields})
        self.flush()

    def flush(self, sync: bool = False) -> None:
        if self._file is None:
            return
        try:
            self._file.flush()
            if sync:
                os.fsync(self._file.fileno())
        except OSError as exc:
            self._fail(exc)
            return
        self._last_flush = self._clock()
        if sync:
            self._last_fsync = self._last_flush

    def close(self) -> None:
        self.flush(sync=True)
        if self._file is not None:
            self._file.close()
            self._file = None

    def _fail(self, exc: OSError) -> None:
        """Stop writing: a full disk must not take the flight down with its record."""
        self.error = exc.strerror or str(exc)
        file, self._file = self._file, None
        with contextlib.suppress(OSError):  # its buffer is flushed once more, and fails the same way
            file.close()  # type: ignore[union-attr]


@dataclass
class LogContents:
    header: dict[str, Any]
    steps: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    truncated: bool = False  # the last line was cut (the writer was killed mid-line)
    bad_lines: int = 0  # lines that are not JSON objects, other than a cut last line


class FlightLogError(ValueError):
    """The file is not a flight log at all (no header)."""


def read_flight_log(path: str | Path) -> LogContents:
    """Read every whole line; a cut last line is noted, not fatal."""
    text = Path(path).read_text(encoding="utf-8", errors="replace")
    lines = text.split("\n")
    cut = bool(lines and lines[-1])  # no trailing newline: the writer died mid-line
    if not cut:
        lines = lines[:-1]
    contents: LogContents | None = None
    bad = 0
    for i, line in enumerate(lines):
        try:
            row = orjson.loads(line)
        except orjson.JSONDecodeError:
            if i == len(lines) - 1 and cut:
                break
            bad += 1
            continue
        if not isinstance(row, dict):
            bad += 1
            continue
        kind = row.get("kind")
        if kind == "header" and contents is None:
            contents = LogContents(header=row)
        elif contents is None:
            raise FlightLogError(f"{path}: not a flight log (first line is not a header)")
        elif kind == "step":
            contents.steps.append(row)
        elif kind == "event":
            contents.events.append(row)
        else:
            bad += 1
    if contents is None:
        raise FlightLogError(f"{path}: not a flight log (no header line)")
    contents.truncated = cut
    contents.bad_lines = bad
    return contents
