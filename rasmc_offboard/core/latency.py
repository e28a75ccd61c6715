"""Latency figures as the node's summary and the bridge's status report them: p50, p99 and max, in ms."""

from __future__ import annotations

from collections.abc import Iterable


def percentiles_ms(values_s: Iterable[float]) -> dict[str, float | None]:
    """p50, p99 (nearest rank) and max of durations in seconds, in milliseconds; None when there are none."""
    ordered = sorted(values_s)
    if not ordered:
        return {"p50": None, "p99": None, "max": None}

    def pick(q: float) -> float:
        return ordered[min(len(ordered) - 1, int(q * (len(ordered) - 1) + 0.5))] * 1000.0

    return {"p50": pick(0.5), "p99": pick(0.99), "max": ordered[-1] * 1000.0}
