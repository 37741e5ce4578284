"""FollowJointTrajectory's goals as joint_trajectory_controller takes them: checked, then followed.

Pure (no rclpy, no clock). A goal arrives as plain data (:class:`TrajectoryGoal`, the
fields of a trajectory_msgs/JointTrajectory and the goal's tolerances) and becomes, once
checked against the robot, a :class:`JointSpline`: the reference of every active joint
at any time, from the measured state at the goal's start through each point. Joints the
goal does not name hold where they were. The interpolation between two points is, as
joint_trajectory_controller's: quintic when accelerations are given, cubic when
velocities are, and (positions only) quintic from rest to rest, where the controller
would interpolate linearly: a torque law follows a linear segment's corners with torque
steps. After the last point the spline holds it.

:class:`GoalMonitor` judges the goal on the measured state, as joint_trajectory_controller
does: before the last point's time against the path tolerances
(PATH_TOLERANCE_VIOLATED); from then on against the goal tolerances, until they hold
(SUCCESSFUL) or ``goal_time_tolerance`` has passed (GOAL_TOLERANCE_VIOLATED; 0: no
limit). A tolerance of 0 is not checked; in a goal, 0 keeps the default and -1 turns
the check off.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from anat_control.plan_check import PlanLimits, joint_path_violations
from anat_control.reference_buffer import ReferencePoint
from anat_description.errors import AnatError
from anat_description.model import AnatModel

#: control_msgs/action/FollowJointTrajectory result codes.
SUCCESSFUL = 0
INVALID_GOAL = -1
INVALID_JOINTS = -2
OLD_HEADER_TIMESTAMP = -3
PATH_TOLERANCE_VIOLATED = -4
GOAL_TOLERANCE_VIOLATED = -5
#: [s] the spacing of the plan check's samples along a goal (the IK's plan_rate: 100 Hz).
CHECK_PERIOD = 0.01
#: The longest goal the check samples [s] (its cost runs in the controller's process).
MAX_DURATION = 600.0
#: The powers of a quintic and the factors of its first and second derivatives.
_POWERS = np.arange(6)
_D1 = np.arange(1.0, 6.0)
_D2 = np.array([2.0, 6.0, 12.0, 20.0])


class GoalRefused(AnatError):
    """A goal refused before motion: ``code`` (a result code) and the reason."""

    def __init__(self, code: int, message: str) -> None:
        """``code`` is one of the result codes; ``message`` says why, for a person."""
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class JointTolerance:
    """control_msgs/JointTolerance: a joint's bounds [m or rad, per s, per s^2]."""

    name: str
    position: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0


@dataclass(frozen=True)
class TrajectoryGoal:
    """A goal's fields as plain data, in the message's joint order.

    ``times`` [s] are the points' time_from_start; ``velocities`` and ``accelerations``
    hold, per point, an empty list or one value per joint. ``start_ns`` [ns] is the
    header stamp (0: start now).
    """

    joint_names: Sequence[str]
    times: Sequence[float]
    positions: Sequence[Sequence[float]]
    velocities: Sequence[Sequence[float]] = ()
    accelerations: Sequence[Sequence[float]] = ()
    start_ns: int = 0
    path_tolerance: Sequence[JointTolerance] = ()
    goal_tolerance: Sequence[JointTolerance] = ()
    goal_time_tolerance: float = 0.0  # [s]; 0 keeps the default


@dataclass(frozen=True)
class Tolerances:
    """Per active joint (model order), the path and the goal bounds.

    Columns: position, velocity, acceleration (0: not checked); ``goal_time`` [s] after
    the last point (0: no limit).
    """

    path: np.ndarray  # (n, 3)
    goal: np.ndarray  # (n, 3)
    goal_time: float

    @classmethod
    def defaults(cls, n: int, path_position: float = 0.0, goal_position: float = 0.0,
                 stopped_velocity: float = 0.01, goal_time: float = 0.0) -> Tolerances:
        """joint_trajectory_controller's defaults, each joint alike.

        The goal's velocity within ``stopped_velocity``; positions unchecked unless
        given; no goal time limit.
        """
        path = np.zeros((n, 3))
        path[:, 0] = path_position
        goal = np.zeros((n, 3))
        goal[:, 0], goal[:, 1] = goal_position, stopped_velocity
        return cls(path, goal, goal_time)


