"""Where two flight logs of the same flight part: the first control step and the first event that differ.

    python scripts/compare_logs.py A.jsonl B.jsonl

Control steps are compared without their link counters (``link``: frames counted, not flown), events by
name and time. Prints how many steps and events each has, how many lead in common, and the first pair that
differs; what docs/lockstep.md quotes for two lockstep runs of one scenario.
"""

from __future__ import annotations

import argparse
from typing import Any

from rasmc_offboard.onboard.flight_log import read_flight_log


def common_lead(a: list[Any], b: list[Any]) -> int:
    return next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a")
    parser.add_argument("b")
    args = parser.parse_args()
    logs = [read_flight_log(path) for path in (args.a, args.b)]
    steps = [[{k: v for k, v in s.items() if k != "link"} for s in log.steps] for log in logs]
    events = [[(e.get("event"), e.get("t")) for e in log.events if e.get("event") != "summary"] for log in logs]
    for what, (a, b) in (("steps", steps), ("events", events)):
        same = common_lead(a, b)
        print(f"{what}: {len(a)} and {len(b)}, the first {same} the same")
        if same < max(len(a), len(b)):
            first = [x[same] if same < len(x) else "(none)" for x in (a, b)]
            shown = [f"t={x['t']}" if isinstance(x, dict) else str(x) for x in first]
            print(f"  first difference: {shown[0]} against {shown[1]}")


if __name__ == "__main__":
    main()
