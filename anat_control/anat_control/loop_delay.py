"""How late the controller's loop runs, and when that is too late for its gains. Pure.

A command acts from when the drive applies it until the next one, and answers a state
measured before it was computed, so a loop on a starved host (states answered tens of
ms after they were measured, commands tens of ms apart) has a delay far above its
period. The paper's joint-1 gains (kp = kd = 80) take 12.9 ms of it
(:func:`anat_description.hold.delay_margin`); beyond it their own feedback throws the
robot, whatever bounds the command. So the controller measures the delay on its own
clock and leaves tracking for its safe hold, whose bandwidth it lowers to suit the
delay, until the loop runs in time again:

- :class:`LoopDelay`: each command's delay, the wait of the state it answers in the
  queue (its lag above the recent floor, :class:`anat_ros_util.stamps.QueueLag`) plus
  its time from arrival to the command, plus half the time since the previous command
  (a command held over an interval acts on average half of it late; at most
  ``max_interval``: what a gap adds is the lost state's business), over the last
  ``window`` of commands.
- :class:`SlowLoopGuard`: slow once their median leaves the gains less than LEAVE_KEEP
  of phase margin, over a full window; in time again once it has left them RESUME_KEEP
  for ``recover``.

:func:`guard_for` builds the guard of a set of gains.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from anat_description.hold import delay_margin
from anat_description.validation import require_positive

#: [rad] The phase margin below which the tracking gains are left for the safe hold.
LEAVE_KEEP = np.radians(20.0)
#: [rad] The margin they must keep again (for ``recover`` s) before tracking resumes.
RESUME_KEEP = np.radians(40.0)
#: The quantile of the loop's delays the safe hold is made for (:func:`hold_delay`).
HOLD_QUANTILE = 0.9


def hold_delay(high_ns: float, period_ns: int) -> float:
    """The delay [s] the safe hold's bandwidth is chosen for (GravityHold.limit_delay).

    The hold is what is left when all else failed, so it is made for the loop's worse
    commands, not its typical one: the window's HOLD_QUANTILE ``high_ns`` [ns], plus one
    control period ``period_ns`` [ns] that this node cannot see, the drive's own
    sampling (a command waits in the drive for its next tick; a state is measured at a
    tick and sent after it).
    """
    return (float(high_ns) + float(period_ns)) * 1e-9


def tracking_allowance(kp: tuple[float, ...] | np.ndarray, kd: tuple[float, ...] | np.ndarray,
                       keep: float = LEAVE_KEEP) -> float:
    """The loop delay [s] the tracking gains take keeping ``keep`` (eq. (20) per joint).

    The least over the joints; the paper's gains: 15.1 ms keeping 20 degrees (joint 1),
    10.8 ms keeping 40.
    """
    return float(np.min(delay_margin(np.asarray(kp), np.asarray(kd), keep)))


class LoopDelay:
    """Each command's delay [ns] over the last ``window_ns``, and their quantiles."""

    def __init__(self, window_ns: int = 500_000_000,
                 max_interval_ns: int = 50_000_000) -> None:
        """No command yet."""
        self.window_ns = int(window_ns)
        self.max_interval_ns = int(max_interval_ns)
        self._rows: deque[tuple[int, int]] = deque()  # (sent, delay), oldest first
        self.last_sent_ns: int | None = None

    def sent(self, sent_ns: int, age_ns: int) -> None:
        """A command sent at ``sent_ns`` [ns], answering a state ``age_ns`` [ns] old."""
        sent_ns = int(sent_ns)
        if self.last_sent_ns is not None:
            interval = min(max(sent_ns - self.last_sent_ns, 0), self.max_interval_ns)
            # A command held over the interval acts on average half of it late.
            self._rows.append((sent_ns, max(int(age_ns), 0) + interval // 2))
        self.last_sent_ns = sent_ns
        rows = self._rows
        while rows and rows[0][0] <= sent_ns - self.window_ns:
            rows.popleft()

    def quantiles_ns(self, *q: float) -> list[float]:
        """The window's delays [ns] at the quantiles ``q`` in [0, 1] (0 before two commands).

        The guard leaves tracking on the median, not the mean: a single gap of the loop
        is a disturbance its feedback rejects, a delay most of its commands have is one
        it lives with.
        """
        if not self._rows:
            return [0.0] * len(q)
        return [float(x) for x in np.quantile([d for _, d in self._rows], q)]

    @property
    def full(self) -> bool:
        """Whether the window's commands span at least half of it."""
        rows = self._rows
        return bool(rows) and 2 * (rows[-1][0] - rows[0][0]) >= self.window_ns


class SlowLoopGuard:
    """Slow: the median delay above ``leave`` [s]; in time: below ``resume`` for ``recover`` s.

    Judged every ``every`` [s] of commands (the median costs a sort of the window).
    """

    def __init__(self, leave: float, resume: float, recover: float = 1.0,
                 every: float = 0.05) -> None:
        """In time, to begin with."""
        require_positive('loop delay allowance', leave)
        require_positive('loop delay to resume at', resume)
        self.allowance_ns = leave * 1e9
        self.resume_ns = min(resume, leave) * 1e9
        self.recover_ns = int(recover * 1e9)
        self.every_ns = int(every * 1e9)
        self.slow = False
        self.delay_ns = 0.0  # [ns] the median delay at the last judgement
        self.high_ns = 0.0  # [ns] its HOLD_QUANTILE at the last judgement
        self._judged_ns: int | None = None
        self._below_since: int | None = None

    def update(self, now_ns: int, delay: LoopDelay) -> bool | None:
        """Judge at ``now_ns`` [ns]: True just turned slow, False just in time again, else None."""
        if self._judged_ns is not None and now_ns - self._judged_ns < self.every_ns:
            return None
        self._judged_ns = int(now_ns)
        median, self.high_ns = delay.quantiles_ns(0.5, HOLD_QUANTILE)
        self.delay_ns = median
        if not self.slow:
            if delay.full and median > self.allowance_ns:
                self.slow, self._below_since = True, None
                return True
            return None
        if median >= self.resume_ns:
            self._below_since = None
            return None
        if self._below_since is None:
            self._below_since = int(now_ns)
        if now_ns - self._below_since >= self.recover_ns:
            self.slow = False
            return False
        return None


def guard_for(kp: tuple[float, ...] | np.ndarray, kd: tuple[float, ...] | np.ndarray
              ) -> SlowLoopGuard:
    """The slow-loop guard of the tracking gains ``kp`` [1/s^2], ``kd`` [1/s]."""
    return SlowLoopGuard(tracking_allowance(kp, kd, LEAVE_KEEP),
                         tracking_allowance(kp, kd, RESUME_KEEP))

