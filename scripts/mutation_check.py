#!/usr/bin/env python3
"""Break each safety and control behaviour, one at a time, and see which test notices.

For every entry of ``MUTATIONS`` (the behaviour, the file, a snippet of it, what replaces the
snippet, the tests that should notice) this script edits a scratch copy of the tree (a temporary
directory: the work tree is never touched), runs those tests with ``-x`` and the suite's per-test
timeout in force, restores the file and prints one line:

    CAUGHT    the behaviour  <- the first test that failed
    HUNG      the behaviour  <- a test stopped by the timeout (a broken mechanism that waits for ever)
    SURVIVED  the behaviour     (every test passed: nothing checks this behaviour)
    STALE     the behaviour     (the snippet is no longer in the file: update the table)

Exit status 0 only when every behaviour is CAUGHT. Not part of ``make test`` (it runs the safety
tests some thirty times: about 10 minutes on 2 cores).

The tests use fixed UDP ports, so the script runs itself in a private network namespace
(``unshare -n``, as root); elsewhere run it as ``unshare -rn sh -c 'ip link set lo up &&
.venv/bin/python scripts/mutation_check.py'``. Usage: ``scripts/mutation_check.py [-k TEXT]``
(only behaviours whose description contains TEXT), ``--list``.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NETNS_FLAG = "RASMC_MUTATION_NETNS"
PER_TEST_TIMEOUT_S = 120  # the suite's own (pyproject.toml)
RUN_TIMEOUT_S = 900  # one mutation's whole test run
COPY_IGNORE = shutil.ignore_patterns(".git", ".venv", "out", ".pytest_cache", ".ruff_cache", "logs")

E2E = "tests/test_safety_e2e.py"
SITL = "tests/test_sitl_e2e.py"
HOSTILE = "tests/test_bridge_hostile.py"
FIELD = "tests/test_field_mode.py"
RULES = "tests/test_node_autopilot_rules.py"
HOSTILE_FILTER = f"{HOSTILE}::test_bad_telemetry_from_the_autopilots_address_is_counted_by_reason_and_never_used"


@dataclass(frozen=True)
class Mutation:
    behaviour: str
    file: str
    original: str
    replacement: str
    tests: tuple[str, ...]


MUTATIONS = [
    # --- the controllers ---------------------------------------------------------------------------
    Mutation("RASMC: sigma_hat projected onto [0, sigma_max]", "rasmc_offboard/core/controllers/rasmc.py",
             "self.sigma_hat = self.sigma_max if sigma > self.sigma_max else sigma", "self.sigma_hat = sigma",
             ("tests/test_safety_units.py", "tests/test_rasmc.py")),
    Mutation("RASMC: drag estimate clamped at drag_max", "rasmc_offboard/core/controllers/rasmc.py",
             "self.k_hat = 0.0 if k < 0.0 else self.k_max if k > self.k_max else k",
             "self.k_hat = 0.0 if k < 0.0 else k", ("tests/test_safety_units.py", "tests/test_rasmc.py")),
    Mutation("RASMC: drag estimate clamped at 0", "rasmc_offboard/core/controllers/rasmc.py",
             "self.k_hat = 0.0 if k < 0.0 else self.k_max if k > self.k_max else k",
             "self.k_hat = self.k_max if k > self.k_max else k", ("tests/test_safety_units.py", "tests/test_rasmc.py")),
    Mutation("RASMC: robust term sigma_hat tanh(s/b) (accuracy on paper_helix)",
             "rasmc_offboard/core/controllers/rasmc.py",
             "+ self.sigma_hat * math.tanh(s / self.b)", "+ 0.0 * math.tanh(s / self.b)",
             (f"{E2E}::test_tuned_rasmc_tracks_paper_helix_within_bounds_offline",
              f"{E2E}::test_tuned_rasmc_tracks_paper_helix_within_bounds_over_mavlink")),
    Mutation("RASMC: reaching term h s / a s (accuracy on paper_helix)", "rasmc_offboard/core/controllers/rasmc.py",
             "u = self.c * e_dot + self.gain * s +", "u = self.c * e_dot + 0.5 * self.gain * s +",
             (f"{E2E}::test_tuned_rasmc_tracks_paper_helix_within_bounds_offline",
              f"{E2E}::test_tuned_rasmc_tracks_paper_helix_within_bounds_over_mavlink")),
    Mutation("controllers: tilt limit", "rasmc_offboard/core/controllers/base.py",
             "    if horizontal > horizontal_max:\n", "    if False:\n",
             ("tests/test_controller_properties.py", "tests/test_baselines.py")),
    Mutation("controllers: torque limit", "rasmc_offboard/core/controllers/base.py",
             "return BodyTorques(clamp(roll, -limit[0], limit[0]), clamp(pitch, -limit[1], limit[1]),\n"
             "                       clamp(yaw, -limit[2], limit[2]))", "return BodyTorques(roll, pitch, yaw)",
             ("tests/test_controller_properties.py",)),
    Mutation("metrics: torque_rms_nm", "rasmc_offboard/lab/metrics.py",
             '"torque_rms_nm": _rms(np.linalg.norm(a["torques_nm"][m], axis=1)),', '"torque_rms_nm": 0.0,',
             ("tests/test_metrics.py",)),
    # --- telemetry the node accepts --------------------------------------------------------------
    Mutation("telemetry: non-finite ATTITUDE rejected", "rasmc_offboard/onboard/telemetry.py",
             'values = (roll, pitch, yaw, p, q, r)\n        t = time_boot_ms / 1000.0\n'
             '        if not all(math.isfinite(v) for v in values):',
             'values = (roll, pitch, yaw, p, q, r)\n        t = time_boot_ms / 1000.0\n        if False:',
             (HOSTILE_FILTER,)),
    Mutation("telemetry: reordered / stale ATTITUDE rejected", "rasmc_offboard/onboard/telemetry.py",
             "if self.attitude_time_s is not None and t <= self.attitude_time_s:", "if False:",
             (HOSTILE_FILTER,)),
    Mutation("telemetry: ATTITUDE outside the envelope rejected", "rasmc_offboard/onboard/telemetry.py",
             "if abs(roll) > env.max_tilt_rad or abs(pitch) > env.max_tilt_rad:", "if False:",
             (HOSTILE_FILTER,)),
    Mutation("telemetry: LOCAL_POSITION_NED outside the envelope rejected", "rasmc_offboard/onboard/telemetry.py",
             "if math.sqrt(x * x + y * y + z * z) > env.max_distance_m or", "if False and",
             (HOSTILE_FILTER,)),
    Mutation("link: source filter (only the configured autopilot)", "rasmc_offboard/onboard/link.py",
             "return src in self.pairs or (*src, msg.get_type()) in self.extra", "return True",
             ("tests/test_link.py", f"{SITL}::test_hostile_datagrams_and_foreign_telemetry_change_nothing")),
    Mutation("link: signature check", "rasmc_offboard/onboard/link.py",
             "if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):", "if False:",
             ("tests/test_link.py",
              f"{HOSTILE}::test_unsigned_and_wrongly_signed_telemetry_is_rejected_on_a_signed_link")),
    # --- the node's safety net ---------------------------------------------------------------------
    Mutation("node: telemetry watchdog (it never expires)", "rasmc_offboard/core/safety.py",
             "if self.last is not None and now - self.last > self.timeout_s:", "if False:",
             (f"{E2E}::test_telemetry_loss_hands_back_to_hold_before_px4s_own_failsafe",
              f"{E2E}::test_telemetry_that_turns_non_finite_stops_the_stream_and_hands_back")),
    Mutation("node: an exception in the control path leads to the failsafe", "rasmc_offboard/onboard/node.py",
             'self.trigger_failsafe(f"internal error: {exc!r}")\n                return', "continue",
             (f"{E2E}::test_an_exception_in_the_control_path_hands_back_to_hold",)),
    Mutation("node: safety.failsafe_action (land) honoured", "rasmc_offboard/onboard/supervisor.py",
             "action = hand_back or self.safety.failsafe_action", 'action = hand_back or "hold"',
             (f"{E2E}::test_the_failsafe_commands_the_profiles_action",)),
    Mutation("node: the stream stops at a failsafe", "rasmc_offboard/onboard/node.py",
             "        self._stop_streaming(reason)\n        self._finish(\"failsafe\", reason)",
             "        self._finish(\"failsafe\", reason)",
             (f"{E2E}::test_an_exception_in_the_control_path_hands_back_to_hold",
              f"{E2E}::test_telemetry_that_turns_non_finite_stops_the_stream_and_hands_back")),
    Mutation("node: a rejected sample is answered with the last setpoint, in every phase",
             "rasmc_offboard/onboard/mission_state.py",
             "if have_last and (not sample_ok or (",
             "if have_last and phase == Phase.IN_CONTROL and (not sample_ok or (",
             (HOSTILE_FILTER,)),
    Mutation("node: a non-finite setpoint is never sent", "rasmc_offboard/onboard/supervisor.py",
             "if not all_finite(*sp.values()):", "if False:",
             (f"{E2E}::test_a_non_finite_setpoint_never_reaches_the_vehicle",)),
    Mutation("node: ArduPilot attitude setpoints refused without GUID_OPTIONS bit 3",
             "rasmc_offboard/onboard/autopilot_setup.py",
             "if options is None or not int(options) & 8:", "if False:",
             (f"{E2E}::test_ardupilot_attitude_setpoints_are_refused_without_guid_options_bit_3",)),
    Mutation("node: GUID_OPTIONS checked for bit 3, not for any bit", "rasmc_offboard/onboard/autopilot_setup.py",
             "if options is None or not int(options) & 8:", "if options is None or not int(options):",
             (f"{E2E}::test_ardupilot_attitude_setpoints_are_refused_without_guid_options_bit_3",)),
    Mutation("node: flown relative to the heading when control began", "rasmc_offboard/onboard/control_tick.py",
             "self.yaw_offset = state.psi - scn.initial.yaw_rad", "self.yaw_offset = 0.0",
             (f"{E2E}::test_the_trajectory_is_flown_from_the_start_position_and_heading",)),
    Mutation("node: flown relative to the position when control began", "rasmc_offboard/onboard/control_tick.py",
             "self.origin = (state.x - init[0], state.y - init[1], oz)",
             "self.origin = (0.0, 0.0, oz)",
             (f"{E2E}::test_the_trajectory_is_flown_from_the_start_position_and_heading",)),
    Mutation("node: SET_MESSAGE_INTERVAL sent", "rasmc_offboard/onboard/autopilot_setup.py",
             "result = await client.set_message_interval(message_id, rate)", "result = MAV_RESULT_ACCEPTED",
             (f"{E2E}::test_the_node_asks_for_its_telemetry_rates",)),
    Mutation("node: fault injections retried", "rasmc_offboard/onboard/command_queue.py",
             "await self.client.command(item.command, *item.params)",
             "await self.client.command(item.command, *item.params, retries=1)",
             (f"{E2E}::test_a_lost_fault_injection_and_a_lost_clear_are_sent_again",)),
    Mutation("node: geofence", "rasmc_offboard/onboard/supervisor.py",
             "return fence or self.guard.update(tau, error)", "return self.guard.update(tau, error)",
             (f"{SITL}::test_leaving_the_geofence_hands_back_to_hold",)),
    Mutation("node: sustained tracking error guard", "rasmc_offboard/onboard/supervisor.py",
             "return fence or self.guard.update(tau, error)", "return fence",
             (f"{SITL}::test_sustained_tracking_error_hands_back_to_hold",)),
    Mutation("node: pilot override respected", "rasmc_offboard/onboard/supervisor.py",
             "if in_control and new_mode != self.node_mode and", "if False and",
             (f"{SITL}::test_pilot_override_is_respected",)),
    Mutation("node: SIGTERM hands back", "rasmc_offboard/onboard/supervisor.py",
             "    if not (had_control or (auto and armed)):",
             "    if reason == \"signal\" or not (had_control or (auto and armed)):",
             (f"{SITL}::test_signal_mid_flight_hands_back_and_exits_cleanly",)),
    # --- what the real autopilots taught the node (issue 10) ---------------------------------------
    Mutation("node: nothing an autopilot would obey goes out outside the node's mode (ArduCopter GUIDED)",
             "rasmc_offboard/onboard/supervisor.py",
             "    return autopilot == \"px4\" and not modes.obeys_attitude_setpoints(autopilot, mode)",
             "    return True",
             (f"{FIELD}::test_field_mode_waits_takes_over_flies_relative_and_hands_back",)),
    Mutation("node: a mode counts only when the HEARTBEAT shows it", "rasmc_offboard/onboard/mission.py",
             "lambda: client.status.mode == name,", "lambda: True,",
             ("tests/test_mission.py", f"{RULES}::test_a_refused_offboard_is_an_error_not_a_flight")),
    Mutation("node: a disarmed vehicle in the node's mode is no takeover", "rasmc_offboard/onboard/mission_state.py",
             "return Takeover.TAKE if armed else Takeover.DISARMED", "return Takeover.TAKE",
             (f"{FIELD}::test_px4_in_offboard_while_disarmed_is_no_takeover_and_no_override",)),
    Mutation("node: --auto takes off to the scenario's start height", "rasmc_offboard/onboard/mission.py",
             "    takeoff = start_height_m >= TAKEOFF_MIN_HEIGHT_M", "    takeoff = False",
             (f"{RULES}::test_every_shipped_scenario_flies_at_its_intended_height", "tests/test_mission.py")),
    Mutation("node: the flight ends at rest before the hand-back", "rasmc_offboard/onboard/node.py",
             "            self._bring_to_rest(tau - scn.duration_s, state)",
             "            self._finish(\"done\", \"trajectory complete\")",
             (f"{RULES}::test_a_flight_ends_at_rest_before_the_hand_back",)),
    Mutation("node: the hover-thrust estimate learns only airborne", "rasmc_offboard/onboard/control_tick.py",
             "not in_control or not airborne or", "not in_control or",
             (f"{RULES}::test_hover_estimate_does_not_learn_while_held_on_the_ground",
              f"{RULES}::test_hover_estimate_does_not_learn_on_the_ground")),
    Mutation("node: torque setpoints refused where the autopilot ignores them",
             "rasmc_offboard/onboard/autopilot_setup.py",
             "if version is None or version[:2] > PX4_ACTUATOR_LAST:", "if False:",
             (f"{RULES}::test_torque_setpoints_are_refused_where_the_autopilot_ignores_them",)),
    Mutation("node: a takeoff under way is held, never disarmed", "rasmc_offboard/onboard/supervisor.py",
             "    if on_ground and not taking_off:", "    if on_ground:",
             (f"{FIELD}::test_sigterm_during_the_auto_takeoff_hands_back_to_hold",)),
    Mutation("safety: the oscillation guard fires on a limit cycle", "rasmc_offboard/core/safety.py",
             "            if crossings >= self.min_crossings:", "            if False:",
             ("tests/test_oscillation_guard.py",)),
    # --- what may run onboard, and how systemd runs it ---------------------------------------------
    Mutation("onboard: the node never imports SciPy", "rasmc_offboard/onboard/node.py",
             "from rasmc_offboard.core import modes\n",
             "from rasmc_offboard.core import modes\nimport scipy.linalg  # noqa\n",
             ("tests/test_safety_boundary.py",)),
    Mutation("onboard: frames never imports the simulator", "rasmc_offboard/core/frames.py",
             "\nimport math\n", "\nimport math\n\nimport sim_bridge.plant  # noqa\n",
             ("tests/test_safety_boundary.py",)),
    Mutation("onboard: no matplotlib at the end of a flight", "rasmc_offboard/onboard/fly.py",
             "        log.event(\"summary\", None, **result)",
             "        import matplotlib  # noqa\n        log.event(\"summary\", None, **result)",
             ("tests/test_safety_boundary.py",
              f"{E2E}::test_tuned_rasmc_tracks_paper_helix_within_bounds_over_mavlink")),
    Mutation("systemd: no restart after exit 2 (RestartPreventExitStatus=2)", "systemd/rasmc-offboard.service",
             "RestartPreventExitStatus=2\n", "", ("tests/test_systemd.py",)),
    Mutation("controllers: ADRC's observer sees the measured attitude under the autopilot's loop",
             "rasmc_offboard/core/controllers/factory.py",
             'observe_measured_attitude=inner_loop == "autopilot"', "observe_measured_attitude=False",
             ("tests/test_inner_loop.py",)),
    Mutation("controllers: FT-RASMC lumps no inner-loop lag under the autopilot's loop",
             "rasmc_offboard/core/controllers/factory.py",
             'if inner_loop == "autopilot":\n            gains', 'if False:\n            gains',
             ("tests/test_inner_loop.py",)),
    Mutation("controllers: LQR reports its integrator", "rasmc_offboard/core/controllers/lqr.py",
             "k[0] * i for n, k, i", "0.0 * i for n, k, i", ("tests/test_estimates.py",)),
    Mutation("controllers: the position loop is slowed to the autopilot's attitude response",
             "rasmc_offboard/core/controllers/base.py",
             "r = inner_loop_scale(self.position.horizontal_velocity_gain(), response_s)", "r = 1.0",
             ("tests/test_inner_loop.py",)),
    Mutation("mavsdk backend: a node silent in OFFBOARD ends MAVSDK's re-send", "rasmc_offboard/onboard/mavsdk_link.py",
             "silent and not stopped and", "silent and False and", ("tests/test_mavsdk_backend.py",)),
    Mutation("mavsdk backend: no HEARTBEAT is made up before MAVSDK reports a mode",
             "rasmc_offboard/onboard/mavsdk_link.py", "        if self._mode is None:\n            return\n", "",
             ("tests/test_mavsdk_backend.py",)),
]


def in_private_netns() -> bool:
    return os.environ.get(NETNS_FLAG) == "1"


def reexec_in_netns() -> int:
    """Run this script again inside ``unshare -n`` with the loopback up."""
    env = dict(os.environ, **{NETNS_FLAG: "1"})
    cmd = ["unshare", "-n", "sh", "-c", 'ip link set lo up && exec "$@"', "sh", sys.executable, *sys.argv]
    try:
        return subprocess.call(cmd, env=env)
    except OSError as exc:
        print(f"mutation_check: cannot create a network namespace ({exc}); run it as: unshare -rn sh -c "
              "'ip link set lo up && .venv/bin/python scripts/mutation_check.py'", file=sys.stderr)
        return 2


def run_tests(tree: Path, tests: tuple[str, ...]) -> tuple[str, str, float]:
    """(verdict, which test or why, wall seconds) of one pytest run in ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1", COLUMNS="250")
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-rf", "-p", "no:cacheprovider", "-n", "2",
           f"--timeout={PER_TEST_TIMEOUT_S}", *tests]
    started = time.monotonic()
    try:
        done = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return "HUNG", f"the run did not end within {RUN_TIMEOUT_S} s", time.monotonic() - started
    wall = time.monotonic() - started
    if done.returncode == 0:
        return "SURVIVED", "", wall
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)(?: - (.*))?$", done.stdout, re.MULTILINE)
    if not failed:
        tail = (done.stdout + done.stderr).strip().splitlines()[-3:]
        return "ERROR", " | ".join(tail), wall
    test, why = failed[0]
    if "Timeout" in (why or ""):
        return "HUNG", test, wall
    return "CAUGHT", f"{test}: {(why or '').strip()[:100]}", wall


