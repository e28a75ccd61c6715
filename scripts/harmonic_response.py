"""What a periodic disturbance meets behind an autopilot's attitude loop, from one flight log.

    python scripts/harmonic_response.py LOG.jsonl [--hz F] [--from T0] [--until T1]

At one frequency (default: the first disturbance of the log's scenario, over the phase it starts in, from 0.5 s
after its onset) it prints, from the logged steps: the attitude loop's response R (measured over commanded roll
and pitch, gain and phase); per horizontal axis the tracking error's amplitude, and, where the log has a
disturbance estimate (``dist_x``, ``dist_y``: FT-RASMC's observer), the estimate over the scenario's injected
disturbance E and what cancelling the estimate through that loop leaves of the disturbance,
``|1 - E R|`` (R the mean of roll's and pitch's; above 1 the cancellation adds to the disturbance).
docs/ft-rasmc.md Sec. 7 quotes it for paper_helix over the bridge.
"""

from __future__ import annotations

import argparse
import cmath
import math
from dataclasses import dataclass

import numpy as np

from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.onboard.flight_log import read_flight_log

SETTLE_S = 0.5  # left out after the disturbance's onset, so the window holds the steady response


def phasor(t: np.ndarray, x: np.ndarray, hz: float) -> np.ndarray:
    """The complex amplitude ``a`` of ``x`` (a column per axis) at ``hz``: ``x ~ Re(a exp(-i w t))`` plus a
    constant, least squares (a window of non-whole periods does not leak into it as one Fourier bin would)."""
    w = 2.0 * math.pi * hz
    basis = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    coeffs, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return coeffs[0] - 1j * coeffs[1]


def shown(z: complex) -> str:
    return f"{abs(z):.2f} at {math.degrees(cmath.phase(z)):+.0f} deg"


def _phase_end(header: dict, t: float) -> float:
    """The end of the logged phase that holds ``t`` (the disturbance phase, not the fault after it)."""
    for phase in header.get("phases", []):
        if phase["start_s"] <= t < phase["end_s"]:
            return float(phase["end_s"])
    return float(header["duration_s"])


@dataclass
class HarmonicResponse:
    """Complex amplitudes at one frequency: R per tilt axis, and per horizontal axis the error's amplitude
    (m), the estimate over the injected disturbance E and ``|1 - E R|`` (None without an estimate)."""

    path: str
    hz: float
    window_s: tuple[float, float]
    steps: int
    response: dict[str, complex]
    error_m: dict[str, float]
    estimate: dict[str, complex | None]
    residual: dict[str, float | None]

    def describe(self) -> str:
        lines = [f"{self.path}: {self.hz:.2f} Hz over [{self.window_s[0]:.1f}, {self.window_s[1]:.1f}) s, "
                 f"{self.steps} steps",
                 "attitude loop R (measured over commanded): "
                 + ", ".join(f"{n} {shown(r)}" for n, r in self.response.items())]
        for axis, error in self.error_m.items():
            line = f"{axis}: error amplitude {error:.4f} m"
            estimate, residual = self.estimate[axis], self.residual[axis]
            if estimate is not None:
                line += (f"; its disturbance estimate E {shown(estimate)} of the injected; cancelled through R it "
                         f"leaves |1 - E R| = {residual:.2f} of the disturbance")
            lines.append(line)
        return "\n".join(lines)


def analyse(path: str, hz: float | None = None, start: float | None = None, end: float | None = None
            ) -> HarmonicResponse:
    log = read_flight_log(path)
    scenario = load_scenario(log.header["scenario"])
    disturbance = scenario.disturbances[0] if scenario.disturbances else None
    if disturbance is not None:
        hz = disturbance.signal.frequency_hz if hz is None else hz
        start = disturbance.start_s + SETTLE_S if start is None else start
        end = _phase_end(log.header, start) if end is None else end
    if hz is None or start is None or end is None:
        raise SystemExit(f"{path}: the scenario has no disturbance: give --hz, --from and --until")
    steps = [s for s in log.steps if start <= s["t"] < end and not s.get("stopping")]
    if len(steps) < 10:
        raise SystemExit(f"{path}: {len(steps)} steps in [{start}, {end}) s: too few")
    t = np.array([s["t"] for s in steps])
    state = np.array([s["state"] for s in steps])
    ref = np.array([s["ref"] for s in steps])
    cmd = np.array([s["cmd"] for s in steps])
    tilt = phasor(t, state[:, 6:8], hz) / phasor(t, cmd[:, :2], hz)
    response = {"roll": complex(tilt[0]), "pitch": complex(tilt[1])}
    mean_response = sum(response.values()) / 2.0
    error = dict(zip(("x", "y"), map(float, np.abs(phasor(t, ref[:, :2] - state[:, :2], hz))), strict=True))
    estimate: dict[str, complex | None] = {"x": None, "y": None}
    residual: dict[str, float | None] = {"x": None, "y": None}
    if disturbance is not None:
        injected = complex(phasor(t, np.array([disturbance.signal.at(v) for v in t]), hz))
        for axis in estimate:
            key = f"dist_{axis}"
            if axis in disturbance.axes and key in steps[0]["estimates"]:
                estimate[axis] = complex(phasor(t, np.array([s["estimates"][key] for s in steps]), hz)) / injected
                residual[axis] = abs(1.0 - estimate[axis] * mean_response)
    return HarmonicResponse(path, hz, (start, end), len(steps), response, error, estimate, residual)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="+")
    parser.add_argument("--hz", type=float, help="the frequency (default: the scenario's first disturbance's)")
    parser.add_argument("--from", dest="start", type=float, help="window start, s (default: that onset + 0.5)")
    parser.add_argument("--until", dest="end", type=float, help="window end, s (default: that disturbance's end)")
    args = parser.parse_args()
    for path in args.logs:
        print(analyse(path, args.hz, args.start, args.end).describe())


if __name__ == "__main__":
    main()
