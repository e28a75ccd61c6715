"""``rasmc-offboard fly``: open the link and the logs, run the node, summarise the flight.

Every flight writes, under ``--log-dir``, ``<stamp>-<scenario>.jsonl`` (the flight log,
``flight_log.py``) and ``<stamp>-<scenario>.tlog`` (all MAVLink traffic, pymavlink's format).
The summary (``summary``) is what ``sitl`` merges into its JSON. The exit code says how the
flight ended (``exit_codes``); while it runs, a one-line status goes to stderr (``progress.StatusLine``).
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from rasmc_offboard.core.latency import percentiles_ms
from rasmc_offboard.core.progress import StatusLine, to_devnull
from rasmc_offboard.onboard import exit_codes
from rasmc_offboard.onboard.autopilot_setup import NodeError, NodeRefusal
from rasmc_offboard.onboard.flight_log import FlightLog
from rasmc_offboard.onboard.link import LinkError, MavlinkLink
from rasmc_offboard.onboard.mission_state import Phase
from rasmc_offboard.onboard.node import FlyOptions, OffboardNode
from rasmc_offboard.onboard.sd_notify import SystemdNotifier

STATUS_PERIOD_S = 0.25
# The autopilot's latest warning is shown while it matters: before the node has control (why it will not arm)
BEFORE_CONTROL = (Phase.CONNECTING, Phase.WAITING_HEALTHY, Phase.PROOF_OF_LIFE)


def _jitter(ticks: list[float], period_s: float) -> list[float]:
    return [abs((b - a) - period_s) for a, b in itertools.pairwise(ticks)]


def open_flight_log(log_dir: Path, scenario: str, header: dict[str, Any]) -> FlightLog:
    """``<stamp>-<scenario>.jsonl``, created with its header written (the ``.tlog`` takes the same name).

    Two flights started in the same second into one directory (two ``sitl`` runs side by side) would
    otherwise write one file and each read back a mix, so a name already taken gets ``-2``, ``-3``, ...
    Creating the file exclusively reserves the name; the header follows at once, as it always did, so
    a reader never finds the file empty for longer than that.
    """
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for n in itertools.count(1):
        path = log_dir / (f"{stamp}-{scenario}.jsonl" if n == 1 else f"{stamp}-{scenario}-{n}.jsonl")
        try:
            return FlightLog(path, header, exclusive=True)
        except FileExistsError:
            continue
    raise AssertionError("unreachable")


def summary(node: OffboardNode, flight_log: Path, tlog: Path) -> dict[str, Any]:
    stats = node.stats
    period = 1.0 / node.control_hz
    jitter = percentiles_ms(_jitter(stats.tick_wall_s, period))
    return {
        "outcome": {"reason": node.outcome.reason, "detail": node.outcome.detail, "t_s": node.outcome.t_s},
        "link": {
            "telemetry_received": stats.telemetry_received, "setpoints_sent": stats.setpoints_sent,
            "rejected_frames": node.link.stats.rejected_frames, "foreign_dropped": node.link.stats.foreign_dropped,
            "unread_skipped": node.link.stats.unread_skipped,
            "telemetry_rejected": dict(node.telemetry.rejected),
            "nonfinite_setpoints_blocked": stats.nonfinite_setpoints_blocked,
            "latency_ms": percentiles_ms(stats.latency_s),
            "loop_jitter_ms": {"p50": jitter["p50"], "p99": jitter["p99"]},
            "lockstep": node.lockstep,
            "backend": node.opts.backend,
            **({"mavsdk_resend_stops": node.link.stats.resend_stops, "untranslated": node.link.stats.untranslated}
               if node.opts.backend == "mavsdk" else {}),
        },
        "failsafe": {k: node.supervisor.failsafe.get(k) for k in ("triggered", "reason", "t_s", "detection_latency_s")},
        "pilot_override": {"detected": node.supervisor.override_detected, "t_s": node.supervisor.override_t_s},
        "hover_thrust": {"final": node.hover.hover, "updates": node.hover.updates},
        "fault_plan": [r.__dict__ for r in node.faults.records] if node.faults is not None else None,
        "logs": {"flight_log": str(flight_log), "tlog": str(tlog), "flight_log_error": node.log.error,
                 "flight_log_rows_lost": node.log.rows_lost, "tlog_frames_lost": node.link.stats.tlog_lost},
        "mean_latency_ms": statistics.fmean(stats.latency_s) * 1000.0 if stats.latency_s else None,
        "warnings": list(node.warnings),
    }


def status_text(node: OffboardNode, since: float) -> tuple[str, tuple[Any, ...]]:
    """State, mode, error and link of a node running since ``since`` (monotonic), in one line; and what of
    it counts as a change."""
    status, stats = node.client.status, node.link.stats
    t = node._scenario_time()
    parts = [node.phase.value if t is None else f"{node.phase.value} t={t:.1f}s",
             f"mode {status.mode}{' armed' if status.armed else ''}"]
    if stats.frames_in == 0:
        parts.append(f"link: nothing heard from {node.opts.url} for {time.monotonic() - since:.0f} s")
    else:
        parts.append(f"link: {stats.frames_in} in {stats.frames_out} out, {node.stats.telemetry_received} telemetry")
    motors = node.control.motor_effectiveness() if node.control.started else None
    if motors is not None:
        parts.append("motors " + " ".join(f"{eta:.2f}" for eta in motors))
    said = status.warning_since(0) if node.phase in BEFORE_CONTROL else None
    if said is not None:  # e.g. ArduPilot's "PreArm: ..." while the pilot tries to arm
        parts.append(f"autopilot: {said!r}")
    problem = ""
    if node.supervisor.failsafe.get("reason"):
        problem = f"failsafe: {node.supervisor.failsafe['reason']}"
    elif node.error:
        problem = f"error: {node.error}"
    elif node.finished.is_set():
        problem = f"ended: {node.outcome.reason} {node.outcome.detail}".rstrip()
    if problem:
        parts.append(problem)
    if node.log.error is not None:
        parts.append(f"flight log stopped: {node.log.error}")
    return " | ".join(parts), (node.phase, status.mode, status.armed, stats.frames_in > 0, said, problem,
                               node.log.error)


async def _show_status(node: OffboardNode, line: StatusLine, since: float) -> None:
    while True:
        line.show(*status_text(node, since))
        await asyncio.sleep(STATUS_PERIOD_S)


async def _run_node(node: OffboardNode) -> None:
    """``node.run()``, except that a signal while still waiting for the first HEARTBEAT ends at once."""
    run = asyncio.ensure_future(node.run())
    finished = asyncio.ensure_future(node.finished.wait())
    try:
        await asyncio.wait({run, finished}, return_when=asyncio.FIRST_COMPLETED)
        if not run.done() and node.phase == Phase.CONNECTING:
            run.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await run
            return
        await run
    finally:
        finished.cancel()


async def open_link(opts: FlyOptions, tlog: str) -> Any:
    """The node's link: pymavlink's own, or MAVSDK's plugins behind the same interface (``mavsdk_link.py``)."""
    cfg = opts.profile.node
    ids = {"source_system": cfg.source_system, "source_component": cfg.source_component,
           "target_system": cfg.target_system, "target_component": cfg.target_component}
    if opts.backend == "mavsdk":
        from rasmc_offboard.onboard.mavsdk_link import MavsdkLink, refuse_unsupported

        refuse_unsupported(opts.autopilot, opts.setpoint)
        return await MavsdkLink.open(opts.url, signing_key_file=cfg.signing_key_file, tlog_path=tlog, **ids)
    return await MavlinkLink.open(opts.url, signing_key_file=cfg.signing_key_file, tlog_path=tlog, **ids)


