"""Refuse before moving: the IK's planned joint path against the robot's limits.

Before any motion the workspace trajectory is run through the same CLIK the IK node
uses (:class:`anat_control.ik.ClikIntegrator`, from the same start), and every planned
point is checked:

- position: q_d within the URDF limits, less ``position_margin`` of each range (the
  controller's soft limits lie there); the CLIK clips at the URDF limit, so a reference
  that sits on it is refused too;
- velocity and acceleration: |q_dot_d|, |q_ddot_d| within ``headroom`` x the URDF
  velocity limits and the acceleration limits (the URDF has none: see
  :meth:`anat_description.model.AnatModel.acceleration_limits`);
- effort: the inverse dynamics along the path, tau = rnea(q_d, q_dot_d, q_ddot_d) +
  F q_dot_d, within ``headroom`` x the effort limits (the rest is the feedback's);
- workspace: the IK's task error |x - f(q_d)| within ``task_tolerance`` (a path the
  joints cannot follow kinematically shows here first).

The verdict names the joint, the limit and the time of each first violation. Pure (no
rclpy, no clock).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from anat_control.ik import ClikIntegrator, JointReference, Sample
from anat_description.errors import AnatError, ConfigError
from anat_description.model import AnatModel
from anat_description.validation import require_positive

#: The limits a plan is checked against, in the order they are reported.
LIMITS = ('reach', 'position', 'velocity', 'acceleration', 'effort', 'workspace')


@dataclass(frozen=True)
class PlanLimits:
    """The bounds of a plan, per joint in model order ([m, rad], [m/s, rad/s], ...)."""

    names: tuple[str, ...]
    q_low: np.ndarray
    q_high: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    effort: np.ndarray
    units: tuple[str, ...]  # 'm' or 'rad' per joint
    task_tolerance: float  # [m]

    @classmethod
    def of(cls, anat: AnatModel, acceleration: Sequence[float], headroom: float = 0.9,
           position_margin: float = 0.02, task_tolerance: float = 1e-3) -> PlanLimits:
        """The limits of ``anat``'s URDF and ``acceleration`` [m/s^2, rad/s^2] per joint."""
        model = anat.model
        n = anat.nq
        if len(acceleration) != n:
            raise ConfigError(f'acceleration limits have {len(acceleration)} values, '
                              f'expected {n} (one per active joint {list(anat.joint_names)})')
        if not 0.0 < headroom <= 1.0:
            raise ConfigError(f'plan_headroom = {headroom} must be in (0, 1]')
        if not 0.0 <= position_margin < 0.5:
            raise ConfigError(f'plan_position_margin = {position_margin} must be in [0, 0.5)')
        require_positive('plan_task_tolerance', task_tolerance)
        a_max = np.asarray(acceleration, dtype=float)
        if not np.all(np.isfinite(a_max)) or np.any(a_max <= 0.0):
            raise ConfigError(f'acceleration limits {a_max.tolist()} must be finite and > 0')
        low = np.asarray(model.lowerPositionLimit, dtype=float)
        high = np.asarray(model.upperPositionLimit, dtype=float)
        span = high - low
        units = tuple('m' if p else 'rad' for p in anat.prismatic())
        return cls(tuple(anat.joint_names), low + position_margin * span,
                   high - position_margin * span,
                   headroom * np.asarray(model.velocityLimit, dtype=float),
                   headroom * a_max, headroom * np.asarray(model.effortLimit, dtype=float),
                   units, float(task_tolerance))


