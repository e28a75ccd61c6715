"""A flight log's tracking from a scenario time on: position error max / RMS, and the attitude error's swing.

    python scripts/tracking_summary.py [--after 5] [--until T] [--sine HZ] LOG.jsonl [LOG.jsonl ...]

Per log, over its control steps from ``--after`` (to ``--until``) seconds of scenario time (the braking to
rest after the trajectory left out): the position error |state - reference| max and RMS (m), and the peak
to peak of the measured roll and pitch minus their commands (deg), the figure the issue's "no attitude
oscillation above 5 deg peak to peak" is read against; where the reference moves (0.5 m/s or more), the
mean error along its velocity (cm, + ahead of it), which tells a feed-forward that arrives late (behind)
from one that arrives early (README, "The feed-forward, led"); the mean error per axis (cm, world frame:
a steady error, README "The delivery gap"); with ``--sine``, the amplitude per axis of the error at that
frequency (cm; a least-squares fit of a sine, a cosine and a constant), which on paper_helix's 1.5 Hz
disturbance tells the loops' rejection apart. docs/real-sitl-results.md quotes it for real-SITL flights.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from rasmc_offboard.onboard.flight_log import read_flight_log


def summary(path: str, after_s: float, until_s: float = math.inf, sine_hz: float | None = None) -> str:
    steps = [s for s in read_flight_log(path).steps if not s.get("stopping") and after_s <= s["t"] < until_s]
    if not steps:
        return f"{path}: no control steps from {after_s:g} s"
    errors = [math.dist(s["state"][:3], s["ref"][:3]) for s in steps]
    rms = math.sqrt(sum(e * e for e in errors) / len(errors))
    swing = [math.degrees(max(v) - min(v)) for v in ([s["state"][6] - s["cmd"][0] for s in steps],
                                                      [s["state"][7] - s["cmd"][1] for s in steps])]
    along = [((s["state"][0] - s["ref"][0]) * s["ref"][3] + (s["state"][1] - s["ref"][1]) * s["ref"][4])
             / math.hypot(s["ref"][3], s["ref"][4]) for s in steps if math.hypot(s["ref"][3], s["ref"][4]) >= 0.5]
    ahead = f"; along the reference's velocity {100.0 * sum(along) / len(along):+.1f} cm" if along else ""
    error = np.array([[s["state"][i] - s["ref"][i] for i in range(3)] for s in steps])
    mean = "; mean error x, y, z " + ", ".join(f"{100.0 * m:+.1f}" for m in error.mean(axis=0)) + " cm"
    return (f"{path}: from {after_s:g} s, position error max {max(errors):.3f} m, RMS {rms:.3f} m; attitude error "
            f"peak to peak roll {swing[0]:.1f} deg, pitch {swing[1]:.1f} deg{ahead}{mean}"
            + (sine_amplitudes(np.array([s["t"] for s in steps]), error, sine_hz) if sine_hz else ""))


def sine_amplitudes(t: np.ndarray, error: np.ndarray, hz: float) -> str:
    w = 2.0 * math.pi * hz
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    coeffs, *_ = np.linalg.lstsq(basis, error, rcond=None)
    amplitude = np.hypot(coeffs[0], coeffs[1])
    return f"; at {hz:g} Hz amplitude x, y, z " + ", ".join(f"{100.0 * a:.1f}" for a in amplitude) + " cm"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="+")
    parser.add_argument("--after", type=float, default=5.0, help="scenario time to start from, s (default 5)")
    parser.add_argument("--until", type=float, default=math.inf, help="scenario time to end before, s")
    parser.add_argument("--sine", type=float, help="also the error's amplitude at this frequency, Hz")
    args = parser.parse_args()
    for path in args.logs:
        print(summary(path, args.after, args.until, args.sine))


if __name__ == "__main__":
    main()
