"""The node's phases and what moves it between them: pure rules, no I/O, no clock.

``connecting -> waiting_healthy -> proof_of_life -> in_control -> handing_back -> done``. The
transition table is the whole state machine: an event a phase has no entry for changes nothing
(a second takeover, a hand-back after the hand-back). What the vehicle must show before an
event is raised lives here too (a takeover needs the node's mode on an armed vehicle; the flight
ends once the vehicle is at rest after the trajectory), and so does what each phase answers a
control tick with. The safety rules that end a flight early are in ``supervisor.py``.
"""

from __future__ import annotations

from enum import StrEnum

# The end of the scenario: the reference brakes from the trajectory's last velocity (``control_tick.py``),
# and the node hands back once the vehicle is at rest (or after STOP_MAX_S).
STOP_MIN_S = 3.0
STOP_MAX_S = 10.0
REST_SPEED_MPS = 0.2


class Phase(StrEnum):
    CONNECTING = "connecting"
    WAITING_HEALTHY = "waiting_healthy"
    PROOF_OF_LIFE = "proof_of_life"
    IN_CONTROL = "in_control"
    HANDING_BACK = "handing_back"
    DONE = "done"


class Event(StrEnum):
    CONNECTED = "connected"  # the autopilot's first HEARTBEAT
    HEALTHY = "healthy"  # SYS_STATUS: the sensors a flight needs and the pre-arm checks pass
    TAKE_CONTROL = "take_control"  # field: the pilot selected the node's mode; --auto: the mission completed
    HAND_BACK = "hand_back"  # the flight ended: done, failsafe, override, signal or error
    STOPPED = "stopped"  # the node exits


class Takeover(StrEnum):
    """What the node's mode showing in the HEARTBEAT means (field mode)."""

    NONE = "none"
    TAKE = "take"
    DISARMED = "disarmed"  # PX4 returns to the last selected mode on disarm: no takeover


class Answer(StrEnum):
    """What a control tick is answered with."""

    CONTROL = "control"  # the control step's setpoint
    LAST = "last"  # the last setpoint sent, again
    PROOF_OF_LIFE = "proof_of_life"  # level at the current heading


_BEFORE_HAND_BACK = (Phase.CONNECTING, Phase.WAITING_HEALTHY, Phase.PROOF_OF_LIFE, Phase.IN_CONTROL)
TRANSITIONS: dict[tuple[Phase, Event], Phase] = {
    (Phase.CONNECTING, Event.CONNECTED): Phase.WAITING_HEALTHY,
    (Phase.WAITING_HEALTHY, Event.HEALTHY): Phase.PROOF_OF_LIFE,
    (Phase.PROOF_OF_LIFE, Event.TAKE_CONTROL): Phase.IN_CONTROL,
    **{(phase, Event.HAND_BACK): Phase.HANDING_BACK for phase in _BEFORE_HAND_BACK},
    **{(phase, Event.STOPPED): Phase.DONE for phase in Phase if phase != Phase.DONE},
}


def next_phase(phase: Phase, event: Event) -> Phase | None:
    """The phase ``event`` leads to from ``phase``; None: the event changes nothing there."""
    return TRANSITIONS.get((phase, event))


def field_takeover(phase: Phase, mode: str, node_mode: str, armed: bool, auto: bool) -> Takeover:
    """Field mode: the pilot hands the vehicle over by selecting the node's mode while it is armed."""
    if auto or phase != Phase.PROOF_OF_LIFE or mode != node_mode:
        return Takeover.NONE
    return Takeover.TAKE if armed else Takeover.DISARMED


def tick_answer(phase: Phase, sample_ok: bool, have_last: bool, in_node_mode: bool, setpoint: str) -> Answer:
    """In control the control step answers; a rejected sample (any phase: never a heading-0 proof of
    life) or the hand-back's mode change still pending get the last command again; else proof of life.
    Rates are no command to hold (they would keep turning the vehicle)."""
    if phase == Phase.IN_CONTROL and sample_ok:
        return Answer.CONTROL
    if have_last and (not sample_ok or (
            phase == Phase.HANDING_BACK and in_node_mode and setpoint != "rates")):
        return Answer.LAST
    return Answer.PROOF_OF_LIFE


def rest_verdict(since_end_s: float, speed_mps: float) -> str | None:
    """After the trajectory: why the flight is done, once the vehicle is at rest or braking took too long."""
    if since_end_s >= STOP_MAX_S or (since_end_s >= STOP_MIN_S and speed_mps < REST_SPEED_MPS):
        return "trajectory complete, vehicle at rest" if speed_mps < REST_SPEED_MPS \
            else f"trajectory complete, still at {speed_mps:.2f} m/s after {STOP_MAX_S:g} s"
    return None