@dataclass(frozen=True)
class Segment:
    """A polynomial per joint on [t0, t1] [s]: ``coeffs`` (6, n), lowest order first."""

    t0: float
    t1: float
    coeffs: np.ndarray


def _quintic(p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, p1: np.ndarray,
             v1: np.ndarray, a1: np.ndarray, T: float) -> np.ndarray:
    """Coefficients of the quintic from (p0, v0, a0) to (p1, v1, a1) in T [s]."""
    d = p1 - p0
    return np.array([p0, v0, 0.5 * a0,
                     (20 * d - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T ** 2) / (2 * T ** 3),
                     (-30 * d + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T ** 2)
                     / (2 * T ** 4),
                     (12 * d - 6 * (v1 + v0) * T - (a0 - a1) * T ** 2) / (2 * T ** 5)])


def _cubic(p0: np.ndarray, v0: np.ndarray, p1: np.ndarray, v1: np.ndarray, T: float
           ) -> np.ndarray:
    """Coefficients (padded to 6) of the cubic from (p0, v0) to (p1, v1) in T [s]."""
    d = p1 - p0
    zero = np.zeros_like(p0)
    return np.array([p0, v0, (3 * d - (2 * v0 + v1) * T) / T ** 2,
                     (-2 * d + (v0 + v1) * T) / T ** 3, zero, zero])


class JointSpline:
    """The reference of every active joint from ``start_ns`` [ns] on; holds the end."""

    def __init__(self, start_ns: int, segments: Sequence[Segment], end: ReferencePoint
                 ) -> None:
        """``segments`` on the goal's time axis [s] from 0; ``end`` is held after them."""
        self.start_ns = int(start_ns)
        self.segments = list(segments)
        self._t1 = [s.t1 for s in self.segments]
        self.duration = self._t1[-1] if self._t1 else 0.0
        self.end_ns = self.start_ns + int(round(self.duration * 1e9))
        self._end = end

    def covers(self, t_ns: int) -> bool:
        """Whether there is a reference at ``t_ns``: from the start on."""
        return t_ns >= self.start_ns

    def at(self, t_ns: int) -> ReferencePoint:
        """q_d, q_dot_d, q_ddot_d at ``t_ns`` [ns] (before the start: the first point)."""
        t = max((t_ns - self.start_ns) * 1e-9, 0.0)
        if t >= self.duration:
            end = self._end
            return ReferencePoint(int(t_ns), end.q, end.v, end.a)
        segment = self.segments[bisect.bisect_right(self._t1, t)]
        c, s = segment.coeffs, t - segment.t0
        powers = s ** _POWERS
        q = powers @ c
        v = (_D1 * powers[:5]) @ c[1:]
        a = (_D2 * powers[:4]) @ c[2:]
        return ReferencePoint(int(t_ns), q, v, a)


@dataclass
class FollowedGoal:
    """A checked goal: its spline, tolerances, the joints it moves, its last point."""

    spline: JointSpline
    tolerances: Tolerances
    moved: np.ndarray  # bool per active joint: named in the goal
    peak: dict[str, float] = field(default_factory=dict)  # the plan check's peak use


def _floats(rows: Sequence[Sequence[float]], k: int, what: str, names: Sequence[str]
            ) -> np.ndarray:
    values = np.asarray(rows[k], dtype=float)
    if len(values) != len(names):
        raise GoalRefused(INVALID_GOAL, f'point {k} has {len(values)} {what} for '
                          f'{len(names)} joints')
    if not np.isfinite(values).all():
        raise GoalRefused(INVALID_GOAL, f'point {k} has a non-finite {what[:-1]}')
    return values


def _field(rows: Sequence[Sequence[float]], count: int, what: str) -> bool:
    """Whether every point gives ``what`` (True), or none does (False)."""
    given = [len(rows[k]) > 0 if k < len(rows) else False for k in range(count)]
    if any(given) and not all(given):
        raise GoalRefused(INVALID_GOAL, f'{what} are given for some points and not others')
    return all(given) and count > 0


