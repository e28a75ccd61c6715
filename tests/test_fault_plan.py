"""Field fault plans: the schema names file and key, each interlock refuses, deferral, abort, derate."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import config
from rasmc_offboard.onboard.fault_plan import (
    Abort,
    ClearFailure,
    Derate,
    EndDerate,
    FaultPlan,
    FaultPlanRunner,
    InjectFailure,
    check_plan_allowed,
    load_fault_plan,
)
from rasmc_offboard.onboard.flight_log import LogContents, read_flight_log
from sim_bridge.launcher import BridgeProcess
from sim_bridge.lockstep_client import LockstepClient

OK = {"altitude_m": 5.0, "in_offboard": True, "inside_fence": True, "tracking_error_m": 0.05}


def plan(*events: dict, **settings) -> FaultPlan:
    return config.build(FaultPlan, {"min_altitude_m": 2.0, "events": list(events), **settings}, "plan.yaml")


def problems(tmp_path: Path, data: object) -> list[str]:
    path = tmp_path / "plan.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(config.ConfigError) as info:
        load_fault_plan(path)
    return info.value.lines()


def fly(runner: FaultPlanRunner, t0: float, t1: float, dt: float = 0.02, **conditions) -> list[tuple[float, object]]:
    """Step the runner like the node's 50 Hz position loop; every action with its time."""
    out, n = [], 0
    while (t := t0 + n * dt) <= t1 + 1e-9:
        out += [(round(t, 6), a) for a in runner.step(t, **{**OK, **conditions})]
        n += 1
    return out


def test_a_plan_file_loads(tmp_path: Path) -> None:
    path = tmp_path / "plan.yaml"
    path.write_text("min_altitude_m: 3\nevents:\n  - {t_s: 8, kind: motor_off, motor: 1, end_s: 8.5}\n"
                    "  - {t_s: 12, kind: derate, effectiveness: 0.7, ramp_s: 1.0}\n")
    loaded = load_fault_plan(path)
    assert loaded.abort_error_m == 0.3 and loaded.require_sys_failure_en and loaded.injects
    assert [e.kind for e in loaded.events] == ["motor_off", "derate"]


@pytest.mark.parametrize(("data", "expected"), [
    ({"events": [{"t_s": 1, "kind": "derate", "effectiveness": 0.5}]}, "min_altitude_m: missing"),
    ({"min_altitude_m": 2, "events": []}, "events: a plan needs at least one event"),
    ({"min_altitude_m": 2, "events": [{"t_s": 1, "kind": "motor_of", "motor": 1}]},
     "events[0].kind: expected one of 'motor_off', 'motor_wrong', 'derate', got 'motor_of'"),
    ({"min_altitude_m": 2, "events": [{"t_s": 1, "kind": "motor_off", "motor": 5}]}, "events[0].motor: must be <= 4"),
    ({"min_altitude_m": 2, "events": [{"t_s": 1, "kind": "motor_off"}]}, "events[0].motor: missing"),
    ({"min_altitude_m": 2, "events": [{"t_s": 1, "kind": "derate"}]}, "events[0].effectiveness: missing"),
    ({"min_altitude_m": 2, "events": [{"t_s": 1, "kind": "derate", "effectiveness": 0}]},
     "events[0].effectiveness: must be > 0"),
    ({"min_altitude_m": 2, "events": [{"t_s": 1, "kind": "derate", "effectiveness": 0.5, "motor": 2}]},
     "events[0].motor: a derate scales the node's collective commands"),
    ({"min_altitude_m": 2, "events": [{"t_s": 1, "kind": "motor_off", "motor": 1, "effectiveness": 0.5}]},
     "events[0].effectiveness: only for kind derate"),
    ({"min_altitude_m": 2, "events": [{"t_s": 3, "kind": "motor_off", "motor": 1, "end_s": 2}]},
     "events[0].end_s: must be after t_s"),
    ({"min_altitude_m": 2, "events": [{"t_s": 3, "kind": "motor_off", "motor": 1}, {"t_s": 1, "kind": "motor_off",
                                                                                     "motor": 2}]},
     "events[1].t_s: events must be listed in time order"),
    ({"min_altitude_m": 2, "events": [{"t_s": 1, "kind": "motor_off", "motor": 1, "end_s": 5},
                                      {"t_s": 4, "kind": "motor_wrong", "motor": 1}]},
     "events[1].t_s: overlaps events[0] on the same target (motor 1)"),
    ({"min_altitude_m": 2, "events": [{"t_s": 1, "kind": "derate", "effectiveness": 0.5},
                                      {"t_s": 9, "kind": "derate", "effectiveness": 0.8}]},
     "events[1].t_s: overlaps events[0] on the same target (derate)"),
    ({"min_altitude_m": 2, "abort_eror_m": 0.5, "events": [{"t_s": 1, "kind": "derate", "effectiveness": 0.5}]},
     "abort_eror_m: unknown key (did you mean 'abort_error_m'?)"),
])
def test_schema_errors_name_the_file_and_the_key(tmp_path: Path, data: dict, expected: str) -> None:
    lines = problems(tmp_path, data)
    assert any(line.startswith(f"{tmp_path / 'plan.yaml'}: {expected}") for line in lines), lines