@dataclass(frozen=True)
class Violation:
    """A planned value beyond its bound: joint (or 'tool'), limit, value, bound, time [s]."""

    joint: str
    limit: str
    value: float
    bound: float
    t: float  # [s] on the plan's time axis (0 at its start)
    unit: str
    detail: str = ''  # 'reach': why the start cannot be solved

    def __str__(self) -> str:
        """For a person: which joint, which limit, how far, when."""
        if self.limit == 'reach':
            return f'the start cannot be solved: {self.detail}'
        if self.limit == 'workspace':
            return (f'the tool leaves the path by {self.value * 1e3:.2f} mm (tolerance '
                    f'{self.bound * 1e3:.2f} mm) at t = {self.t:.3f} s: the IK cannot follow '
                    'it within the joint limits')
        if self.limit == 'position':
            return (f'{self.joint} position reaches {self.value:.4f} {self.unit}, beyond its '
                    f'limit {self.bound:.4f} {self.unit}, at t = {self.t:.3f} s')
        unit = {'velocity': f'{self.unit}/s', 'acceleration': f'{self.unit}/s^2',
                'effort': 'N' if self.unit == 'm' else 'N.m'}[self.limit]
        return (f'{self.joint} {self.limit} {self.value:.3f} {unit} exceeds its limit '
                f'{self.bound:.3f} {unit} at t = {self.t:.3f} s')


@dataclass(frozen=True)
class PlanVerdict:
    """The check of one plan: its first violations and the peak use of each limit."""

    violations: tuple[Violation, ...]  # the first one of each (joint, limit), by time
    points: int
    duration: float  # [s] checked
    peak: dict[str, float] = field(default_factory=dict)  # max |value| / bound per limit

    @property
    def ok(self) -> bool:
        """Whether the plan is within every limit."""
        return not self.violations

    def reason(self) -> str:
        """One line for a person: the earliest violation, and how many more there are."""
        if self.ok:
            return (f'plan within limits over {self.duration:.2f} s ({self.points} points); '
                    'peak use ' + ', '.join(f'{k} {v:.0%}' for k, v in self.peak.items()))
        more = len(self.violations) - 1
        return ('trajectory refused before motion: ' + str(self.violations[0])
                + (f' (and {more} more limit(s): ' + '; '.join(
                    str(v) for v in self.violations[1:4]) + ')' if more else ''))


def joint_path_violations(lim: PlanLimits, t_axis: np.ndarray, path: np.ndarray
                          ) -> tuple[list[Violation], dict[str, float]]:
    """A joint path's first violation per (joint, limit), and the peak use per limit.

    ``path`` is (4, k, n): q, q_dot, q_ddot and the torque along it at ``t_axis`` [s].
    """
    first: list[Violation] = []
    peak = dict.fromkeys(('velocity', 'acceleration', 'effort'), 0.0)
    for limit, values, bound in (('velocity', path[1], lim.v_max),
                                 ('acceleration', path[2], lim.a_max),
                                 ('effort', path[3], lim.effort)):
        use = np.abs(values) / bound
        peak[limit] = float(use.max())
        for i in np.flatnonzero((use > 1.0).any(axis=0)):
            k = int(np.argmax(use[:, i] > 1.0))
            value = float(values[k, i])
            first.append(Violation(lim.names[i], limit, value,
                                   float(np.sign(value) * bound[i]), float(t_axis[k]),
                                   lim.units[i]))
    q = path[0]
    outside = (q < lim.q_low) | (q > lim.q_high)
    for i in np.flatnonzero(outside.any(axis=0)):
        k = int(np.argmax(outside[:, i]))
        bound = lim.q_low[i] if q[k, i] < lim.q_low[i] else lim.q_high[i]
        first.append(Violation(lim.names[i], 'position', float(q[k, i]), float(bound),
                               float(t_axis[k]), lim.units[i]))
    first.sort(key=lambda v: (v.t, LIMITS.index(v.limit)))
    return first, peak


