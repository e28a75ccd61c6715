"""The node's phases on their own (``onboard/mission_state.py``): every transition, takeover, tick answer, rest."""

from __future__ import annotations

import pytest

from rasmc_offboard.onboard.mission_state import (
    REST_SPEED_MPS,
    STOP_MAX_S,
    STOP_MIN_S,
    TRANSITIONS,
    Answer,
    Event,
    Phase,
    Takeover,
    field_takeover,
    next_phase,
    rest_verdict,
    tick_answer,
)

P = Phase


@pytest.mark.parametrize(("phase", "event", "expected"), [
    (P.CONNECTING, Event.CONNECTED, P.WAITING_HEALTHY),
    (P.WAITING_HEALTHY, Event.HEALTHY, P.PROOF_OF_LIFE),
    (P.PROOF_OF_LIFE, Event.TAKE_CONTROL, P.IN_CONTROL),
    (P.CONNECTING, Event.HAND_BACK, P.HANDING_BACK),
    (P.WAITING_HEALTHY, Event.HAND_BACK, P.HANDING_BACK),
    (P.PROOF_OF_LIFE, Event.HAND_BACK, P.HANDING_BACK),
    (P.IN_CONTROL, Event.HAND_BACK, P.HANDING_BACK),
    *[(phase, Event.STOPPED, P.DONE) for phase in Phase if phase != P.DONE],
])
def test_each_transition_of_the_table(phase: Phase, event: Event, expected: Phase) -> None:
    assert next_phase(phase, event) == expected


def test_an_event_a_phase_has_no_entry_for_changes_nothing() -> None:
    assert next_phase(P.WAITING_HEALTHY, Event.TAKE_CONTROL) is None  # no takeover before the vehicle is healthy
    assert next_phase(P.IN_CONTROL, Event.TAKE_CONTROL) is None  # a second takeover
    assert next_phase(P.HANDING_BACK, Event.HAND_BACK) is None  # a hand-back after the hand-back
    assert next_phase(P.DONE, Event.STOPPED) is None
    assert next_phase(P.CONNECTING, Event.HEALTHY) is None  # healthy before the first HEARTBEAT: not yet
    assert all(TRANSITIONS[key] != key[0] for key in TRANSITIONS)  # no self-loops: every entry is logged as a change


def test_the_pilot_hands_over_by_selecting_the_nodes_mode_on_an_armed_vehicle() -> None:
    assert field_takeover(P.PROOF_OF_LIFE, "OFFBOARD", "OFFBOARD", armed=True, auto=False) == Takeover.TAKE
    # PX4 returns to the last selected mode on disarm: OFFBOARD on a disarmed vehicle is no takeover
    assert field_takeover(P.PROOF_OF_LIFE, "OFFBOARD", "OFFBOARD", armed=False, auto=False) == Takeover.DISARMED
    assert field_takeover(P.PROOF_OF_LIFE, "POSCTL", "OFFBOARD", armed=True, auto=False) == Takeover.NONE
    assert field_takeover(P.WAITING_HEALTHY, "OFFBOARD", "OFFBOARD", armed=True, auto=False) == Takeover.NONE
    assert field_takeover(P.IN_CONTROL, "OFFBOARD", "OFFBOARD", armed=True, auto=False) == Takeover.NONE
    # --auto takes control when its mission completes, never from a mode change
    assert field_takeover(P.PROOF_OF_LIFE, "OFFBOARD", "OFFBOARD", armed=True, auto=True) == Takeover.NONE


def test_a_tick_is_answered_by_control_only_in_control_and_never_with_a_heading_0_proof_of_life() -> None:
    assert tick_answer(P.IN_CONTROL, True, True, True, "attitude") == Answer.CONTROL
    # a rejected sample holds the last setpoint in every phase (if there is one)
    for phase in (P.PROOF_OF_LIFE, P.IN_CONTROL, P.HANDING_BACK):
        assert tick_answer(phase, False, True, True, "attitude") == Answer.LAST
    assert tick_answer(P.IN_CONTROL, False, False, True, "attitude") == Answer.PROOF_OF_LIFE
    # the hand-back's mode change still pending: the last command, except body rates (they keep turning)
    assert tick_answer(P.HANDING_BACK, True, True, True, "attitude") == Answer.LAST
    assert tick_answer(P.HANDING_BACK, True, True, True, "rates") == Answer.PROOF_OF_LIFE
    assert tick_answer(P.HANDING_BACK, True, True, False, "attitude") == Answer.PROOF_OF_LIFE
    assert tick_answer(P.PROOF_OF_LIFE, True, True, True, "attitude") == Answer.PROOF_OF_LIFE


def test_the_flight_is_done_at_rest_after_the_minimum_braking_time_or_at_the_maximum() -> None:
    slow, fast = REST_SPEED_MPS / 2, REST_SPEED_MPS * 5
    assert rest_verdict(STOP_MIN_S - 0.01, slow) is None  # at rest, but braking just began
    assert rest_verdict(STOP_MIN_S, slow) == "trajectory complete, vehicle at rest"
    assert rest_verdict(STOP_MAX_S - 0.01, fast) is None
    assert rest_verdict(STOP_MAX_S, fast) == f"trajectory complete, still at {fast:.2f} m/s after {STOP_MAX_S:g} s"
