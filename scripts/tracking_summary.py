"""A flight log's tracking from a scenario time on: position error max / RMS, and the attitude error's swing.

    python scripts/tracking_summary.py [--after 5] [--until T] [--sine HZ] LOG.jsonl [LOG.jsonl ...]

Per log, over its control steps from ``--after`` (to ``--until``) seconds of scenario time (the braking to
rest after the trajectory left out): the position error |state - reference| max and RMS (m), and the peak
to peak of the measured roll and pitch minus their commands (deg), the figure the issue's "no attitude
oscillation above 5 deg peak to peak" is read against; where the reference moves (0.5 m/s or more), the
mean error along its velocity (cm, + ahead of it), which tells a feed-forward that arrives late (behind)
from one that arrives early (docs/behind-the-autopilot.md, "The feed-forward, led"); the mean error per axis
(cm, world frame: a steady error, docs/behind-the-autopilot.md "The delivery gap"); with ``--sine``, the amplitude
per axis of the error at that frequency (cm; a least-squares fit of a sine, a cosine and a constant), which on
paper_helix's 1.5 Hz disturbance tells the loops' rejection apart; and the logged velocity's mean against the
logged position's derivative per axis (cm/s: the estimator's inconsistency, docs/ft-rasmc.md (5d)).
docs/real-sitl-results.md quotes it for real-SITL flights.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from harmonic_response import phasor  # this folder, on the path when run as a script

from rasmc_offboard.onboard.flight_log import read_flight_log


def summary(path: str, after_s: float, until_s: float = math.inf, sine_hz: float | None = None) -> str:
    steps = [s for s in read_flight_log(path).steps if not s.get("stopping") and after_s <= s["t"] < until_s]
    if not steps:
        return f"{path}: no control steps from {after_s:g} s"
    t = np.array([s["t"] for s in steps])
    state, ref = np.array([s["state"] for s in steps]), np.array([s["ref"] for s in steps])
    error = state[:, :3] - ref[:, :3]
    errors = np.linalg.norm(error, axis=1)
    rms = math.sqrt(float(np.mean(errors * errors)))
    cmd = np.array([s["cmd"][:2] for s in steps])
    swing = np.degrees(np.ptp(state[:, 6:8] - cmd, axis=0))
    speed = np.hypot(ref[:, 3], ref[:, 4])
    moving = speed >= 0.5
    along = (error[moving, 0] * ref[moving, 3] + error[moving, 1] * ref[moving, 4]) / speed[moving]
    ahead = f"; along the reference's velocity {100.0 * along.mean():+.1f} cm" if len(along) else ""
    mean = "; mean error x, y, z " + ", ".join(f"{100.0 * m:+.1f}" for m in error.mean(axis=0)) + " cm"
    return (f"{path}: from {after_s:g} s, position error max {errors.max():.3f} m, RMS {rms:.3f} m; attitude error "
            f"peak to peak roll {swing[0]:.1f} deg, pitch {swing[1]:.1f} deg{ahead}{mean}"
            + velocity_inconsistency(t, state) + (sine_amplitudes(t, error, sine_hz) if sine_hz else ""))


def velocity_inconsistency(t: np.ndarray, state: np.ndarray) -> str:
    """How far the logged velocity is from the logged position's derivative, on average per axis: the
    position's change over the span against the velocity's integral (docs/ft-rasmc.md (5d))."""
    span = t[-1] - t[0]
    if span <= 0.0:
        return ""
    mean_v = ((state[1:, 3:6] + state[:-1, 3:6]) * 0.5 * np.diff(t)[:, None]).sum(axis=0) / span
    off = (state[-1, :3] - state[0, :3]) / span - mean_v
    return "; velocity off the position's derivative x, y, z " + ", ".join(f"{100.0 * v:+.1f}" for v in off) + " cm/s"


def sine_amplitudes(t: np.ndarray, error: np.ndarray, hz: float) -> str:
    amplitude = np.abs(phasor(t, error, hz))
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