def tolerances_of(goal: TrajectoryGoal, names: Sequence[str], defaults: Tolerances
                  ) -> Tolerances:
    """The goal's tolerances over the defaults (0 keeps the default, -1 turns it off)."""
    index = {name: i for i, name in enumerate(names)}
    path, goal_tol = defaults.path.copy(), defaults.goal.copy()
    for table, given, what in ((path, goal.path_tolerance, 'path_tolerance'),
                               (goal_tol, goal.goal_tolerance, 'goal_tolerance')):
        for tol in given:
            if tol.name not in index:
                raise GoalRefused(INVALID_JOINTS, f'{what} names {tol.name!r}, not one of '
                                  f'the active joints {list(names)}')
            for column, value in enumerate((tol.position, tol.velocity, tol.acceleration)):
                if not math.isfinite(value) or (value < 0.0 and value != -1.0):
                    raise GoalRefused(INVALID_GOAL, f'{what} of {tol.name}: {value} must be '
                                      '> 0, 0 (the default) or -1 (not checked)')
                if value == -1.0:
                    table[index[tol.name], column] = 0.0
                elif value > 0.0:
                    table[index[tol.name], column] = value
    goal_time = defaults.goal_time
    if not math.isfinite(goal.goal_time_tolerance) or goal.goal_time_tolerance < 0.0:
        raise GoalRefused(INVALID_GOAL, f'goal_time_tolerance {goal.goal_time_tolerance} s '
                          'must be >= 0')
    if goal.goal_time_tolerance > 0.0:
        goal_time = goal.goal_time_tolerance
    return Tolerances(path, goal_tol, goal_time)


@dataclass(frozen=True)
class CheckedGoal:
    """A goal's points as checked: the named joints' columns (model indices) and values."""

    columns: list[int]
    times: np.ndarray  # [s] time_from_start
    positions: np.ndarray  # (points, named joints) [m, rad]
    velocities: np.ndarray | None  # the same shape, or None when not given
    accelerations: np.ndarray | None
    start_ns: int  # [ns] the header stamp (0: now)


def check_goal(goal: TrajectoryGoal, anat: AnatModel, now_ns: int) -> CheckedGoal:
    """Check what a goal says by itself, before the robot's state is needed.

    Raises GoalRefused: INVALID_JOINTS for a name that is not an active joint (or one
    given twice); OLD_HEADER_TIMESTAMP for a goal stamped to end before ``now_ns``;
    INVALID_GOAL for times that do not strictly increase, vectors of the wrong length,
    a value that is not finite or beyond its limit, or a last point not at rest.
    """
    names = list(anat.joint_names)
    given = list(goal.joint_names)
    if not given:
        raise GoalRefused(INVALID_JOINTS, 'the trajectory names no joint')
    columns: list[int] = []
    for name in given:
        if name not in names:
            raise GoalRefused(INVALID_JOINTS, f'unknown joint {name!r}: the active joints '
                              f'are {names}')
        if names.index(name) in columns:
            raise GoalRefused(INVALID_JOINTS, f'joint {name!r} is named twice')
        columns.append(names.index(name))
    count = len(goal.times)
    if count == 0 or len(goal.positions) != count:
        raise GoalRefused(INVALID_GOAL, f'{count} times for {len(goal.positions)} points: '
                          'every point needs its positions')
    times = np.asarray(goal.times, dtype=float)
    if not np.isfinite(times).all() or times[0] < 0.0:
        raise GoalRefused(INVALID_GOAL, 'time_from_start must be finite and >= 0')
    if np.any(np.diff(times) <= 0.0):
        k = int(np.argmax(np.diff(times) <= 0.0))
        raise GoalRefused(INVALID_GOAL, f'time_from_start does not strictly increase: point '
                          f'{k + 1} at {times[k + 1]:g} s after point {k} at {times[k]:g} s')
    if times[-1] > MAX_DURATION:
        raise GoalRefused(INVALID_GOAL, f'the trajectory lasts {times[-1]:g} s, more than '
                          f'{MAX_DURATION:g} s')
    start_ns = int(goal.start_ns) if goal.start_ns > 0 else 0
    if start_ns and start_ns + int(times[-1] * 1e9) < now_ns:
        raise GoalRefused(OLD_HEADER_TIMESTAMP, 'the trajectory, stamped '
                          f'{start_ns * 1e-9:.3f} s, ended before now ({now_ns * 1e-9:.3f} s)')
    has_v = _field(goal.velocities, count, 'velocities')
    has_a = _field(goal.accelerations, count, 'accelerations')
    if has_a and not has_v:
        raise GoalRefused(INVALID_GOAL, 'accelerations are given without velocities')
    pos = np.array([_floats(goal.positions, k, 'positions', given) for k in range(count)])
    vel = (np.array([_floats(goal.velocities, k, 'velocities', given) for k in range(count)])
           if has_v else None)
    acc = (np.array([_floats(goal.accelerations, k, 'accelerations', given)
                     for k in range(count)]) if has_a else None)
    _check_points(pos, vel, acc, anat, columns)
    if vel is not None and np.any(np.abs(vel[-1]) > np.finfo(np.float32).eps):
        i = int(np.argmax(np.abs(vel[-1])))
        raise GoalRefused(INVALID_GOAL, f'the last point does not come to rest: {given[i]} '
                          f'velocity {vel[-1, i]:g}')
    return CheckedGoal(columns, times, pos, vel, acc, start_ns)


