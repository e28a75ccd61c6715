"""One lockstep ``rasmc-offboard sitl`` flight from this checkout and one from another, in turn.

    python scripts/sitl_alternate.py OTHER_CHECKOUT [--pairs N] [--scenario paper_helix --plant paper
                                     --config paper_tuned] [--instance 88]

Make OTHER_CHECKOUT with ``git worktree add /tmp/before COMMIT``. Each flight is the whole command in
a process of its own (``python -m rasmc_offboard.cli sitl ... -q --json``, the checkout first on
``sys.path``), timed from its first line of Python: when it started the bridge, when the bridge was
ready, and when the CLI returned (Python's own start-up and exit, about 0.1 s, are not in it; the
bench's ``sitl_lockstep_rtf`` includes them). Alternating cancels most of the machine's drift between
flights, which on a shared VM is larger than most changes. Linux; 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

# Runs in the child: marks when sitl starts the bridge and when it is ready, then the CLI as a user runs it.
CHILD = """
import json, sys, time
t0 = time.monotonic()
import subprocess
marks = {}
class Popen(subprocess.Popen):
    def __init__(self, *a, **k):
        marks.setdefault("bridge_started_s", time.monotonic() - t0)
        super().__init__(*a, **k)
subprocess.Popen = Popen
import rasmc_offboard.lab.sitl as sitl
wait = sitl._wait_ready
def wait_ready(*a, **k):
    wait(*a, **k)
    marks["bridge_ready_s"] = time.monotonic() - t0
sitl._wait_ready = wait_ready
from rasmc_offboard.cli import main
sys.argv = ["rasmc-offboard", "sitl", *sys.argv[1:]]
try:
    main()
except SystemExit:
    pass
marks["whole_s"] = time.monotonic() - t0
print(json.dumps(marks), file=sys.stderr)
"""


def flight(checkout: Path, args: argparse.Namespace) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / "result.json"
        env = {**os.environ, "PYTHONPATH": str(checkout)}
        done = subprocess.run([sys.executable, "-c", CHILD, "--scenario", args.scenario, "--plant", args.plant,
                               "--config", args.config, "--instance", str(args.instance), "-q", "--json",
                               str(result)], cwd=checkout, env=env, capture_output=True, text=True, check=False)
        if not result.exists():
            raise SystemExit(f"{checkout}: the flight failed: {done.stderr.strip()[-400:]}")
        marks = json.loads(done.stderr.strip().splitlines()[-1])
        marks["sim_s"] = json.loads(result.read_text())["bridge"]["sim_time_s"]
    return marks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("other", type=Path)
    parser.add_argument("--pairs", type=int, default=5)
    parser.add_argument("--scenario", default="paper_helix")
    parser.add_argument("--plant", default="paper")
    parser.add_argument("--config", default="paper_tuned")
    parser.add_argument("--instance", type=int, default=88)
    args = parser.parse_args()
    checkouts = {"other": args.other.resolve(), "this": HERE}
    flight(checkouts["other"], args)  # a first flight compiles whatever Numba kernel that checkout lacks
    whole: dict[str, list[float]] = {name: [] for name in checkouts}
    for _ in range(args.pairs):
        for name, checkout in checkouts.items():
            m = flight(checkout, args)
            whole[name].append(m["whole_s"])
            print(f"{name}: bridge started {m.get('bridge_started_s', float('nan')):.2f} s, ready "
                  f"{m.get('bridge_ready_s', float('nan')):.2f} s, exit {m['whole_s']:.2f} s "
                  f"({m['sim_s'] / m['whole_s']:.1f}x real time)", flush=True)
    faster = sum(a < b for a, b in zip(whole["this"], whole["other"], strict=True))
    print(f"this {min(whole['this']):.2f}-{max(whole['this']):.2f} s (median {statistics.median(whole['this']):.2f}), "
          f"other {min(whole['other']):.2f}-{max(whole['other']):.2f} s "
          f"(median {statistics.median(whole['other']):.2f}); this faster in {faster} of {args.pairs} pairs")


if __name__ == "__main__":
    main()
