"""``rasmc-sim-bridge`` / ``python -m sim_bridge``: the paper's plant behind a PX4-SITL-like endpoint.

Bad options or config print one clear error and exit 2; SIGINT and SIGTERM stop the loop
cleanly (status written, sockets closed, exit 0). Both links bind the loopback unless ``--bind``
names another address (with a warning); ``--gcs-port`` moves the ground station's port.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import os
import signal
import sys
from pathlib import Path
from typing import NoReturn

from rasmc_offboard.core.config import ConfigError, InputError
from sim_bridge.bridge import GCS_PORT, Bridge, BridgeOptions, api_ports, gcs_ports
from sim_bridge.lockstep import DEFAULT_TIMEOUT_S
from sim_bridge.status import status, summary_line, write_status


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0.0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _instance(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 0 <= value <= 400:
        raise argparse.ArgumentTypeError("must be in 0..400 (ports 14540+N .. 18570+N)")
    return value


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a UDP port 1..65535, got {value}")
    return value


def _ipv4(text: str) -> str:
    try:
        return str(ipaddress.IPv4Address(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an IPv4 address (127.0.0.1, 0.0.0.0), got {text!r}") from None


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rasmc-sim-bridge", description=__doc__.splitlines()[0])
    p.add_argument("--plant", choices=("paper", "f450"), default="paper", help="plant model (default paper)")
    p.add_argument("--scenario", metavar="NAME|PATH", help="scenario: faults, disturbances, link and pilot events")
    p.add_argument("--config", metavar="FILE", help="vehicle profile YAML (default: the plant's own profile)")
    p.add_argument("--instance", type=_instance, default=0, metavar="N",
                   help="SITL instance: binds UDP 14580+N, sends to 14540+N, GCS from 18570+N to 14550")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4", help="personality (default px4)")
    clock = p.add_mutually_exclusive_group()
    clock.add_argument("--realtime", action="store_const", dest="time_mode", const="realtime",
                       help="pace simulated time to the wall clock (default)")
    clock.add_argument("--lockstep", action="store_const", dest="time_mode", const="lockstep",
                       help="advance only on the attached client's answers (docs/lockstep.md)")
    clock.add_argument("--speed", type=_positive, metavar="X", help="pace at X times real time")
    p.add_argument("--lockstep-timeout", type=_positive, default=DEFAULT_TIMEOUT_S, metavar="S",
                   help=f"wall seconds to wait for a lockstep answer (default {DEFAULT_TIMEOUT_S})")
    p.add_argument("--no-gcs", action="store_true", help="no GCS link")
    p.add_argument("--gcs-port", type=_port, default=GCS_PORT, metavar="PORT",
                   help=f"UDP port the GCS link sends to (default {GCS_PORT}, where QGroundControl listens)")
    p.add_argument("--bind", type=_ipv4, default="127.0.0.1", metavar="ADDR",
                   help="address both links bind (default 127.0.0.1, this machine only); another address, e.g. "
                        "0.0.0.0, lets ground stations on other hosts connect by sending to the bridge first")
    p.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter's value at boot (repeatable), as in a SITL .parm file")
    p.add_argument("--px4-version", type=_version, default=(1, 14), metavar="MAJOR.MINOR",
                   help="PX4 version to announce (default 1.14); 1.13 and older act on SET_ACTUATOR_CONTROL_TARGET")
    p.add_argument("--status-json", type=Path, metavar="FILE", help="write counters and vehicle state here")
    return p


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        if not sep or not name:
            raise ValueError
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE, e.g. GUID_OPTIONS=8") from None


def _version(text: str) -> tuple[int, int]:
    try:
        major, minor = (int(part) for part in text.split("."))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected MAJOR.MINOR, e.g. 1.13") from None
    return major, minor


def run() -> NoReturn:
    """The console script: ``main``, then out without the interpreter's teardown.

    By then the status JSON is written, the sockets are closed and the output is flushed; what
    is left is Python and Numba freeing every object one by one, measured at 0.35-0.45 s, which
    every ``sitl`` run and test waited through."""
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    time_mode = "speed" if args.speed is not None else (args.time_mode or "realtime")
    opts = BridgeOptions(plant=args.plant, scenario=args.scenario, config=args.config, instance=args.instance,
                         autopilot=args.autopilot, time_mode=time_mode, speed=args.speed or 1.0,
                         lockstep_timeout_s=args.lockstep_timeout, status_json=args.status_json,
                         gcs=not args.no_gcs, gcs_port=args.gcs_port, bind=args.bind, px4_version=args.px4_version,
                         params=tuple(args.param))
    try:
        bridge = Bridge(opts)
    except (ConfigError, InputError, OSError) as exc:
        print(f"rasmc-sim-bridge: error: {exc}", file=sys.stderr)
        return 2
    stop = False

    def request_stop(signum: int, _frame: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    if opts.status_json is not None:
        path = opts.status_json
        bridge.on_status = lambda: write_status(path, status(bridge))
    if not ipaddress.IPv4Address(opts.bind).is_loopback:
        print(f"rasmc-sim-bridge: warning: bound to {opts.bind}, not the loopback: any host that can reach this "
              "machine can command the simulated vehicle", file=sys.stderr, flush=True)
    bound, sent = api_ports(opts.instance)
    gcs_bound, gcs_sent = gcs_ports(opts.instance, opts.gcs_port)
    gcs = f"; gcs udp {opts.bind}:{gcs_bound} -> 127.0.0.1:{gcs_sent}" if opts.gcs else ""
    print(f"rasmc-sim-bridge ready: {opts.autopilot} {opts.plant} {time_mode}; api udp {opts.bind}:{bound} -> "
          f"127.0.0.1:{sent}{gcs}", flush=True)
    try:
        bridge.run(lambda: stop)
    finally:
        data = status(bridge)
        if opts.status_json is not None:
            write_status(opts.status_json, data)
        bridge.close()
        print(summary_line(data), flush=True)
    return 0
