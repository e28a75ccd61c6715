"""Field fault plans: timed faults injected on purpose, only when it is safe, aborted when tracking fails.

A plan is a YAML file (``rasmc-offboard fly --fault-plan FILE --allow-fault-injection``)::

    min_altitude_m: 3.0          # required: no fault below this height above the local origin
    abort_error_m: 0.3           # default: the paper's safety threshold
    require_sys_failure_en: true # default: refuse an inject plan unless PX4's SYS_FAILURE_EN is 1
    events:
      - {t_s: 8.0, kind: motor_off, motor: 1, end_s: 8.5}
      - {t_s: 12.0, kind: derate, effectiveness: 0.7, ramp_s: 1.0, end_s: 16.0}

Times are scenario time: seconds since the node took control. Two kinds of fault:

- ``motor_off`` / ``motor_wrong``: PX4's own failure injection (MAV_CMD_INJECT_FAILURE, unit
  101 SYSTEM_MOTOR, type 1 OFF / 4 WRONG, instance = the PX4 motor number 1-4), cleared (type 0
  OK) at ``end_s``.
- ``derate``: loss of effectiveness emulated on the node's own commands, paper Eq. 19 with
  ``beta = factor``: the node multiplies the collective thrust it sends by ``factor`` and, with
  ``--setpoint actuator``, the three body torques too (with ``attitude`` the autopilot closes the
  attitude loop, so only the thrust is the node's). The node's estimators keep seeing the
  unscaled command, as they would with a real degraded rotor. ``factor`` falls linearly from 1 to
  ``effectiveness`` over ``ramp_s`` (0: a step) and returns to 1 at ``end_s``.

Interlocks, checked at every position-loop step: an event fires only while the vehicle is in
OFFBOARD, at or above ``min_altitude_m`` and inside the geofence. An event whose time comes
while one is closed is *deferred* (recorded once, with the reason) and fires as soon as all are
open again, unless its ``end_s`` passes first (then it is *skipped*). ``end_s`` never moves, so
a deferral only ever shortens a fault. An interlock that closes while a fault is active aborts
the plan, and so does a tracking error above ``abort_error_m`` at any step after the first
event fired. An abort clears every active fault first (PX4 keeps an injected failure across
mode changes: Hold needs all four motors back), happens once, and nothing fires after it.
``stop`` does the same clearing when the flight ends for any other reason.

This module does no I/O: ``FaultPlanRunner.step`` returns the actions for the node to take and
keeps a ``Record`` (time, what, why) of every decision for the flight log.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import config
from rasmc_offboard.core.config import bounds

Kind = Literal["motor_off", "motor_wrong", "derate"]
INJECT_TYPES: dict[str, int] = {"motor_off": mavlink.FAILURE_TYPE_OFF, "motor_wrong": mavlink.FAILURE_TYPE_WRONG}


@dataclass(frozen=True)
class FaultEvent:
    """One fault, from ``t_s`` until ``end_s`` (None: until the plan stops)."""

    t_s: float = field(metadata=bounds(ge=0.0))
    kind: Kind
    motor: int | None = field(default=None, metadata=bounds(ge=1, le=4))  # PX4 numbering, inject kinds
    effectiveness: float | None = field(default=None, metadata=bounds(gt=0.0, le=1.0))  # derate
    ramp_s: float = field(default=0.0, metadata=bounds(ge=0.0))  # derate
    end_s: float | None = None

    def check(self) -> list[tuple[str, str]]:
        problems = []
        if self.kind == "derate":
            if self.effectiveness is None:
                problems.append(("effectiveness", "missing; a derate needs the effectiveness (0 < e <= 1) "
                                                  "the node's commands are scaled to"))
            if self.motor is not None:
                problems.append(("motor", "a derate scales the node's collective commands, not one motor; "
                                          "use motor_off/motor_wrong for one motor"))
        else:
            if self.motor is None:
                problems.append(("motor", f"missing; {self.kind} needs the PX4 motor number (1-4)"))
            if self.effectiveness is not None:
                problems.append(("effectiveness", f"only for kind derate; {self.kind} is PX4's own failure"))
            if self.ramp_s:
                problems.append(("ramp_s", f"only for kind derate; {self.kind} is PX4's own failure"))
        if self.end_s is not None and self.end_s <= self.t_s:
            problems.append(("end_s", "must be after t_s"))
        return problems

    @property
    def end(self) -> float:
        return float("inf") if self.end_s is None else self.end_s

    @property
    def injects(self) -> bool:
        return self.kind in INJECT_TYPES


@dataclass(frozen=True)
class FaultPlan:
    min_altitude_m: float = field(metadata=bounds(gt=0.0))
    events: list[FaultEvent] = field(default_factory=list)
    name: str = ""
    description: str = ""
    abort_error_m: float = field(default=0.3, metadata=bounds(gt=0.0))
    require_sys_failure_en: bool = True

    def check(self) -> list[tuple[str, str]]:
        if not self.events:
            return [("events", "a plan needs at least one event")]
        problems = []
        for i, (a, b) in enumerate(itertools.pairwise(self.events)):
            if b.t_s < a.t_s:
                problems.append((f"events[{i + 1}].t_s", "events must be listed in time order"))
        # One fault at a time per target: the derate, or each motor (two faults on one motor would
        # make the first one's clearing undo the second).
        for i, j in itertools.combinations(range(len(self.events)), 2):
            a, b = self.events[i], self.events[j]
            same = a.kind == b.kind == "derate" or (a.injects and b.injects and a.motor == b.motor)
            if same and b.t_s < a.end and a.t_s < b.end:
                target = "derate" if a.kind == "derate" else f"motor {a.motor}"
                problems.append((f"events[{j}].t_s", f"overlaps events[{i}] on the same target ({target})"))
        return problems

    @property
    def injects(self) -> bool:
        """Whether the plan asks the autopilot for failures (needs PX4 and SYS_FAILURE_EN)."""
        return any(e.injects for e in self.events)


def load_fault_plan(path: str | Path) -> FaultPlan:
    """Load and validate; every problem is a ``ConfigError`` line naming the file and key."""
    return config.load(FaultPlan, path)


def check_plan_allowed(allow_flag: bool, sys_failure_en: float | None, plan: FaultPlan) -> str | None:
    """Why this plan must not fly, or None. ``sys_failure_en``: PX4's parameter, None if unread."""
    if not allow_flag:
        return "a fault plan is refused without --allow-fault-injection"
    if plan.injects and plan.require_sys_failure_en:
        if sys_failure_en is None:
            return ("the plan injects failures but SYS_FAILURE_EN could not be read "
                    "(MAV_CMD_INJECT_FAILURE is PX4's; use derate events on other autopilots)")
        if sys_failure_en != 1:
            return f"the plan injects failures but SYS_FAILURE_EN is {sys_failure_en:g}; set it to 1 on the vehicle"
    return None


