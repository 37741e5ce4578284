"""The controller's safe state, and its bumpless way back into tracking. Pure (no rclpy).

- :class:`SafeState`: where the controller goes on a lost reference, an emergency stop
  or a soft limit it cannot honour: a controlled stop, then a hold against gravity
  (IEC 60204-1 stop category 2), never zero torque. On entry it plans a stop from the
  measured q0, v0: per joint v_r = v0 (1 - h(t/T)), h the quintic smoothstep, so the
  reference comes to rest at q0 + v0 T / 2 with zero acceleration at both ends; T is at
  least ``ramp`` and long enough that the feed-forward's own change per period (M_ii x
  the reference's jerk) stays within half the step bound. The torque is the nominal
  inverse dynamics along that reference (gravity included) plus the hold's PD
  (:class:`anat_description.hold.GravityHold` gains) on the error to it, plus the
  offset from the last command, tau_last - tau(q0, v0), fading out linearly over the
  entry ramp (long enough that its part of a period's change is within the other half
  of the bound). So the first safe command is the last command, and neither the ramp
  nor the stop steps it by more than the bound, even when the robot moves fast. The
  caller bounds each command's step while the stop and the ramp run
  (:meth:`SafeState.ramping`), not after: a PD whose output is slew-limited for good
  limit-cycles when a disturbance meets it. A robot at rest (v0 = 0) is held where it
  was measured.
- :class:`DriveEcho`: whether the drive applies this controller's commands, from the
  effort it reports: when its own reaction acts instead (its hold after late or
  missing commands, a brake), the robot stops while the reference moves on, and the
  controller must re-enter through the blend once the drive lets go, not meet a
  tracking error of the whole stop with the full gains.
- :class:`ResumeBlend`: on re-entry into tracking (after a hold, an e-stop reset, a lost
  state, or a restart of the controller while the reference kept moving) the reference
  the law sees starts at the measured state and joins the planned one over a quintic
  offset: o(t_r) = q_m - q_d(t_r), o'(t_r) = q_dot_m - q_dot_d(t_r),
  o''(t_r) = -q_ddot_d(t_r) (the robot's acceleration is taken as 0: it was held), and
  o, o', o'' are 0 at t_r + T. So the first commanded position, velocity and
  acceleration are the robot's own, and the law's first torque is what holds it there:
  no torque step. T is at least ``blend_time`` and long enough that the offset's own
  velocity stays within half the joint's velocity limit (its peak is 15/8 |o| / T).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from anat_control.reference_buffer import ReferencePoint
from anat_description.errors import ConfigError
from anat_description.hold import GravityHold, HoldConfig
from anat_description.validation import require_positive

_NS = 1e-9
_JERK_PEAK = 10.0 / np.sqrt(3.0)  # max |h''| of the quintic smoothstep h


#: The most control periods one command's step bound covers (see :func:`step_periods`).
MAX_STEP_PERIODS = 4


def step_periods(since_sent_ns: int, since_stamp_ns: int, period_ns: int) -> int:
    """The control periods the step bound covers between the acting command and the next.

    The step bound is a bound on the torque's rate, max_torque_step per control period:
    when a loaded host answers every second or fourth state, the torque may move that
    many bounds per command, or a law (or the safe state's ramp) bound per command lags
    its own feedback by that much and limit-cycles. The periods are the fewer of those
    since the acting command was sent (``since_sent_ns``, this node's steady clock) and
    between the states the two commands answer (``since_stamp_ns``, the drive's time),
    rounded, at least 1 and at most MAX_STEP_PERIODS (a longer stall steps no more than
    a loop four times slow; after state_timeout the step counts from the drive's
    effort again).
    """
    periods = round(min(since_sent_ns, since_stamp_ns) / period_ns)
    return int(min(MAX_STEP_PERIODS, max(1, periods)))


def limit_step(tau: np.ndarray, last: np.ndarray | None, max_step: np.ndarray
               ) -> np.ndarray:
    """``tau`` [N, N.m] within ``max_step`` of the last command (none: unlimited).

    The bound on the torque step from one tracking command to the next, by
    construction: a stall of the loop or a reference that jumped cannot step the torque
    by more. Tracking itself stays far below it. Not for the safe hold's feedback:
    :class:`SafeState` bounds its own ramp instead (a rate-limited PD limit-cycles).
    """
    if last is None:
        return tau
    return np.minimum(np.maximum(tau, last - max_step), last + max_step)


class SafeState:
    """A controlled stop from the measured state, then a hold against gravity, ramped in."""

    def __init__(self, model: pin.Model, hold: HoldConfig | None = None,
                 ramp: float = 0.05, period: float = 0.0) -> None:
        """``ramp`` [s] > 0 is the shortest time from the last command to the full hold.

        ``period`` [s]: the control period the hold's PD is sampled at (its bandwidth is
        capped for it: :class:`GravityHold`).
        """
        require_positive('safe_ramp', ramp)
        self.model, self.data = model, model.createData()
        self.hold = GravityHold(model, hold, period)
        self.ramp_ns = int(ramp * 1e9)
        self.entry_ramp_ns = self.ramp_ns  # this entry's ramp: longer for a larger offset
        self.stop_ns = self.ramp_ns  # this entry's stop T: longer for a faster robot
        self.entered_ns: int | None = None
        self.offset_ns = 0  # [ns] when the offset's ramp began: entry, or a gain change
        n = int(model.nv)
        self.q0, self.v0 = np.zeros(n), np.zeros(n)  # [m, rad], [m/s, rad/s] on entry
        self.offset = np.zeros(n)  # [N, N.m] tau_last - the stop's torque on entry

    @property
    def active(self) -> bool:
        """Whether the safe state holds the robot now."""
        return self.entered_ns is not None

    @property
    def q_hold(self) -> np.ndarray:
        """Where the robot is held once stopped [m, rad]: q0 + v0 T / 2."""
        return self.q0 + self.v0 * (0.5 * self.stop_ns * _NS)

    def enter(self, t_ns: int, q: np.ndarray, tau_last: np.ndarray | None,
              v: np.ndarray | None = None, max_step: np.ndarray | None = None,
              period_ns: int = 0) -> None:
        """Stop from ``q`` [m, rad], ``v`` [m/s, rad/s] at ``t_ns``, from ``tau_last`` [N, N.m].

        ``tau_last`` None: this controller has commanded nothing yet (it just started, or
        the state was lost), so the drive's own hold is what acts: no ramp, the safe
        hold at once (a ramp from zero would drop joint 1). With ``max_step`` [N, N.m]
        and ``period_ns`` [ns], the stop and the ramp last long enough that each one's
        own part of a period's change stays within half of ``max_step``. ``v`` None is
        taken as at rest.
        """
        self.q0 = np.array(q, dtype=float)
        self.v0 = np.zeros_like(self.q0) if v is None else np.array(v, dtype=float)
        self.entered_ns = int(t_ns)
        self.hold.engage(self.q0)  # the PD gains from the inertia felt at q0
        step = (None if max_step is None or period_ns <= 0
                else np.asarray(max_step, dtype=float))
        self.stop_ns = self.ramp_ns
        if step is not None:
            # The reference's jerk peaks at 5.7735 |v0| / T^2 (the quintic's h''):
            # M_ii x jerk x period <= max_step / 2.
            inertia = np.diag(pin.crba(self.model, self.data, self.q0))
            dt = period_ns * _NS
            needed = np.sqrt(2.0 * inertia * _JERK_PEAK * np.abs(self.v0) * dt / step)
            self.stop_ns = max(self.ramp_ns, int(np.ceil(float(np.max(needed)) * 1e9)))
        entry = self._stop_torque(self.entered_ns, self.q0, self.v0)
        self.offset = (np.zeros_like(entry) if tau_last is None
                       else np.array(tau_last, dtype=float) - entry)
        self._ramp_offset(self.entered_ns, step, period_ns)

    def _ramp_offset(self, t_ns: int, step: np.ndarray | None, period_ns: int) -> None:
        """The offset fades out from ``t_ns``, within half of ``step`` per period."""
        self.offset_ns = int(t_ns)
        self.entry_ramp_ns = self.ramp_ns
        if step is not None and period_ns > 0:
            periods = float(np.max(2.0 * np.abs(self.offset) / step))
            self.entry_ramp_ns = max(self.ramp_ns, int(np.ceil(periods)) * int(period_ns))

    def set_gains(self, t_ns: int, q: np.ndarray, v: np.ndarray,
                  change: Callable[[], bool], max_step: np.ndarray | None = None,
                  period_ns: int = 0) -> None:
        """Let ``change()`` alter the hold's gains at ``t_ns``, bumplessly.

        ``change()`` returns whether it did. The feedback's jump at the measured q
        [m, rad], v [m/s, rad/s] joins the offset, which fades out again from ``t_ns``
        within half of ``max_step`` [N, N.m] per ``period_ns`` [ns], so the torque is
        continuous through a change of the gains.
        """
        if self.entered_ns is None:
            change()
            return
        kp, kd = self.hold.kp.copy(), self.hold.kd.copy()
        if not change():
            return
        q_r, v_r, _ = self.reference(t_ns)
        jump = (kp - self.hold.kp) * (q_r - q) + (kd - self.hold.kd) * (v_r - v)
        self.offset = self._offset_at(t_ns) + jump
        step = None if max_step is None else np.asarray(max_step, dtype=float)
        self._ramp_offset(t_ns, step, period_ns)

    def _offset_at(self, t_ns: int) -> np.ndarray:
        """What is left of the offset at ``t_ns`` [N, N.m]."""
        s = min(1.0, max(0.0, (t_ns - self.offset_ns) / self.entry_ramp_ns))
        return (1.0 - s) * self.offset

    def leave(self) -> None:
        """Tracking again."""
        self.entered_ns = None

    def ramping(self, t_ns: int) -> bool:
        """Whether at ``t_ns`` the stop or the ramp from the last command still runs."""
        return (self.entered_ns is not None
                and (t_ns - self.entered_ns < self.stop_ns
                     or t_ns - self.offset_ns < self.entry_ramp_ns))

    def reference(self, t_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The stop's q_r [m, rad], v_r [m/s, rad/s], a_r [m/s^2, rad/s^2] at ``t_ns``."""
        if self.entered_ns is None:
            raise ConfigError('SafeState.reference() before enter()')
        T = self.stop_ns * _NS
        tau = min(1.0, max(0.0, (t_ns - self.entered_ns) / self.stop_ns))
        t2, t3 = tau * tau, tau * tau * tau
        h = 10.0 * t3 - 15.0 * t3 * tau + 6.0 * t3 * t2
        h_d = 30.0 * t2 - 60.0 * t3 + 30.0 * t2 * t2
        big_h = 2.5 * t3 * tau - 3.0 * t3 * t2 + t3 * t3  # the integral of h
        return (self.q0 + self.v0 * (T * (tau - big_h)), self.v0 * (1.0 - h),
                self.v0 * (-h_d / T))

    def _stop_torque(self, t_ns: int, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        q_r, v_r, a_r = self.reference(t_ns)
        tau = pin.rnea(self.model, self.data, q_r, v_r, a_r)
        return tau + self.hold.kp * (q_r - q) + self.hold.kd * (v_r - v)

    def torque(self, t_ns: int, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The safe torque [N, N.m] at ``t_ns`` for the measured q, v (entered first)."""
        if self.entered_ns is None:
            raise ConfigError('SafeState.torque() before enter()')
        tau = self._stop_torque(t_ns, q, v)
        if t_ns - self.offset_ns < self.entry_ramp_ns:
            tau = tau + self._offset_at(t_ns)
        return np.clip(tau, -self.hold.effort_limit, self.hold.effort_limit)


class DriveEcho:
    """Whether the effort the drive reports is one of this controller's recent commands."""

    def __init__(self, effort_limit: np.ndarray, tolerance: float = 0.1,
                 depth: int = 16) -> None:
        """Ours when within ``tolerance`` x the effort limit of one of the last ``depth``.

        (The drive applies a command one or a few periods after it answered a state; a
        drive that reports measured current adds its ripple and lag, far below 10 %.)
        """
        self.scale = 1.0 / (tolerance * np.asarray(effort_limit, dtype=float))
        self.recent = np.zeros((int(depth), len(self.scale)))  # a ring of commands
        self.count = 0  # commands noted since the last clear

    def sent(self, tau: np.ndarray) -> None:
        """Note a command [N, N.m] sent."""
        self.recent[self.count % len(self.recent)] = tau
        self.count += 1

    def clear(self) -> None:
        """Nothing of ours acts (a gap, a restart): no judgement until we command again."""
        self.count = 0

    def foreign(self, applied: np.ndarray | None) -> bool:
        """Whether ``applied`` [N, N.m] is none of the recent commands (the drive's own)."""
        if applied is None or not self.count:
            return False
        recent = self.recent[:min(self.count, len(self.recent))]
        return bool(np.min(np.max(np.abs(recent - applied) * self.scale, axis=1)) > 1.0)


class ResumeBlend:
    """A quintic offset from the measured state onto the reference, fading to zero."""

    def __init__(self, velocity_limit: np.ndarray, blend_time: float = 0.5) -> None:
        """``velocity_limit`` [m/s, rad/s] per joint; ``blend_time`` [s] the shortest T."""
        require_positive('blend_time', blend_time)
        self.velocity_limit = np.asarray(velocity_limit, dtype=float)
        self.blend_time = float(blend_time)
        self.start_ns: int | None = None
        self.duration_ns = 0
        self.o0 = self.o0_dot = self.o0_ddot = np.zeros(len(self.velocity_limit))

    @property
    def active(self) -> bool:
        """Whether a blend is under way."""
        return self.start_ns is not None

    def start(self, t_ns: int, q: np.ndarray, v: np.ndarray, reference: ReferencePoint
              ) -> None:
        """Begin at ``t_ns`` from the measured q [m, rad], v [m/s, rad/s]."""
        self.o0 = np.asarray(q, dtype=float) - reference.q
        self.o0_dot = np.asarray(v, dtype=float) - reference.v
        self.o0_ddot = -np.asarray(reference.a, dtype=float)
        needed = float(np.max(3.75 * np.abs(self.o0) / self.velocity_limit, initial=0.0))
        self.duration_ns = int(max(self.blend_time, needed) * 1e9)
        self.start_ns = int(t_ns)

    def apply(self, t_ns: int, reference: ReferencePoint) -> ReferencePoint:
        """``reference`` plus the offset at ``t_ns``; the blend ends at t_r + T."""
        if self.start_ns is None:
            return reference
        T = self.duration_ns * _NS
        tau = (t_ns - self.start_ns) / self.duration_ns
        if tau >= 1.0:
            self.start_ns = None
            return reference
        tau = max(tau, 0.0)
        t2, t3 = tau * tau, tau * tau * tau
        h0 = 1.0 - 10.0 * t3 + 15.0 * t3 * tau - 6.0 * t3 * t2
        h0_d = -30.0 * t2 + 60.0 * t3 - 30.0 * t2 * t2
        h0_dd = -60.0 * tau + 180.0 * t2 - 120.0 * t3
        h1 = tau - 6.0 * t3 + 8.0 * t3 * tau - 3.0 * t3 * t2
        h1_d = 1.0 - 18.0 * t2 + 32.0 * t3 - 15.0 * t2 * t2
        h1_dd = -36.0 * tau + 96.0 * t2 - 60.0 * t3
        h2 = 0.5 * t2 - 1.5 * t3 + 1.5 * t3 * tau - 0.5 * t3 * t2
        h2_d = tau - 4.5 * t2 + 6.0 * t3 - 2.5 * t2 * t2
        h2_dd = 1.0 - 9.0 * tau + 18.0 * t2 - 10.0 * t3
        o0, o0_dot, o0_ddot = self.o0, self.o0_dot, self.o0_ddot
        return ReferencePoint(
            reference.t_ns,
            reference.q + o0 * h0 + (T * h1) * o0_dot + (T * T * h2) * o0_ddot,
            reference.v + (h0_d / T) * o0 + h1_d * o0_dot + (T * h2_d) * o0_ddot,
            reference.a + (h0_dd / (T * T)) * o0 + (h1_dd / T) * o0_dot + h2_dd * o0_ddot)
