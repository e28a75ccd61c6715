"""``rasmc-offboard``: the command line. Each subcommand is a thin shell over a library call.

Exit codes: 0 success, 2 bad input (config, scenario, option), 1 a run that failed; ``fly`` and
``sitl`` also say how a flight ended (``exit_codes``: 3 failsafe, 4 pilot override, 5 crashed,
128+N a signal). Config and scenario problems are printed one per line as
``FILE: dotted.key: what is wrong``; every other user mistake is one line, never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import shlex
import signal
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from rasmc_offboard.core import config
from rasmc_offboard.core.controllers import CONTROLLERS
from rasmc_offboard.core.progress import to_devnull
from rasmc_offboard.core.scenario import PLANT_KINDS
from rasmc_offboard.onboard import exit_codes

EXIT_BAD_INPUT = exit_codes.REFUSED
CONFIG_HELP = ("vehicle profile name or YAML (default: paper for the paper plant, f450 for f450, "
               "rotorpy_hummingbird for rotorpy)")


def _command_line(argv: Sequence[str]) -> str:
    return "rasmc-offboard " + " ".join(shlex.quote(a) for a in argv)


def _ms(value: float | None) -> str:
    """A latency for the summary line: to the microsecond, or ``n/a`` where none was measured."""
    return f"{value:.3f} ms" if isinstance(value, int | float) else "n/a"


@contextlib.contextmanager
def _reader_may_leave() -> Iterator[None]:
    """``fly ... | head``: a reader that left is not the flight's failure, so the exit code stays the
    flight's, and what is left to print goes to /dev/null (not a BrokenPipeError traceback)."""
    try:
        yield
        sys.stdout.flush()  # a pipe's output is buffered: its reader is found gone here, or at the exit
    except BrokenPipeError:
        to_devnull([sys.stdout.fileno()])


