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
        if not self.samples:
            return {"n": 0, "p50": None, "p99": None, "max": None}
        ordered = sorted(self.samples)

        def ms(q: float) -> float:
            return round(ordered[min(len(ordered) - 1, int(q * (len(ordered) - 1) + 0.5))] * 1000.0, 3)

        return {"n": len(ordered), "p50": ms(0.5), "p99": ms(0.99), "max": round(ordered[-1] * 1000.0, 3)}
