"""The plant side's policies: brake, real-time command watchdog, lockstep stepper."""

from __future__ import annotations

import numpy as np
import pytest

from anat_hw_bridge.plant_policy import (
    AnswerMonitor,
    Brake,
    BrakeEvent,
    CommandWatchdog,
    LateGrace,
    LockstepStepper,
)

MS = 1_000_000  # [ns]
TAU = np.array([63.0, 1.0])


def test_brake_starts_on_and_reports_each_change_once():
    """On at start; release and engage report OFF and ON once each, and count engagements."""
    brake = Brake()
    assert brake.on and brake.engage() is None
    assert brake.release() is BrakeEvent.OFF and brake.release() is None
    assert brake.engage() is BrakeEvent.ON and brake.engage() is None
    assert brake.engagements == 1


TOLERANCE = 500 * MS


def test_watchdog_first_tick_only_starts_the_clock():
    """The first tick integrates nothing: there is no interval yet."""
    tick = CommandWatchdog(100 * MS, TOLERANCE).tick(0)
    assert not tick.step and tick.event is None


def test_watchdog_stays_engaged_without_commands():
    """With no command at all, every tick is the command-loss reaction, over its time."""
    watchdog = CommandWatchdog(100 * MS, TOLERANCE)
    watchdog.tick(0)
    for k in range(1, 5):
        tick = watchdog.tick(k * MS)
        assert not tick.step and tick.dt_ns == MS
    assert watchdog.brake.on


def test_watchdog_applies_a_fresh_command_over_the_elapsed_time():
    """A fresh command is applied over the time since the last tick; the reaction ends."""
    watchdog = CommandWatchdog(100 * MS, TOLERANCE)
    watchdog.tick(0)
    assert watchdog.on_command(1 * MS, 1 * MS, TAU) is None
    tick = watchdog.tick(2 * MS)
    assert tick.step and tick.dt_ns == 2 * MS and tick.event is BrakeEvent.OFF
    np.testing.assert_array_equal(tick.tau, TAU)
    assert watchdog.tick(3 * MS).event is None  # released once


def test_watchdog_engages_once_the_command_arrived_longer_ago_than_the_timeout():
    """A command that arrived more than the timeout ago no longer counts."""
    watchdog = CommandWatchdog(10 * MS, TOLERANCE)
    watchdog.tick(0)
    watchdog.on_command(0, 0, TAU)
    assert watchdog.tick(10 * MS).step
    tick = watchdog.tick(11 * MS)
    assert not tick.step and tick.event is BrakeEvent.ON


def test_a_late_command_is_not_applied_and_ends_the_one_in_force_after_its_grace():
    """Late (the caller's judgement): not applied; the command in force lasts the grace.

    A loop that only answers late hands over to the drive's reaction after the grace,
    not after the whole timeout; an on-time command lifts the grace. A late command's
    stamp is still checked.
    """
    watchdog = CommandWatchdog(100 * MS, TOLERANCE)
    watchdog.tick(0)
    assert watchdog.on_command(0, 0, TAU) is None
    assert watchdog.on_command(1 * MS, 2 * MS, 2 * TAU, late_grace_ns=20 * MS) is None
    tick = watchdog.tick(3 * MS)
    assert tick.step
    np.testing.assert_array_equal(tick.tau, TAU)  # the late one was not applied
    assert watchdog.on_command(5 * MS, 10 * MS, 3 * TAU, late_grace_ns=20 * MS) is None
    assert watchdog.tick(22 * MS).step  # the first late one's grace: 2 + 20 ms
    tick = watchdog.tick(23 * MS)
    assert not tick.step and tick.event is BrakeEvent.ON  # not the 100 ms timeout
    assert watchdog.on_command(23 * MS, 24 * MS, 4 * TAU) is None  # on time again
    tick = watchdog.tick(30 * MS)
    assert tick.step and tick.event is BrakeEvent.OFF
    np.testing.assert_array_equal(tick.tau, 4 * TAU)
    assert watchdog.tick(120 * MS).step  # no grace left: the timeout again
    assert watchdog.on_command(10 * TOLERANCE, 121 * MS, TAU, late_grace_ns=20 * MS)
    assert watchdog.tick(123 * MS).step  # a refused stamp changes nothing


