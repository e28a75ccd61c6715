"""``rasmc-offboard tune``: a seeded gain search for any controller, profile and set of scenarios.

**The objective** (one, for every controller): ``J = mean over every phase of every scenario of
(RMS + MAX_WEIGHT * max) position error``, in metres, flown offline on the scenario's plant (or
``--plant``). A candidate whose flight diverges (position error above ``DIVERGED_M`` or a non-finite
state) scores infinity. Lower is better.

**The search**: candidate 0 is the profile's own gains, so a search never returns worse than where it
started; candidate ``i >= 1`` draws every parameter log-uniformly from its range with a generator
seeded by ``(seed, i)`` alone. A candidate is therefore the same whatever executor, worker count or
order flies it, and a search of N candidates is the first N of any longer one with the same seed:
``--samples`` is the budget, and giving every controller the same one keeps a comparison fair.
Candidates run on the campaigns' executors (``executors.py``: local cores or a Dask cluster).

**The result** can be written as a profile (``--write``) that names its base profile and records the
command, objective and score that produced it, so every tuned profile can be regenerated.
"""

from __future__ import annotations

import copy
import functools
import math
import os
import re
import shlex
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rasmc_offboard.core import config
from rasmc_offboard.core.config import InputError
from rasmc_offboard.core.controllers.factory import CONTROLLERS
from rasmc_offboard.core.profile import Profile, profile_data, resolve_profile_path
from rasmc_offboard.core.scenario import Scenario, load_scenario
from rasmc_offboard.lab import metrics
from rasmc_offboard.lab.executors import chunks_of, map_chunks
from rasmc_offboard.lab.offline import Progress, run_offline

MAX_WEIGHT = 0.25
DIVERGED_M = 5.0
OBJECTIVE = (f"mean over every phase of every scenario of (RMS + {MAX_WEIGHT} x max) position error [m], "
             f"offline; infinite if a flight diverges (error > {DIVERGED_M} m or non-finite)")
PARAM = re.compile(r"^(?P<key>[a-z_]+(\.[a-z_]+)*)(\[(?P<index>\d(,\d)*)\])?=(?P<low>[^:]+):(?P<high>[^:]+)$")


@dataclass(frozen=True)
class TuneParam:
    """One searched gain: ``key`` under ``controllers.<controller>`` (dotted), optionally some axes only
    (one value for all of them: ``position.c[0,1]`` is x and y together)."""

    key: str
    low: float
    high: float
    index: tuple[int, ...] | None = None

    @property
    def label(self) -> str:
        return self.key if self.index is None else f"{self.key}[{','.join(map(str, self.index))}]"


def parse_param(text: str) -> TuneParam:
    """``position.c=1:4`` (every axis), ``position.c[2]=1:4`` (one axis) or ``position.c[0,1]=1:4`` (x and y
    together): a range ``0 < low <= high``."""
    m = PARAM.match(text.strip())
    if m is None:
        raise InputError(f"--param '{text}': expected KEY=LOW:HIGH or KEY[AXIS]=LOW:HIGH, e.g. position.c=1:4")
    try:
        low, high = float(m["low"]), float(m["high"])
    except ValueError:
        raise InputError(f"--param '{text}': LOW and HIGH must be numbers") from None
    if not (0.0 < low <= high and math.isfinite(high)):
        raise InputError(f"--param '{text}': the range must be positive with LOW <= HIGH (log-uniform search)")
    index = tuple(int(i) for i in m["index"].split(",")) if m["index"] is not None else None
    return TuneParam(m["key"], low, high, index)


