"""Monte Carlo fault-injection campaigns: many offline runs of one scenario, each with its own draw.

What one run draws (U = uniform), on top of the scenario's trajectory, phases and d_i:

- **Model error**: the true plant differs from the controller's nominal ``vehicle``: mass x U(0.9, 1.1),
  each inertia x U(0.8, 1.2), each drag coefficient x log-U(0.5, 2). The controller keeps the profile's
  nominal numbers; only the plant section (``profile.plant.paper`` / ``.f450`` / ``.rotorpy``) changes.
  rotorpy: mass and inertia scales as drawn, and the first drag draw scales all of its aerodynamic
  coefficients together. A plant registered from outside gets no model error (its parameters are its own).
- **Fault** (replaces the scenario's own faults): at U(0.25, 0.75) x duration, one of three kinds on one
  target. Paper plant (paper Eq. 19; no motors, so the target is an input channel thrust/roll/pitch/yaw):
  loss of 10-50 % effectiveness, a constant bias of 0.5-2 N or N m either sign, or an oscillating bias
  of amplitude 0.5-2 at 0.5-3 Hz (the paper's own fault is 2 sin(3 pi t)). Plants with rotors (F450, rotorpy,
  registered ones; a motor 1-4 by PX4 number, ``MotorFault``): loss of
  10-50 %, a thrust bias of 0.3-1.5 N either sign (on the F450; other plants scale it by their hover thrust
  per rotor over the F450's, ``_bias_scale``), or stuck at its speed. ``off`` is not drawn: none of
  the four controllers can fly a quadrotor on three rotors, so it would be a constant, not a sample.
- **Wind** (added to the scenario's own): steady U(0, 5) m/s and one 1-cosine gust of U(0, 4) m/s, each
  in a random horizontal direction, the gust U(1, 3) s long starting at U(0.1, 0.9) x duration; plants
  with air also turbulence U(0, 0.3) m/s. The F450 feels wind through its drag on the
  air-relative velocity, rotorpy through its own aerodynamics.
  The paper plant has no air: its drag (0.02 N s/m) would make any wind negligible, so wind enters as
  the paper's own disturbance channel d_i, the acceleration the F450's linear drag gives per m/s
  (``WIND_ACCEL_PER_MPS``), so that one draw means the same wind on both plants.
- **Sensor noise** (replaces the scenario's): U(0, 2) x ``NOISE_REFERENCE`` (the F450 profile's
  motion-capture-grade numbers), white, per sample (``Sensor``).
- **Latency**: the controller sees the measured state 0-4 attitude periods late (0-20 ms at 200 Hz),
  through a ring buffer of measured states (``Sensor``).

Success (``judge``): no crash (no non-finite state, tilt never above 80 deg, never below the ground,
z = -0.1 m), inside the profile's geofence all the time, and the largest position error over the
scenario's phases below 0.3 m, the paper's safety threshold (Sec. 4.2).

Determinism: run ``k`` of seed ``S`` draws everything from ``numpy.random.default_rng([S, k])``
(sensor noise and turbulence from a seed drawn there), every controller flies the same draw, and
nothing depends on which process flies it: the results are the same for any executor and worker count,
and ``--only-run k`` flies run k alone.

Executors. ``local``: one machine, every core: ``concurrent.futures.ProcessPoolExecutor`` over chunks
of runs (a run is pure Python holding the GIL, so processes, not threads; chunks amortise the
transfer of the spec). ``dask``: beyond one machine, ``dask.distributed``. Why Dask: the tasks are
plain picklable Python functions of small inputs, which Dask ships as they are; ``Client(address)``
attaches to an existing cluster (``dask scheduler``/``dask worker``, SSH, Kubernetes, HPC queues via
dask-jobqueue) with no code change; its ``LocalCluster`` runs the same path on one machine, which is how
it is tested; and it is a pip install of pure Python. Ray would serve too, but brings its own runtime
(GCS server, raylets, shared-memory object store) to install, secure and test for the same map;
``--executor ray`` is refused with that reason. Workers of a remote cluster need this package installed
(and, for ``--plant rotorpy``, the ``rotorpy`` extra). Every campaign flies each draw through
``run_offline``, whatever the plant: the vectorised twin (``campaign_vector.py``) covers the paper plant
with RASMC only and is a benchmark, not an executor.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rasmc_offboard.core.config import InputError
from rasmc_offboard.core.plant_params import SensorNoise
from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.safety import Geofence, geofence_breach
from rasmc_offboard.core.scenario import ALL_INPUTS, ActuatorFault, Disturbance, Gust, MotorFault, Scenario, Signal
from rasmc_offboard.core.types import VehicleState
from rasmc_offboard.lab import metrics
from rasmc_offboard.lab.executors import chunks_of, map_chunks
from rasmc_offboard.lab.flight_record import FlightRecord
from rasmc_offboard.lab.offline import Progress, run_offline, steps_per
from sim_bridge.white_noise import WhiteNoise

# Success criterion.
ERROR_MAX_M = 0.3  # paper Sec. 4.2: the safety threshold of its motor-loss test
TILT_MAX_RAD = math.radians(80.0)
GROUND_Z_M = -0.1  # ground is z = 0 (every shipped scenario starts on or above it); 10 cm of slack at the start

# Draw ranges (module docstring).
MASS_SCALE = (0.9, 1.1)
INERTIA_SCALE = (0.8, 1.2)
DRAG_SCALE = (0.5, 2.0)  # log-uniform
FAULT_TIME_FRACTION = (0.25, 0.75)
LOSS = (0.1, 0.5)  # fraction of effectiveness lost
PAPER_BIAS = (0.5, 2.0)  # N or N m
PAPER_OSCILLATION_HZ = (0.5, 3.0)
MOTOR_BIAS_N = (0.3, 1.5)  # on the F450: 8-41 % of its 3.68 N hover thrust per rotor
F450_ROTOR_HOVER_N = 1.5 * 9.81 / 4.0  # config/f450.yaml's mass: what MOTOR_BIAS_N is relative to
WIND_MPS = 5.0
GUST_MPS = 4.0
GUST_S = (1.0, 3.0)
GUST_START_FRACTION = (0.1, 0.9)
TURBULENCE_MPS = 0.3
NOISE_SCALE = (0.0, 2.0)
NOISE_REFERENCE = SensorNoise(position_m=0.005, velocity_mps=0.02, attitude_rad=0.003, rate_rad_s=0.002)
LATENCY_PERIODS = (0, 4)
WIND_ACCEL_PER_MPS = 0.25 / 1.5  # the F450's linear drag over its mass (config/f450.yaml), 1/s

PAPER_FAULTS = ("loss", "bias", "oscillation")
MOTOR_FAULTS = ("loss", "bias", "stuck")
PHASE_KEYS = ("pos_err_max_m", "pos_err_rms_m", "att_err_max_rad", "att_err_rms_rad")


@dataclass(frozen=True)
class CampaignSpec:
    """Everything a run depends on. Picklable: it travels to worker processes and Dask workers."""

    scenario: Scenario
    profile: Profile
    plant: str
    seed: int
    controllers: tuple[str, ...]


@dataclass(frozen=True)
class Draw:
    """One run's world: the perturbed scenario and true plant, the latency, and what was drawn (JSON)."""

    scenario: Scenario
    profile: Profile
    summary: dict[str, Any]
    sensor_sigma: tuple[float, ...]
    latency_periods: int
    noise_seed: int

    def sensor(self) -> Sensor:
        """A fresh sensor: every controller flying this draw sees the same noise."""
        return Sensor(self.sensor_sigma, self.latency_periods, np.random.default_rng(self.noise_seed))