def test_watchdog_judges_by_arrival_not_by_the_stamp():
    """A stamp in the future does not keep a command fresh: the arrival counts."""
    watchdog = CommandWatchdog(10 * MS, TOLERANCE)
    watchdog.tick(0)
    watchdog.on_command(400 * MS, 0, TAU)  # stamped 0.4 s ahead, within the tolerance
    assert watchdog.tick(5 * MS).step
    assert not watchdog.tick(11 * MS).step  # 11 ms after its arrival: stale


@pytest.mark.parametrize('offset_ms', [100_000, -100_000, 501, -501])
def test_watchdog_refuses_a_stamp_beyond_the_tolerance(offset_ms):
    """A stamp further than the tolerance from the arrival is refused, with the offset."""
    watchdog = CommandWatchdog(10 * MS, TOLERANCE)
    watchdog.tick(0)
    reason = watchdog.on_command(1000 * MS + offset_ms * MS, 1000 * MS, TAU)
    assert reason is not None and f'{offset_ms * 1e-3:+.3f} s' in reason
    assert watchdog.command is None and not watchdog.tick(1001 * MS).step


def test_watchdog_does_not_apply_the_last_command_over_its_own_stall():
    """After a 2 s stall of the tick, the old command is not applied over the stall.

    (Before: a plant that stalled right after its controller died applied the dead
    controller's torque for the whole stall.) A command read after the stall counts.
    """
    watchdog = CommandWatchdog(10 * MS, TOLERANCE)
    watchdog.tick(0)
    watchdog.on_command(0, 0, TAU)
    assert watchdog.tick(1 * MS).step
    tick = watchdog.tick(2001 * MS)
    assert not tick.step and tick.event is BrakeEvent.ON
    assert tick.dt_ns == watchdog.max_gap_ns  # the reaction acts over the (bounded) stall
    watchdog.on_command(1999 * MS, 2001 * MS, TAU)  # queued during the stall, read now
    assert watchdog.tick(2002 * MS).step


def test_watchdog_bounds_one_integration():
    """A very long stall integrates at most max_gap."""
    watchdog = CommandWatchdog(10 * MS, TOLERANCE, max_gap_ns=200 * MS)
    watchdog.tick(0)
    watchdog.on_command(0, 4999 * MS - 1, TAU)  # arrived just before the tick
    assert watchdog.tick(4999 * MS).dt_ns == 200 * MS


def test_lockstep_steps_only_on_the_command_for_the_current_step():
    """Only the command stamped t_k advances the step; stale or future ones are ignored."""
    stepper = LockstepStepper(MS, 500 * MS)
    stepper.start(0)
    assert stepper.on_command(1 * MS, 10) == (False, None)
    assert stepper.on_command(0, 20) == (True, BrakeEvent.OFF)
    assert stepper.t_ns == MS
    assert stepper.on_command(0, 30) == (False, None)  # an answer to an older step
    assert stepper.on_command(MS, 40) == (True, None)
    assert stepper.t_ns == 2 * MS


def test_lockstep_republishes_while_waiting_and_reports_the_timeout_once():
    """Waiting: republish every 100 ms; a wait beyond the timeout is reported once."""
    stepper = LockstepStepper(MS, 500 * MS)
    stepper.start(0)
    stepper.published(0)
    assert stepper.poll(50 * MS) == (False, False)
    assert stepper.poll(150 * MS) == (True, False)
    stepper.published(150 * MS)
    assert stepper.poll(600 * MS) == (True, True)
    stepper.published(600 * MS)
    assert stepper.poll(650 * MS) == (False, False)  # reported once
    assert stepper.timed_out
    stepper.on_command(0, 700 * MS)
    assert not stepper.timed_out  # a step ends the wait
    assert stepper.poll(1000 * MS) == (True, False)