@dataclass(frozen=True)
class TuneSpec:
    """Everything a candidate's score depends on (what every worker receives)."""

    controller: str
    profile: str  # a shipped name or a path
    scenarios: tuple[str, ...]
    params: tuple[TuneParam, ...]
    plant: str | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise InputError(f"unknown controller '{self.controller}'; expected one of {', '.join(CONTROLLERS)}")
        if not self.scenarios:
            raise InputError("tune needs at least one --scenario")
        if not self.params:
            raise InputError("tune needs at least one --param KEY=LOW:HIGH to search")
        base = self.gains()
        for p in self.params:
            value = _lookup(base, p.key)
            if value is None:
                raise InputError(f"--param {p.label}: controllers.{self.controller} has no gain '{p.key}' "
                                 f"(its gains: {', '.join(_gain_names(base))})")
            if p.index is not None and not (isinstance(value, list) and max(p.index) < len(value)):
                raise InputError(f"--param {p.label}: '{p.key}' is not a vector with axes {p.label[len(p.key):]}")

    @functools.cached_property
    def data(self) -> dict[str, Any]:
        """The profile's YAML mapping, read once (``base:`` resolved); callers copy before changing it."""
        return profile_data(resolve_profile_path(self.profile))

    def gains(self) -> dict[str, Any]:
        return self.data.get("controllers", {}).get(self.controller, {})


def _lookup(tree: dict[str, Any], key: str) -> Any:
    node: Any = tree
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _gain_names(tree: dict[str, Any], prefix: str = "") -> list[str]:
    out: list[str] = []
    for name, value in tree.items():
        out.extend(_gain_names(value, f"{prefix}{name}.") if isinstance(value, dict) else [f"{prefix}{name}"])
    return out


def candidate_values(spec: TuneSpec, index: int) -> dict[str, float] | None:
    """Candidate ``index``'s draw (``None`` for candidate 0: the profile's own gains)."""
    if index == 0:
        return None
    rng = np.random.default_rng([spec.seed, index])
    return {p.label: float(math.exp(rng.uniform(math.log(p.low), math.log(p.high)))) for p in spec.params}


def candidate_gains(spec: TuneSpec, values: dict[str, float] | None) -> dict[str, Any]:
    """``controllers.<controller>`` of the profile with the candidate's values put in."""
    gains = copy.deepcopy(spec.gains())
    for p in spec.params if values is not None else ():
        parent = _lookup(gains, p.key.rpartition(".")[0]) if "." in p.key else gains
        leaf = p.key.rpartition(".")[2]
        current, value = parent[leaf], values[p.label]  # type: ignore[index]
        if p.index is not None:
            for i in p.index:
                current[i] = value
        elif isinstance(current, list):
            parent[leaf] = [value] * len(current)  # type: ignore[index]
        else:
            parent[leaf] = value  # type: ignore[index]
    return gains


def candidate_profile(spec: TuneSpec, values: dict[str, float] | None) -> Profile:
    data = copy.deepcopy(spec.data)
    data.setdefault("controllers", {})[spec.controller] = candidate_gains(spec, values)
    return config.build(Profile, data, f"{spec.profile} (tune candidate)")


def objective(spec: TuneSpec, profile: Profile, scenarios: Sequence[Scenario]) -> tuple[float, dict[str, Any]]:
    """``J`` (module docstring) and each scenario's phases (max, RMS position error)."""
    terms: list[float] = []
    detail: dict[str, Any] = {}
    for scenario in scenarios:
        result = run_offline(scenario, profile, spec.controller, spec.plant, estimates=False)
        flown = metrics.compute(result.record, scenario, result.dt_s, result.wall_s)
        phases = {name: (ph["pos_err_max_m"], ph["pos_err_rms_m"]) for name, ph in flown["phases"].items()}
        detail[scenario.name] = phases
        state = np.asarray(result.record.state)
        errors = [v for pair in phases.values() for v in pair]
        if not np.isfinite(state).all() or any(v is None or not math.isfinite(v) or v > DIVERGED_M for v in errors):
            return math.inf, detail
        terms.extend(rms + MAX_WEIGHT * peak for peak, rms in phases.values())
    return float(np.mean(terms)), detail