class Sensor:
    """What the controller sees: the plant's state plus white noise, ``periods`` attitude periods late.

    The noise is the plant's own model and code (``sim_bridge/white_noise.py``: true state + N(0, sigma)
    per component, per sample), drawn here from the run's generator, so that the run need not ask the
    plant for it. The delay is a ring buffer of measured states, started full of the first one (the
    vehicle was at rest there before time 0).
    """

    __slots__ = ("_buffer", "_i", "_noise")

    def __init__(self, sigma: Sequence[float], periods: int, rng: np.random.Generator) -> None:
        self._noise = WhiteNoise(sigma, rng) if any(sigma) else None
        self._buffer: list[VehicleState] = []
        self._i = periods

    def _noisy(self, state: VehicleState) -> VehicleState:
        return state if self._noise is None else self._noise.added_to(state.as_tuple())

    def __call__(self, state: VehicleState) -> VehicleState:
        state = self._noisy(state)
        if not self._buffer:
            if self._i == 0:
                return state
            self._buffer = [state] * self._i
            self._i = 0
        late = self._buffer[self._i]
        self._buffer[self._i] = state
        self._i = (self._i + 1) % len(self._buffer)
        return late


def _scaled(values: Sequence[float], scales: Sequence[float]) -> tuple[float, ...]:
    return tuple(v * k for v, k in zip(values, scales, strict=True))