def test_faults_on_different_motors_may_overlap() -> None:
    p = plan({"t_s": 1, "kind": "motor_off", "motor": 1, "end_s": 5}, {"t_s": 2, "kind": "motor_wrong", "motor": 2})
    assert len(p.events) == 2


def test_refused_without_the_flag_and_without_sys_failure_en() -> None:
    inject = plan({"t_s": 1, "kind": "motor_off", "motor": 1})
    derate = plan({"t_s": 1, "kind": "derate", "effectiveness": 0.8})
    assert "--allow-fault-injection" in check_plan_allowed(False, 1.0, inject)
    assert "--allow-fault-injection" in check_plan_allowed(False, None, derate)
    assert "SYS_FAILURE_EN is 0" in check_plan_allowed(True, 0.0, inject)
    assert "could not be read" in check_plan_allowed(True, None, inject)
    assert check_plan_allowed(True, 1.0, inject) is None
    assert check_plan_allowed(True, None, derate) is None  # a derate is the node's own: no autopilot support needed
    unchecked = plan({"t_s": 1, "kind": "motor_off", "motor": 1}, require_sys_failure_en=False)
    assert check_plan_allowed(True, 0.0, unchecked) is None


def test_a_motor_fault_is_injected_then_cleared_at_end_s() -> None:
    runner = FaultPlanRunner(plan({"t_s": 1.0, "kind": "motor_off", "motor": 3, "end_s": 1.5},
                                  {"t_s": 2.0, "kind": "motor_wrong", "motor": 1, "end_s": 2.2}))
    actions = fly(runner, 0.0, 3.0)
    assert actions == [(1.0, InjectFailure(instance=3, type=1)), (1.5, ClearFailure(instance=3)),
                       (2.0, InjectFailure(instance=1, type=4)), (2.2, ClearFailure(instance=1))]
    assert actions[0][1].unit == 101 and actions[1][1].type == 0
    assert [(r.t_s, r.what, r.index) for r in runner.pop_records()] == [
        (1.0, "fired", 0), (1.5, "ended", 0), (2.0, "fired", 1), (2.2, "ended", 1)]
    assert runner.pop_records() == []


@pytest.mark.parametrize(("condition", "why"), [
    ({"in_offboard": False}, "not in OFFBOARD"),
    ({"altitude_m": 1.5}, "altitude 1.50 m below min_altitude_m 2 m"),
    ({"inside_fence": False}, "outside the geofence"),
    ({"altitude_m": float("nan")}, "below min_altitude_m"),
])
def test_each_interlock_defers_the_event_until_it_opens(condition: dict, why: str) -> None:
    runner = FaultPlanRunner(plan({"t_s": 1.0, "kind": "motor_off", "motor": 2}))
    assert fly(runner, 0.0, 2.0, **condition) == []
    records = runner.pop_records()
    assert [(r.t_s, r.what) for r in records] == [(1.0, "deferred")] and why in records[0].why
    assert fly(runner, 2.02, 2.1) == [(2.02, InjectFailure(instance=2, type=1))]
    fired = runner.pop_records()[0]
    assert fired.what == "fired" and "1.02 s late" in fired.why


def test_an_event_whose_window_passes_while_deferred_is_skipped() -> None:
    runner = FaultPlanRunner(plan({"t_s": 1.0, "kind": "derate", "effectiveness": 0.5, "end_s": 1.5}))
    assert fly(runner, 0.0, 3.0, altitude_m=0.5) == []
    assert [r.what for r in runner.pop_records()] == ["deferred", "skipped"]


def test_abort_on_tracking_error_after_the_first_event_clears_faults_and_ends_the_plan() -> None:
    runner = FaultPlanRunner(plan({"t_s": 1.0, "kind": "motor_off", "motor": 1},
                                  {"t_s": 1.0, "kind": "derate", "effectiveness": 0.6},
                                  {"t_s": 4.0, "kind": "motor_off", "motor": 2}))
    assert fly(runner, 0.0, 0.98, tracking_error_m=0.9) == []  # before the first event: the node's own guard only
    assert fly(runner, 1.0, 1.0) == [(1.0, InjectFailure(instance=1, type=1)), (1.0, Derate(0.6))]
    actions = runner.step(1.02, 5.0, True, True, 0.31)
    assert actions == [ClearFailure(instance=1), EndDerate(),
                       Abort("tracking error 0.31 m above abort_error_m 0.3 m")]
    assert runner.stopped and fly(runner, 1.04, 6.0, tracking_error_m=2.0) == []  # once; nothing fires after it
    assert [r.what for r in runner.records].count("abort") == 1
    assert runner.stop(6.0, "flight finished") == []


