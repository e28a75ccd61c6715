"""``make demo``: the paper scenario flown over MAVLink against the built-in bridge.

For each controller, the bridge (a subprocess, lockstep) runs the paper's plant behind its
PX4-like endpoint and the node flies ``paper_helix`` with ``--auto``: arm, OFFBOARD, the
helix with the paper's disturbances and faults, land, disarm (a controller the node's failsafe
stops is a result: its row stays, with a line saying when and why). Prints the metrics table and
the link figures, writes the metrics JSON and overlaid figures under ``out/demo/``. Then, for
the record, flies the paper's own printed gains offline, without and with the torque limit (README "Results").
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rasmc_offboard.core.controllers.factory import CONTROLLERS
from rasmc_offboard.lab.experiment import metrics_table, prepare, simulate
from rasmc_offboard.lab.figures import write_figures
from rasmc_offboard.lab.report import build_report
from rasmc_offboard.lab.sitl import SitlOptions, run_sitl
from rasmc_offboard.onboard import exit_codes

OUT = Path("out/demo")
PROFILE = "paper_tuned"
COMMAND = "make demo"


def main() -> int:
    runs, records, stopped = [], [], []
    for name in CONTROLLERS:
        print(f"flying paper_helix over MAVLink: {name} (bridge in lockstep, node --auto) ...", flush=True)
        result, code = run_sitl(SitlOptions(scenario="paper_helix", controller=name, plant="paper", config=PROFILE,
                                             setpoint="actuator", out_dir=OUT / name))
        outcome = result["outcome"]
        if code == exit_codes.FAILSAFE:  # a controller the node's guards stopped: a result, shown as one
            at = "" if outcome["t_s"] is None else f" at t = {outcome['t_s']:.2f} s"
            stopped.append(f"{name}: the node's failsafe ended its flight{at} ({outcome['detail']}); "
                           "its phases are measured up to there")
        elif code != exit_codes.DONE:
            print(f"{name}: the flight failed: {outcome}", file=sys.stderr)
            return 1
        link, final = result["link"], result["vehicle_final"]
        print(f"  {link['telemetry_received']} telemetry in, {link['setpoints_sent']} setpoints out, latency p99 "
              f"{link['latency_ms']['p99']:.3f} ms; ended {final['mode']}, landed={final['landed']}, "
              f"crashed={final['crashed']}", flush=True)
        runs.append(result)
        records.append(build_report(result["logs"]["flight_log"])[1])
    print(f"\n## paper_helix over MAVLink (paper plant, profile {PROFILE}, full dual loop on the companion)\n")
    print(metrics_table(runs))
    for line in stopped:
        print(f"\n{line}")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "sitl.json").write_text(json.dumps({"runs": runs}, indent=2, default=str) + "\n")
    for path in write_figures(records, OUT, COMMAND):
        print(f"figure: {path}")
    for config, words in (("paper", "no limits, as the paper"), ("paper_limited", "torque limit 50 N m")):
        paper, _ = simulate(prepare("paper_helix", "paper", config), "rasmc")
        worst = paper["phases"]["fault"]["pos_err_max_m"]
        print(f"The paper's printed gains ({config}: {words}), offline: RASMC's fault-phase max position error "
              f"{worst:.3f} m (README, Results).")
    print(f"\nMetrics JSON and figures: {OUT}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