def check(tree: Path, mutation: Mutation) -> tuple[str, str, float]:
    path = tree / mutation.file
    text = path.read_text()
    if text.count(mutation.original) != 1:
        return "STALE", f"snippet found {text.count(mutation.original)} times in {mutation.file}", 0.0
    path.write_text(text.replace(mutation.original, mutation.replacement))
    try:
        return run_tests(tree, mutation.tests)
    finally:
        path.write_text(text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-k", metavar="TEXT", help="only behaviours whose description contains TEXT")
    parser.add_argument("--list", action="store_true", help="list the behaviours and exit")
    args = parser.parse_args()
    chosen = [m for m in MUTATIONS if args.k is None or args.k.lower() in m.behaviour.lower()]
    if args.list:
        for m in chosen:
            print(f"{m.behaviour}  [{m.file}]  -> {' '.join(m.tests)}")
        return 0
    if not in_private_netns():
        return reexec_in_netns()
    with tempfile.TemporaryDirectory(prefix="rasmc-mutation-") as scratch:
        tree = Path(scratch) / "tree"
        shutil.copytree(ROOT, tree, ignore=COPY_IGNORE)
        probe = "import rasmc_offboard, sim_bridge; print(rasmc_offboard.__file__)"
        where = subprocess.run([sys.executable, "-c", probe], cwd=tree, env=dict(os.environ, PYTHONPATH=str(tree)),
                               capture_output=True, text=True)
        if not where.stdout.startswith(str(tree)):
            print(f"mutation_check: the scratch copy is not what Python imports ({where.stdout.strip()})",
                  file=sys.stderr)
            return 2
        baseline = run_tests(tree, tuple(dict.fromkeys(t for m in chosen for t in m.tests)))
        print(f"baseline (no mutation): {'passed' if baseline[0] == 'SURVIVED' else baseline[0] + ' ' + baseline[1]}"
              f" in {baseline[2]:.0f} s", flush=True)
        if baseline[0] != "SURVIVED":
            return 1
        verdicts = []
        for mutation in chosen:
            verdict, detail, wall = check(tree, mutation)
            verdicts.append(verdict)
            print(f"{verdict:<9} {mutation.behaviour}  ({wall:.0f} s)" + (f"\n          <- {detail}" if detail else ""),
                  flush=True)
    counts = {v: verdicts.count(v) for v in dict.fromkeys(verdicts)}
    print("summary: " + ", ".join(f"{n} {v}" for v, n in counts.items()) + f" of {len(verdicts)}")
    return 0 if set(verdicts) == {"CAUGHT"} else 1


if __name__ == "__main__":
    sys.exit(main())
