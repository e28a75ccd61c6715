"""``rasmc-offboard bench``: speed figures, measured here and printed (a benchmark, not a test).

- ``controller_step_us``: one full position + attitude step per controller, median over many
  steps of a flight (states and references change every call, as in flight).
- ``plant_step_us``: one physics step per plant (RK4 at the profile's step), median of batches.
- ``offline_rtf``: paper_helix with RASMC at 1 kHz physics, simulated seconds per wall second.
- ``sitl_lockstep_rtf``: paper_helix flown by ``rasmc-offboard sitl`` (bridge subprocess in lockstep,
  the node over MAVLink, profile paper_tuned), run as a process of its own as a user runs it: the
  simulated seconds the bridge advanced (takeoff, scenario, landing; its status JSON) over the wall time
  of the whole command, from starting it to its exit (``whole_s``: Python's start-up and imports
  included; no figures, which only ``--out`` asks for). ``details`` also has ``run_sitl``'s own
  ``wall_s`` (bridge start to the report read back) and ``rtf_run_sitl`` on it, which the bench
  reported as this figure before 2026-12-21. The median of three flights (``--quick``: one; the slowest and
  fastest are printed beside it, ``rtf_min`` and ``rtf_max``), each in
  ``details``: node and bridge start side by side and fly on one core (``sitl.one_core``), and one
  flight on this VM varies by a quarter. Measured in the same invocation as ``offline_rtf``, so the two can be compared.
- ``sitl_lockstep_rtf_f450``: the same for motor_loss_30 on the F450 plant (profile f450).
- ``latency_ms``: p50/p99 of the node's telemetry-in to setpoint-out time (``link.latency_ms``) in a
  realtime SITL flight of paper_helix, flown by FT-RASMC (``realtime_latency_ms``).
- ``campaign_1000_wall_s``: ``rasmc-offboard campaign --scenario paper_helix --config paper_tuned
  --runs 1000 --seed 0`` (RASMC, every core), wall time. ``campaign_1000_vectorised_wall_s``: the same
  1000 draws of paper plant + RASMC vectorised across runs in NumPy (``campaign_vector.py``), one
  process. ``--quick`` flies 200 runs each way and leaves both ``null`` (``details`` has the 200-run
  walls): the vectorised cost is not proportional to the runs, so scaling it up would mislead.
- ``backends``: prototype_circle on the F450 bridge in real time, FT-RASMC, attitude setpoints, flown
  once with each ``--backend`` (pymavlink, then mavsdk). Per backend: the bridge's wire response time
  (newest ATTITUDE out to each new SET_ATTITUDE_TARGET in, ``sim_bridge/response_time.py``), the
  node's own latency (``link.latency_ms``: for MAVSDK from the message reaching the node, after
  MAVSDK's threads) and the tracking phase's max/RMS error.
- ``node_peak_rss_mb``: peak resident memory (``ru_maxrss`` of the child, MiB) of ``rasmc-offboard fly
  --auto`` run as a subprocess (its ``VmHWM``) through a 60 s realtime flight (a 1 m circle; ``--quick``: 15 s).
- ``bridge``: ``sim_bridge.bench.bridge_bench()`` (bridge cost per physics step, telemetry jitter,
  the reference client's lockstep speed).

The SITL parts use instances ``instance_base`` .. ``instance_base + 8`` (default 290, clear of the
tests' instances; ``check_instance_base`` refuses a base whose ports are in use). ``--skip`` takes any of
``SECTIONS``. ``goals_table`` prints each figure beside its goal.
"""

from __future__ import annotations

import json
import math
import os
import platform
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from rasmc_offboard.core.controllers.factory import CONTROLLERS, make_controller
from rasmc_offboard.core.profile import load_profile, resolve_profile_path
from rasmc_offboard.core.types import ControlInput, Reference, VehicleState

SECTIONS = ("controller", "plant", "offline", "sitl", "latency", "backends", "campaign", "vectorised", "memory",
            "bridge")
