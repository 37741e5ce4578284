"""The controller's joint_trajectory_controller interface: the action and the topic.

Part of ``anat_controller`` (its node, its executor):

- ``~/follow_joint_trajectory`` (control_msgs/action/FollowJointTrajectory). A goal is
  checked before any motion (:func:`anat_control.joint_trajectory.plan_goal`); a refused
  one is accepted and at once aborted with its result code and reason (INVALID_JOINTS,
  INVALID_GOAL, OLD_HEADER_TIMESTAMP), where joint_trajectory_controller rejects it
  without one. A checked goal is followed through the blend from the measured state;
  feedback (desired, actual, error) comes at FEEDBACK_RATE; it ends SUCCEEDED within
  its goal tolerances, or ABORTED with PATH_TOLERANCE_VIOLATED or
  GOAL_TOLERANCE_VIOLATED (the robot then holds where it is), or ABORTED with
  INVALID_GOAL when the controller holds the robot (an emergency stop, a loop too
  slow for the gains). Cancel: the robot stops
  and holds where it is, through the blend; the goal ends CANCELED with result code
  SUCCESSFUL (0) and the reason, as joint_trajectory_controller leaves it. A new goal
  preempts the running one, which ends ABORTED with INVALID_GOAL ("preempted", JTC's
  code and words). An empty trajectory stops: the robot holds where it is, and the goal
  succeeds.
- ``~/joint_trajectory`` (trajectory_msgs/JointTrajectory): the same, without a result:
  it replaces the current goal or trajectory; a refused one is logged and counted.
- The rectangle's ``joint_reference`` stream and a goal do not mix: a goal is refused
  (INVALID_GOAL) while the stream drives the robot, and the stream's points are refused
  while a goal runs; after a goal ended (the robot holds its last point, or where it
  stopped) a fresh stream takes over again through the blend.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rclpy.time import Time
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from anat_control.joint_trajectory import (
    INVALID_GOAL,
    SUCCESSFUL,
    FollowedGoal,
    GoalMonitor,
    GoalRefused,
    JointSpline,
    JointTolerance,
    Tolerances,
    TrajectoryGoal,
    check_goal,
    plan_goal,
)
from anat_control.plan_check import PlanLimits
from anat_control.reference_buffer import ReferencePoint
from anat_control.tick_policy import ControllerTickPolicy, Tick, TickKind
from anat_description.model import AnatModel
from anat_ros_util.qos import EVENT_QOS

#: [Hz] feedback of a running goal, as a few tens of Hz of joint_trajectory_controller's.
FEEDBACK_RATE = 25.0
#: [s] how long a goal that came before the first joint_states waits for it (steady).
STATE_WAIT = 1.0
PREEMPTED = 'Current goal preempted by new incoming action.'


@dataclass
class _Goal:
    """A goal being followed: its handle, its monitor, the future its execution awaits."""

    handle: ServerGoalHandle
    monitor: GoalMonitor | None
    done: Future
    outcome: tuple[str, int, str] | None = None  # (status, code, message) once it ended


def trajectory_goal(msg: JointTrajectory, path: Any = (), goal: Any = (),
                    goal_time_s: float = 0.0) -> TrajectoryGoal:
    """The plain goal of a trajectory_msgs/JointTrajectory and its tolerances."""
    def tolerances(items: Any) -> list[JointTolerance]:
        return [JointTolerance(t.name, t.position, t.velocity, t.acceleration) for t in items]
    return TrajectoryGoal(
        joint_names=list(msg.joint_names),
        times=[p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points],
        positions=[list(p.positions) for p in msg.points],
        velocities=[list(p.velocities) for p in msg.points],
        accelerations=[list(p.accelerations) for p in msg.points],
        start_ns=Time.from_msg(msg.header.stamp).nanoseconds,
        path_tolerance=tolerances(path), goal_tolerance=tolerances(goal),
        goal_time_tolerance=goal_time_s)


def hold_at(q: np.ndarray, t_ns: int) -> JointSpline:
    """A reference that rests at ``q`` [m, rad] from ``t_ns`` on."""
    zero = np.zeros(len(q))
    return JointSpline(t_ns, [], ReferencePoint(t_ns, np.asarray(q, dtype=float).copy(), zero,
                                                zero))


class TrajectoryInterface:
    """FollowJointTrajectory and ~/joint_trajectory on ``node``, driving ``policy``."""

    def __init__(self, node: Node, policy: ControllerTickPolicy, anat: AnatModel,
                 defaults: Tolerances) -> None:
        """The action server, the topic and the feedback timer on ``node``."""
        self.node, self.policy, self.anat = node, policy, anat
        self.names = list(anat.joint_names)
        self.defaults = defaults
        self.limits = PlanLimits.of(anat, anat.acceleration_limits().tolist())
        self.goal: _Goal | None = None  # the goal followed (or last followed)
        self.entries: dict[bytes, _Goal] = {}  # goals accepted, until their execution runs
        # A goal that came before the first joint_states: planned on it (or refused
        # STATE_WAIT later): (entry, goal, steady deadline [ns]).
        self.waiting: tuple[_Goal, TrajectoryGoal, int] | None = None
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.goal_running = False  # a goal or a topic trajectory is being followed
        self.last_tick: Tick | None = None
        self.counts = {'goals': 0, 'goals_refused': 0, 'trajectories_refused': 0}
        self.server = ActionServer(
            node, FollowJointTrajectory, '~/follow_joint_trajectory',
            execute_callback=self._execute, goal_callback=lambda _: GoalResponse.ACCEPT,
            handle_accepted_callback=self._accepted, cancel_callback=self._cancel)
        node.create_subscription(JointTrajectory, '~/joint_trajectory', self._on_topic,
                                 EVENT_QOS)
        node.create_timer(1.0 / FEEDBACK_RATE, self._feedback, clock=self.steady)

    # The reference stream's side --------------------------------------------------
    def stream_allowed(self) -> bool:
        """Whether joint_reference points may drive the robot now (no goal running).

        After a goal ended, a stream takes over again: the hold is dropped (the stream's
        first tick re-enters through the blend).
        """
        if self.goal_running:
            return False
        if self.policy.source is not None:
            self.policy.follow(None)
        return True

    def _stream_drives(self, now_ns: int) -> bool:
        """Whether the joint_reference stream drives the robot at ``now_ns``."""
        buffer = self.policy.buffer
        return (self.policy.source is None and buffer.newest_ns is not None
                and buffer.newest_ns + buffer.timeout_ns >= now_ns)

    # Goals ---------------------------------------------------------------------------
    def _now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _plan(self, goal: TrajectoryGoal) -> FollowedGoal | None:
        """The checked goal, or None for an empty trajectory (a stop); raises GoalRefused."""
        now_ns = self._now_ns()
        if goal.times:
            check_goal(goal, self.anat, now_ns)  # what the goal says by itself, first
        if self._stream_drives(now_ns):
            raise GoalRefused(INVALID_GOAL, 'the joint_reference stream (the rectangle) '
                              'drives the robot: a goal is taken once it has ended')
        state = self.policy.state
        if state is None:
            raise _NoState()
        if not goal.times:
            return None
        _, q, v = state
        return plan_goal(goal, self.anat, self.limits, q, v, now_ns, self.defaults)

    def _start(self, followed: FollowedGoal | None) -> None:
        """Follow ``followed`` (None: stop and hold where the robot is)."""
        if followed is None:
            self._hold()
            return
        self.policy.follow(followed.spline)
        self.goal_running = True

    def _hold(self) -> None:
        """Stop and hold at the measured position, through the blend."""
        self.goal_running = False
        if self.policy.state is not None:
            _, q, _ = self.policy.state
            self.policy.follow(hold_at(q, self._now_ns()))

    def _accepted(self, handle: ServerGoalHandle) -> None:
        """Check the new goal; follow it (preempting the running one) or abort it at once.

        A refused goal leaves the running one alone, as joint_trajectory_controller's
        rejection does.
        """
        self.counts['goals'] += 1
        request = handle.request
        goal = trajectory_goal(request.trajectory, request.path_tolerance,
                               request.goal_tolerance,
                               request.goal_time_tolerance.sec
                               + request.goal_time_tolerance.nanosec * 1e-9)
        entry = _Goal(handle, None, Future())
        self.entries[bytes(handle.goal_id.uuid)] = entry
        self._take(entry, goal)
        handle.execute()

    def _take(self, entry: _Goal, goal: TrajectoryGoal) -> None:
        """Plan ``goal``: follow it, or end it refused, or wait for the first state."""
        try:
            followed = self._plan(goal)
        except _NoState:
            self._end_waiting('aborted', INVALID_GOAL, PREEMPTED)
            self.waiting = (entry, goal, self.steady.now().nanoseconds + int(STATE_WAIT * 1e9))
            return
        except GoalRefused as exc:
            self.counts['goals_refused'] += 1
            self.node.get_logger().error(f'FollowJointTrajectory goal refused: {exc}')
            entry.outcome = ('aborted', exc.code, str(exc))
            entry.done.set_result(entry.outcome)
        else:
            self._end('aborted', INVALID_GOAL, PREEMPTED)
            self.goal = entry
            self._start(followed)
            if followed is None:
                self._end('succeeded', SUCCESSFUL, 'empty trajectory: holding where the '
                          'robot is')
            else:
                entry.monitor = GoalMonitor(followed, self.names)
                self.node.get_logger().info(
                    f'FollowJointTrajectory goal of {len(goal.times)} points over '
                    f'{followed.spline.duration:.3f} s accepted; peak use '
                    + ', '.join(f'{k} {v:.0%}' for k, v in followed.peak.items()))

    def on_state(self) -> bool:
        """The first joint_states came: plan the goal that waited for it, if any."""
        if self.waiting is None or self.policy.state is None:
            return False
        entry, goal, _ = self.waiting
        self.waiting = None
        self._take(entry, goal)
        return True

    def _end_waiting(self, status: str, code: int, message: str) -> None:
        """End the goal that waits for the first state (preempted, or no state came)."""
        if self.waiting is not None:
            entry = self.waiting[0]
            self.waiting = None
            entry.outcome = (status, code, message)
            entry.done.set_result(entry.outcome)

    def _cancel(self, handle: ServerGoalHandle) -> CancelResponse:
        """Cancel the running goal: stop and hold where the robot is."""
        if self.goal is None or self.goal.handle is not handle or self.goal.outcome:
            return CancelResponse.REJECT
        self._hold()
        return CancelResponse.ACCEPT

    def _end(self, status: str, code: int, message: str) -> None:
        """End the current goal with ``status`` ('succeeded', 'aborted', 'canceled')."""
        entry = self.goal
        if entry is None or entry.outcome is not None:
            return
        entry.outcome = (status, code, message)
        if status != 'succeeded':
            self._hold()
        if not entry.done.done():
            entry.done.set_result(entry.outcome)

    async def _execute(self, handle: ServerGoalHandle) -> FollowJointTrajectory.Result:
        """Wait for the goal's end; report it with its status, code and reason."""
        entry = self.entries.pop(bytes(handle.goal_id.uuid), None)
        if entry is None:
            status, code, message = 'aborted', INVALID_GOAL, PREEMPTED
        else:
            status, code, message = await entry.done
        result = FollowJointTrajectory.Result(error_code=code, error_string=message)
        if status == 'succeeded':
            handle.succeed()
        elif status == 'canceled':
            handle.canceled()
        else:
            handle.abort()
        return result

    # The topic -----------------------------------------------------------------------
    def _on_topic(self, msg: JointTrajectory) -> None:
        try:
            followed = self._plan(trajectory_goal(msg))
        except (GoalRefused, _NoState) as exc:
            self.counts['trajectories_refused'] += 1
            reason = str(exc) or 'no joint_states yet: the start is not known'
            self.node.get_logger().error(f'~/joint_trajectory refused: {reason}',
                                         throttle_duration_sec=1.0)
            return
        self._end_waiting('aborted', INVALID_GOAL, PREEMPTED)
        self._end('aborted', INVALID_GOAL, PREEMPTED)
        self.goal = None
        self._start(followed)

    # The loop's side -------------------------------------------------------------------
    def on_tick(self, tick: Tick) -> None:
        """Judge the running goal on this tick's measured state and commanded reference."""
        self.last_tick = tick
        entry = self.goal
        if entry is None or entry.monitor is None or entry.outcome is not None:
            if self.goal_running and entry is None and tick.reference is not None:
                self._topic_tick(tick)
            return
        if tick.q is None or tick.v is None or tick.reference is None:
            return
        if tick.kind is TickKind.HOLD and tick.reason in ('emergency_stop', 'slow_loop'):
            self.goal_running = False
            why = 'an emergency stop' if tick.reason == 'emergency_stop' else 'a slow loop'
            self._end('aborted', INVALID_GOAL, f'the controller holds the robot ({why})')
            self.node.get_logger().error(f'FollowJointTrajectory goal aborted: {why}')
            return
        verdict = entry.monitor.verdict(tick.t_ns, tick.q, tick.v, tick.reference)
        if verdict is not None:
            code, message = verdict
            self.goal_running = False
            self._end('succeeded' if code == SUCCESSFUL else 'aborted', code, message)
            log = self.node.get_logger()
            (log.info if code == SUCCESSFUL else log.error)(
                f'FollowJointTrajectory goal: {message}')

    def _topic_tick(self, tick: Tick) -> None:
        """A topic trajectory has no tolerances: it runs until its last point's time."""
        source = self.policy.source
        if isinstance(source, JointSpline) and tick.t_ns >= source.end_ns:
            self.goal_running = False

    def _feedback(self) -> None:
        if self.waiting is not None and self.steady.now().nanoseconds > self.waiting[2]:
            self._end_waiting('aborted', INVALID_GOAL, f'no joint_states within {STATE_WAIT:g}'
                              ' s: the start is not known')
        entry, tick = self.goal, self.last_tick
        if entry is None or entry.outcome is not None:
            return
        if entry.handle.is_cancel_requested:
            self._end('canceled', SUCCESSFUL, 'goal canceled: the robot holds where it '
                      'stopped')
            return
        if tick is None or tick.q is None or tick.v is None or tick.reference is None:
            return
        feedback = FollowJointTrajectory.Feedback(joint_names=self.names)
        feedback.header.stamp = Time(nanoseconds=tick.t_ns).to_msg()
        desired, q, v = tick.reference, tick.q, tick.v
        feedback.desired = _point(desired.q, desired.v, desired.a)
        feedback.actual = _point(q, v, None)
        feedback.error = _point(desired.q - q, desired.v - v, None)
        entry.handle.publish_feedback(feedback)


class _NoState(Exception):
    """No joint_states yet: a goal waits for the first, a topic trajectory is refused."""


def _point(q: np.ndarray, v: np.ndarray, a: np.ndarray | None) -> JointTrajectoryPoint:
    point = JointTrajectoryPoint(positions=q.tolist(), velocities=v.tolist())
    if a is not None:
        point.accelerations = a.tolist()
    return point