class PlanChecker:
    """Check a sampled workspace trajectory through the CLIK of ``ik``'s settings."""

    def __init__(self, anat: AnatModel, ik: ClikIntegrator, limits: PlanLimits) -> None:
        """A CLIK of its own (``ik``'s config), so the caller's state is not touched."""
        self.anat, self.limits = anat, limits
        self.ik = ClikIntegrator(anat, ik.config)
        self.model = anat.model
        self.data = self.model.createData()
        self.friction = np.asarray(self.model.damping, dtype=float)

    def check(self, times: Sequence[float], samples: Sequence[Sample],
              q_seed: np.ndarray, max_step: float,
              start: JointReference | None = None) -> PlanVerdict:
        """Integrate from ``q_seed`` (or ``start``) over ``samples`` at ``times`` [s].

        ``times`` are on the plan's own axis (0 at its start); violations carry them.
        ``max_step`` [s] is the IK's longest integration step (longer gaps are
        sub-stepped as the node does). An unreachable start is a violation of 'reach'.
        """
        lim = self.limits
        first: list[Violation] = []  # the first of each (joint, limit)
        peak = dict.fromkeys(('velocity', 'acceleration', 'effort'), 0.0)
        if not times:
            return PlanVerdict((), 0, 0.0, peak)
        try:
            ref = start if start is not None else self.ik.start(*samples[0], q_seed=q_seed)
        except AnatError as exc:
            return PlanVerdict((Violation('tool', 'reach', float('nan'), 0.0, times[0], 'm',
                                          str(exc)),), 0, 0.0, peak)
        # The path first (the CLIK is sequential), the checks after, on whole arrays.
        k_total, n = len(times), self.model.nq
        path = np.empty((4, k_total, n))  # q, v, a, tau per point
        task_error = np.empty(k_total)
        model, data, friction = self.model, self.data, self.friction
        for k, t in enumerate(times):
            if k > 0:
                ref = self.ik.advance(ref, samples[k - 1], samples[k], t - times[k - 1],
                                      max_step)
            path[0, k], path[1, k], path[2, k] = ref.q, ref.v, ref.a
            path[3, k] = pin.rnea(model, data, ref.q, ref.v, ref.a)
            task_error[k] = ref.task_error
        path[3] += friction * path[1]
        t_axis = np.asarray(times, dtype=float)
        joints, peak = joint_path_violations(lim, t_axis, path)
        first.extend(joints)
        over = task_error > lim.task_tolerance
        if over.any():
            k = int(np.argmax(over))
            first.append(Violation('tool', 'workspace', float(task_error[k]),
                                   lim.task_tolerance, float(t_axis[k]), 'm'))
        violations = tuple(sorted(first, key=lambda v: (v.t, LIMITS.index(v.limit))))
        return PlanVerdict(violations, k_total, times[-1] - times[0], peak)


class SampledPlan:
    """A whole workspace motion as received: absolute times [ns] and samples, in order.

    Between its points the position is interpolated linearly; after the last one the
    motion holds it (the rectangle ends at rest); before the first one there is none.
    """

    def __init__(self, times_ns: Sequence[int], samples: Sequence[Sample]) -> None:
        """Points sorted by time, at least one, strictly increasing times."""
        if not times_ns:
            raise ConfigError('a plan needs at least one point')
        self.times_ns = np.asarray(times_ns, dtype=np.int64)
        if np.any(np.diff(self.times_ns) <= 0):
            raise ConfigError('plan point times must increase strictly')
        self.samples = list(samples)
        self._x = np.array([s[0] for s in samples], dtype=float)
        if not np.all(np.isfinite(self._x)):
            raise ConfigError('a plan point is not finite')

    @property
    def start_ns(self) -> int:
        """Time of the first point [ns]."""
        return int(self.times_ns[0])

    def deviation(self, t_ns: int, x: np.ndarray) -> float | None:
        """|x - plan position at t_ns| [m]; None before the plan begins."""
        times = self.times_ns
        if t_ns < times[0]:
            return None
        i = int(np.searchsorted(times, t_ns, side='right'))
        if i >= len(times):
            p = self._x[-1]
        else:
            w = (t_ns - times[i - 1]) / (times[i] - times[i - 1])
            p = self._x[i - 1] + w * (self._x[i] - self._x[i - 1])
        return float(np.linalg.norm(np.asarray(x, dtype=float) - p))

    def after(self, t_ns: int) -> tuple[list[int], list[Sample]]:
        """The points strictly after ``t_ns``: their times [ns] and samples."""
        i = int(np.searchsorted(self.times_ns, t_ns, side='right'))
        return self.times_ns[i:].tolist(), self.samples[i:]