SITL_PROFILE = "paper_tuned"
# Instance N binds 14580+N and 18570+N and sends to 14540+N, so N and N+40 share a port. 290..298
# (and their partners 250..258, 330..338) are clear of every instance the tests use.
DEFAULT_INSTANCE_BASE = 290
# base: lockstep paper_helix, +1 lockstep F450, +2 latency, +3 memory, +4..+6 the bridge's own bench,
# +7 and +8 the two backends
INSTANCES_USED = 9
MAX_INSTANCE = 400  # the bridge's --instance range
API_PORT_BASE = 14540

# (figure, key path into the results, "<=" or ">=", goal, unit): the goals of issues 1 and 12.
GOALS: tuple[tuple[str, tuple[str, ...], str, float, str], ...] = (
    ("RASMC position + attitude step", ("controller_step_us", "rasmc"), "<=", 20.0, "us"),
    ("offline paper_helix (RASMC, 1 kHz physics)", ("offline_rtf",), ">=", 100.0, "x real time"),
    ("lockstep sitl paper_helix, whole command", ("sitl_lockstep_rtf",), ">=", 10.0, "x real time"),
    ("lockstep sitl motor_loss_30 (F450), whole command", ("sitl_lockstep_rtf_f450",), ">=", 15.0, "x real time"),
    ("realtime latency p99 (telemetry in to setpoint out)", ("latency_ms", "p99"), "<=", 2.0, "ms"),
    ("campaign, 1000 runs", ("campaign_1000_wall_s",), "<=", 120.0, "s"),
)
# Figures without a goal, shown beside the others.
FIGURES: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("paper plant step", ("plant_step_us", "paper"), "us"),
    ("F450 plant step", ("plant_step_us", "f450"), "us"),
    ("vectorised campaign, 1000 runs", ("campaign_1000_vectorised_wall_s",), "s"),
    ("node peak RSS", ("node_peak_rss_mb",), "MiB"),
    ("realtime wire response p50, pymavlink", ("backends", "pymavlink", "wire_ms", "p50"), "ms"),
    ("realtime wire response p99, pymavlink", ("backends", "pymavlink", "wire_ms", "p99"), "ms"),
    ("realtime wire response p50, mavsdk", ("backends", "mavsdk", "wire_ms", "p50"), "ms"),
    ("realtime wire response p99, mavsdk", ("backends", "mavsdk", "wire_ms", "p99"), "ms"),
    ("lockstep sitl paper_helix, slowest of the flights", ("details", "sitl_lockstep", "rtf_min"), "x real time"),
    ("lockstep sitl paper_helix, fastest of the flights", ("details", "sitl_lockstep", "rtf_max"), "x real time"),
    ("lockstep sitl motor_loss_30 (F450), slowest of the flights", ("details", "sitl_lockstep_f450", "rtf_min"),
     "x real time"),
    ("lockstep sitl motor_loss_30 (F450), fastest of the flights", ("details", "sitl_lockstep_f450", "rtf_max"),
     "x real time"),
    ("bridge cost per physics step", ("bridge", "step_cost_us"), "us"),
    ("bridge lockstep paper_helix, 50 Hz reference client", ("bridge", "lockstep_paper_helix", "rtf"),
     "x real time"),
)


def check_instance_base(base: int) -> None:
    """The bench's instances must exist, and their ports must be free now: a second bench, a test run or
    a bridge on one of them would cross its flights with ours (N and N+40 share a port)."""
    from rasmc_offboard.core.config import InputError

    last = base + INSTANCES_USED - 1
    if base < 0 or last > MAX_INSTANCE:
        raise InputError(f"--instance-base {base}: expected 0..{MAX_INSTANCE - INSTANCES_USED + 1} "
                         f"(the bench uses instances N..N+{INSTANCES_USED - 1})")
    from sim_bridge.bridge import api_ports, gcs_ports

    for instance in range(base, last + 1):
        for port in (*api_ports(instance), gcs_ports(instance)[0]):
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
                try:
                    probe.bind(("127.0.0.1", port))
                except OSError:
                    raise InputError(f"instance {instance}: UDP port 127.0.0.1:{port} is in use (another bench, "
                                     f"a test run or a bridge?); choose another --instance-base") from None


def _lookup(results: dict[str, Any], path: tuple[str, ...]) -> float | None:
    value: Any = results
    for key in path:
        if not isinstance(value, dict) or value.get(key) is None:
            return None
        value = value[key]
    return float(value)


