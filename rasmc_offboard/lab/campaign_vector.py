"""The campaign's paper plant + RASMC vectorised across runs: every run one row of NumPy arrays.

Measured by ``rasmc-offboard bench`` (``campaign_1000_vectorised_wall_s``) against the process pool
(``campaign_1000_wall_s``), as issue 6 asks. It flies the same draws (``campaign.draw_run``: model
error, fault, wind, sensor noise from the same generator, latency) through a NumPy transcription of
``sim_bridge/paper_plant.py`` (RK4 of paper Eq. 20 with Eq. 19 faults), ``controllers/rasmc.py``, the
command filter and ``thrust_vector_to_attitude``, and judges with the campaign's own crash and fence
conditions; per-phase errors are accumulated as it goes (no record is kept).

It is not a campaign executor: it covers one plant and one controller of the campaign's two and four;
NumPy's elementwise sin, tanh and hypot are not bitwise the ``math`` module's, so runs that go chaotic
(crashes) end differently and results would depend on the executor, which the campaign promises they do
not; and every change to RASMC or the plant would have to be made twice. ``tests/test_campaign.py``
pins it to the reference on runs that stay flying.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from rasmc_offboard.core.config import InputError
from rasmc_offboard.core.controllers.base import wrap_pi  # its % works elementwise on arrays
from rasmc_offboard.core.controllers.factory import command_filter
from rasmc_offboard.core.safety import geofence_breach
from rasmc_offboard.core.trajectories import make_trajectory
from rasmc_offboard.core.types import VehicleState
from rasmc_offboard.lab.campaign import (
    CRASHES,
    PHASE_KEYS,
    CampaignSpec,
    Draw,
    crash_conditions,
    draw_run,
    maybe_outside,
    verdict,
)
from rasmc_offboard.lab.offline import steps_per
from sim_bridge.perturbations import Perturbations


def _padded(tables: list[np.ndarray], width: int) -> np.ndarray:
    """Per-run event tables padded to one length with rows that never start (start = inf), as
    ``out[field, row]``: one contiguous (N,) array per field and row."""
    rows = max((len(t) for t in tables), default=0)
    out = np.zeros((len(tables), rows, width))
    out[:, :, 0] = math.inf
    for i, t in enumerate(tables):
        out[i, :len(t)] = t
    return np.ascontiguousarray(out.transpose(2, 1, 0))


class _Plant:
    """``PaperPlant`` for N runs. State component-major, ``s[i]`` is component i of every run (N,), so
    that each term of Eq. 20 is one contiguous NumPy operation; ``state`` is the (N, 12) view of it."""

    def __init__(self, draws: Sequence[Draw], dt: float) -> None:
        params = [d.profile.plant.paper for d in draws]
        self.p = np.array([[p.mass_kg, *p.inertia_kgm2, *p.drag_translational_ns_m, *p.drag_rotational_nms_rad,
                            p.gravity_mps2] for p in params if p is not None]).T.copy()
        tables = [Perturbations(d.scenario).as_arrays() for d in draws]
        self.dist = _padded([t[0] for t in tables], 12)
        self.faults = _padded([t[1] for t in tables], 11)
        self.dt = dt
        self.steps = 0
        self.s = np.zeros((12, len(draws)))

    @property
    def state(self) -> np.ndarray:
        return self.s.T

    def _forcing(self, t: float, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Paper Eq. 19 faults on ``u`` (4, N) and the summed d_i (6, N), rows in order as the kernel adds them."""
        d, f = self.dist, self.faults
        active = (d[0] <= t) & (t < d[1])
        value = np.where(active, d[2] + d[3] * np.sin(d[4] * t + d[5]), 0.0)
        accel = np.zeros((6, u.shape[1]))
        for j in range(d.shape[1]):
            accel = accel + d[6:12, j] * value[j]
        applied = u
        for j in range(f.shape[1]):
            active = (f[0, j] <= t) & (t < f[1, j])
            bias = f[3, j] + f[4, j] * np.sin(f[5, j] * t + f[6, j])
            applied = np.where(active & (f[7:11, j] != 0.0), f[2, j] * applied + bias, applied)
        return applied, accel

    def _derivative(self, s: np.ndarray, applied: np.ndarray, accel: np.ndarray) -> np.ndarray:
        p = self.p
        m, ixx, iyy, izz = p[0], p[1], p[2], p[3]
        cph, sph = np.cos(s[6]), np.sin(s[6])
        cth, sth = np.cos(s[7]), np.sin(s[7])
        cps, sps = np.cos(s[8]), np.sin(s[8])
        a = applied[0] / m
        w1, w2, w3 = s[9], s[10], s[11]
        return np.stack([
            s[3], s[4], s[5],
            (cph * sth * cps + sph * sps) * a - p[4] / m * s[3] + accel[0],
            (cph * sth * sps - sph * cps) * a - p[5] / m * s[4] + accel[1],
            cph * cth * a - p[10] - p[6] / m * s[5] + accel[2],
            w1, w2, w3,
            (iyy - izz) / ixx * w2 * w3 + applied[1] / ixx - p[7] / ixx * w1 + accel[3],
            (izz - ixx) / iyy * w1 * w3 + applied[2] / iyy - p[8] / iyy * w2 + accel[4],
            (ixx - iyy) / izz * w1 * w2 + applied[3] / izz - p[9] / izz * w3 + accel[5]])

    def advance(self, u: np.ndarray, steps: int) -> None:
        """RK4 with ``u`` (N, 4) held, as ``kernels.paper_advance``."""
        h, s, u = self.dt, self.s, np.ascontiguousarray(u.T)
        for n in range(steps):
            t = (self.steps + n) * h
            k1 = self._derivative(s, *self._forcing(t, u))
            mid = self._forcing(t + 0.5 * h, u)
            k2 = self._derivative(s + 0.5 * h * k1, *mid)
            k3 = self._derivative(s + 0.5 * h * k2, *mid)
            k4 = self._derivative(s + h * k3, *self._forcing(t + h, u))
            s = s + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self.s = s
        self.steps += steps


