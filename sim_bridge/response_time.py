"""How fast a client answers telemetry, measured on the wire at the bridge (real time only).

For every SET_ATTITUDE_TARGET that differs from the one before, the wall time since the newest
ATTITUDE the bridge sent on the API link. A client that computes a setpoint per ATTITUDE sample is
measured from packet out to packet in, whatever runs inside it (the node's pymavlink link, MAVSDK's
threads). Repeats are left out: MAVSDK re-sends the last setpoint at 20 Hz on its own. In lockstep
the bridge waits for each answer, so the figure means nothing there and is not reported.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any

from rasmc_offboard.core.latency import percentiles_ms

MAX_SAMPLES = 200_000


class ResponseTimer:
    def __init__(self) -> None:
        self._sent: float | None = None
        self._last: tuple[float, ...] | None = None
        self.samples: deque[float] = deque(maxlen=MAX_SAMPLES)

    def attitude_sent(self) -> None:
        self._sent = time.perf_counter()

    def setpoint(self, values: tuple[float, ...]) -> None:
        if values == self._last:
            return
        self._last = values
        if self._sent is not None:
            self.samples.append(time.perf_counter() - self._sent)

    def summary(self) -> dict[str, Any]:
        figures = percentiles_ms(self.samples)
        return {"n": len(self.samples), **{k: None if v is None else round(v, 3) for k, v in figures.items()}}
