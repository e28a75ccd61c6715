"""A one-line progress bar on stderr, shown only when stderr is a terminal."""

from __future__ import annotations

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