def tune_chunk(spec: TuneSpec, indices: Sequence[int]) -> list[dict[str, Any]]:
    """Score candidates ``indices`` (module-level, so every executor can ship it)."""
    scenarios = [load_scenario(name) for name in spec.scenarios]
    out = []
    for index in indices:
        values = candidate_values(spec, index)
        try:
            score, detail = objective(spec, candidate_profile(spec, values), scenarios)
        except config.ConfigError as exc:  # a drawn gain outside the schema's bounds
            score, detail = math.inf, {"invalid": str(exc)}
        out.append({"candidate": index, "values": values, "objective": score, "scenarios": detail})
    return out


def run_tune(spec: TuneSpec, samples: int, *, executor: str = "local", workers: int | None = None,
             scheduler: str | None = None, progress: Progress | None = None) -> tuple[list[dict[str, Any]], float]:
    """Candidates ``0..samples-1``, best first (ties by candidate number), and the wall time."""
    if samples < 1:
        raise InputError("--samples must be at least 1 (candidate 0 is the profile's own gains)")
    workers = workers or os.cpu_count() or 1
    chunks = chunks_of(list(range(samples)), workers)
    finished = 0

    def done(n: int) -> None:
        nonlocal finished
        finished += n
        if progress is not None:
            progress(finished / samples)

    started = time.perf_counter()
    results = map_chunks(tune_chunk, spec, chunks, executor, workers, scheduler, done)
    results.sort(key=lambda r: (r["objective"], r["candidate"]))
    return results, time.perf_counter() - started


def results_table(results: Sequence[dict[str, Any]], params: Sequence[TuneParam], top: int = 10) -> str:
    labels = [p.label for p in params]
    lines = ["| rank | candidate | objective [m] | " + " | ".join(labels) + " |",
             "|---|---|---|" + "---|" * len(labels)]
    for rank, r in enumerate(results[:top], 1):
        values = ["(profile)"] * len(labels) if r["values"] is None else [f"{r['values'][lab]:.4g}" for lab in labels]
        lines.append(f"| {rank} | {r['candidate']} | {r['objective']:.4f} | " + " | ".join(values) + " |")
    return "\n".join(lines)


def tuned_profile_text(spec: TuneSpec, best: dict[str, Any], start: dict[str, Any], name: str, command: str,
                       samples: int, existing: str | None = None) -> str:
    """A profile on ``base: <profile>`` with the best candidate's gains and a comment line saying how
    they were found. ``existing``: a profile this command wrote before (for another controller, same
    base), whose other controllers and their lines are kept, so one profile can hold every controller's
    search."""
    plant = spec.plant or "each scenario's own"
    mine = (f"# {spec.controller}: {command} | scenarios {', '.join(spec.scenarios)}; plant {plant}; {samples} "
            f"candidates, seed {spec.seed}; best candidate {best['candidate']}, objective {best['objective']:.4f} m "
            f"(the base profile's gains: {start['objective']:.4f} m)")
    lines, body = [], {"base": spec.profile, "name": name, "controllers": {}}
    if existing is not None:
        old = yaml.safe_load(existing) or {}
        if old.get("base") != spec.profile:
            raise InputError(f"--write: the file's profile is based on '{old.get('base')}', not '{spec.profile}'; "
                             "write to another file")
        body["controllers"] = old.get("controllers", {})
        lines = [line for line in existing.splitlines()
                 if line.startswith("# ") and not line.startswith(("# Tuned by", f"# {spec.controller}: "))]
    body["controllers"][spec.controller] = candidate_gains(spec, best["values"])
    header = [f"# Tuned by rasmc-offboard tune. Objective: {OBJECTIVE}.", *lines, mine]
    return "\n".join(header) + "\n" + yaml.safe_dump(body, sort_keys=False, default_flow_style=None)


def write_tuned_profile(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def command_line(argv: Sequence[str]) -> str:
    return "rasmc-offboard " + shlex.join(argv)