def _one_cosine(start_s: float, duration_s: float, peak: float, axis: str) -> Disturbance:
    """``peak/2 (1 - cos(2 pi (t - start) / duration))`` on one axis over the gust's window."""
    f = 1.0 / duration_s
    return Disturbance(start_s=start_s, end_s=start_s + duration_s, axes=(axis,),  # type: ignore[arg-type]
                       signal=Signal(0.5 * peak, 0.5 * peak, f, -0.5 * math.pi - 2.0 * math.pi * f * start_s))


@dataclass(frozen=True)
class _Numbers:
    """One run's random numbers, drawn in a fixed order whatever the plant (so both plants see one wind)."""

    mass: float
    inertia: list[float]
    drag: list[float]
    fault_t: float
    kind: int
    target: int
    magnitude: float  # 0..1 within the fault kind's range
    sign: float
    frequency_hz: float
    wind: float
    wind_dir: float
    gust: float
    gust_dir: float
    gust_s: float
    gust_t: float
    turbulence: float
    noise_scale: float
    latency: int
    noise_seed: int

    @classmethod
    def draw(cls, rng: np.random.Generator, duration_s: float) -> _Numbers:
        return cls(
            mass=float(rng.uniform(*MASS_SCALE)), inertia=rng.uniform(*INERTIA_SCALE, size=3).tolist(),
            drag=np.exp(rng.uniform(math.log(DRAG_SCALE[0]), math.log(DRAG_SCALE[1]), size=6)).tolist(),
            fault_t=float(rng.uniform(*FAULT_TIME_FRACTION)) * duration_s,
            kind=int(rng.integers(3)), target=int(rng.integers(4)), magnitude=float(rng.uniform()),
            sign=float(rng.choice((-1.0, 1.0))), frequency_hz=float(rng.uniform(*PAPER_OSCILLATION_HZ)),
            wind=float(rng.uniform(0.0, WIND_MPS)), wind_dir=float(rng.uniform(0.0, 2.0 * math.pi)),
            gust=float(rng.uniform(0.0, GUST_MPS)), gust_dir=float(rng.uniform(0.0, 2.0 * math.pi)),
            gust_s=float(rng.uniform(*GUST_S)), gust_t=float(rng.uniform(*GUST_START_FRACTION)) * duration_s,
            turbulence=float(rng.uniform(0.0, TURBULENCE_MPS)), noise_scale=float(rng.uniform(*NOISE_SCALE)),
            latency=int(rng.integers(LATENCY_PERIODS[0], LATENCY_PERIODS[1] + 1)),
            noise_seed=int(rng.integers(2**31)))

    def within(self, low_high: tuple[float, float]) -> float:
        return low_high[0] + (low_high[1] - low_high[0]) * self.magnitude

    def horizontal(self, speed: float, direction: float) -> tuple[float, float]:
        return (speed * math.cos(direction), speed * math.sin(direction))

    def sensor_sigma(self) -> tuple[float, ...]:
        n, k = NOISE_REFERENCE, self.noise_scale
        return tuple(v * k for v in (n.position_m, n.velocity_mps, n.attitude_rad, n.rate_rad_s) for _ in range(3))


