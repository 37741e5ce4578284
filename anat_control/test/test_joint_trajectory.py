"""FollowJointTrajectory goals: refused with JTC's codes, followed through their points."""

from __future__ import annotations

import numpy as np
import pytest

from anat_control.joint_trajectory import (
    GOAL_TOLERANCE_VIOLATED,
    INVALID_GOAL,
    INVALID_JOINTS,
    OLD_HEADER_TIMESTAMP,
    PATH_TOLERANCE_VIOLATED,
    SUCCESSFUL,
    GoalMonitor,
    GoalRefused,
    JointTolerance,
    Tolerances,
    TrajectoryGoal,
    plan_goal,
)
from anat_control.plan_check import PlanLimits
from anat_control.reference_buffer import ReferencePoint

NAMES = ['joint1', 'joint2', 'joint3', 'joint4', 'joint5']
S = 1_000_000_000  # [ns]


@pytest.fixture()
def limits(anat):
    """The IK's plan limits of the model."""
    return PlanLimits.of(anat, anat.acceleration_limits())


@pytest.fixture()
def start(anat):
    """A measured state inside the limits, at rest."""
    return anat.neutral(), np.zeros(anat.nq)


def three_points(q0: np.ndarray, with_v: bool = False, with_a: bool = False) -> TrajectoryGoal:
    """A 3-point goal around ``q0`` at 1, 2, 3 s (joint 1 up 2 cm, the others 0.1 rad)."""
    offsets = np.array([[0.01, 0.05, -0.05, 0.05, 0.0], [0.02, 0.1, 0.0, -0.05, 0.1],
                        [0.0, 0.0, 0.05, 0.0, -0.05]])
    positions = (q0 + offsets).tolist()
    velocities = [[0.01, 0.05, 0.0, 0.0, 0.02], [0.0, -0.05, 0.05, 0.02, -0.05],
                  [0.0] * 5] if with_v else []
    accelerations = [[0.0, 0.01, 0.0, 0.0, 0.0], [0.0, 0.0, -0.02, 0.0, 0.0],
                     [0.0] * 5] if with_a else []
    return TrajectoryGoal(NAMES, [1.0, 2.0, 3.0], positions, velocities, accelerations)


@pytest.mark.parametrize('with_v,with_a', [(False, False), (True, False), (True, True)])
def test_the_spline_starts_at_the_measured_state_and_passes_each_point(anat, limits, start,
                                                                      with_v, with_a):
    """From q, v measured at the start, through every point at its time, then held.

    Positions and velocities are continuous at the points (accelerations too when
    given), and the end is held at rest.
    """
    q0, v0 = start
    v0 = v0 + 0.01
    goal = three_points(q0, with_v, with_a)
    followed = plan_goal(goal, anat, limits, q0, v0, 5 * S, Tolerances.defaults(5))
    spline = followed.spline
    first = spline.at(5 * S)
    np.testing.assert_allclose(first.q, q0, atol=1e-12)
    np.testing.assert_allclose(first.v, v0, atol=1e-12)
    for k, t in enumerate(goal.times):
        point = spline.at(5 * S + int(t * S))
        np.testing.assert_allclose(point.q, goal.positions[k], atol=1e-9)
        if with_v:
            np.testing.assert_allclose(point.v, goal.velocities[k], atol=1e-9)
        if with_a:
            np.testing.assert_allclose(point.a, goal.accelerations[k], atol=1e-9)
        before, after = spline.at(5 * S + int(t * S) - 1000), spline.at(5 * S + int(t * S) + 1000)
        np.testing.assert_allclose(before.q, after.q, atol=1e-6)
        np.testing.assert_allclose(before.v, after.v, atol=1e-4)
    end = spline.at(20 * S)
    np.testing.assert_allclose(end.q, goal.positions[-1])
    assert not end.v.any() and not end.a.any()
    assert spline.end_ns == 8 * S and followed.moved.all()


def test_velocity_is_the_derivative_of_position(anat, limits, start):
    """Within a segment, v and a equal the finite differences of q and v."""
    q0, v0 = start
    spline = plan_goal(three_points(q0, True, True), anat, limits, q0, v0, 0,
                       Tolerances.defaults(5)).spline
    h = 1000  # [ns]
    for t in (0.3, 1.4, 2.7):
        t_ns = int(t * S)
        a, b = spline.at(t_ns - h), spline.at(t_ns + h)
        mid = spline.at(t_ns)
        np.testing.assert_allclose((b.q - a.q) / (2 * h * 1e-9), mid.v, atol=1e-6)
        np.testing.assert_allclose((b.v - a.v) / (2 * h * 1e-9), mid.a, atol=1e-4)


def test_joints_the_goal_does_not_name_hold(anat, limits, start):
    """A goal for joints 2 and 4, in that order: the others stay where they were."""
    q0, v0 = start
    goal = TrajectoryGoal(['joint4', 'joint2'], [1.5], [[q0[3] + 0.1, q0[1] - 0.1]])
    followed = plan_goal(goal, anat, limits, q0, v0, 0, Tolerances.defaults(5))
    for t in (0.5, 1.0, 2.0):
        q = followed.spline.at(int(t * S)).q
        np.testing.assert_allclose(q[[0, 2, 4]], q0[[0, 2, 4]], atol=1e-12)
    np.testing.assert_allclose(followed.spline.at(2 * S).q[[1, 3]], [q0[1] - 0.1, q0[3] + 0.1])
    assert followed.moved.tolist() == [False, True, False, True, False]