# --- what the node is asked to do -----------------------------------------------------------

@dataclass(frozen=True)
class InjectFailure:
    """COMMAND_LONG MAV_CMD_INJECT_FAILURE: param1 unit, param2 type, param3 instance."""

    instance: int
    type: int
    unit: int = mavlink.FAILURE_UNIT_SYSTEM_MOTOR


@dataclass(frozen=True)
class ClearFailure:
    """MAV_CMD_INJECT_FAILURE with type OK: the motor works again."""

    instance: int
    unit: int = mavlink.FAILURE_UNIT_SYSTEM_MOTOR
    type: int = mavlink.FAILURE_TYPE_OK


@dataclass(frozen=True)
class Derate:
    """Scale the commands sent from now on (see the module docstring for which)."""

    factor: float


@dataclass(frozen=True)
class EndDerate:
    """Send the commands unscaled again."""


@dataclass(frozen=True)
class Abort:
    """Hand the vehicle back (Hold): the plan is over."""

    reason: str


Action = InjectFailure | ClearFailure | Derate | EndDerate | Abort
What = Literal["fired", "deferred", "skipped", "ended", "abort", "stopped"]


@dataclass(frozen=True)
class Record:
    """One decision, for the flight log: ``log.event("fault_plan", r.t_s, **r.fields())``.

    No field is called ``kind``, ``event`` or ``t``: those are the flight log's own keys.
    """

    t_s: float
    what: What
    why: str
    index: int | None = None  # into plan.events
    fault: str | None = None  # the event's kind
    motor: int | None = None

    def fields(self) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if k != "t_s"}