def test_an_interlock_closing_while_a_fault_is_active_aborts() -> None:
    runner = FaultPlanRunner(plan({"t_s": 1.0, "kind": "motor_off", "motor": 4}))
    fly(runner, 0.0, 1.5)
    actions = runner.step(1.52, 1.9, True, True, 0.1)
    assert actions[0] == ClearFailure(instance=4) and isinstance(actions[-1], Abort)
    assert "below min_altitude_m" in actions[-1].reason and "while a fault was active" in actions[-1].reason


def test_derate_factor_ramps_down_holds_and_ends() -> None:
    runner = FaultPlanRunner(plan({"t_s": 1.0, "kind": "derate", "effectiveness": 0.6, "ramp_s": 0.5, "end_s": 3.0}))
    factors = {t: a.factor for t, a in fly(runner, 0.0, 4.0) if isinstance(a, Derate)}
    assert min(factors) == pytest.approx(1.02) and max(factors) == pytest.approx(1.5)  # changes only while ramping
    assert factors[1.02] == pytest.approx(1.0 - 0.4 * 0.04)
    assert factors[1.26] == pytest.approx(1.0 - 0.4 * 0.52)
    assert factors[1.5] == pytest.approx(0.6) and runner.factor == 1.0
    ends = [t for t, a in fly(FaultPlanRunner(runner.plan), 0.0, 4.0) if isinstance(a, EndDerate)]
    assert ends == [3.0]


def test_stop_clears_what_is_active_and_reports_what_never_fired() -> None:
    runner = FaultPlanRunner(plan({"t_s": 1.0, "kind": "motor_wrong", "motor": 2},
                                  {"t_s": 9.0, "kind": "motor_off", "motor": 3}))
    fly(runner, 0.0, 2.0)
    assert runner.stop(2.0, "pilot override") == [ClearFailure(instance=2)]
    last = runner.records[-1]
    assert last.what == "stopped" and last.why == "pilot override; 1 event(s) never fired"
    assert runner.step(9.0, **OK) == [] and runner.stop(9.5, "again") == []
    assert last.fields() == {"what": "stopped", "why": last.why, "index": None, "fault": None, "motor": None}


# --- against the bridge: the node flies a plan (SITL instances 31-33, see tests/test_systemd.py) -------------

def _hold(duration_s: float) -> str:
    """Climb to 2 m where control began and hold."""
    return f"name: hold\nduration_s: {duration_s}\ntrajectory: {{kind: hover, center_m: [0.0, 0.0, 2.0]}}\n"


def _bridge(instance: int, tmp_path: Path, duration_s: float = 600.0) -> BridgeProcess:
    (tmp_path / "hold.yaml").write_text(_hold(duration_s))
    return BridgeProcess(["--instance", str(instance), "--lockstep", "--lockstep-timeout", "1.5", "--no-gcs",
                          "--config", "config/paper_tuned.yaml", "--scenario", str(tmp_path / "hold.yaml"),
                          "--status-json", str(tmp_path / f"status{instance}.json")])


def _run(instance: int, tmp_path: Path, plan_text: str, *flags: str, name: str) -> subprocess.CompletedProcess[str]:
    (tmp_path / f"{name}.yaml").write_text(plan_text)
    return subprocess.run(
        [sys.executable, "-m", "rasmc_offboard.cli", "fly", "--connect", f"udpin://127.0.0.1:{14540 + instance}",
         "--config", "paper_tuned", "--scenario", str(tmp_path / "hold.yaml"), "--auto", "--log-dir",
         str(tmp_path / name), "--fault-plan", str(tmp_path / f"{name}.yaml"), *flags],
        capture_output=True, text=True, timeout=60)


def _fly(instance: int, tmp_path: Path, plan_text: str, *flags: str, name: str = "run") -> tuple[int, LogContents]:
    code = _run(instance, tmp_path, plan_text, *flags, name=name).returncode
    (log,) = (tmp_path / name).glob("*.jsonl")
    return code, read_flight_log(log)


def _events(log: LogContents, name: str) -> list[dict]:
    return [e for e in log.events if e["event"] == name]