def _paper_world(spec: CampaignSpec, d: _Numbers, fault: dict[str, Any]) -> tuple[Scenario, Profile]:
    from sim_bridge.paper_plant import paper_params_from_profile

    kind, channel = PAPER_FAULTS[d.kind], ALL_INPUTS[d.target]
    fault.update(kind=kind, target=channel)
    if kind == "loss":
        fault["effectiveness"] = 1.0 - d.within(LOSS)
        actuator = ActuatorFault(start_s=d.fault_t, effectiveness=fault["effectiveness"], inputs=(channel,))
    elif kind == "bias":
        fault["bias"] = d.sign * d.within(PAPER_BIAS)
        actuator = ActuatorFault(start_s=d.fault_t, bias=Signal(offset=fault["bias"]), inputs=(channel,))
    else:
        fault.update(amplitude=d.within(PAPER_BIAS), frequency_hz=d.frequency_hz)
        actuator = ActuatorFault(start_s=d.fault_t, bias=Signal(amplitude=fault["amplitude"],
                                                                frequency_hz=d.frequency_hz), inputs=(channel,))
    a = WIND_ACCEL_PER_MPS
    steady, peak = d.horizontal(d.wind, d.wind_dir), d.horizontal(d.gust, d.gust_dir)
    wind = [Disturbance(start_s=0.0, signal=Signal(offset=a * steady[i]), axes=(axis,))  # type: ignore[arg-type]
            for i, axis in enumerate(("x", "y"))]
    wind += [_one_cosine(d.gust_t, d.gust_s, a * peak[i], axis) for i, axis in enumerate(("x", "y"))]
    base = spec.scenario
    scenario = dataclasses.replace(base, actuator_faults=[actuator], motor_faults=[],
                                   disturbances=[*base.disturbances, *wind], sensor_noise=False, seed=d.noise_seed)
    p = paper_params_from_profile(spec.profile)
    plant = dataclasses.replace(
        p, mass_kg=p.mass_kg * d.mass, inertia_kgm2=_scaled(p.inertia_kgm2, d.inertia),
        drag_translational_ns_m=_scaled(p.drag_translational_ns_m, d.drag[:3]),
        drag_rotational_nms_rad=_scaled(p.drag_rotational_nms_rad, d.drag[3:]))
    return scenario, dataclasses.replace(spec.profile, plant=dataclasses.replace(spec.profile.plant, paper=plant))


def _rotor_scenario(spec: CampaignSpec, d: _Numbers, fault: dict[str, Any], bias_scale: float = 1.0) -> Scenario:
    """The drawn motor fault and wind in plant-neutral terms (a rotor by PX4 number, the air in ENU), for
    any plant with rotors and aerodynamics (F450, rotorpy, a registered one). ``bias_scale`` carries the
    F450's thrust-bias range to another vehicle's hover thrust (``_bias_scale``)."""
    kind, motor = MOTOR_FAULTS[d.kind], d.target + 1
    fault.update(kind=kind, target=f"motor {motor}")
    if kind == "loss":
        fault["effectiveness"] = 1.0 - d.within(LOSS)
    elif kind == "bias":
        fault["bias_n"] = d.sign * d.within(MOTOR_BIAS_N) * bias_scale
    motor_fault = MotorFault(start_s=d.fault_t, motor=motor, kind=kind,  # type: ignore[arg-type]
                             effectiveness=fault.get("effectiveness", 1.0), bias_n=fault.get("bias_n", 0.0))
    base, w = spec.scenario, spec.scenario.wind
    steady, peak = d.horizontal(d.wind, d.wind_dir), d.horizontal(d.gust, d.gust_dir)
    air = dataclasses.replace(
        w, steady_mps=(w.steady_mps[0] + steady[0], w.steady_mps[1] + steady[1], w.steady_mps[2]),
        gusts=[*w.gusts, Gust(start_s=d.gust_t, duration_s=d.gust_s, peak_mps=(peak[0], peak[1], 0.0))],
        turbulence_std_mps=w.turbulence_std_mps + d.turbulence)
    return dataclasses.replace(base, actuator_faults=[], motor_faults=[motor_fault], wind=air,
                               sensor_noise=False, seed=d.noise_seed)


