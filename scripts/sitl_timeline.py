"""Where a lockstep ``rasmc-offboard sitl`` run's wall time goes, phase by phase, with each side's CPU.

    python scripts/sitl_timeline.py [--any-core] [--flights N] SCENARIO PLANT PROFILE

Prints per flight: the bridge's start-up (until its ready line), the flight (the node's ``run_fly``),
reading the log back for the report, ``run_sitl``'s ``wall_s`` and the real-time factor; then the CPU
seconds of the bridge (the child) and of the node (this process), and this process's voluntary context
switches. ``--any-core`` leaves both processes free to run on any core instead of the one core
``run_sitl`` puts them on (``lab/sitl.py: one_core``), to compare the two. Instance 88; Linux only.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import rasmc_offboard.lab.report as report
import rasmc_offboard.lab.sitl as sitl
import rasmc_offboard.onboard.fly as fly


def timed(phases: dict[str, float], name: str, module=sitl):
    """``name`` of ``module`` wrapped so that its wall time is added to ``phases[name]``."""
    inner = getattr(module, name)

    def wrapper(*args, **kwargs):
        started = time.monotonic()
        try:
            return inner(*args, **kwargs)
        finally:
            phases[name] = phases.get(name, 0.0) + time.monotonic() - started

    setattr(module, name, wrapper)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("plant")
    parser.add_argument("profile")
    parser.add_argument("--flights", type=int, default=1)
    parser.add_argument("--any-core", action="store_true")
    args = parser.parse_args()
    if args.any_core:
        sitl.one_core = lambda bridge_pid: None
    phases: dict[str, float] = {}
    timed(phases, "_wait_ready")
    timed(phases, "build_report", report)  # run_sitl imports it after the flight
    timed(phases, "run_fly", fly)  # run_sitl imports it while the bridge starts
    for _ in range(args.flights):
        phases.clear()
        children, me = resource.getrusage(resource.RUSAGE_CHILDREN), resource.getrusage(resource.RUSAGE_SELF)
        with tempfile.TemporaryDirectory() as tmp:
            result, code = sitl.run_sitl(sitl.SitlOptions(scenario=args.scenario, plant=args.plant,
                                                          config=args.profile, instance=88, out_dir=Path(tmp)))
        children2, me2 = resource.getrusage(resource.RUSAGE_CHILDREN), resource.getrusage(resource.RUSAGE_SELF)
        sim_s = result["bridge"]["sim_time_s"]
        cpu = lambda a, b: (b.ru_utime + b.ru_stime) - (a.ru_utime + a.ru_stime)  # noqa: E731
        print(f"exit {code}, core {result['cpu']}: bridge start-up {phases['_wait_ready']:.2f} s, flight "
              f"{phases['run_fly']:.2f} s, report {phases['build_report']:.2f} s; wall_s {result['wall_s']:.2f} s "
              f"for {sim_s:.1f} s simulated ({sim_s / result['wall_s']:.1f}x), "
              f"{result['bridge']['lockstep']['ticks']} ticks; CPU bridge {cpu(children, children2):.2f} s, "
              f"node {cpu(me, me2):.2f} s; voluntary context switches {me2.ru_nvcsw - me.ru_nvcsw}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