class FaultPlanRunner:
    """Decides, once per position-loop step, which faults start, end or abort."""

    def __init__(self, plan: FaultPlan) -> None:
        self.plan = plan
        self.records: list[Record] = []
        self.stopped = False
        self.factor = 1.0  # the derate factor last handed out
        self._pending = list(range(len(plan.events)))
        self._active: dict[int, float] = {}  # event index -> when it fired
        self._deferred: set[int] = set()
        self._guard_armed = False
        self._unread = 0

    def step(self, t_s: float, altitude_m: float, in_offboard: bool, inside_fence: bool,
             tracking_error_m: float) -> list[Action]:
        if self.stopped:
            return []
        if self._guard_armed and not tracking_error_m <= self.plan.abort_error_m:  # NaN aborts too
            return self._abort(t_s, f"tracking error {tracking_error_m:.2f} m above "
                                    f"abort_error_m {self.plan.abort_error_m:g} m")
        closed = self._closed(altitude_m, in_offboard, inside_fence)
        if closed and self._active:
            return self._abort(t_s, f"{closed} while a fault was active")
        actions: list[Action] = []
        for i in list(self._active):
            if t_s >= self.plan.events[i].end:
                actions += self._end(i, t_s, "end_s reached")
        for i in list(self._pending):
            event = self.plan.events[i]
            if event.t_s > t_s:
                break
            if t_s >= event.end:
                self._pending.remove(i)
                self._record(t_s, "skipped", f"end_s {event.end:g} passed before it could fire"
                             + (f" ({closed})" if closed else ""), i)
            elif closed:
                if i not in self._deferred:
                    self._deferred.add(i)
                    self._record(t_s, "deferred", closed, i)
            else:
                actions += self._fire(i, t_s)
        factor = self._derate_factor(t_s)
        if factor is not None and factor != self.factor:
            self.factor = factor
            actions.append(Derate(factor))
        return actions

    def stop(self, t_s: float, why: str) -> list[Action]:
        """The flight ends (finished, failsafe, override, signal): clear what is active, fire nothing more."""
        if self.stopped:
            return []
        actions = self._clear_all(t_s, why)
        unfired = f"; {len(self._pending)} event(s) never fired" if self._pending else ""
        self._record(t_s, "stopped", why + unfired)
        self.stopped = True
        return actions

    def pop_records(self) -> list[Record]:
        """The records made since the last call (for the node to log)."""
        new = self.records[self._unread:]
        self._unread = len(self.records)
        return new

    # --- internals --------------------------------------------------------------------------

    def _closed(self, altitude_m: float, in_offboard: bool, inside_fence: bool) -> str | None:
        reasons = []
        if not in_offboard:
            reasons.append("not in OFFBOARD")
        if not altitude_m >= self.plan.min_altitude_m:
            reasons.append(f"altitude {altitude_m:.2f} m below min_altitude_m {self.plan.min_altitude_m:g} m")
        if not inside_fence:
            reasons.append("outside the geofence")
        return "; ".join(reasons) or None

    def _fire(self, i: int, t_s: float) -> list[Action]:
        event = self.plan.events[i]
        self._pending.remove(i)
        self._active[i] = t_s
        self._guard_armed = True
        late = t_s - event.t_s
        why = f"deferred, fired {late:.2f} s late" if i in self._deferred else "t_s reached"
        self._record(t_s, "fired", why, i)
        if event.injects:
            assert event.motor is not None  # the schema's check
            return [InjectFailure(instance=event.motor, type=INJECT_TYPES[event.kind])]
        return []  # the derate factor follows in step()

    def _end(self, i: int, t_s: float, why: str) -> list[Action]:
        event = self.plan.events[i]
        del self._active[i]
        self._record(t_s, "ended", why, i)
        if event.injects:
            assert event.motor is not None
            return [ClearFailure(instance=event.motor)]
        self.factor = 1.0
        return [EndDerate()]

    def _clear_all(self, t_s: float, why: str) -> list[Action]:
        actions: list[Action] = []
        for i in list(self._active):
            actions += self._end(i, t_s, why)
        return actions

    def _abort(self, t_s: float, why: str) -> list[Action]:
        actions = self._clear_all(t_s, "abort")
        self._record(t_s, "abort", why)
        self.stopped = True
        return [*actions, Abort(why)]

    def _derate_factor(self, t_s: float) -> float | None:
        for i, fired in self._active.items():
            event = self.plan.events[i]
            if event.kind == "derate":
                assert event.effectiveness is not None
                progress = 1.0 if event.ramp_s == 0.0 else min(1.0, (t_s - fired) / event.ramp_s)
                return 1.0 - (1.0 - event.effectiveness) * progress
        return None

    def _record(self, t_s: float, what: What, why: str, i: int | None = None) -> None:
        event = self.plan.events[i] if i is not None else None
        self.records.append(Record(t_s, what, why, i, event.kind if event else None, event.motor if event else None))
