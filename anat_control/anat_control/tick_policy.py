"""The controller's tick policy: when to command, against which reference, when to hold.

Pure (time is an argument, no clock inside), so the controller node, a bridge, an
emulator and a unit test drive the same decisions. As in ros2_controllers' joint
trajectory controller, inputs are only stored (``on_state``, ``add_reference``) and the
decision is taken in one place, :meth:`ControllerTickPolicy.decide`:

- realtime, trigger 'state': each state is answered on arrival, at the receiver's
  time; trigger 'timer': a timer decides at its time with the newest state;
- no state yet, or (realtime) none that arrived within ``state_timeout`` on the
  receiver's clock (never judged by its stamp): no command (:attr:`TickKind.NO_STATE`);
  the drive's command-loss reaction takes over;
- a reference that covers the tick time (interpolated, or the newest point for up to
  ``reference_timeout`` beyond it): track it (:attr:`TickKind.TRACK`);
- none, or an emergency stop latched (:meth:`ControllerTickPolicy.emergency_stop`,
  until :meth:`reset`), or a loop too slow for the gains
  (:meth:`ControllerTickPolicy.slow_loop`, :mod:`anat_control.loop_delay`): the safe
  state (:attr:`TickKind.HOLD`, with its ``reason``), at
  the position measured on entry (the node's :class:`anat_control.safe_state.SafeState`
  holds it against gravity);
- re-entry into tracking (the first TRACK of the process, or after a HOLD or a lost
  state) starts a :class:`anat_control.safe_state.ResumeBlend` from the measured state,
  so the commanded reference joins the planned one without a jump;
- lockstep: every state is answered at its own stamp, as soon as the reference covers
  that stamp (a pending state waits; a newer state replaces it);
- a followed trajectory (:meth:`ControllerTickPolicy.follow`: a FollowJointTrajectory
  goal's spline, or a hold) is the reference instead of the buffer while it is set; it
  starts through the blend, from the measured state.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Protocol

import numpy as np

from anat_control.reference_buffer import ReferenceBuffer, ReferencePoint
from anat_control.safe_state import ResumeBlend


class ReferenceSource(Protocol):
    """A reference defined at any time from its start (a goal's spline, a hold)."""

    def covers(self, t_ns: int) -> bool:
        """Whether it has a reference at ``t_ns`` [ns]."""

    def at(self, t_ns: int) -> ReferencePoint:
        """The reference at ``t_ns`` [ns]."""


class TickKind(Enum):
    """What one control tick does."""

    TRACK = 'track'
    HOLD = 'hold'
    NO_STATE = 'no_state'


@dataclass(frozen=True)
class Tick:
    """One decision at time ``t_ns`` [ns].

    For TRACK and HOLD: the measured state (``stamp_ns`` [ns], ``q`` [m, rad], ``v``
    [m/s, rad/s]) and the reference to apply (TRACK: blended on re-entry), with
    ``planned`` the reference as planned (for the tracking error; None while holding for
    want of a reference: there is no plan then); ``entered_hold`` marks
    the first tick of a hold, ``reason`` why it holds ('no_reference',
    'emergency_stop' or 'slow_loop'). For NO_STATE the arrays are None.
    """

    kind: TickKind
    t_ns: int
    stamp_ns: int = 0
    q: np.ndarray | None = None
    v: np.ndarray | None = None
    reference: ReferencePoint | None = None
    entered_hold: bool = False
    planned: ReferencePoint | None = None
    reason: str = ''


class ControllerTickPolicy:
    """The decisions of the controller's loop for ``n`` joints in ``mode``.

    ``state_timeout_ns`` and ``reference_timeout_ns`` [ns] are the freshness limits
    (they may change while running: :meth:`set_timeouts`).
    """

    def __init__(self, n: int, mode: str, state_timeout_ns: int,
                 reference_timeout_ns: int, trigger: str = 'timer',
                 blend: ResumeBlend | None = None) -> None:
        """Start with no state, no reference and nothing pending; ``blend``: re-entry."""
        self.n = n
        self.lockstep = mode == 'lockstep'
        self.on_arrival = not self.lockstep and trigger == 'state'
        self.state_timeout_ns = int(state_timeout_ns)
        self.buffer = ReferenceBuffer(int(reference_timeout_ns))
        self.state: tuple[int, np.ndarray, np.ndarray] | None = None  # (stamp, q, v)
        self.arrival_ns = 0  # [ns] when the newest state arrived (lockstep: its stamp)
        self.pending_ns: int | None = None
        self.holding = False
        self.tracking = False  # whether the last tick tracked (else: re-entry blends)
        self.estopped = False
        self.slow = False  # the loop runs too late for the gains: hold until in time
        self.blend = blend
        self.hold_q = np.zeros(n)  # [m, rad] where the current hold rests; set on entry
        self.source: ReferenceSource | None = None  # a followed trajectory, else the buffer

    def set_timeouts(self, state_timeout_ns: int, reference_timeout_ns: int) -> None:
        """New freshness limits [ns], from the next decision on."""
        self.state_timeout_ns = int(state_timeout_ns)
        self.buffer.timeout_ns = int(reference_timeout_ns)

    # Inputs ----------------------------------------------------------------------
    def on_state(self, stamp_ns: int, q: np.ndarray, v: np.ndarray,
                 now_ns: int | None = None) -> Tick | None:
        """Store a measured state and return the tick that answers it, if any.

        ``now_ns`` [ns] is its arrival on the receiver's clock (realtime; lockstep uses
        the stamp, the simulation's time). Lockstep: the tick at its stamp, once the
        reference covers it. Realtime with trigger 'state': the tick at ``now_ns``.
        Trigger 'timer': None.
        """
        self.state = (int(stamp_ns), q, v)
        self.arrival_ns = int(stamp_ns) if (self.lockstep or now_ns is None) else int(now_ns)
        if self.lockstep:
            self.pending_ns = int(stamp_ns)
            return self.poll()
        if self.on_arrival and now_ns is not None:
            return self.on_timer(now_ns)
        return None

    def lost(self, now_ns: int) -> bool:
        """Realtime: whether the state is missing or stale at ``now_ns``.

        If so, the next TRACK re-enters through a blend (the robot moved on its own
        meanwhile).
        """
        if self.stale(now_ns):
            self.tracking = False
            return True
        return False

    def drive_acts(self) -> None:
        """The drive applies its own torque, not ours: the next TRACK re-enters (blend)."""
        self.tracking = False

    def stale(self, now_ns: int) -> bool:
        """Whether at ``now_ns`` there is no state, or none arrived within ``state_timeout``."""
        return self.state is None or now_ns - self.arrival_ns > self.state_timeout_ns

    def add_reference(self, point: ReferencePoint) -> None:
        """Store a reference point (raises InvalidInput for a non-finite one)."""
        self.buffer.add(point)

    def add_references(self, times: list[int], q: np.ndarray, v: np.ndarray,
                       a: np.ndarray) -> int:
        """Store a block of reference points (rows); return how many were refused."""
        return self.buffer.extend(times, q, v, a)

    def follow(self, source: ReferenceSource | None) -> None:
        """Take the reference from ``source`` (None: from the buffer again).

        The next TRACK re-enters through the blend, from the measured state, so that a
        new goal, a preempting one or a stop joins the robot where it is.
        """
        self.source = source
        self.tracking = False

    def covers(self, t_ns: int) -> bool:
        """Whether a reference exists at ``t_ns``: the followed one, else the buffer's."""
        return (self.source.covers(t_ns) if self.source is not None
                else self.buffer.covers(t_ns))

    def reference_at(self, t_ns: int) -> ReferencePoint | None:
        """The reference at ``t_ns``: the followed trajectory's, else the buffer's."""
        if self.source is not None:
            return self.source.at(t_ns) if self.source.covers(t_ns) else None
        return self.buffer.at(t_ns)

    def poll(self) -> Tick | None:
        """Lockstep: the tick for the pending state if the reference now covers it."""
        if self.pending_ns is None or not self.covers(self.pending_ns):
            return None
        t_ns, self.pending_ns = self.pending_ns, None
        return self.decide(t_ns)

    # Decisions -------------------------------------------------------------------
    def emergency_stop(self) -> None:
        """Latch the safe state from the next tick on, until :meth:`reset`."""
        self.estopped = True

    def reset(self) -> None:
        """Release an emergency stop; tracking resumes through a blend."""
        self.estopped = False

    def slow_loop(self, slow: bool) -> None:
        """The loop runs too late for the gains (hold), or in time again (blend back in)."""
        self.slow = bool(slow)

    def on_timer(self, now_ns: int) -> Tick:
        """Realtime: the tick at ``now_ns``; NO_STATE when the state is missing or stale."""
        if self.lost(now_ns):
            return Tick(TickKind.NO_STATE, int(now_ns))
        return self.decide(now_ns)

    def decide(self, t_ns: int) -> Tick:
        """Track the reference at ``t_ns``, or hold; drops reference points now past."""
        if self.state is None:
            return Tick(TickKind.NO_STATE, int(t_ns))
        stamp_ns, q, v = self.state
        halted = self.estopped or self.slow
        reference = None if halted else self.reference_at(t_ns)
        if reference is not None:
            self.holding = False
            command = reference
            if self.blend is not None:
                if not self.tracking:
                    self.blend.start(t_ns, q, v, reference)
                command = self.blend.apply(t_ns, reference)
            self.tracking = True
            tick = Tick(TickKind.TRACK, int(t_ns), stamp_ns, q, v, command, planned=reference)
        else:
            entered = not self.holding
            self.tracking = False
            if entered:
                self.holding = True
                self.hold_q = q.copy()
            zero = np.zeros(self.n)
            hold = ReferencePoint(int(t_ns), self.hold_q, zero, zero)
            # The plan goes on under an emergency stop or a slow loop (the tracking error
            # says how far the robot is from it); with no reference there is no plan.
            planned = self.reference_at(t_ns) if halted else None
            reason = ('emergency_stop' if self.estopped
                      else 'slow_loop' if self.slow else 'no_reference')
            tick = Tick(TickKind.HOLD, int(t_ns), stamp_ns, q, v, hold, entered, planned,
                        reason)
        self.buffer.prune(t_ns)
        return tick