def _f450_world(spec: CampaignSpec, d: _Numbers, fault: dict[str, Any]) -> tuple[Scenario, Profile]:
    scenario = _rotor_scenario(spec, d, fault)
    p = spec.profile.plant.f450
    if p is None:
        raise InputError(f"profile '{spec.profile.name}' has no plant.f450 section; use config/f450.yaml")
    plant = dataclasses.replace(
        p, mass_kg=p.mass_kg * d.mass, inertia_kgm2=_scaled(p.inertia_kgm2, d.inertia),
        drag_linear_ns_m=_scaled(p.drag_linear_ns_m, d.drag[:3]),
        drag_rotational_nms_rad=_scaled(p.drag_rotational_nms_rad, d.drag[3:]))
    return scenario, dataclasses.replace(spec.profile, plant=dataclasses.replace(spec.profile.plant, f450=plant))


def _bias_scale(profile: Profile) -> float:
    """The nominal vehicle's hover thrust per rotor over the F450's: a thrust bias draws the same fraction of
    hover thrust on any vehicle (1.5 N on a 0.5 kg Hummingbird would be 122 % of a rotor's hover thrust)."""
    v = profile.vehicle
    return v.mass_kg * v.gravity_mps2 / 4.0 / F450_ROTOR_HOVER_N


def _rotorpy_world(spec: CampaignSpec, d: _Numbers, fault: dict[str, Any]) -> tuple[Scenario, Profile]:
    """As the F450's; rotorpy's aerodynamic coefficients all take the first drag draw (one scale for them all)."""
    scenario = _rotor_scenario(spec, d, fault, _bias_scale(spec.profile))
    p = spec.profile.plant.rotorpy
    if p is None:
        raise InputError(f"profile '{spec.profile.name}' has no plant.rotorpy section; "
                         "use config/rotorpy_hummingbird.yaml")
    plant = dataclasses.replace(p, mass_scale=p.mass_scale * d.mass, inertia_scale=_scaled(p.inertia_scale, d.inertia),
                                aero_scale=p.aero_scale * d.drag[0])
    return scenario, dataclasses.replace(spec.profile, plant=dataclasses.replace(spec.profile.plant, rotorpy=plant))


def _registered_world(spec: CampaignSpec, d: _Numbers, fault: dict[str, Any]) -> tuple[Scenario, Profile]:
    """A plant registered from outside: the plant-neutral fault and wind, and no model error (its
    parameters are its own business)."""
    return _rotor_scenario(spec, d, fault, _bias_scale(spec.profile)), spec.profile


WORLDS = {"paper": _paper_world, "f450": _f450_world, "rotorpy": _rotorpy_world}


def draw_run(spec: CampaignSpec, index: int) -> Draw:
    """Run ``index``'s world, from ``default_rng([seed, index])`` alone (module docstring)."""
    d = _Numbers.draw(np.random.default_rng([spec.seed, index]), spec.scenario.duration_s)
    fault: dict[str, Any] = {"t_s": d.fault_t}
    world = WORLDS.get(spec.plant, _registered_world)
    scenario, profile = world(spec, d, fault)
    loops = spec.profile.loops
    period_s = steps_per(loops.attitude_hz, loops.physics_dt_s) * loops.physics_dt_s
    summary = {
        "model": {"mass_scale": d.mass, "inertia_scale": d.inertia, "drag_scale": d.drag},
        "fault": fault,
        "wind": {"steady_mps": d.wind, "direction_rad": d.wind_dir, "gust_peak_mps": d.gust,
                 "gust_direction_rad": d.gust_dir, "gust_start_s": d.gust_t, "gust_duration_s": d.gust_s,
                 "turbulence_std_mps": d.turbulence if spec.plant != "paper" else 0.0},
        "sensor_noise_scale": d.noise_scale, "latency_ms": d.latency * period_s * 1000.0, "noise_seed": d.noise_seed,
    }
    return Draw(scenario, profile, summary, d.sensor_sigma(), d.latency, d.noise_seed)