class _Axes:
    """Three ``rasmc._AdaptiveAxis`` for N runs: estimates (N, 3)."""

    def __init__(self, g: Any, gain: Sequence[float], scale: Sequence[float], n: int) -> None:
        self.c, self.gain, self.b = np.array(g.c), np.array(gain), np.array(g.b)
        self.gamma, self.lam, self.scale = np.array(g.gamma), np.array(g.lam), np.array(scale)
        self.k_max, self.sigma_max, self.deadzone = np.array(g.drag_max), np.array(g.sigma_max), g.deadzone
        self.k_hat = np.tile(np.minimum(g.drag_initial, g.drag_max), (n, 1))
        self.sigma_hat = np.tile(np.minimum(g.sigma_initial, g.sigma_max), (n, 1))

    def law(self, e: np.ndarray, e_dot: np.ndarray, rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = e_dot + self.c * e
        u = self.c * e_dot + self.gain * s + self.k_hat * self.scale * rate + self.sigma_hat * np.tanh(s / self.b)
        return u, s

    def adapt(self, s: np.ndarray, rate: np.ndarray, dt: float) -> None:
        moving = np.abs(s) > self.deadzone
        k = self.k_hat + dt * self.gamma * self.scale * rate * s
        k = np.where(k < 0.0, 0.0, np.where(k > self.k_max, self.k_max, k))
        sigma = self.sigma_hat + dt * self.lam * np.abs(s)
        sigma = np.where(sigma > self.sigma_max, self.sigma_max, sigma)
        self.k_hat = np.where(moving, k, self.k_hat)
        self.sigma_hat = np.where(moving, sigma, self.sigma_hat)


def _clock(last: float | None, t: float, nominal: float) -> float:
    """``LoopClock.step``."""
    if last is None:
        return nominal
    dt = t - last
    return dt if 0.2 * nominal <= dt <= 5.0 * nominal else nominal


def _clip(x: np.ndarray, low: Any, high: Any) -> np.ndarray:
    """``base.clamp``, elementwise (nan stays nan)."""
    return np.where(x < low, low, np.where(x > high, high, x))


def _thrust_vector_to_attitude(ux: np.ndarray, uy: np.ndarray, uz: np.ndarray, yaw: float, mass: float,
                               lim: Any) -> tuple[np.ndarray, np.ndarray]:
    """``base.thrust_vector_to_attitude`` for N runs: thrust (N,) and roll, pitch, yaw commands (N, 3)."""
    uz = np.where(lim.vertical_accel_min_mps2 > uz, lim.vertical_accel_min_mps2, uz)
    horizontal = np.hypot(ux, uy)
    horizontal_max = uz * math.tan(lim.tilt_max_rad)
    over = horizontal > horizontal_max
    scale = np.where(over, horizontal_max / np.where(over, horizontal, 1.0), 1.0)
    ux, uy = np.where(over, ux * scale, ux), np.where(over, uy * scale, uy)
    norm = np.sqrt(ux * ux + uy * uy + uz * uz)
    s_psi, c_psi = math.sin(yaw), math.cos(yaw)
    roll = np.arcsin(_clip((ux * s_psi - uy * c_psi) / norm, -1.0, 1.0))
    pitch = np.arctan2(ux * c_psi + uy * s_psi, uz)
    thrust = _clip(mass * norm, lim.thrust_min_n, lim.thrust_max_n)
    return thrust, np.column_stack([roll, pitch, np.full_like(roll, yaw)])


class _Judge:
    """Per-phase errors and the campaign's verdict, accumulated sample by sample (``campaign.judge``)."""

    def __init__(self, spec: CampaignSpec, n: int) -> None:
        self.phases = [(p.name, p.start_s, p.end_s) for p in spec.scenario.phases]
        self.sums = {name: {key: np.full(n, -np.inf) if key.endswith("max") else np.zeros(n)
                            for key in ("pos_max", "pos_sq", "att_max", "att_sq")} for name, _, _ in self.phases}
        self.counts = dict.fromkeys(self.sums, 0)
        self.overall = np.full(n, -np.inf)
        self.crash: list[str | None] = [None] * n
        self.fence: list[str | None] = [None] * n
        self.flying = np.ones(n, dtype=bool)
        self.geofence, self.origin = spec.profile.safety.geofence, spec.scenario.initial.position_m

    def sample(self, t: float, truth: np.ndarray, ref: Any, cmd: np.ndarray) -> None:
        e_pos = np.linalg.norm(np.array([ref.x, ref.y, ref.z]) - truth[:, 0:3], axis=1)
        diff = cmd - truth[:, 6:9]
        diff[:, 2] = wrap_pi(diff[:, 2])
        e_att = np.abs(diff).max(axis=1)
        self.overall = np.maximum(self.overall, e_pos)
        for name, start, end in self.phases:
            if start <= t < end:
                acc = self.sums[name]
                acc["pos_max"] = np.maximum(acc["pos_max"], e_pos)
                acc["pos_sq"] = acc["pos_sq"] + e_pos * e_pos
                acc["att_max"] = np.maximum(acc["att_max"], e_att)
                acc["att_sq"] = acc["att_sq"] + e_att * e_att
                self.counts[name] += 1
        for reason, bad in zip(CRASHES, crash_conditions(truth), strict=True):
            for i in np.flatnonzero(self.flying & bad):
                self.crash[i] = f"{reason} at t = {t:.2f} s"
                self.flying[i] = False
        for i in np.flatnonzero(self.flying & maybe_outside(truth, self.origin, self.geofence)):
            if self.fence[i] is None:
                breach = geofence_breach(self.geofence, VehicleState(*truth[i].tolist()), self.origin)
                if breach is not None:
                    self.fence[i] = f"{breach} at t = {t:.2f} s"

    def result(self, spec: CampaignSpec, index: int, i: int, draw: Draw) -> dict[str, Any]:
        phases = {}
        for name, acc in self.sums.items():
            count = self.counts[name]
            values = ((acc["pos_max"][i], math.sqrt(acc["pos_sq"][i] / count), acc["att_max"][i],
                       math.sqrt(acc["att_sq"][i] / count)) if count else (math.nan,) * 4)
            phases[name] = {k: float(v) for k, v in zip(PHASE_KEYS, values, strict=True)}
        errors = [ph["pos_err_max_m"] for ph in phases.values()] or [float(self.overall[i])]
        finite = [e for e in errors if math.isfinite(e)]
        return {"run": index, "seed": [spec.seed, index], "controller": "rasmc",
                **verdict(self.crash[i], self.fence[i], max(finite) if finite else None),
                "phases": phases, "draw": draw.summary}


def run_vectorised(spec: CampaignSpec, indices: Sequence[int]) -> list[dict[str, Any]]:
    """The campaign results of runs ``indices`` (paper plant, RASMC), as ``campaign.run_campaign`` gives."""
    if spec.plant != "paper" or spec.controllers != ("rasmc",):
        raise InputError("the vectorised variant flies RASMC on the paper plant only")
    draws = [draw_run(spec, i) for i in indices]
    n, profile, scenario = len(draws), spec.profile, spec.scenario
    v, lim, loops, gains = profile.vehicle, profile.limits, profile.loops, profile.controllers.rasmc
    dt = loops.physics_dt_s
    att_steps = steps_per(loops.attitude_hz, dt)
    pos_every = max(1, steps_per(loops.position_hz, dt) // att_steps)
    total = round(scenario.duration_s / (att_steps * dt))
    trajectory = make_trajectory(scenario.trajectory)
    plant = _Plant(draws, dt)
    plant.state[:, 0:3] = scenario.initial.position_m
    plant.state[:, 8] = scenario.initial.yaw_rad
    judge = _Judge(spec, n)

    pos = _Axes(gains.position, gains.position.h, [1.0 / v.mass_kg] * 3, n)
    att = _Axes(gains.attitude, gains.attitude.a, [1.0 / i for i in v.inertia_kgm2], n)
    ixx, iyy, izz = v.inertia_kgm2
    cr, cp, cy = (iyy - izz) / ixx, (izz - ixx) / iyy, (ixx - iyy) / izz
    inertia, torque_max = np.array(v.inertia_kgm2), np.array(lim.torque_max_nm)
    cf = command_filter(profile)  # its exact discretisation, read rather than derived again
    (a00, a01), (a10, a11) = cf._a
    b0, b1 = cf._b
    inv_dt = 1.0 / cf._dt

    sigma = np.array([d.sensor_sigma for d in draws])[:, None, :]
    rngs = [np.random.default_rng(d.noise_seed) for d in draws]
    latency = np.array([d.latency_periods for d in draws])
    depth = int(latency.max()) + 1
    history = np.zeros((depth, n, 12))
    rows = np.arange(n)
    block = 256  # noise rows drawn per run at a time: the same stream as campaign.Sensor's blocks

    fx = fv = first = noise = thrust = cmd = None
    pos_last: float | None = None
    att_last: float | None = None
    with np.errstate(all="ignore"):
        for k in range(total + 1):
            t = plant.steps * dt
            truth = plant.state
            if k % block == 0:
                noise = np.stack([r.standard_normal((block, 12)) for r in rngs]) * sigma
            measured = truth + noise[:, k % block]
            first = measured if first is None else first
            history[k % depth] = measured
            seen = np.where((k >= latency)[:, None], history[(k - latency) % depth, rows], first)
            ref = trajectory(t)
            if cmd is None or k % pos_every == 0:
                dtp = _clock(pos_last, t, 1.0 / loops.position_hz)
                pos_last = t
                vel = seen[:, 3:6]
                law, s_pos = pos.law(np.array([ref.x, ref.y, ref.z]) - seen[:, 0:3],
                                     np.array([ref.vx, ref.vy, ref.vz]) - vel, vel)
                thrust, cmd = _thrust_vector_to_attitude(ref.ax + law[:, 0], ref.ay + law[:, 1],
                                                         v.gravity_mps2 + ref.az + law[:, 2], ref.psi, v.mass_kg, lim)
                pos.adapt(s_pos, vel, dtp)
            dta = _clock(att_last, t, 1.0 / loops.attitude_hz)
            att_last = t
            if fx is None or fv is None:
                fx, fv = seen[:, 6:9].copy(), np.zeros((n, 3))
            u = cmd.copy()
            u[:, 2] = fx[:, 2] + wrap_pi(cmd[:, 2] - fx[:, 2])
            v_next = a10 * fx + a11 * fv + b1 * u
            angle, rate, accel = fx, fv, (v_next - fv) * inv_dt
            fx, fv = a00 * fx + a01 * fv + b0 * u, v_next
            e = angle - seen[:, 6:9]
            e[:, 2] = wrap_pi(angle[:, 2] - seen[:, 8])
            w = seen[:, 9:12]
            law, s_att = att.law(e, rate - w, w)
            coupled = np.column_stack([cr * w[:, 1] * w[:, 2], cp * w[:, 0] * w[:, 2], cy * w[:, 0] * w[:, 1]])
            torques = _clip(inertia * (accel + law - coupled), -torque_max, torque_max)
            att.adapt(s_att, w, dta)
            judge.sample(t, truth, ref, cmd)
            if k == total:
                break
            plant.advance(np.column_stack([thrust, torques]), att_steps)
    return [judge.result(spec, index, i, draws[i]) for i, index in enumerate(indices)]
