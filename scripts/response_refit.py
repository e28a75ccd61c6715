"""The attitude-response fit from a flight log, as the node made it before 2026-12-21 and as it makes it now.

    python scripts/response_refit.py LOG.jsonl [LOG.jsonl ...]

Per log: the response the node identified (its ``attitude_response`` event); how many of the ticks of the
first ``RESPONSE_FIT_S`` were position steps under the rule before 2026-12-21 (a step once the period less
0.5 ms had passed); and ``attitude_response.fit`` on those steps once as the node then took them (as if
evenly spaced) and once as it takes them now (on an even grid). docs/real-sitl-results.md, "The response
fit's spacing and SIH's velocity, flown", quotes it for the seventh sitting's PX4 SIH flights. Each fit
also says what share of the measured tilt's variation it explains, and whether the node believes it
(``attitude_response.MIN_EXPLAINED``); the line says how much the commands varied, per axis and pooled (the
gate before 2026-12-22: 0.01 rad pooled).
"""

from __future__ import annotations

import argparse

import numpy as np

from rasmc_offboard.onboard.attitude_response import believable, fit, variation
from rasmc_offboard.onboard.control_tick import RESPONSE_FIT_S
from rasmc_offboard.onboard.flight_log import read_flight_log

OLD_MARGIN_S = 0.0005  # the rule before 2026-12-21: a step once the period less 0.5 ms had passed


def refit(path: str, period_s: float) -> str:
    log = read_flight_log(path)
    node = [e for e in log.events if e["event"] == "attitude_response"]
    rows, last = [], None
    for s in log.steps:
        if last is None or s["t"] - last >= period_s - OLD_MARGIN_S:
            rows.append((s["t"], *s["cmd"][:2], *s["state"][6:8]))
            last = s["t"]
        if s["t"] >= RESPONSE_FIT_S:
            break
    ticks = sum(1 for s in log.steps if s["t"] <= rows[-1][0]) if rows else 0
    data = np.array(rows)
    if len(data) < 2:
        return f"{path}: no control steps"
    dt = float(np.median(np.diff(data[:, 0])))
    as_even = fit(data[0, 0] + dt * np.arange(len(data)), data[:, 1:3], data[:, 3:5])
    gridded = fit(data[:, 0], data[:, 1:3], data[:, 3:5])

    def shown(r) -> str:
        if r is None:
            return "none (too few samples, or nothing commanded)"
        belief = "" if believable(r) else ", not believed"
        return f"{r.lag_s:.2f} + {r.delay_s:.3f} s ({r.explained:.0%} explained{belief})"

    shown_node = "none"
    if node and "lag_s" in node[0]:
        shown_node = f"{node[0]['lag_s']:.2f} + {node[0]['delay_s']:.3f} s"
        shown_node += " (not believed)" if node[0].get("fitted") is False else ""
    elif node:
        shown_node = f"none ({node[0].get('why', '')})"
    commanded = data[:, 1:3]
    return (f"{path}: the node identified {shown_node}; {len(data)} of {ticks} ticks were steps; commands varied "
            f"{1000.0 * variation(commanded):.1f} mrad per axis ({1000.0 * float(np.std(commanded)):.1f} pooled, the "
            f"gate before 2026-12-22); fitted as evenly spaced {shown(as_even)}, on an even grid {shown(gridded)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="+")
    parser.add_argument("--period", type=float, default=0.02, help="the position loop's period, s (default 0.02)")
    args = parser.parse_args()
    for path in args.logs:
        print(refit(path, args.period))


if __name__ == "__main__":
    main()
