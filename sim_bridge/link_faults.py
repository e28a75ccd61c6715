"""The scenario's link faults on the bridge's telemetry towards the node (the API link).

A message handed to ``LinkFaults.offer`` at simulated time ``t`` is dropped (inside a
``telemetry_dropouts`` window, or by ``packet_loss``), or released at ``t + latency + jitter``.
Everything is in simulated time with a seeded generator, so a lockstep run with link faults
is as repeatable as one without. The faults apply from scenario time 0 (the first OFFBOARD
entry); before that the link is clean. Jitter never reorders the stream: a message is never
released before the one offered ahead of it (a UDP link on one path keeps its order).
"""

from __future__ import annotations

import random
from collections import deque

from rasmc_offboard.core.scenario import Link


class LinkFaults:
    __slots__ = ("_last_release", "_queue", "_rng", "dropped", "link", "origin_s")

    def __init__(self, link: Link, seed: int) -> None:
        self.link = link
        self.origin_s: float | None = None
        self._rng = random.Random(seed)
        self._queue: deque[tuple[float, bytes, int | None]] = deque()
        self._last_release = 0.0
        self.dropped = 0

    @property
    def active(self) -> bool:
        link = self.link
        return self.origin_s is not None and bool(link.telemetry_dropouts or link.latency_ms or link.jitter_ms
                                                  or link.packet_loss)

    def offer(self, t: float, frame: bytes, tick_ms: int | None = None) -> bool:
        """Queue ``frame`` (sent at ``t``; ``tick_ms`` marks a lockstep tick); False when dropped."""
        ts = t - self.origin_s if self.origin_s is not None else -1.0
        link = self.link
        if any(w.active(ts) for w in link.telemetry_dropouts) or (
                link.packet_loss and self._rng.random() < link.packet_loss):
            self.dropped += 1
            return False
        delay = link.latency_ms + (self._rng.uniform(0.0, link.jitter_ms) if link.jitter_ms else 0.0)
        release = max(t + delay * 1e-3, self._last_release)
        self._last_release = release
        self._queue.append((release, frame, tick_ms))
        return True

    def next_release(self) -> float | None:
        return self._queue[0][0] if self._queue else None

    def due(self, t: float) -> list[tuple[bytes, int | None]]:
        """``(frame, tick_ms)`` of the frames whose release time has come, in order."""
        out = []
        q = self._queue
        while q and q[0][0] <= t + 1e-9:
            _, frame, tick = q.popleft()
            out.append((frame, tick))
        return out
