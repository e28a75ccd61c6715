"""What writing and reading a flight log's rows costs: the standard library's json against orjson.

    python scripts/log_codec_bench.py LOG.jsonl [--repeats 3]

Every line of LOG (a ``sitl --out DIR`` flight log: DIR/logs/*.jsonl) encoded as the node writes it and
decoded as ``read_flight_log`` reads it, best of ``--repeats``, in µs a row; then whether every row reads
back equal through each. The figures of docs/speed.md 11 and the README ("What is where").
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

import orjson


def best_us_per_row(work: Callable[[], object], rows: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - started)
    return best / rows * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    lines = Path(args.log).read_text(encoding="utf-8").splitlines()
    rows = [orjson.loads(line) for line in lines]
    option = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_APPEND_NEWLINE  # as flight_log.py writes
    timings = {
        "json dumps": lambda: [json.dumps(r, separators=(",", ":"), allow_nan=False) for r in rows],
        "orjson dumps": lambda: [orjson.dumps(r, option=option) for r in rows],
        "json loads": lambda: [json.loads(line) for line in lines],
        "orjson loads": lambda: [orjson.loads(line) for line in lines],
    }
    for name, work in timings.items():
        print(f"{name}: {best_us_per_row(work, len(rows), args.repeats):.1f} µs a row")
    same = sum(orjson.loads(orjson.dumps(r, option=option)) == r == json.loads(json.dumps(r)) for r in rows)
    print(f"{len(rows)} rows, {same} read back equal through both")


if __name__ == "__main__":
    main()