def test_answers_on_time_late_and_skipped_periods_are_counted():
    """Answered before the next state: on time; after: late; skipped periods: missed.

    Latency runs from the state's send to the command's arrival, on the plant's clock.
    """
    answers = AnswerMonitor(period_ns=1 * MS)
    answers.published(-2 * MS, sent_ns=8 * MS)  # before the loop closed: not counted
    answers.published(-1 * MS, sent_ns=9 * MS)
    answers.published(0, sent_ns=10 * MS)
    assert answers.answered(0, arrival_ns=10 * MS + 300_000) == 300_000  # on time
    answers.published(1 * MS, sent_ns=11 * MS)
    answers.published(2 * MS, sent_ns=12 * MS)  # period 1 closes unanswered ...
    assert answers.answered(1 * MS, arrival_ns=12 * MS + 100_000) == 1_100_000  # ... late
    assert answers.answered(1 * MS, arrival_ns=12 * MS + 200_000) is None  # answered once
    assert answers.answered(77 * MS, arrival_ns=12 * MS) is None  # not a state of ours
    answers.published(5 * MS, sent_ns=15 * MS)  # the tick came late: 3 and 4 skipped
    report = answers.report()
    assert (report.periods, report.sent) == (5, 3)  # closed: 0..4 on the timeline
    assert (report.on_time, report.late, report.missed) == (1, 1, 4)
    assert report.on_time_fraction == pytest.approx(0.2)
    assert report.latency_p50_ms == pytest.approx(0.305)  # the bin's upper edge, 5 us bins
    assert report.latency_p99_ms == pytest.approx(1.105)
    assert report.latency_max_ms == pytest.approx(1.1)  # exact
    assert report.latency_max_at_s == pytest.approx(0.001)  # state 1, 1 ms after state 0


def test_answer_report_before_any_period():
    """No period closed yet: nothing on time, no latency."""
    report = AnswerMonitor(period_ns=MS).report()
    assert report.periods == 0 and report.on_time_fraction == 0.0
    assert np.isnan(report.latency_p99_ms)


def test_loop_closes_when_the_first_command_arrives():
    """A late first answer (the controller starting) is start-up: the count begins then."""
    answers = AnswerMonitor(period_ns=MS)
    answers.published(0, sent_ns=0)
    answers.published(1 * MS, sent_ns=1 * MS)
    assert answers.answered(0, arrival_ns=1 * MS + 100_000) is None  # start-up
    assert answers.answered(1 * MS, arrival_ns=1 * MS + 200_000) == 200_000
    answers.published(2 * MS, sent_ns=2 * MS)
    report = answers.report()
    assert (report.periods, report.on_time, report.late, report.missed) == (1, 1, 0, 0)
    assert report.latency_max_ms == pytest.approx(0.2)


def test_the_age_of_an_answered_state_is_the_loops_delay_on_this_clock():
    """age(stamp): how long ago the state stamped so went out; None for unknown stamps."""
    answers = AnswerMonitor(1_000_000)
    answers.published(5_000_000, 100_000_000)
    answers.published(6_000_000, 101_000_000)
    assert answers.age(5_000_000, 112_500_000) == 12_500_000
    assert answers.age(6_000_000, 101_400_000) == 400_000
    assert answers.age(7_000_000, 101_400_000) is None  # newer than any it sent
    assert answers.age(4_000_000, 101_400_000) is None  # before the first: by hand
    answers.answered(6_000_000, 101_400_000)
    assert answers.age(6_000_000, 101_500_000) is None  # answered: no longer open
    # Older than every state kept (keep 64): at least as old as the oldest kept.
    for k in range(7, 80):
        answers.published(k * 1_000_000, 100_000_000 + k * 1_000_000)
    oldest_stamp, oldest_sent = next(iter(answers.open.items()))
    assert oldest_stamp > 5_000_000
    assert answers.age(5_000_000, 200_000_000) == 200_000_000 - oldest_sent


def test_late_grace_keeps_the_earliest_deadline_until_an_on_time_command():
    """Two late commands: the first one's deadline holds; an on-time one lifts it."""
    grace = LateGrace()
    assert not grace.expired(10**12)
    grace.late(2 * MS, 20 * MS)
    grace.late(10 * MS, 20 * MS)
    assert not grace.expired(22 * MS) and grace.expired(23 * MS)
    grace.on_time()
    assert not grace.expired(10**12)
