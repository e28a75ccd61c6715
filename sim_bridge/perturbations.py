"""The scenario's timed disturbances and actuator faults, as functions of plant time.

Every plant reads them here so that a scenario means the same thing on each: the paper's
``d_i`` are accelerations added per axis, its actuator fault ``U_r = beta_r U_r^a + f_r``
(paper Eq. 19) acts on the commanded inputs, and a motor fault (``motor_effects``) says what
happens to one rotor of a quad X by PX4 number, for a plant with rotors to map onto its own.
Scenario time 0 is ``origin_s`` of plant time (offline: 0; in SITL: the moment the vehicle first
enters OFFBOARD). Before the origin is set nothing is applied.
"""

from __future__ import annotations

import math

import numpy as np

from rasmc_offboard.core.scenario import ALL_AXES, ALL_INPUTS, MotorFault, Scenario

ZERO6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

# Per-motor fault effect: (thrust scale, thrust offset N, speed-command gain, lag on?)
Effect = tuple[float, float, float, bool]
HEALTHY: Effect = (1.0, 0.0, 1.0, True)


def motor_effects(faults: list[MotorFault], ts: float | None) -> tuple[Effect, ...]:
    """What the motor faults active at scenario time ``ts`` do to each of the four motors (PX4 order):
    ``loss`` scales the rotor's thrust (and so its yaw reaction), ``bias`` adds thrust, ``stuck`` holds
    its speed (no lag towards the command), ``off`` removes its thrust and commands it to stop."""
    effects = [HEALTHY] * 4
    if ts is None:
        return tuple(effects)
    for f in faults:
        if not f.active(ts):
            continue
        scale, offset, gain, lag = effects[f.motor - 1]
        if f.kind == "loss":
            scale *= f.effectiveness
        elif f.kind == "bias":
            offset += f.bias_n
        elif f.kind == "stuck":
            lag = False
        else:  # off
            scale, offset, gain = 0.0, 0.0, 0.0
        effects[f.motor - 1] = (scale, offset, gain, lag)
    return tuple(effects)


class Perturbations:
    __slots__ = ("_disturbances", "_faults", "origin_s")

    def __init__(self, scenario: Scenario | None, origin_s: float | None = 0.0) -> None:
        self.origin_s = origin_s
        events = scenario.disturbances if scenario else []
        faults = scenario.actuator_faults if scenario else []
        self._disturbances = [(d, tuple(float(a in d.axes) for a in ALL_AXES)) for d in events]
        self._faults = [(f, tuple(i in f.inputs for i in ALL_INPUTS)) for f in faults]

    def as_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The timeline as two float arrays, for compiled plant kernels.

        Disturbance rows: ``start, end, offset, amplitude, omega, phase, mask[6]``; fault rows:
        ``start, end, effectiveness, offset, amplitude, omega, phase, mask[4]`` (end ``inf``
        when open, omega = 2 pi f).
        """
        def window(ev) -> list[float]:
            return [ev.start_s, math.inf if ev.end_s is None else ev.end_s]

        def signal(sig) -> list[float]:
            return [sig.offset, sig.amplitude, 2.0 * math.pi * sig.frequency_hz, sig.phase_rad]

        dist = [window(d) + signal(d.signal) + list(mask) for d, mask in self._disturbances]
        faults = [window(f) + [f.effectiveness] + signal(f.bias) + [float(m) for m in mask] for f, mask in self._faults]
        return (np.asarray(dist, dtype=float).reshape(-1, 12), np.asarray(faults, dtype=float).reshape(-1, 11))

    @property
    def empty(self) -> bool:
        return not self._disturbances and not self._faults

    def accelerations(self, t: float) -> tuple[float, float, float, float, float, float]:
        """Sum of the active d_i at plant time ``t``: (x, y, z, roll, pitch, yaw) accelerations."""
        if self.origin_s is None or not self._disturbances:
            return ZERO6
        ts = t - self.origin_s
        out = [0.0] * 6
        for dist, mask in self._disturbances:
            if dist.active(ts):
                value = dist.signal.at(ts)
                for i in range(6):
                    out[i] += mask[i] * value
        return tuple(out)  # type: ignore[return-value]

    def inputs(self, t: float, u: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """The inputs the vehicle really gets: paper Eq. 19 per active fault."""
        if self.origin_s is None or not self._faults:
            return u
        ts = t - self.origin_s
        out = list(u)
        for fault, mask in self._faults:
            if fault.active(ts):
                bias = fault.bias.at(ts)
                for i in range(4):
                    if mask[i]:
                        out[i] = fault.effectiveness * out[i] + bias
        return tuple(out)  # type: ignore[return-value]