def goals(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Each goal with what was measured and whether it passed (``None``: not measured in this run)."""
    out = []
    for label, path, op, goal, unit in GOALS:
        measured = _lookup(results, path)
        passed = None if measured is None else (measured <= goal if op == "<=" else measured >= goal)
        out.append({"figure": ".".join(path), "label": label, "goal": f"{op} {goal:g} {unit}",
                    "measured": measured, "pass": passed})
    return out


def goals_table(results: dict[str, Any]) -> str:
    """A Markdown table: figure, goal, measured, pass/miss; then the figures that have no goal."""
    rows = ["| figure | goal | measured | |", "|---|---|---|---|"]
    for g, (_, _, _, _, unit) in zip(goals(results), GOALS, strict=True):
        measured = "skipped" if g["measured"] is None else f"{g['measured']:.3g} {unit}"
        verdict = {True: "pass", False: "**miss**", None: ""}[g["pass"]]
        rows.append(f"| {g['label']} (`{g['figure']}`) | {g['goal']} | {measured} | {verdict} |")
    for label, path, unit in FIGURES:
        value = _lookup(results, path)
        if value is not None:
            rows.append(f"| {label} (`{'.'.join(path)}`) | | {value:.3g} {unit} | |")
    if "kernels" in results.get("machine", {}):
        rows += ["", f"The plants' kernels: {results['machine']['kernels']} (sim_bridge/compiled.py)."]
    return "\n".join(rows)


def _states(n: int) -> list[tuple[VehicleState, Reference]]:
    """A deterministic sweep of states and references around a hover (no RNG needed)."""
    out = []
    for i in range(n):
        a = 0.01 * i
        out.append((VehicleState(math.sin(a), math.cos(a), 2.0 + 0.1 * math.sin(3 * a), 0.3 * math.cos(a), 0.2,
                                 0.1 * math.sin(a), 0.05 * math.sin(2 * a), -0.04 * math.cos(a), 0.5,
                                 0.1 * math.cos(a), 0.1 * math.sin(a), 0.02),
                    Reference(3 * math.cos(a), 3 * math.sin(a), 2.0 + 0.5 * a, -3 * math.sin(a), 3 * math.cos(a),
                              0.5, -3 * math.cos(a), -3 * math.sin(a), 0.0, 0.5)))
    return out


def controller_step_us(name: str, profile_name: str = "paper", steps: int = 4000, repeats: int = 5) -> float:
    profile = load_profile(profile_name)
    ctrl = make_controller(name, profile)
    samples = _states(steps)
    dt = 1.0 / profile.loops.attitude_hz
    medians = []
    for _ in range(repeats):
        ctrl.reset()
        started = time.perf_counter_ns()
        for k, (state, ref) in enumerate(samples):
            t = k * dt
            target = ctrl.position.update(t, state, ref)
            ctrl.attitude.update(t, state, target)
        medians.append((time.perf_counter_ns() - started) / steps / 1000.0)
    return statistics.median(medians)


def plant_step_us(kind: str, steps: int = 5000, repeats: int = 5) -> float | None:
    from rasmc_offboard.core.scenario import load_scenario
    from sim_bridge.plant import PlantConfigError, make_plant

    profile_name = "paper" if kind == "paper" else "f450"
    try:
        profile = load_profile(profile_name)
        plant = make_plant(kind, profile, load_scenario("paper_helix"))
    except (PlantConfigError, FileNotFoundError):
        return None
    weight = profile.vehicle.mass_kg * profile.vehicle.gravity_mps2
    u = ControlInput(weight, 0.001, -0.001, 0.0)
    results = []
    for _ in range(repeats):
        plant.reset((0.0, 0.0, 2.0), 0.0)
        started = time.perf_counter_ns()
        for _ in range(steps // 5):
            plant.advance(u, 5)
        results.append((time.perf_counter_ns() - started) / steps / 1000.0)
    return statistics.median(results)


def offline_rtf(repeats: int = 3) -> float:
    from rasmc_offboard.core.scenario import load_scenario
    from rasmc_offboard.lab.offline import run_offline

    scenario = load_scenario("paper_helix")
    profile = load_profile("paper_tuned")
    walls = [run_offline(scenario, profile, "rasmc", "paper").wall_s for _ in range(repeats)]
    return scenario.duration_s / statistics.median(walls)


def _sitl(realtime: bool, instance: int, out_dir: Path, scenario: str = "paper_helix",
          config: str = SITL_PROFILE, **more: Any) -> dict[str, Any]:
    from rasmc_offboard.lab.sitl import SitlOptions, run_sitl

    result, code = run_sitl(SitlOptions(scenario=scenario, config=config, instance=instance,
                                        realtime=realtime, out_dir=out_dir, **more))
    if code != 0:
        raise RuntimeError(f"the SITL flight failed (exit {code}): {result['outcome']}")
    return result


def sitl_command(instance: int, scenario: str, config: str, plant: str) -> dict[str, Any]:
    """One ``rasmc-offboard sitl`` run as a user runs it, a process of its own: its result JSON and
    ``whole_s``, from starting the process to its exit (Python's start-up and imports, the bridge, the
    flight, the report; no figures, which only ``--out`` asks for). Logs go to a temporary directory."""
    with tempfile.TemporaryDirectory() as tmp:
        result_path = Path(tmp) / "result.json"
        started = time.monotonic()
        done = subprocess.run([sys.executable, "-m", "rasmc_offboard.cli", "sitl", "--scenario", scenario,
                               "--plant", plant, "--config", config, "--instance", str(instance), "-q",
                               "--json", str(result_path)], cwd=tmp, capture_output=True, text=True, check=False)
        whole = time.monotonic() - started
        if done.returncode != 0 or not result_path.exists():
            raise RuntimeError(f"the SITL flight failed (exit {done.returncode}): {done.stderr.strip()[-500:]}")
        result = json.loads(result_path.read_text())
    return {**result, "whole_s": whole}


def sitl_lockstep(instance: int = DEFAULT_INSTANCE_BASE, scenario: str = "paper_helix",
                  config: str = SITL_PROFILE, plant: str = "paper", flights: int = 3) -> dict[str, Any]:
    """Simulated seconds of the whole lockstep ``sitl`` command over its wall time (module docstring):
    the median of ``flights`` flights, each of which is listed (one flight on this VM varied 4.1-5.7 s,
    ``scripts/sitl_timeline.py``), with ``run_sitl``'s part of it (``wall_s``, ``rtf_run_sitl``)."""
    each = []
    for _ in range(flights):
        result = sitl_command(instance, scenario, config, plant)
        sim_s = result["bridge"]["sim_time_s"]
        each.append({"rtf": sim_s / result["whole_s"], "sim_s": sim_s, "whole_s": result["whole_s"],
                     "wall_s": result["wall_s"], "rtf_run_sitl": sim_s / result["wall_s"], "cpu": result["cpu"],
                     "lockstep_timeouts": result["bridge"]["lockstep"]["timeouts"]})
    ranked = sorted(each, key=lambda f: f["rtf"])
    return {**ranked[len(each) // 2], "scenario": scenario, "flights": each,
            "rtf_min": ranked[0]["rtf"], "rtf_max": ranked[-1]["rtf"]}


def realtime_latency_ms(instance: int = DEFAULT_INSTANCE_BASE + 2) -> dict[str, float]:
    """The node's telemetry-to-setpoint latency in a realtime SITL flight of paper_helix, flown by FT-RASMC:
    the paper's RASMC under ``paper_tuned``'s torque limit is marginal against real-time jitter (1 of 3
    realtime flights tipped over 3 s in, on 2 cores; lockstep, the other flights here, is exact)."""
    with tempfile.TemporaryDirectory() as tmp:
        result = _sitl(True, instance, Path(tmp), controller="ftrasmc")
    latency = result["link"]["latency_ms"]
    return {"p50": latency["p50"], "p99": latency["p99"], "max": latency["max"],
            "setpoints": result["link"]["setpoints_sent"]}


def backend_latency(backend: str, instance: int) -> dict[str, Any]:
    """One realtime F450 circle through ``backend``: wire and node latency, and the tracking error."""
    with tempfile.TemporaryDirectory() as tmp:
        result = _sitl(True, instance, Path(tmp), "prototype_circle", "f450", plant="f450", controller="ftrasmc",
                       setpoint="attitude", backend=backend)
    tracking = result["phases"]["tracking"]
    return {"wire_ms": result["bridge"]["setpoint_response_ms"], "node_ms": result["link"]["latency_ms"],
            "tracking_max_m": tracking["pos_err_max_m"], "tracking_rms_m": tracking["pos_err_rms_m"],
            "setpoints_sent": result["link"]["setpoints_sent"],
            "setpoints_seen_by_bridge": result["bridge"]["setpoints"]}


def campaign_wall_s(runs: int = 1000, workers: int | None = None) -> float:
    """Wall time of a ``runs``-run RASMC campaign of paper_helix (profile paper_tuned, seed 0)."""
    from rasmc_offboard.lab.campaign import CampaignSpec, run_campaign
    from rasmc_offboard.lab.experiment import prepare

    exp = prepare("paper_helix", "paper", SITL_PROFILE)
    return run_campaign(CampaignSpec(exp.scenario, exp.profile, "paper", 0, ("rasmc",)), runs, workers=workers)[1]


def vectorised_campaign_wall_s(runs: int = 1000) -> float:
    """Wall time of the same draws flown by the NumPy-vectorised paper plant + RASMC (one process)."""
    from rasmc_offboard.lab.campaign import CampaignSpec
    from rasmc_offboard.lab.campaign_vector import run_vectorised
    from rasmc_offboard.lab.experiment import prepare

    exp = prepare("paper_helix", "paper", SITL_PROFILE)
    started = time.perf_counter()
    run_vectorised(CampaignSpec(exp.scenario, exp.profile, "paper", 0, ("rasmc",)), range(runs))
    return time.perf_counter() - started


def _circle_scenario(path: Path, duration_s: float) -> Path:
    """A 1 m circle at 2 m on the paper plant, ``duration_s`` long (paper_helix would climb out of the fence)."""
    path.write_text(yaml.safe_dump({
        "name": "bench_circle", "plant": "paper", "duration_s": duration_s,
        "trajectory": {"kind": "circle", "center_m": [0.0, 0.0, 2.0], "radius_m": 1.0, "omega_rad_s": 0.5},
        "initial": {"position_m": [1.0, 0.0, 0.0]}}))
    return path


def _vm_hwm_kib(pid: int) -> int | None:
    """The process's peak resident set (``VmHWM``), kB; ``None`` once it has exited."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        pass
    return None


def node_peak_rss(duration_s: float = 60.0, instance: int = DEFAULT_INSTANCE_BASE + 3) -> dict[str, Any]:
    """Peak RSS of the node (``rasmc-offboard fly --auto`` as a subprocess) through a realtime flight.

    ``VmHWM`` of the node's own process, sampled every 0.1 s until it exits (it only grows). Not the
    child's ``ru_maxrss``: Linux carries the parent's high-water mark across fork and exec into it.
    """
    from sim_bridge.launcher import BridgeProcess

    with tempfile.TemporaryDirectory() as tmp:
        scenario = str(_circle_scenario(Path(tmp) / "circle.yaml", duration_s))
        config = str(resolve_profile_path(SITL_PROFILE))
        with BridgeProcess(["--instance", str(instance), "--realtime", "--no-gcs", "--scenario", scenario,
                            "--config", config]), open(Path(tmp) / "node.out", "wb") as out, \
                open(Path(tmp) / "node.err", "wb") as err:
            started = time.monotonic()
            node = subprocess.Popen([sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect",
                                     f"udpin://127.0.0.1:{API_PORT_BASE + instance}", "--config", config,
                                     "--scenario", scenario, "--auto", "--log-dir", str(Path(tmp) / "logs")],
                                    stdout=out, stderr=err)
            peak_kib = 0
            while node.poll() is None:
                peak_kib = max(peak_kib, _vm_hwm_kib(node.pid) or 0)
                time.sleep(0.1)
            wall = time.monotonic() - started
        if node.returncode != 0:
            raise RuntimeError(f"the node exited {node.returncode}: {(Path(tmp) / 'node.err').read_text()[-2000:]}")
        summary = json.loads((Path(tmp) / "node.out").read_text())
    return {"peak_rss_mb": peak_kib / 1024.0, "flight_s": duration_s, "wall_s": wall,
            "outcome": summary["outcome"]["reason"], "latency_ms": summary["link"]["latency_ms"]}


def _kernels() -> str:
    """How the plants' kernels run here: built ahead of time by ``make`` or jitted by Numba at each start
    (``sim_bridge/compiled.py``); the SITL figures depend on it by about 0.25-0.5 s a flight."""
    from sim_bridge.compiled import is_ahead_of_time

    return "ahead of time" if all(map(is_ahead_of_time, ("paper_advance", "f450_advance"))) else "numba jit"


def _available_controllers() -> list[str]:
    profile = load_profile("paper")
    names = []
    for name in CONTROLLERS:
        try:
            make_controller(name, profile)
        except ValueError:
            continue
        names.append(name)
    return names


def run_benchmarks(quick: bool = False, skip: tuple[str, ...] = (),
                   log: Callable[[str], None] = lambda line: None,
                   instance_base: int = DEFAULT_INSTANCE_BASE) -> dict[str, Any]:
    """Every section not in ``skip`` (``SECTIONS``); a skipped figure is ``None``. ``log`` hears each start.
    SITL instances ``instance_base`` .. ``instance_base + INSTANCES_USED - 1``."""
    check_instance_base(instance_base)
    unknown = sorted(set(skip) - set(SECTIONS))
    if unknown:
        from rasmc_offboard.core.config import InputError

        raise InputError(f"--skip: unknown section(s) {', '.join(unknown)}; expected some of {', '.join(SECTIONS)}")
    repeats = 2 if quick else 5
    runs = 200 if quick else 1000
    details: dict[str, Any] = {}
    results: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "processor": platform.machine(), "cpus": os.cpu_count(),
                    "kernels": _kernels()},
        "quick": quick, "skipped": list(skip), "instance_base": instance_base,
    }

    def section(name: str, key: str, measure: Callable[[], Any]) -> None:
        if name in skip:
            results[key] = None
            return
        log(f"bench: {name} ...")
        results[key] = measure()

    section("controller", "controller_step_us",
            lambda: {name: controller_step_us(name, repeats=repeats) for name in _available_controllers()})
    section("plant", "plant_step_us",
            lambda: {kind: plant_step_us(kind, repeats=repeats) for kind in ("paper", "f450")})
    section("offline", "offline_rtf", lambda: offline_rtf(repeats=1 if quick else 3))

    def lockstep() -> float:
        details["sitl_lockstep"] = sitl_lockstep(instance_base, flights=1 if quick else 3)
        return details["sitl_lockstep"]["rtf"]

    def lockstep_f450() -> float:
        details["sitl_lockstep_f450"] = sitl_lockstep(instance_base + 1, "motor_loss_30", "f450", "f450",
                                                      flights=1 if quick else 3)
        return details["sitl_lockstep_f450"]["rtf"]

    def latency() -> dict[str, float]:
        details["latency"] = realtime_latency_ms(instance_base + 2)
        return {k: details["latency"][k] for k in ("p50", "p99")}

    def campaign() -> float | None:
        wall = campaign_wall_s(runs)
        details["campaign"] = {"runs": runs, "wall_s": wall, "workers": os.cpu_count()}
        return wall if runs == 1000 else None

    def vectorised() -> float | None:
        wall = vectorised_campaign_wall_s(runs)
        details["vectorised"] = {"runs": runs, "wall_s": wall, "workers": 1}
        return wall if runs == 1000 else None

    def memory() -> float:
        details["memory"] = node_peak_rss(15.0 if quick else 60.0, instance_base + 3)
        return details["memory"]["peak_rss_mb"]

    section("sitl", "sitl_lockstep_rtf", lockstep)
    section("sitl", "sitl_lockstep_rtf_f450", lockstep_f450)
    section("latency", "latency_ms", latency)
    section("backends", "backends", lambda: {backend: backend_latency(backend, instance_base + 7 + i)
                                             for i, backend in enumerate(("pymavlink", "mavsdk"))})
    section("campaign", "campaign_1000_wall_s", campaign)
    section("vectorised", "campaign_1000_vectorised_wall_s", vectorised)
    section("memory", "node_peak_rss_mb", memory)

    def bridge() -> dict[str, Any]:
        from sim_bridge.bench import bridge_bench

        return bridge_bench(instance_base + 4)

    section("bridge", "bridge", bridge)
    results["details"] = details
    results["goals"] = goals(results)
    return results