def test_the_node_refuses_a_plan_without_the_flag_or_without_sys_failure_en(tmp_path: Path) -> None:
    plan_text = "min_altitude_m: 1.0\nevents: [{t_s: 3.0, kind: motor_off, motor: 1}]\n"
    with _bridge(31, tmp_path):
        refused = _run(31, tmp_path, plan_text, name="no_flag")  # may be refused before a flight log exists
        logs = list((tmp_path / "no_flag").glob("*.jsonl"))
        said = refused.stderr + "".join(log.read_text() for log in logs)
        assert refused.returncode == 2 and "--allow-fault-injection" in said  # bad input: systemd does not restart
        assert not any(read_flight_log(log).steps for log in logs)
        code, log = _fly(31, tmp_path, plan_text, "--allow-fault-injection", name="no_param")
        assert code == 2
        (check,) = _events(log, "fault_plan_check")
        assert not check["allowed"] and "SYS_FAILURE_EN is 0" in check["reason"]
    assert not _events(log, "armed") and not log.steps
    assert not json.loads((tmp_path / "status31.json").read_text())["vehicle"]["armed"]


def test_a_motor_fault_is_injected_acknowledged_and_the_abort_hands_back_to_hold(tmp_path: Path) -> None:
    plan_text = "min_altitude_m: 1.0\nevents: [{t_s: 4.0, kind: motor_off, motor: 1}]\n"
    with _bridge(32, tmp_path):
        px4 = LockstepClient(32)
        try:
            px4.wait_heartbeat()  # udpin: the bridge's address comes from what it sent
            one = struct.unpack("<f", struct.pack("<i", 1))[0]  # PX4 sends INT32 parameters bytewise
            px4.set_param("SYS_FAILURE_EN", one, mavlink.MAV_PARAM_TYPE_INT32)
        finally:
            px4.close()
        code, log = _fly(32, tmp_path, plan_text, "--allow-fault-injection")
    assert code == 3  # the abort is a failsafe (rasmc_offboard.onboard.exit_codes)
    (check,) = _events(log, "fault_plan_check")
    assert check["allowed"] and check["sys_failure_en"] == 1.0
    records = _events(log, "fault_plan")
    assert [r["what"] for r in records] == ["fired", "ended", "abort"]
    fired, cleared, abort = records
    assert fired["t"] == pytest.approx(4.0, abs=0.021) and (fired["fault"], fired["motor"]) == ("motor_off", 1)
    assert abort["t"] > fired["t"] and "tracking error" in abort["why"] and cleared["why"] == "abort"
    acks = [(e["command"], e["instance"], e["result"]) for e in _events(log, "fault_ack")]
    assert acks == [("InjectFailure", 1, "ACCEPTED"), ("ClearFailure", 1, "ACCEPTED")]
    (failsafe,) = _events(log, "failsafe")
    assert "fault plan" in failsafe["reason"] and "tracking error" in failsafe["reason"]
    assert failsafe["action"] == "hold"
    assert _events(log, "handed_back")[0]["mode"] == "AUTO.LOITER"
    vehicle = json.loads((tmp_path / "status32.json").read_text())["vehicle"]
    assert vehicle["mode"] == "AUTO.LOITER" and vehicle["motor_faults"] == {} and vehicle["failures_injected"] == 2
    assert vehicle["armed"] and not vehicle["crashed"]  # aborted in time: Hold flies it on four motors


def test_a_derate_is_deferred_below_min_altitude_then_scales_what_is_sent(tmp_path: Path) -> None:
    plan_text = ("min_altitude_m: 1.0\nabort_error_m: 2.0\nevents:\n"
                 "  - {t_s: 0.3, kind: derate, effectiveness: 0.9, end_s: 1.5}\n"  # due in the climb, at 0.5 m
                 "  - {t_s: 3.0, kind: derate, effectiveness: 0.7, ramp_s: 0.2, end_s: 3.6}\n")
    with _bridge(33, tmp_path, duration_s=6.0):
        code, log = _fly(33, tmp_path, plan_text, "--allow-fault-injection")  # no SYS_FAILURE_EN needed
    assert code == 0
    records = _events(log, "fault_plan")
    assert [(r["what"], r["index"]) for r in records] == [("deferred", 0), ("fired", 0), ("ended", 0), ("fired", 1),
                                                          ("ended", 1), ("stopped", None)]
    assert records[0]["t"] == pytest.approx(0.3, abs=0.021) and "below min_altitude_m" in records[0]["why"]
    z = {round(s["t"], 2): s["state"][2] for s in log.steps}
    fired = round(records[1]["t"], 2)
    assert z[fired] >= 1.0 > z[round(fired - 0.02, 2)] and "late" in records[1]["why"]
    derate = {round(s["t"], 2): s["derate"] for s in log.steps}
    assert derate[2.98] == 1.0 and derate[3.1] == pytest.approx(0.85) and derate[3.4] == pytest.approx(0.7)
    assert derate[3.6] == 1.0
    assert min(z[t] for t in z if 3.0 <= t <= 4.0) < z[2.98] - 0.05  # 30 % less thrust: the vehicle sinks
    assert _events(log, "finish")[0]["reason"] == "done"