@pytest.mark.parametrize('change,code,reason', [
    (dict(joint_names=['joint1', 'elbow']), INVALID_JOINTS, "unknown joint 'elbow'"),
    (dict(joint_names=['joint1', 'joint1']), INVALID_JOINTS, 'named twice'),
    (dict(joint_names=[]), INVALID_JOINTS, 'names no joint'),
    (dict(times=[1.0, 1.0]), INVALID_GOAL, 'does not strictly increase'),
    (dict(times=[-1.0, 1.0]), INVALID_GOAL, '>= 0'),
    (dict(positions=[[0.01, 0.0], [0.01]]), INVALID_GOAL, 'point 1 has 1 positions'),
    (dict(positions=[[0.01, 0.0], [0.01, float('nan')]]), INVALID_GOAL, 'non-finite'),
    (dict(positions=[[0.01, 0.0], [5.0, 0.0]]), INVALID_GOAL,
     r'point 1: joint1 position 5\.\d+ m is outside its limits'),
    (dict(velocities=[[0.0, 0.0], [0.0, 0.2]]), INVALID_GOAL,
     'the last point does not come to rest: joint2'),
    (dict(velocities=[[0.0, 0.0], []]), INVALID_GOAL, 'some points and not others'),
    (dict(times=[0.05, 0.1], positions=[[0.0, 1.0], [0.0, 1.0]]), INVALID_GOAL,
     'trajectory refused before motion: joint2'),
    (dict(start_ns=1 * S), OLD_HEADER_TIMESTAMP, 'ended before now'),
    (dict(goal_tolerance=[JointTolerance('joint9', 0.1)]), INVALID_JOINTS, "'joint9'"),
    (dict(path_tolerance=[JointTolerance('joint1', -2.0)]), INVALID_GOAL, 'must be > 0'),
])
def test_a_bad_goal_is_refused_with_its_code_and_reason(anat, limits, start, change, code,
                                                       reason):
    """Each refusal names what is wrong, with joint_trajectory_controller's result code.

    Positions are given as offsets from the measured joints 1 and 2.
    """
    q0, v0 = start
    base = dict(joint_names=['joint1', 'joint2'], times=[1.0, 2.0],
                positions=[[0.01, 0.0], [0.01, 0.0]], velocities=[], accelerations=[])
    fields = {**base, **change}
    fields['positions'] = [[q0[i] + x for i, x in enumerate(row)] for row in fields['positions']]
    goal = TrajectoryGoal(**fields)
    with pytest.raises(GoalRefused, match=reason) as refused:
        plan_goal(goal, anat, limits, q0, v0, 10 * S, Tolerances.defaults(5))
    assert refused.value.code == code


def test_goal_tolerances_override_the_defaults_as_jtc_reads_them(anat, limits, start):
    """> 0 sets a bound, 0 keeps the default, -1 turns the check off."""
    q0, v0 = start
    goal = TrajectoryGoal(NAMES, [1.0], [q0.tolist()],
                          goal_tolerance=[JointTolerance('joint2', 0.02, -1.0),
                                          JointTolerance('joint3', 0.0, 0.5)],
                          path_tolerance=[JointTolerance('joint1', 0.003)],
                          goal_time_tolerance=0.5)
    tol = plan_goal(goal, anat, limits, q0, v0, 0,
                    Tolerances.defaults(5, goal_position=0.01)).tolerances
    assert tol.goal[:, 0].tolist() == [0.01, 0.02, 0.01, 0.01, 0.01]
    assert tol.goal[:, 1].tolist() == [0.01, 0.0, 0.5, 0.01, 0.01]
    assert tol.path[:, 0].tolist() == [0.003, 0.0, 0.0, 0.0, 0.0]
    assert tol.goal_time == 0.5


def test_the_monitor_judges_path_then_goal_then_goal_time(anat, limits, start):
    """PATH_TOLERANCE_VIOLATED before the end, SUCCESSFUL within, then the time limit."""
    q0, v0 = start
    goal = TrajectoryGoal(NAMES, [1.0], [q0.tolist()],
                          path_tolerance=[JointTolerance('joint1', 0.001)],
                          goal_tolerance=[JointTolerance('joint1', 0.002)],
                          goal_time_tolerance=0.2)
    monitor = GoalMonitor(plan_goal(goal, anat, limits, q0, v0, 0, Tolerances.defaults(5)),
                          NAMES)
    desired = ReferencePoint(0, q0, np.zeros(5), np.zeros(5))
    off = q0.copy()
    off[0] += 0.0015
    assert monitor.verdict(S // 2, q0, v0, desired) is None
    code, message = monitor.verdict(S // 2, off, v0, desired)
    assert code == PATH_TOLERANCE_VIOLATED and 'joint1 position' in message
    assert monitor.verdict(S, off, v0, desired) == (SUCCESSFUL,
                                                    'goal reached within the goal tolerances')
    far = q0.copy()
    far[0] += 0.003
    assert monitor.verdict(S + S // 10, far, v0, desired) is None  # within goal_time
    code, message = monitor.verdict(S + S // 2, far, v0, desired)
    assert code == GOAL_TOLERANCE_VIOLATED and 'goal_time_tolerance 0.2 s' in message
    moving = np.zeros(5)
    moving[4] = 0.05  # beyond the stopped velocity tolerance, 0.01
    assert monitor.verdict(S, q0, moving, desired) is None
