"""The plant side's loop policies: command watchdog, brake, lockstep step.

Pure (every time is an argument [ns], no clock inside), so the mock plant node, the
serial bridge, an emulated microcontroller and a unit test drive the same decisions.

- :class:`Brake`: on until the first command, and whenever commands stop; its
  transitions are reported once each, so a node logs them once.
- :class:`CommandWatchdog` (real time): each tick integrates the time that passed under
  the newest command while that command is fresh (its stamp within ``timeout``), and
  brakes otherwise. After a stall of the tick itself, queued commands have not been
  read yet, so a stalled tick does not count against the command.
- :class:`LockstepStepper`: the simulation owns the time; it advances one period only
  when the command stamped for the current step arrives, republishes the step while it
  waits, and reports a wait longer than ``wait_timeout`` once.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np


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
    """What one real-time tick does: integrate ``tau`` over ``dt_ns`` [ns], or brake."""

    step: bool
    tau: np.ndarray | None
    dt_ns: int
    event: BrakeEvent | None


class CommandWatchdog:
    """Real-time command freshness and brake; ``max_gap_ns`` bounds one integration."""

    def __init__(self, timeout_ns: int, max_gap_ns: int = 1_000_000_000) -> None:
        """No command yet, no tick yet, braked."""
        self.timeout_ns = int(timeout_ns)
        self.max_gap_ns = int(max_gap_ns)
        self.brake = Brake()
        self.command: tuple[int, np.ndarray] | None = None  # (stamp ns, tau)
        self.last_tick_ns: int | None = None

    def on_command(self, stamp_ns: int, tau: np.ndarray) -> None:
        """Store the newest command, stamped ``stamp_ns`` [ns]."""
        self.command = (int(stamp_ns), tau)

    def tick(self, now_ns: int) -> PlantTick:
        """The decision of the tick at ``now_ns`` [ns]."""
        last, self.last_tick_ns = self.last_tick_ns, int(now_ns)
        if last is None:
            return PlantTick(False, None, 0, None)  # the first tick only starts the clock
        dt_ns = int(now_ns) - last
        stalled = dt_ns > self.timeout_ns
        command = self.command
        if (command is not None and dt_ns > 0
                and (stalled or now_ns - command[0] <= self.timeout_ns)):
            # The robot keeps moving while the simulator is late: integrate the time
            # that really passed, bounded so that a very long stall stays cheap.
            return PlantTick(True, command[1], min(dt_ns, self.max_gap_ns),
                             self.brake.release())
        return PlantTick(False, None, max(dt_ns, 0), self.brake.engage())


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