def _write_json(path: str | None, data: Any) -> None:
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(data, indent=2, allow_nan=False, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    raise TypeError(f"not JSON serialisable: {value!r}")


def _clean(data: Any) -> Any:
    """JSON has no NaN or infinity (a diverged tune candidate scores infinity): write null instead, so
    every JSON we emit is strict."""
    if isinstance(data, dict):
        return {k: _clean(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [_clean(v) for v in data]
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data


def cmd_sim(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from rasmc_offboard.core.progress import progress_bar
    from rasmc_offboard.lab.experiment import estimates_table, metrics_table, prepare, simulate

    exp = prepare(args.scenario, args.plant, args.config)
    result, record = simulate(exp, args.controller, progress_bar(f"{args.controller} {exp.scenario.name}"))
    print(metrics_table([result]))
    if result["estimates"]:
        print()
        print(estimates_table(result))
    _write_json(args.json, _clean(result))
    if args.out:
        from rasmc_offboard.lab.figures import write_figures

        for path in write_figures([record], args.out, _command_line(argv)):
            print(f"figure: {path}")
    return 0


def cmd_compare(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from rasmc_offboard.core.progress import progress_bar
    from rasmc_offboard.lab.experiment import metrics_table, prepare, simulate

    exp = prepare(args.scenario, args.plant, args.config)
    runs, records = [], []
    for name in args.controllers:
        result, record = simulate(exp, name, progress_bar(f"{name:5s} {exp.scenario.name}"))
        runs.append(result)
        records.append(record)
    table = metrics_table(runs)
    print(table)
    _write_json(args.json, _clean({"runs": runs}))
    if args.out:
        from rasmc_offboard.lab.figures import write_figures

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "compare.md").write_text(f"Made by: `{_command_line(argv)}`\n\n{table}\n")
        for path in write_figures(records, out, _command_line(argv)):
            print(f"figure: {path}")
    return 0


def _config_path(name: str) -> Path:
    """A YAML path as given, else a shipped profile or scenario of that name (as ``--config``/``--scenario``)."""
    from rasmc_offboard.core.profile import resolve_profile_path
    from rasmc_offboard.core.scenario import resolve_scenario_path

    given = Path(name)
    if given.exists() or given.suffix in (".yaml", ".yml") or "/" in name:
        return given
    for resolve in (resolve_profile_path, resolve_scenario_path):
        candidate = Path(resolve(name))
        if candidate.exists():
            return candidate
    raise config.InputError(f"{name}: no such file, and no shipped profile or scenario of that name")


def cmd_paper_figures(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from rasmc_offboard.lab.experiment import prepare
    from rasmc_offboard.lab.paper_figures import paper_figures

    exp = prepare(args.scenario, args.plant, args.config)
    for path in paper_figures(exp.scenario, exp.profile, args.controllers, exp.plant, args.out, _command_line(argv)):
        print(f"figure: {path}")
    return 0


def cmd_check_config(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from rasmc_offboard.core.profile import Profile, profile_data
    from rasmc_offboard.core.scenario import Scenario

    path = _config_path(args.file)
    data = config.read_yaml(path)
    if isinstance(data, dict) and "trajectory" in data:
        config.build(Scenario, data, str(path))
        kind = "scenario"
    elif isinstance(data, dict) and "events" in data:
        from rasmc_offboard.onboard.fault_plan import FaultPlan

        config.build(FaultPlan, data, str(path))
        kind = "fault plan"
    else:
        config.build(Profile, profile_data(path), str(path))
        kind = "profile"
    print(f"{path}: valid {kind}")
    return 0


def cmd_fly(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from rasmc_offboard.core.profile import load_profile
    from rasmc_offboard.core.scenario import load_scenario
    from rasmc_offboard.onboard.fly import run_fly
    from rasmc_offboard.onboard.node import FlyOptions

    plan = None
    if args.fault_plan:
        from rasmc_offboard.onboard.fault_plan import load_fault_plan

        if not args.allow_fault_injection:
            print("rasmc-offboard fly: --fault-plan is refused without --allow-fault-injection", file=sys.stderr)
            return EXIT_BAD_INPUT
        plan = load_fault_plan(args.fault_plan)
    opts = FlyOptions(url=args.connect, profile=load_profile(args.config), scenario=load_scenario(args.scenario),
                      controller=args.controller, autopilot=args.autopilot, setpoint=args.setpoint,
                      log_dir=Path(args.log_dir), auto=args.auto, fault_plan=plan,
                      allow_fault_injection=args.allow_fault_injection, backend=args.backend)
    result, code = run_fly(opts, quiet=args.quiet)
    if result is not None:
        with _reader_may_leave():
            print(json.dumps(_clean(result), indent=2))
    return code


def cmd_sitl(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from rasmc_offboard.lab.sitl import SitlError, SitlOptions, run_sitl_record  # light: starts the bridge first

    opts = SitlOptions(scenario=args.scenario, controller=args.controller, plant=args.plant, config=args.config,
                       instance=args.instance, realtime=args.realtime or args.backend == "mavsdk",
                       setpoint=args.setpoint or ("actuator" if args.autopilot == "px4" and args.backend == "pymavlink"
                                                  else "attitude"), backend=args.backend,
                       autopilot=args.autopilot, out_dir=Path(args.out or "out/sitl"))
    try:
        result, code, record = run_sitl_record(opts, quiet=args.quiet)
    except SitlError as exc:
        print(f"rasmc-offboard sitl: {exc}", file=sys.stderr)
        return exit_codes.ERROR
    from rasmc_offboard.lab.experiment import metrics_table

    link, final = result["link"], result["vehicle_final"]
    with _reader_may_leave():
        if result.get("phases"):
            print(metrics_table([result]))
        print(f"link: {link['telemetry_received']} telemetry in, {link['setpoints_sent']} setpoints out, "
              f"latency p50 {_ms(link['latency_ms']['p50'])} p99 {_ms(link['latency_ms']['p99'])}; "
              f"outcome {result['outcome']['reason']}; vehicle {final['mode']} armed={final['armed']} "
              f"landed={final['landed']} crashed={final['crashed']}; exit {code}"
              + (f"; flight log stopped ({result['logs']['flight_log_error']}): the metrics cover its start only"
                 if result["logs"].get("flight_log_error") else ""))
    _write_json(args.json, _clean(result))
    if args.out and result.get("phases"):
        from rasmc_offboard.lab.figures import write_figures

        write_figures([record], args.out, _command_line(argv))
    return code


def cmd_report(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from rasmc_offboard.lab.experiment import metrics_table
    from rasmc_offboard.lab.report import build_report
    from rasmc_offboard.onboard.flight_log import FlightLogError

    try:
        result, record, log = build_report(args.log)
    except FlightLogError as exc:
        raise config.InputError(str(exc)) from None
    except OSError as exc:
        raise config.InputError(f"{args.log}: {exc.strerror or exc}") from None
    if log.truncated:
        print(f"{args.log}: the last line was cut (the writer was stopped mid-write); read {len(log.steps)} steps")
    if log.bad_lines:
        print(f"{args.log}: {log.bad_lines} line(s) are not flight-log rows (not strict JSON, or of no known kind): "
              f"skipped; read {len(log.steps)} steps")
    if not record.t:
        print(f"{args.log}: no control steps logged (the node never had control): no metrics or figures")
    if result.get("phases"):
        print(metrics_table([result]))
    for event in result["events"]:
        print(f"event t={event.get('t')}: {event.get('event')} "
              + " ".join(f"{k}={v}" for k, v in event.items() if k not in ("t", "event")))
    from rasmc_offboard.lab.fault_estimate_report import motor_fault_lines

    for line in motor_fault_lines(result["motor_faults"]):
        print(line)
    out = Path(args.out)
    _write_json(str(out / "report.json"), _clean(result))
    if record.t:
        from rasmc_offboard.lab.figures import write_figures

        for path in write_figures([record], out, _command_line(argv)):
            print(f"figure: {path}")
    return 0


def cmd_campaign(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from rasmc_offboard.lab.campaign_cli import campaign_command

    out = campaign_command(args, _command_line(argv))
    print(out.text)
    _write_json(args.json, _clean(out.data))
    return 0


def cmd_tune(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from pathlib import Path

    from rasmc_offboard.core.progress import progress_bar
    from rasmc_offboard.lab.tune import (
        OBJECTIVE,
        TuneSpec,
        parse_param,
        results_table,
        run_tune,
        tuned_profile_text,
        write_tuned_profile,
    )

    spec = TuneSpec(args.controller, args.config, tuple(args.scenario), tuple(parse_param(p) for p in args.param),
                    args.plant, args.seed)
    results, wall = run_tune(spec, args.samples, executor=args.executor, workers=args.workers,
                             scheduler=args.scheduler, progress=progress_bar(f"tune {args.controller}"))
    best, start = results[0], next(r for r in results if r["candidate"] == 0)
    print(f"objective: {OBJECTIVE}")
    print(results_table(results, spec.params))
    print(f"best: candidate {best['candidate']}, objective {best['objective']:.4f} m "
          f"(the profile's own gains: {start['objective']:.4f} m); {args.samples} candidates in {wall:.1f} s")
    if args.write:
        path = Path(args.write)
        existing = path.read_text() if path.is_file() else None
        text = tuned_profile_text(spec, best, start, args.name or path.stem, _command_line(argv), args.samples,
                                  existing)
        write_tuned_profile(path, text)
        print(f"profile: {args.write}")
    _write_json(args.json, _clean({"objective": OBJECTIVE, "controller": spec.controller, "profile": spec.profile,
                                   "scenarios": list(spec.scenarios), "seed": spec.seed, "samples": args.samples,
                                   "wall_s": wall, "best": best, "start": start, "results": results}))
    return 0


def cmd_bench(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from rasmc_offboard.lab.bench import DEFAULT_INSTANCE_BASE, goals_table, run_benchmarks

    skip = tuple(name.strip() for name in (args.skip or "").split(",") if name.strip())
    base = DEFAULT_INSTANCE_BASE if args.instance_base is None else args.instance_base
    results = run_benchmarks(quick=args.quick, skip=skip, log=lambda line: print(line, file=sys.stderr, flush=True),
                             instance_base=base)
    print(goals_table(results))
    _write_json(args.json, _clean(results))
    return 0


def _add_experiment_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", required=True, help="shipped scenario name (e.g. paper_helix) or a YAML path")
    p.add_argument("--plant", choices=PLANT_KINDS, help="plant to fly (default: the scenario's; rotorpy needs the "
                                                        "rotorpy extra)")
    p.add_argument("--config", help=CONFIG_HELP)
    p.add_argument("--json", metavar="FILE", help="write the metrics JSON here")
    p.add_argument("--out", metavar="DIR", help="write PNG figures here")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rasmc-offboard", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("sim", help="fly a scenario offline (controller and plant in one process)")
    _add_experiment_options(p)
    p.add_argument("--controller", choices=CONTROLLERS, default="rasmc")
    p.set_defaults(func=cmd_sim)

    p = sub.add_parser("compare", help="fly a scenario offline with every controller")
    _add_experiment_options(p)
    p.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS),
                   help="which controllers (default: all)")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("paper-figures", help="the paper's Figures 3-8 (and error against time) from offline runs")
    p.add_argument("--scenario", default="paper_helix")
    p.add_argument("--plant", choices=PLANT_KINDS, help="plant to fly (default: the scenario's)")
    p.add_argument("--config", default="paper_tuned", help="vehicle profile (default: paper_tuned)")
    p.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=["rasmc", "ftrasmc", "adrc", "lqr"])
    p.add_argument("--out", required=True, metavar="DIR", help="write the PNG figures here")
    p.set_defaults(func=cmd_paper_figures)

    p = sub.add_parser("check-config",
                       help="validate a profile, scenario or fault-plan YAML (exit 2 and one line per problem)")
    p.add_argument("file", help="a YAML path, or a shipped profile or scenario name (f450, motor_loss_30)")
    p.set_defaults(func=cmd_check_config)

    p = sub.add_parser("fly", help="fly the vehicle over MAVLink (the onboard node)", epilog=exit_codes.HELP)
    p.add_argument("--connect", required=True, metavar="URL",
                   help="udpin://0.0.0.0:14540, udpout://host:port, tcp://host:port or serial:///dev/ttyAMA0:921600")
    p.add_argument("--config", required=True, help="vehicle profile YAML (or a shipped name)")
    p.add_argument("--scenario", default="hover", help="what to fly once in control (default: hover)")
    p.add_argument("--controller", choices=CONTROLLERS, default="rasmc")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    p.add_argument("--setpoint", choices=("attitude", "rates", "actuator"), default="attitude",
                   help="attitude: SET_ATTITUDE_TARGET (autopilot runs the attitude loop); rates: body rates "
                        "(the companion runs the attitude loop's outer part); actuator: torques (PX4 <= 1.13)")
    p.add_argument("--log-dir", default="logs", help="flight log and .tlog go here")
    p.add_argument("--auto", action="store_true", help="bench/SITL only: arm, take OFFBOARD, fly, land, disarm")
    p.add_argument("--fault-plan", metavar="FILE", help="timed faults to inject in flight (docs/deployment.md)")
    p.add_argument("--allow-fault-injection", action="store_true",
                   help="required with --fault-plan: you mean to break the vehicle on purpose")
    p.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink",
                   help="pymavlink: the node's own MAVLink link (default; PX4 and ArduPilot, signing, lockstep); "
                        "mavsdk: MAVSDK's telemetry, offboard and action plugins (PX4 only, real time)")
    p.add_argument("-q", "--quiet", action="store_true", help="no live status line on stderr (errors still print)")
    p.set_defaults(func=cmd_fly)

    p = sub.add_parser("sitl", help="fly a scenario over MAVLink against the built-in bridge (a subprocess)",
                       epilog=exit_codes.HELP)
    p.add_argument("--scenario", required=True)
    p.add_argument("--controller", choices=CONTROLLERS, default="rasmc")
    p.add_argument("--plant", choices=("paper", "f450"))
    p.add_argument("--config", help="vehicle profile (default: by plant, as for sim)")
    p.add_argument("--instance", type=int, default=0,
                   help="SITL instance N in 0..400: ports 14540+N / 14580+N / 18570+N")
    p.add_argument("--realtime", action="store_true", help="real time instead of lockstep")
    p.add_argument("--setpoint", choices=("attitude", "rates", "actuator"),
                   help="default: actuator on px4 (the bridge then announces PX4 1.13, the last to act on "
                        "torque setpoints), attitude on ardupilot (it has no torque setpoints)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    p.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink",
                   help="the node's link (see fly --help); mavsdk implies --realtime (MAVSDK stamps setpoints "
                        "with its own clock, so it cannot take part in lockstep) and --setpoint attitude")
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--out", metavar="DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no live status line on stderr")
    p.set_defaults(func=cmd_sitl)

    p = sub.add_parser("report", help="metrics and figures rebuilt from a flight log")
    p.add_argument("log")
    p.add_argument("--out", required=True, metavar="DIR")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("campaign", help="Monte Carlo fault injection: many offline runs, success rate, worst cases")
    p.add_argument("--scenario", required=True, help="shipped scenario name (e.g. paper_helix) or a YAML path")
    p.add_argument("--runs", type=int, required=True, metavar="N", help="number of runs")
    p.add_argument("--seed", type=int, required=True, metavar="S", help="run k draws from default_rng([S, k])")
    p.add_argument("--workers", type=int, metavar="W", help="processes (default: every core)")
    p.add_argument("--executor", choices=("local", "dask", "ray"), default="local",
                   help="local: processes on this machine; dask: a Dask cluster (ray: refused, see the message)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask only: an existing scheduler (default: a LocalCluster)")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--controller", choices=CONTROLLERS, default="rasmc")
    which.add_argument("--controllers", nargs="+", choices=CONTROLLERS, help="several controllers, same draws")
    p.add_argument("--plant", choices=PLANT_KINDS, help="plant to fly (default: the scenario's; rotorpy needs the "
                                                        "rotorpy extra)")
    p.add_argument("--config", help=CONFIG_HELP)
    p.add_argument("--only-run", type=int, metavar="K", help="fly run K alone (the same draw as in the campaign)")
    p.add_argument("--json", metavar="FILE", help="write summary, worst cases and every run here")
    p.add_argument("--out", metavar="DIR", help="write campaign.md and histograms here (--only-run: the run's figures)")
    p.set_defaults(func=cmd_campaign)

    p = sub.add_parser("tune", help="seeded gain search for one controller over scenarios (offline); "
                                    "writes a profile that records the command")
    p.add_argument("--controller", choices=CONTROLLERS, required=True)
    p.add_argument("--config", required=True, help="the profile to start from (name or YAML): candidate 0")
    p.add_argument("--scenario", action="append", required=True, metavar="SCENARIO",
                   help="a scenario to score on (repeat for a set)")
    p.add_argument("--param", action="append", required=True, metavar="KEY=LOW:HIGH",
                   help="a gain under controllers.<controller> and its log-uniform range, e.g. position.c=1:4 "
                        "(every axis) or position.c[2]=1:4 (repeat for each)")
    p.add_argument("--samples", type=int, default=64, metavar="N", help="candidates, the profile's own first "
                                                                        "(the budget; default 64)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="candidate i draws from default_rng([S, i])")
    p.add_argument("--plant", choices=PLANT_KINDS, help="plant to fly (default: each scenario's)")
    p.add_argument("--workers", type=int, metavar="W", help="processes (default: every core)")
    p.add_argument("--executor", choices=("local", "dask", "ray"), default="local",
                   help="local: processes on this machine; dask: a Dask cluster (ray: refused, see the message)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask only: an existing scheduler (default: a LocalCluster)")
    p.add_argument("--write", metavar="FILE", help="write the best gains as a profile (base: --config) here; a file "
                                                   "tune wrote before keeps its other controllers")
    p.add_argument("--name", help="the written profile's name (default: the file's stem)")
    p.add_argument("--json", metavar="FILE", help="write every candidate's values and scores here")
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("bench", help="measure speed (a benchmark, not a test): each figure beside its goal")
    p.add_argument("--json", metavar="FILE", help="write every number (and the goals) here")
    p.add_argument("--instance-base", type=int, default=None, metavar="N",
                   help="SITL instances N..N+8 (default 290, clear of the tests'); refused when their ports are in use")
    p.add_argument("--quick", action="store_true",
                   help="shorter: fewer repeats, 200-run campaigns (1000-run figures null), a 15 s memory flight")
    p.add_argument("--skip", metavar="A,B", help="sections to leave out: controller, plant, offline, sitl, latency, "
                                                 "backends, campaign, vectorised, memory, bridge")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(args_list)
    try:
        code = args.func(args, args_list)
        sys.stdout.flush()
        return code
    except BrokenPipeError:  # any other command's output cut short by its reader (``compare ... | head``)
        to_devnull([sys.stdout.fileno()])
        return exit_codes.SIGNAL_BASE + signal.SIGPIPE
    except KeyboardInterrupt:  # outside the node's own handler (which hands back): start-up, offline runs
        print(f"rasmc-offboard {args.command}: interrupted", file=sys.stderr)
        return exit_codes.SIGNAL_BASE + 2
    except config.ConfigError as exc:
        for line in exc.lines():
            print(line, file=sys.stderr)
        return EXIT_BAD_INPUT
    except config.InputError as exc:
        print(f"rasmc-offboard {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