CRASHES = ("non-finite state", f"tilt above {math.degrees(TILT_MAX_RAD):.0f} deg",
           f"below the ground (z < {GROUND_Z_M:g} m)")


def crash_conditions(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For states ``s`` (..., 12), whether each of ``CRASHES`` holds."""
    with np.errstate(invalid="ignore"):
        tilt = np.arccos(np.clip(np.cos(s[..., 6]) * np.cos(s[..., 7]), -1.0, 1.0))
        return ~np.isfinite(s).all(axis=-1), tilt > TILT_MAX_RAD, s[..., 2] < GROUND_Z_M


def maybe_outside(s: np.ndarray, origin: Sequence[float], fence: Geofence) -> np.ndarray:
    """The fence's own comparisons (``geofence_breach``) on states (..., 12): candidates it then words."""
    d = s[..., :3] - np.asarray(origin)
    return ((np.hypot(d[..., 0], d[..., 1]) > fence.radius_m) | (d[..., 2] > fence.max_altitude_m)
            | (d[..., 2] < fence.min_altitude_m))


def verdict(crash: str | None, fence_breach: str | None, max_error: float | None) -> dict[str, Any]:
    return {"success": crash is None and fence_breach is None and max_error is not None and max_error < ERROR_MAX_M,
            "crashed": crash is not None, "crash": crash, "geofence": fence_breach, "max_error_m": max_error}


def judge(record: FlightRecord, scenario: Scenario, fence: Geofence, phases: dict[str, dict[str, Any]]
          ) -> dict[str, Any]:
    """The success criterion of one run (module docstring), with the reason for each failure.

    ``phases`` are the run's per-phase metrics (``metrics.compute``); the fence is checked up to a crash.
    """
    t, s = np.asarray(record.t), np.asarray(record.state, dtype=float).reshape(-1, 12)
    crash, first = None, len(t)
    for reason, bad in zip(CRASHES, crash_conditions(s), strict=True):
        hits = np.flatnonzero(bad[:first])
        if hits.size:
            first, crash = int(hits[0]), f"{reason} at t = {t[hits[0]]:.2f} s"
    fence_breach = None
    for k in np.flatnonzero(maybe_outside(s[:first], scenario.initial.position_m, fence)):
        breach = geofence_breach(fence, VehicleState(*record.state[k]), scenario.initial.position_m)
        if breach is not None:
            fence_breach = f"{breach} at t = {t[k]:.2f} s"
            break
    errors = [ph["pos_err_max_m"] for ph in phases.values()] or [float(metrics.position_error(record).max())]
    finite = [e for e in errors if math.isfinite(e)]  # an empty phase (nan) does not count; non-finite is a crash
    return verdict(crash, fence_breach, max(finite) if finite else None)


@dataclass
class Flight:
    """One controller's flight of one draw: the campaign's result, and for ``--only-run`` what the
    figures and tables need (``None`` after a numerical error)."""

    result: dict[str, Any]
    record: FlightRecord | None = None
    metrics: dict[str, Any] | None = None


def fly_run(spec: CampaignSpec, index: int, controller: str, draw: Draw | None = None, *,
            estimates: bool = False) -> Flight:
    """Fly run ``index`` with ``controller`` (``estimates``: also record the adaptive estimates)."""
    draw = draw or draw_run(spec, index)
    head = {"run": index, "seed": [spec.seed, index], "controller": controller}
    try:
        flown = run_offline(draw.scenario, draw.profile, controller, spec.plant, sensor=draw.sensor(),
                            estimates=estimates)
    except InputError:
        raise
    except (ArithmeticError, ValueError) as exc:  # a diverging run can overflow the controller's arithmetic
        return Flight({**head, **verdict(f"numerical error: {exc}", None, None), "phases": {}, "draw": draw.summary})
    result = metrics.compute(flown.record, draw.scenario, flown.dt_s, flown.wall_s)
    phases = {name: {k: ph[k] for k in PHASE_KEYS} for name, ph in result["phases"].items()}
    judged = judge(flown.record, draw.scenario, spec.profile.safety.geofence, phases)
    return Flight({**head, **judged, "phases": phases, "draw": draw.summary}, flown.record, result)


def run_chunk(spec: CampaignSpec, indices: Sequence[int]) -> list[dict[str, Any]]:
    """Runs ``indices``, every controller on each draw (the unit of work sent to a worker)."""
    out = []
    for index in indices:
        draw = draw_run(spec, index)
        out.extend(fly_run(spec, index, c, draw).result for c in spec.controllers)
    return out


def run_campaign(spec: CampaignSpec, runs: int | Sequence[int], *, executor: str = "local",
                 workers: int | None = None, scheduler: str | None = None,
                 progress: Progress | None = None) -> tuple[list[dict[str, Any]], float]:
    """Fly runs ``0..runs-1`` (or the given indices); returns the results in run, controller order
    and the wall time. ``workers`` defaults to every core (``os.cpu_count()``)."""
    indices = list(range(runs)) if isinstance(runs, int) else list(runs)
    if not indices:
        raise InputError("a campaign needs at least one run")
    workers = workers or os.cpu_count() or 1
    chunks = chunks_of(indices, workers)
    finished = 0

    def done(n: int) -> None:
        nonlocal finished
        finished += n
        if progress is not None:
            progress(finished / len(indices))

    started = time.perf_counter()
    results = map_chunks(run_chunk, spec, chunks, executor, workers, scheduler, done)
    order = {c: i for i, c in enumerate(spec.controllers)}
    results.sort(key=lambda r: (r["run"], order[r["controller"]]))
    return results, time.perf_counter() - started


# --- statistics ------------------------------------------------------------------------------

PERCENTILES = (50, 90, 99)


def _percentiles(values: Sequence[float]) -> dict[str, float | None]:
    """Empirical percentiles (no interpolation) and the worst; ``None`` where the run there crashed."""
    if not values:
        return {**{f"p{q}": None for q in PERCENTILES}, "max": None}
    arr = np.asarray(values, dtype=float)
    out = {f"p{q}": float(np.percentile(arr, q, method="inverted_cdf")) for q in PERCENTILES}
    out["max"] = float(arr.max())
    return {k: v if math.isfinite(v) else None for k, v in out.items()}


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % confidence interval of a success rate (Wilson score: sound at 0 % and 100 % too)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def _error(result: dict[str, Any], value: float | None) -> float:
    """A crashed run's error counts as infinite: it exceeds every bound."""
    return math.inf if result["crashed"] or value is None else value


def summarise(results: Sequence[dict[str, Any]], controllers: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Per controller: success rate (with its 95 % interval), failure counts, error percentiles over
    all runs (a crashed run counting as an infinite error: ``None`` in JSON), overall and per phase."""
    out = {}
    for name in controllers:
        runs = [r for r in results if r["controller"] == name]
        n = len(runs)
        ok = sum(r["success"] for r in runs)
        phase_names = list(dict.fromkeys(p for r in runs for p in r["phases"]))
        out[name] = {
            "runs": n, "success": ok, "success_rate": ok / n if n else None,
            "success_ci95": list(wilson_interval(ok, n)),
            "crashed": sum(r["crashed"] for r in runs),
            "outside_geofence": sum(r["geofence"] is not None for r in runs),
            "error_over_threshold": sum(not r["crashed"] and r["max_error_m"] is not None
                                        and r["max_error_m"] >= ERROR_MAX_M for r in runs),
            "max_error_m": _percentiles([_error(r, r["max_error_m"]) for r in runs]),
            "phases": {p: {k: _percentiles([_error(r, r["phases"].get(p, {}).get(k)) for r in runs])
                           for k in ("pos_err_max_m", "pos_err_rms_m")} for p in phase_names},
        }
    return out


def worst(results: Sequence[dict[str, Any]], controller: str, count: int = 5) -> list[dict[str, Any]]:
    """The ``count`` runs with the largest max error: crashes first, each group by the largest error it
    reached (a crash's error up to the end of the run), ties by run index."""
    runs = [r for r in results if r["controller"] == controller]
    return sorted(runs, key=lambda r: (not r["crashed"], -(r["max_error_m"] if r["max_error_m"] is not None
                                                            else math.inf), r["run"]))[:count]