def plan_goal(goal: TrajectoryGoal, anat: AnatModel, limits: PlanLimits, q: np.ndarray,
              v: np.ndarray, now_ns: int, defaults: Tolerances) -> FollowedGoal:
    """Check ``goal`` and build its spline from the measured ``q``, ``v`` at ``now_ns``.

    :func:`check_goal` first, the IK's plan check on the spline last.

    Raises GoalRefused as :func:`check_goal` does, and INVALID_GOAL for a spline the plan
    check refuses (the reason names joint, limit and time) or bad tolerances.
    """
    checked = check_goal(goal, anat, now_ns)
    names = list(anat.joint_names)
    n = len(names)
    columns, times = checked.columns, checked.times
    count = len(times)
    held = np.asarray(q, dtype=float).copy()
    pos = np.tile(held, (count, 1))
    vel = np.zeros((count, n))
    acc = np.zeros((count, n))
    pos[:, columns] = checked.positions
    if checked.velocities is not None:
        vel[:, columns] = checked.velocities
    if checked.accelerations is not None:
        acc[:, columns] = checked.accelerations
    has_v, has_a = checked.velocities is not None, checked.accelerations is not None
    start_ns = checked.start_ns or int(now_ns)
    # The first segment runs from the measured state to the first point.
    knots = [0.0, *times.tolist()] if times[0] > 0.0 else times.tolist()
    p_k = [held, *pos] if times[0] > 0.0 else list(pos)
    v_k = [np.asarray(v, dtype=float), *vel] if times[0] > 0.0 else list(vel)
    a_k = [np.zeros(n), *acc] if times[0] > 0.0 else list(acc)
    cubic = has_v and not has_a
    segments = []
    for k in range(len(knots) - 1):
        T = knots[k + 1] - knots[k]
        coeffs = (_cubic(p_k[k], v_k[k], p_k[k + 1], v_k[k + 1], T) if cubic else
                  _quintic(p_k[k], v_k[k], a_k[k], p_k[k + 1], v_k[k + 1], a_k[k + 1], T))
        segments.append(Segment(knots[k], knots[k + 1], coeffs))
    end = ReferencePoint(0, pos[-1], np.zeros(n), np.zeros(n))
    spline = JointSpline(start_ns, segments, end)
    moved = np.zeros(n, dtype=bool)
    moved[columns] = True
    tolerances = tolerances_of(goal, names, defaults)
    peak = _plan_check(spline, anat, limits)
    return FollowedGoal(spline, tolerances, moved, peak)


