"""The hand-back's waits (``onboard/wait_clock.py``): polled, or tick by tick with each answer held."""

from __future__ import annotations

import asyncio
import time

from rasmc_offboard.onboard.wait_clock import HOLD_MAX_S, WaitClock


def test_a_deadline_passes_on_the_vehicles_clock_before_the_wall() -> None:
    vehicle = [10.0]
    clock = WaitClock(lambda: vehicle[0])
    deadline = clock.deadline(30.0)
    assert not deadline.passed()
    vehicle[0] = 39.9
    assert not deadline.passed()
    vehicle[0] = 40.0
    assert deadline.passed()  # 30 s of simulated time in no wall time at all


def test_a_deadline_passes_on_the_wall_when_the_vehicle_has_no_clock() -> None:
    deadline = WaitClock().deadline(0.05)
    assert not deadline.passed()
    time.sleep(0.06)
    assert deadline.passed()


def test_without_ticks_answers_go_out_at_once_and_a_step_is_a_poll() -> None:
    async def run() -> list[str]:
        clock, sent = WaitClock(), []
        clock.hold_answers()  # not following ticks: nothing to hold for
        clock.answer(lambda: sent.append("answer"))
        await asyncio.wait_for(clock.step(), 1.0)
        return sent

    assert asyncio.run(run()) == ["answer"]


def test_a_held_answer_goes_out_after_what_the_waiting_task_sent_for_its_tick() -> None:
    """The order on the wire: tick 1's answer, then (the hand-back having seen tick 2) its command, then
    tick 2's answer; the waiting task wakes once per tick."""

    async def run() -> list[str]:
        clock, wire = WaitClock(), []
        clock.follow_ticks()
        clock.hold_answers()

        async def hand_back() -> None:
            for tick in (1, 2):
                await clock.step()
                wire.append(f"command after tick {tick}")

        task = asyncio.ensure_future(hand_back())
        await asyncio.sleep(0)  # the task now waits for a tick
        for tick in (1, 2):
            clock.answer(lambda tick=tick: wire.append(f"answer {tick}"))
            assert f"answer {tick}" not in wire  # held
            clock.ticked()
            await asyncio.sleep(0.01)
        await task
        assert wire[-1] == "command after tick 2"  # the task ended without another step: still held
        clock.stop_holding()
        return wire

    assert asyncio.run(run()) == ["command after tick 1", "answer 1", "command after tick 2", "answer 2"]


def test_an_answer_held_with_nobody_looking_goes_out_after_hold_max_s() -> None:
    async def run() -> tuple[list[float], float]:
        clock, sent = WaitClock(), []
        clock.follow_ticks()
        clock.hold_answers()
        started = time.monotonic()
        clock.answer(lambda: sent.append(time.monotonic() - started))
        await asyncio.sleep(HOLD_MAX_S / 2)
        early = list(sent)
        await asyncio.sleep(HOLD_MAX_S)
        return early, sent[0] if sent else -1.0

    early, after = asyncio.run(run())
    assert early == [] and after >= HOLD_MAX_S


def test_a_second_answer_pushes_out_the_one_still_held_first() -> None:
    async def run() -> list[int]:
        clock, sent = WaitClock(), []
        clock.follow_ticks()
        clock.hold_answers()
        clock.answer(lambda: sent.append(1))
        clock.answer(lambda: sent.append(2))
        first = list(sent)
        clock.stop_holding()
        clock.answer(lambda: sent.append(3))  # no longer holding: at once
        return first + sent

    assert asyncio.run(run()) == [1, 1, 2, 3]
