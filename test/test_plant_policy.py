"""The plant side's policies: brake, real-time command watchdog, lockstep stepper."""

from __future__ import annotations

import numpy as np

from anat_hw_bridge.plant_policy import Brake, BrakeEvent, CommandWatchdog, LockstepStepper

MS = 1_000_000  # [ns]
TAU = np.array([63.0, 1.0])


def test_brake_starts_on_and_reports_each_change_once():
    """On at start; release and engage report OFF and ON once each, and count engagements."""
    brake = Brake()
    assert brake.on and brake.engage() is None
    assert brake.release() is BrakeEvent.OFF and brake.release() is None
    assert brake.engage() is BrakeEvent.ON and brake.engage() is None
    assert brake.engagements == 1


def test_watchdog_first_tick_only_starts_the_clock():
    """The first tick integrates nothing: there is no interval yet."""
    tick = CommandWatchdog(100 * MS).tick(0)
    assert not tick.step and tick.event is None


def test_watchdog_stays_braked_without_commands():
    """With no command at all, every tick brakes."""
    watchdog = CommandWatchdog(100 * MS)
    watchdog.tick(0)
    for k in range(1, 5):
        assert not watchdog.tick(k * MS).step
    assert watchdog.brake.on


def test_watchdog_applies_a_fresh_command_over_the_elapsed_time():
    """A fresh command is applied over the time since the last tick; the brake comes off."""
    watchdog = CommandWatchdog(100 * MS)
    watchdog.tick(0)
    watchdog.on_command(1 * MS, TAU)
    tick = watchdog.tick(2 * MS)
    assert tick.step and tick.dt_ns == 2 * MS and tick.event is BrakeEvent.OFF
    np.testing.assert_array_equal(tick.tau, TAU)
    assert watchdog.tick(3 * MS).event is None  # released once


def test_watchdog_brakes_once_the_command_is_older_than_the_timeout():
    """A command stamped more than the timeout ago no longer counts: brake on."""
    watchdog = CommandWatchdog(10 * MS)
    watchdog.tick(0)
    watchdog.on_command(0, TAU)
    assert watchdog.tick(10 * MS).step
    tick = watchdog.tick(11 * MS)
    assert not tick.step and tick.event is BrakeEvent.ON


def test_watchdog_does_not_blame_the_command_for_its_own_stall():
    """After a stall of the tick itself, the newest command still applies (it was queued)."""
    watchdog = CommandWatchdog(10 * MS)
    watchdog.tick(0)
    watchdog.on_command(0, TAU)
    tick = watchdog.tick(50 * MS)  # the tick came 50 ms late
    assert tick.step and tick.dt_ns == 50 * MS


def test_watchdog_bounds_one_integration():
    """A very long stall integrates at most max_gap."""
    watchdog = CommandWatchdog(10 * MS, max_gap_ns=200 * MS)
    watchdog.tick(0)
    watchdog.on_command(0, TAU)
    assert watchdog.tick(5000 * MS).dt_ns == 200 * MS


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