def _check_points(pos: np.ndarray, vel: np.ndarray | None, acc: np.ndarray | None,
                  anat: AnatModel, columns: Sequence[int]) -> None:
    """Refuse a point beyond its URDF position or velocity limit or acceleration limit."""
    model = anat.model
    names, prismatic = list(anat.joint_names), anat.prismatic()
    a_max = anat.acceleration_limits()
    for k in range(len(pos)):
        for j, i in enumerate(columns):
            name, unit = names[i], 'm' if prismatic[i] else 'rad'
            low, high = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            if not low <= pos[k, j] <= high:
                raise GoalRefused(INVALID_GOAL, f'point {k}: {name} position {pos[k, j]:.4f} '
                                  f'{unit} is outside its limits [{low:.4f}, {high:.4f}] {unit}')
            if vel is not None and abs(vel[k, j]) > model.velocityLimit[i]:
                raise GoalRefused(INVALID_GOAL, f'point {k}: {name} velocity {vel[k, j]:.3f} '
                                  f'{unit}/s exceeds its limit {model.velocityLimit[i]:.3f}')
            if acc is not None and abs(acc[k, j]) > a_max[i]:
                raise GoalRefused(INVALID_GOAL, f'point {k}: {name} acceleration '
                                  f'{acc[k, j]:.3f} exceeds its limit {a_max[i]:.3f}')


def _plan_check(spline: JointSpline, anat: AnatModel, limits: PlanLimits) -> dict[str, float]:
    """The IK's plan check on the spline, sampled every CHECK_PERIOD; INVALID_GOAL if not."""
    model = anat.model
    data = model.createData()
    t_axis = np.append(np.arange(0.0, spline.duration, CHECK_PERIOD), spline.duration)
    path = np.empty((4, len(t_axis), model.nq))
    friction = np.asarray(model.damping, dtype=float)
    for k, t in enumerate(t_axis):
        point = spline.at(spline.start_ns + int(round(t * 1e9)))
        path[0, k], path[1, k], path[2, k] = point.q, point.v, point.a
        path[3, k] = pin.rnea(model, data, point.q, point.v, point.a) + friction * point.v
    violations, peak = joint_path_violations(limits, t_axis, path)
    if violations:
        more = len(violations) - 1
        raise GoalRefused(INVALID_GOAL, 'trajectory refused before motion: '
                          + str(violations[0]) + (f' (and {more} more)' if more else ''))
    return peak


class GoalMonitor:
    """Judges a followed goal per tick, as joint_trajectory_controller's update does."""

    def __init__(self, goal: FollowedGoal, names: Sequence[str]) -> None:
        """Follow ``goal`` from its spline's start; ``names`` are the active joints."""
        self.goal = goal
        self.names = list(names)

    def verdict(self, t_ns: int, q: np.ndarray, v: np.ndarray, desired: ReferencePoint
                ) -> tuple[int, str] | None:
        """None while it runs; else (result code, message) at ``t_ns`` [ns].

        The error is desired - measured; the acceleration is not measured, so its
        tolerances are not checked.
        """
        spline, tol = self.goal.spline, self.goal.tolerances
        e_q = desired.q - q
        e_v = desired.v - v
        if t_ns < spline.end_ns:
            bad = _outside(e_q, e_v, tol.path, self.names)
            if bad is not None:
                return PATH_TOLERANCE_VIOLATED, f'path tolerance violated: {bad}'
            return None
        bad = _outside(e_q, e_v, tol.goal, self.names)
        if bad is None:
            return SUCCESSFUL, 'goal reached within the goal tolerances'
        late = (t_ns - spline.end_ns) * 1e-9
        if tol.goal_time > 0.0 and late > tol.goal_time:
            return (GOAL_TOLERANCE_VIOLATED, f'goal tolerance not met {late:.3f} s after the '
                    f'last point (goal_time_tolerance {tol.goal_time:g} s): {bad}')
        return None


def _outside(e_q: np.ndarray, e_v: np.ndarray, table: np.ndarray, names: Sequence[str]
             ) -> str | None:
    """The first joint whose error exceeds a checked (non-zero) bound, said; else None."""
    for i in range(len(e_q)):
        for value, bound, what in ((e_q[i], table[i, 0], 'position'),
                                   (e_v[i], table[i, 1], 'velocity')):
            if bound > 0.0 and abs(value) > bound:
                return f'{names[i]} {what} error {value:.4g} beyond {bound:g}'
    return None