async def fly(opts: FlyOptions, quiet: bool = False) -> tuple[dict[str, Any] | None, int]:
    """Fly once; returns the summary (None if no vehicle ever answered) and the exit code (``exit_codes``)."""
    header = {"scenario": opts.scenario.name, "controller": opts.controller, "profile": opts.profile.name,
              "autopilot": opts.autopilot, "setpoint": opts.setpoint, "auto": opts.auto, "url": opts.url,
              "backend": opts.backend,
              "phases": [{"name": p.name, "start_s": p.start_s, "end_s": p.end_s} for p in opts.scenario.phases],
              "first_event_s": opts.scenario.first_event_s(), "duration_s": opts.scenario.duration_s}
    try:
        Path(opts.log_dir).mkdir(parents=True, exist_ok=True)
        log = open_flight_log(Path(opts.log_dir), opts.scenario.name, header)
    except OSError as exc:
        print(f"rasmc-offboard fly: --log-dir {opts.log_dir}: {exc.strerror}", file=sys.stderr)
        return None, exit_codes.REFUSED
    flight_log, tlog = log.path, log.path.with_suffix(".tlog")
    if log.error is not None:  # not even its header (a full disk): no flight without a record
        flight_log.unlink(missing_ok=True)
        print(f"rasmc-offboard fly: --log-dir {opts.log_dir}: cannot write the flight log: {log.error}",
              file=sys.stderr)
        return None, exit_codes.REFUSED
    try:
        link = await open_link(opts, str(tlog))
    except LinkError as exc:
        log.close()
        flight_log.unlink(missing_ok=True)  # a header and nothing else: no flight happened
        print(f"rasmc-offboard fly: {exc}", file=sys.stderr)
        return None, exit_codes.ERROR
    notifier = SystemdNotifier.from_environment()
    terminal = [fd for fd in (1, 2) if os.isatty(fd)]  # after a hang-up they are no longer ttys, only EIO
    node = OffboardNode(opts, link, log, notifier)
    line = StatusLine(enabled=not quiet)
    node.on_warning = lambda warning: line.note(f"rasmc-offboard fly: warning: {warning}")
    since = time.monotonic()
    shower = asyncio.ensure_future(_show_status(node, line, since))
    code, problem = exit_codes.DONE, ""
    try:
        await _run_node(node)
        code = exit_codes.for_outcome(node.outcome.reason, node.outcome.detail)
    except NodeRefusal as exc:
        log.event("refused", None, error=str(exc))
        code = exit_codes.REFUSED
        problem = str(exc)
    except NodeError as exc:
        log.event("error", None, error=str(exc))
        code = exit_codes.ERROR
        problem = str(exc)
    finally:
        shower.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await shower
        if node.outcome.reason == "signal" and node.outcome.detail == "SIGHUP":
            to_devnull(terminal)  # the terminal hung up: the summary and the last status would fail with EIO
        line.show(*status_text(node, since), final=True)
        await link.close()
        result = summary(node, flight_log, tlog)
        log.event("summary", None, **result)
        log.close()
        # the log's last writes (the summary, the close) can fail too: the summary printed says so
        result["logs"].update(flight_log_error=log.error, flight_log_rows_lost=log.rows_lost)
        notifier.close()
    if problem:
        print(f"rasmc-offboard fly: {problem}", file=sys.stderr)
    if log.error is not None:  # the flight went on without its record: a script must not take it for a clean run
        print(f"rasmc-offboard fly: flight log {flight_log} stopped at row {log.rows}: {log.error} "
              f"(the flight went on; {log.rows_lost} rows not written)", file=sys.stderr)
        if code == exit_codes.DONE:
            code = exit_codes.ERROR
    if node.client.status.heartbeats == 0:
        return None, code
    return result, code


def run_fly(opts: FlyOptions, quiet: bool = False) -> tuple[dict[str, Any] | None, int]:
    return asyncio.run(fly(opts, quiet))
