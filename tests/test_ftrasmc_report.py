"""``report``'s motor-fault section: the ftrasmc estimate against the faults that were injected."""

from __future__ import annotations

from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.scenario import load_scenario
from rasmc_offboard.lab.fault_estimate_report import injected_motor_faults, motor_fault_estimates, motor_fault_lines
from rasmc_offboard.lab.offline import run_offline
from rasmc_offboard.onboard.flight_log import LogContents


def test_the_report_names_the_motor_the_scenario_injected() -> None:
    record = run_offline(load_scenario("motor_loss_30"), load_profile("f450"), "ftrasmc", "f450").record
    log = LogContents(header={"scenario": "motor_loss_30"})
    injected = injected_motor_faults(log)
    assert [(f["motor"], f["effectiveness"], f["t_s"]) for f in injected] == [(1, 0.7, 10.0)]
    summary = motor_fault_estimates(record, injected)
    (fault,) = summary["faults"]
    assert fault["named_motor"] == 1
    assert abs(fault["estimate"] - 0.7) < 0.05
    assert fault["seen_after_s"] < 0.5
    assert fault["within_tolerance_after_s"] < 1.0
    assert fault["healthy_min"] > 0.9
    lines = motor_fault_lines(summary)
    assert any("estimate names motor 1" in line for line in lines)


def test_a_fault_plan_event_is_an_injected_fault_and_no_estimate_means_no_section() -> None:
    log = LogContents(header={"scenario": "hover"},
                      events=[{"kind": "event", "event": "fault_plan", "t": 8.0, "what": "fired", "fault": "motor_off",
                               "motor": 2},
                              {"kind": "event", "event": "fault_plan", "t": 8.5, "what": "ended", "fault": "motor_off",
                               "motor": 2}])
    assert injected_motor_faults(log) == [{"motor": 2, "effectiveness": 0.0, "t_s": 8.0, "end_s": 8.5,
                                           "source": "fault plan: motor_off"}]
    record = run_offline(load_scenario("hover"), load_profile("f450"), "lqr", "f450").record
    assert motor_fault_estimates(record, injected_motor_faults(log)) == {}
    assert motor_fault_lines({}) == []


def test_over_mavlink_the_estimate_reads_the_true_loss_against_the_thrust_calibration(tmp_path, capsys) -> None:
    """The node's hover-thrust estimate takes up part of the collective loss in flight (0.37 -> 0.41);
    read against it the estimate said motor 1 0.75 and the healthy motors 1.10. Against the
    calibration before the fault it reads the loss the bridge injected, in ``report`` and live in the
    status line ``fly`` (here inside ``sitl``) shows."""
    import json

    from rasmc_offboard.cli import main
    from rasmc_offboard.onboard import exit_codes

    out = tmp_path / "result.json"
    code = main(["sitl", "--scenario", "motor_loss_30", "--controller", "ftrasmc", "--plant", "f450", "--config",
                 "f450", "--instance", "159", "--setpoint", "actuator", "--out", str(tmp_path), "--json", str(out)])
    assert code == exit_codes.DONE
    result = json.loads(out.read_text())
    (fault,) = result["motor_faults"]["faults"]
    assert fault["named_motor"] == 1
    assert abs(fault["estimate"] - 0.7) < 0.035, fault
    assert fault["healthy_min"] > 0.93, fault
    final = result["motor_faults"]["final"]
    assert all(0.95 < final[m] < 1.05 for m in ("m2", "m3", "m4")), final  # uncorrected: 1.10 each
    assert fault["within_tolerance_after_s"] is not None and fault["within_tolerance_after_s"] < 2.0, fault
    live = [line for line in capsys.readouterr().err.splitlines() if "motors " in line]
    assert live, "no live motor estimate in the status line"
    m1, m2, m3, m4 = (float(v) for v in live[-1].split("motors ")[1].split(" |")[0].split())
    assert abs(m1 - 0.7) < 0.05 and all(0.93 < m < 1.07 for m in (m2, m3, m4)), live[-1]
