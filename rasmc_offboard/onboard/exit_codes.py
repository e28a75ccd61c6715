"""Exit codes of ``rasmc-offboard fly`` and ``sitl``: one per way a flight ends, so a script can tell them apart.

0 and 2 are fixed by the systemd unit (``Restart=on-failure``, ``RestartPreventExitStatus=2``): a
refusal or bad input would only fail again, everything else may be worth a restart. A signal exits
128 + its number, as a shell reports a command it killed (129 SIGHUP, 130 SIGINT, 143 SIGTERM; the
unit lists 143 in ``SuccessExitStatus=`` because ``systemctl stop`` is how it is meant to end).
"""

from __future__ import annotations

import signal

DONE = 0  # the scenario was flown and the vehicle handed back (landed and disarmed with --auto)
ERROR = 1  # the flight could not go ahead or broke off: no vehicle, link failure, a command refused, a bug;
# or it was flown but its flight log stopped (a full disk): the record is incomplete
REFUSED = 2  # bad input or refused as configured (option, config, fault plan): not worth a restart
FAILSAFE = 3  # the node's failsafe ended the flight (telemetry loss, geofence, tracking error, aborted fault plan)
OVERRIDE = 4  # the pilot took the vehicle (the mode left OFFBOARD without the node asking)
CRASHED = 5  # sitl only: the bridge says the vehicle crashed, whatever the node thought
SIGNAL_BASE = 128  # + the signal's number

BY_REASON = {"done": DONE, "error": ERROR, "refused": REFUSED, "failsafe": FAILSAFE, "override": OVERRIDE}

HELP = ("exit codes: 0 done, 1 error (no vehicle, link, refused command, flight log stopped), 2 refused or bad input, "
        "3 failsafe, 4 pilot override, 5 crashed (sitl), 128+N signal N (129 SIGHUP, 130 SIGINT, 143 SIGTERM)")


def for_outcome(reason: str, detail: str = "") -> int:
    """The exit code of a node ``Outcome`` (``reason``; for a signal ``detail`` is its name, e.g. SIGINT)."""
    if reason == "signal":
        try:
            return SIGNAL_BASE + signal.Signals[detail].value
        except KeyError:
            return SIGNAL_BASE + signal.SIGTERM.value
    return BY_REASON.get(reason, ERROR)
