"""The plant side's loop policies: command watchdog, brake, lockstep step.

Pure (every time is an argument [ns], no clock inside), so the mock plant node, the
serial bridge, an emulated microcontroller and a unit test drive the same decisions.

- :class:`Brake`: whether the drive's command-loss reaction (:mod:`.command_loss`:
  hold, brake or zero) is engaged: from the start until the first command, and whenever
  commands stop; its transitions are reported once each, so a node logs them once.
- :class:`CommandWatchdog` (real time): freshness by arrival on the receiver's clock,
  stamps checked against it; each tick integrates the time that passed under the newest
  fresh command, or under the command-loss reaction.
- :class:`LockstepStepper`: the simulation owns the time; it advances one period only
  when the command stamped for the current step arrives, republishes the step while it
  waits, and reports a wait longer than ``wait_timeout`` once.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from anat_ros_util.stamps import stamp_refusal


class BrakeEvent(Enum):
    """A change of the brake, for the log."""

    ON = 'brake on'
    OFF = 'brake off'


class Brake:
    """On until released; ``engage``/``release`` return the change, or None."""

    def __init__(self) -> None:
        """Start braked: nothing is applied before the first command."""
        self.on = True
        self.engagements = 0

    def engage(self) -> BrakeEvent | None:
        """Brake; BrakeEvent.ON if it was off."""
        if self.on:
            return None
        self.on = True
        self.engagements += 1
        return BrakeEvent.ON

    def release(self) -> BrakeEvent | None:
        """Release; BrakeEvent.OFF if it was on."""
        if not self.on:
            return None
        self.on = False
        return BrakeEvent.OFF


@dataclass(frozen=True)
class PlantTick:
    """One real-time tick: ``tau`` (``step``) or the command-loss reaction over ``dt_ns``."""

    step: bool
    tau: np.ndarray | None
    dt_ns: int
    event: BrakeEvent | None


class LateGrace:
    """After a command refused as late, how long the one in force may still act.

    A loop that answers too late hands over to the drive's reaction within the grace,
    not after the whole command timeout; an on-time command lifts it. Pure.
    """

    def __init__(self) -> None:
        """No late command: no deadline."""
        self.deadline_ns: int | None = None

    def late(self, arrival_ns: int, grace_ns: int) -> None:
        """A late command arrived at ``arrival_ns``: the one in force ends ``grace_ns`` on."""
        deadline = int(arrival_ns) + int(grace_ns)
        if self.deadline_ns is None or deadline < self.deadline_ns:
            self.deadline_ns = deadline

    def on_time(self) -> None:
        """An on-time command: no deadline."""
        self.deadline_ns = None

    def expired(self, now_ns: int) -> bool:
        """Whether at ``now_ns`` the command in force is past its grace."""
        return self.deadline_ns is not None and now_ns > self.deadline_ns


class CommandWatchdog:
    """Real-time command freshness, judged by arrival on the receiver's clock.

    A command counts from when it arrived (``arrival_ns``), never from its sender's
    stamp: a stamp in the future would keep it fresh for ever. The stamp must still lie
    within ``stamp_tolerance_ns`` of the arrival, or the command is refused (a clock
    that jumped, a sender on another clock, a forged message). Each tick integrates the
    time that passed under the newest command while it is fresh (arrived within
    ``timeout_ns``); otherwise the drive's command-loss reaction takes over, for that
    time too. So after a stall of the tick itself (the process did not run) the last
    command is not applied over the stall; the commands queued meanwhile count from
    when they are read. ``max_gap_ns`` bounds one integration. A command refused as
    late (it answers a state that went out too long ago, the caller's judgement) is not
    applied, and it shortens the life of the one in force, computed from an older state
    still: that one stays fresh for at most ``late_grace_ns`` after the refusal, unless
    an on-time command comes (a loop too slow for the drive hands over to the drive's
    reaction within that grace, not after the whole timeout).
    """

    def __init__(self, timeout_ns: int, stamp_tolerance_ns: int,
                 max_gap_ns: int = 1_000_000_000) -> None:
        """No command yet, no tick yet, the reaction engaged."""
        self.timeout_ns = int(timeout_ns)
        self.stamp_tolerance_ns = int(stamp_tolerance_ns)
        self.max_gap_ns = int(max_gap_ns)
        self.brake = Brake()
        self.command: tuple[int, np.ndarray] | None = None  # (arrival ns, tau)
        self.grace = LateGrace()  # after a late command, the one in force ends here
        self.last_tick_ns: int | None = None

    def on_command(self, stamp_ns: int, arrival_ns: int, tau: np.ndarray,
                   late_grace_ns: int | None = None) -> str | None:
        """Store the command stamped ``stamp_ns`` that arrived at ``arrival_ns`` [ns].

        ``late_grace_ns`` not None: the caller found it late; it is not stored, and the
        command in force ends ``late_grace_ns`` after this arrival at the latest.
        Returns None, or why it was refused (its stamp too far from the arrival).
        """
        refusal = stamp_refusal(stamp_ns, arrival_ns, self.stamp_tolerance_ns)
        if refusal is not None:
            return refusal
        if late_grace_ns is None:
            self.command = (int(arrival_ns), tau)
            self.grace.on_time()
        else:
            self.grace.late(arrival_ns, late_grace_ns)
        return None

    def fresh(self, now_ns: int) -> bool:
        """Whether at ``now_ns`` the newest command arrived within the timeout.

        (And, after a late one, within its grace.)
        """
        return (self.command is not None and now_ns - self.command[0] <= self.timeout_ns
                and not self.grace.expired(now_ns))

    def tick(self, now_ns: int) -> PlantTick:
        """The decision of the tick at ``now_ns`` [ns]."""
        last, self.last_tick_ns = self.last_tick_ns, int(now_ns)
        if last is None:
            return PlantTick(False, None, 0, None)  # the first tick only starts the clock
        dt_ns = min(max(int(now_ns) - last, 0), self.max_gap_ns)
        if self.command is not None and dt_ns > 0 and self.fresh(now_ns):
            return PlantTick(True, self.command[1], dt_ns, self.brake.release())
        return PlantTick(False, None, dt_ns, self.brake.engage())


class LockstepStepper:
    """Lockstep time: step ``t_ns`` advances by ``period_ns`` per matching command."""

    def __init__(self, period_ns: int, wait_timeout_ns: int,
                 republish_ns: int = 100_000_000) -> None:
        """At step 0, braked, waiting since ``wait_since_ns`` (set by :meth:`start`)."""
        self.period_ns = int(period_ns)
        self.wait_timeout_ns = int(wait_timeout_ns)
        self.republish_ns = int(republish_ns)
        self.t_ns = 0
        self.brake = Brake()
        self.wait_since_ns = 0
        self.last_publish_ns = 0
        self.timed_out = False

    def start(self, wall_ns: int) -> None:
        """The wait for the first command begins at ``wall_ns`` [ns, steady clock]."""
        self.wait_since_ns = int(wall_ns)

    def on_command(self, stamp_ns: int, wall_ns: int) -> tuple[bool, BrakeEvent | None]:
        """True if the command answers the current step: then the step advances.

        An answer to an older step is stale and ignored. The second value is the
        brake's change (the first command releases it).
        """
        if stamp_ns != self.t_ns:
            return False, None
        self.t_ns += self.period_ns
        self.wait_since_ns = int(wall_ns)
        self.timed_out = False
        return True, self.brake.release()

    def published(self, wall_ns: int) -> None:
        """The current step's state went out at ``wall_ns`` [ns]."""
        self.last_publish_ns = int(wall_ns)

    def poll(self, wall_ns: int) -> tuple[bool, bool]:
        """While waiting: (republish the step now, the wait just exceeded the timeout)."""
        republish = wall_ns - self.last_publish_ns > self.republish_ns
        timeout = not self.timed_out and wall_ns - self.wait_since_ns > self.wait_timeout_ns
        if timeout:
            self.timed_out = True
        return republish, timeout


@dataclass(frozen=True)
class AnswerReport:
    """The real-time loop as the plant saw it, from the first period.

    ``periods`` [count] the periods of the timeline so far (from the moment the loop
    closed, the arrival of the first command, to the newest state, at the nominal
    period; before it the controller was still starting), ``sent`` the states that went
    out (a tick that came more than a
    period late skips periods: sent < periods); ``on_time`` answered before the next
    state went out, ``late`` answered after it, ``missed`` the periods without an answer
    in time, skipped ones included. Latencies [ms] run from a state's send to the
    arrival of the command that answers it, both on the plant's own clock (the command
    carries the state's stamp, which the plant itself wrote).
    """

    periods: int
    sent: int
    on_time: int
    late: int
    missed: int
    latency_p50_ms: float
    latency_p99_ms: float
    latency_max_ms: float
    latency_max_at_s: float  # [s] after the loop closed

    @property
    def on_time_fraction(self) -> float:
        """on_time / periods: of the nominal periods, those answered in time."""
        return self.on_time / self.periods if self.periods else 0.0

    def values(self) -> dict[str, str]:
        """The figures as /diagnostics key/values (the mock plant's and the bridge's)."""
        return {'periods': str(self.periods), 'states_sent': str(self.sent),
                'answered_on_time': str(self.on_time),
                'answered_late': str(self.late), 'missed_periods': str(self.missed),
                'on_time_fraction': f'{self.on_time_fraction:.5f}',
                'command_latency_p50_ms': f'{self.latency_p50_ms:.3f}',
                'command_latency_p99_ms': f'{self.latency_p99_ms:.3f}',
                'command_latency_max_ms': f'{self.latency_max_ms:.3f}',
                'command_latency_max_at_s': f'{self.latency_max_at_s:.3f}'}


class AnswerMonitor:
    """Which states got their command within the period, and how fast.

    :meth:`published` opens a period at the stamp the plant sent (its own clock),
    closing the previous one; :meth:`answered` takes a command's stamp and arrival time.
    Only commands for one of the last ``keep`` stamps count (others are not answers).
    ``period_ns`` [ns] is the nominal period, which counts the periods a late tick
    skipped. Latencies go into a histogram of ``bin_ns`` bins up to ``bins`` x ``bin_ns``
    (the percentiles' resolution; the maximum is exact), so that memory and the cost of a
    report stay fixed however long the robot runs.
    """

    def __init__(self, period_ns: int, keep: int = 64, bin_ns: int = 5_000,
                 bins: int = 20_000) -> None:
        """Nothing sent yet."""
        self.period_ns = int(period_ns)
        self.first: int | None = None  # the state open when the first command came [ns]
        self.keep = int(keep)
        self.bin_ns = int(bin_ns)
        self.histogram = [0] * int(bins)  # the last bin holds everything beyond
        self.open: dict[int, int] = {}  # stamp -> send time [ns], newest last
        self.first_sent: int | None = None  # the stamp of the first state sent
        self.current: int | None = None  # stamp of the open period
        self.answered_current = False
        self.periods = self.on_time = self.late = 0
        self.max_latency_ns = -1
        self.max_latency_stamp_ns = 0

    def published(self, stamp_ns: int, sent_ns: int) -> None:
        """A state stamped ``stamp_ns`` went out at ``sent_ns`` [ns]; the last period closes."""
        if self.current is not None and self.first is not None:
            self.periods += 1
            self.on_time += int(self.answered_current)
        self.current, self.answered_current = int(stamp_ns), False
        if self.first_sent is None:
            self.first_sent = int(stamp_ns)
        self.open[int(stamp_ns)] = int(sent_ns)
        if len(self.open) > self.keep:
            del self.open[next(iter(self.open))]

    def age(self, stamp_ns: int, now_ns: int) -> int | None:
        """How long ago [ns] the state stamped ``stamp_ns`` went out; None if unknown.

        A command answering it carries the state's age: the loop's whole delay, both
        ways, on this side's clock alone. A stamp older than every state still kept (but
        not older than the first one sent) answers a state at least as old as the oldest
        kept: that age is returned. A stamp newer than them, or before the first state,
        is no answer of this loop (a command published by hand): None.
        """
        stamp = int(stamp_ns)
        sent = self.open.get(stamp)
        if sent is not None:
            return int(now_ns) - sent
        if self.open and self.first_sent is not None:
            oldest_stamp, oldest_sent = next(iter(self.open.items()))
            if self.first_sent <= stamp < oldest_stamp:
                return int(now_ns) - oldest_sent
        return None

    def answered(self, stamp_ns: int, arrival_ns: int) -> int | None:
        """A command answering ``stamp_ns`` arrived at ``arrival_ns``: its latency [ns]."""
        sent = self.open.pop(int(stamp_ns), None)
        if sent is None:
            return None  # not one of ours, or answered already
        if self.first is None:
            # The loop is closed: the periods count from the state now open. The first
            # answer (the controller's first callback) is start-up, not a period.
            self.first = self.current
            if int(stamp_ns) != self.current:
                return None
        latency = int(arrival_ns) - sent
        self.histogram[min(max(latency, 0) // self.bin_ns, len(self.histogram) - 1)] += 1
        if latency > self.max_latency_ns:
            self.max_latency_ns, self.max_latency_stamp_ns = latency, int(stamp_ns)
        if int(stamp_ns) == self.current:
            self.answered_current = True
        else:
            self.late += 1
        return latency

    def report(self) -> AnswerReport:
        """The figures of the closed periods so far (the open one is not counted).

        A percentile is the upper edge of the histogram bin it falls in.
        """
        counts = np.cumsum(self.histogram)
        nan = float('nan')
        p50 = p99 = top = at = nan
        if counts[-1] > 0:
            p50, p99 = ((float(np.searchsorted(counts, f * counts[-1])) + 1) * self.bin_ns
                        * 1e-6 for f in (0.5, 0.99))
            top = self.max_latency_ns * 1e-6
            at = (self.max_latency_stamp_ns - (self.first or 0)) * 1e-9
        timeline = 0
        if self.first is not None and self.current is not None:
            timeline = round((self.current - self.first) / self.period_ns)
        periods = max(timeline, self.periods)
        return AnswerReport(periods, self.periods, self.on_time, self.late,
                            periods - self.on_time, p50, p99, top, at)
