"""ROS 2 node: pseudo-inverse IK, eq. (3), from workspace points to joint points.

Event-driven: every workspace point is integrated once, in time order, with the CLIK
core, and the joint reference is published with the same stamps. The first point is
solved starting from the measured joint_states, so q_d(0) is the reachable configuration
nearest the robot's. Nothing here depends on when messages arrive.

Refuse before moving: no stream point is integrated before the whole motion, received
latched on ``workspace_plan``, was run through the same CLIK from the same start and
found within the joint position, velocity, acceleration and effort limits
(:mod:`anat_control.plan_check`). An infeasible plan stops the IK before the robot
moves, with an ERROR naming the joint, the limit and the time; the controller then
keeps its safe hold. Every stream point must then lie on the checked plan. At run time
a reference clipped at a joint limit is counted and reported (WARN).
"""

from __future__ import annotations

from collections import deque

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import (
    JointTrajectory,
    JointTrajectoryPoint,
    MultiDOFJointTrajectory,
)

from anat_control.ik import ClikIntegrator, JointReference, Sample
from anat_control.ik_params import IK_SPEC, IkNodeConfig
from anat_control.plan_check import PlanChecker, PlanLimits, SampledPlan
from anat_description.errors import AnatError, InvalidInput
from anat_ros_util.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from anat_ros_util.loop_monitor import LoopMonitor
from anat_ros_util.model_params import model_from_values
from anat_ros_util.node_main import run_node
from anat_ros_util.node_params import NodeParameters
from anat_ros_util.qos import LATCHED_QOS, REFERENCE_QOS, STATE_QOS
from anat_ros_util.stamps import steady_ns
from anat_ros_util.throttle import KindThrottle, RecentReport

#: The most workspace points held while waiting to start (100 s at 1 kHz).
MAX_PENDING = 100_000


class IkNode(Node):
    """workspace_reference + joint_states (for the start) -> joint_reference."""

    def __init__(self) -> None:
        """Parameters -> config -> core -> publishers/subscriptions -> timers."""
        super().__init__('anat_ik')
        self.params = NodeParameters(self, IK_SPEC)
        self.anat = model_from_values(self.params.values)
        config = self.params.require(lambda c: c.for_joints(self.anat.nq))
        self.max_step = config.max_step
        self.ik = ClikIntegrator(self.anat, config.ik)
        self.plan_config = config.plan
        accelerations = (config.plan.acceleration_limits
                         or tuple(self.anat.acceleration_limits().tolist()))
        self.plan_limits = PlanLimits.of(
            self.anat, accelerations, config.plan.headroom, config.plan.position_margin,
            config.plan.task_tolerance)
        self.plan: SampledPlan | None = None
        self.plan_checked = False
        self.plan_summary = 'none'
        self.warned_unplanned = False
        self.clip = RecentReport()  # the newest reference clipped at a joint limit
        self.throttle = KindThrottle()
        self.refusal = RecentReport()
        self.params.on_change(self._apply)
        self.ref: JointReference | None = None
        self.last_ns: int | None = None
        self.last_sample: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.q_measured: np.ndarray | None = None
        # Drained at every message once running; while it waits (for joint_states or a
        # plan) it keeps the newest MAX_PENDING points, from which it will start.
        self.pending: deque[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = deque(
            maxlen=MAX_PENDING)
        self.failure: str | None = None
        self.counts = {'points': 0, 'damped': 0, 'limited': 0, 'plans': 0,
                       'refused_points': 0}
        self.worst_task_error = 0.0
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Its nominal period is the spacing of the points, known from the first two.
        self.monitor: LoopMonitor | None = None
        self.last_input_ns: int | None = None

        self.reference_pub = self.create_publisher(JointTrajectory, 'joint_reference',
                                                   REFERENCE_QOS)
        self.diagnostics = DiagnosticsPublisher(self, diagnose=self._diagnose)
        # joint_states is only needed once, to seed the start; it is dropped after that.
        self.state_sub = self.create_subscription(JointState, 'joint_states',
                                                  self._on_joint_states, STATE_QOS)
        self.create_subscription(MultiDOFJointTrajectory, 'workspace_reference',
                                 self._on_workspace, REFERENCE_QOS)
        self.create_subscription(MultiDOFJointTrajectory, 'workspace_plan', self._on_plan,
                                 LATCHED_QOS)
        self.create_timer(1.0, self._diagnose, clock=self.steady)

    def _apply(self, config: IkNodeConfig) -> None:
        """Post-set: new gains from the next point on; the start posture stays."""
        self.max_step = config.max_step
        posture = self.ik.q_posture
        self.ik = ClikIntegrator(self.anat, config.ik)
        self.ik.q_posture = posture

    # Inputs ----------------------------------------------------------------------
    def _on_joint_states(self, msg: JointState) -> None:
        if self.q_measured is not None:
            return  # a message already queued when the subscription was dropped
        try:
            q = self.anat.reorder(list(msg.name), np.asarray(msg.position, dtype=float))
        except InvalidInput as exc:
            self.get_logger().error(f'joint_states refused: {exc}', throttle_duration_sec=5.0)
            return
        if np.all(np.isfinite(q)):
            self.q_measured = q
            self.destroy_subscription(self.state_sub)
            self._drain()

    def _points(self, msg: MultiDOFJointTrajectory
                ) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
        """The points of ``msg`` as (t [ns], x [m], x_dot [m/s], x_ddot [m/s^2])."""
        base = Time.from_msg(msg.header.stamp).nanoseconds
        points = []
        for point in msg.points:
            if not (point.transforms and point.velocities and point.accelerations):
                self._refuse('shape', 'workspace point without transform, velocity and '
                             'acceleration ignored')
                continue
            p, v, a = (point.transforms[0].translation, point.velocities[0].linear,
                       point.accelerations[0].linear)
            sample = (np.array([p.x, p.y, p.z]), np.array([v.x, v.y, v.z]),
                      np.array([a.x, a.y, a.z]))
            if not all(np.isfinite(part).all() for part in sample):
                self._refuse('non_finite', 'workspace point with non-finite values ignored')
                continue
            points.append((base + Duration.from_msg(point.time_from_start).nanoseconds,
                           *sample))
        return points

    def _refuse(self, kind: str, message: str) -> None:
        """Count a refused workspace point; log at most once per kind per 5 s."""
        self.counts['refused_points'] += 1
        now = steady_ns()
        self.refusal.note(message, now)
        if self.throttle.allow(kind, now):
            self.get_logger().error(message)
        self.diagnostics.soon(now)

    def _on_workspace(self, msg: MultiDOFJointTrajectory) -> None:
        self.last_input_ns = steady_ns()
        self.pending.extend(self._points(msg))
        self._drain()

    def _on_plan(self, msg: MultiDOFJointTrajectory) -> None:
        points = sorted(self._points(msg), key=lambda p: p[0])
        try:
            if len(points) != len(msg.points):
                raise InvalidInput(f'{len(msg.points) - len(points)} of its '
                                   f'{len(msg.points)} points are malformed or not finite')
            self.plan = SampledPlan([p[0] for p in points], [p[1:] for p in points])
        except AnatError as exc:
            self._stop(f'workspace_plan refused: {exc}')
            return
        self.counts['plans'] += 1
        self.plan_checked = False
        self._drain()

    # The integration -------------------------------------------------------------
    def _drain(self) -> None:
        """Integrate every pending point in time order and publish the new references."""
        if self.failure is not None or self.q_measured is None or not self.pending:
            return
        if self.plan is None:
            if self.plan_config.require_plan:
                return  # waiting for workspace_plan (reported)
            if not self.warned_unplanned:
                self.warned_unplanned = True
                self.get_logger().warning('no workspace_plan: the stream runs without the '
                                          'check before motion (require_plan is false)')
        elif not self.plan_checked:
            self._check_plan()
            if self.failure is not None:
                return
        out = JointTrajectory(joint_names=list(self.anat.joint_names))
        first_ns: int | None = None
        while self.pending:
            t_ns, x, x_dot, x_ddot = self.pending.popleft()
            if self.last_ns is not None and t_ns <= self.last_ns:
                continue  # already integrated (a repeated or late message)
            if self.plan is not None:
                off = self.plan.deviation(t_ns, x)
                if off is None or off > self.plan_config.match_tolerance:
                    where = ('before the plan begins' if off is None
                             else f'{off * 1e3:.2f} mm from it')
                    self._stop(f'workspace_reference at {t_ns * 1e-9:.3f} s is {where} '
                               '(the checked workspace_plan): the IK stopped; a stream must '
                               'follow its plan')
                    break
            try:
                self.ref = self._advance(t_ns, x, x_dot, x_ddot)
            except AnatError as exc:
                self._stop(f'IK stopped: {exc}')
                break
            if self.monitor is None and self.last_ns is not None:
                self.monitor = LoopMonitor((t_ns - self.last_ns) * 1e-9)
            if self.monitor is not None:
                self.monitor.tick(t_ns * 1e-9)
            self.last_ns = t_ns
            first_ns = t_ns if first_ns is None else first_ns
            out.points.append(JointTrajectoryPoint(
                positions=self.ref.q.tolist(), velocities=self.ref.v.tolist(),
                accelerations=self.ref.a.tolist(),
                time_from_start=Duration(nanoseconds=t_ns - first_ns).to_msg()))
        if first_ns is not None:
            out.header = Header(stamp=Time(nanoseconds=first_ns).to_msg())
            self.reference_pub.publish(out)

    def _advance(self, t_ns: int, x: np.ndarray, x_dot: np.ndarray,
                 x_ddot: np.ndarray) -> JointReference:
        if self.ref is None or self.last_ns is None or self.last_sample is None:
            ref = self.ik.start(x, x_dot, x_ddot, q_seed=self.q_measured)
        else:
            ref = self.ik.advance(self.ref, self.last_sample, (x, x_dot, x_ddot),
                                  (t_ns - self.last_ns) * 1e-9, self.max_step)
        self.last_sample = (x, x_dot, x_ddot)
        self.counts['points'] += 1
        self.counts['damped'] += int(ref.damped)
        if ref.limited:
            self.counts['limited'] += 1
            self._clipped(ref, t_ns)
        self.worst_task_error = max(self.worst_task_error, ref.task_error)
        return ref

    def _clipped(self, ref: JointReference, t_ns: int) -> None:
        """Report a reference clipped at a joint limit: which joint, which limit, when."""
        what = (f'IK reference clipped at t = {t_ns * 1e-9:.3f} s: '
                + self.ik.clipped(ref) + f" ({self.counts['limited']} points so far)")
        self.clip.note(what, steady_ns())
        self.get_logger().warning(what, throttle_duration_sec=5.0)

    def _check_plan(self) -> None:
        """Check the plan from where the integration stands (or will start) to its end."""
        assert self.plan is not None and self.q_measured is not None
        checker = PlanChecker(self.anat, self.ik, self.plan_limits)
        if self.ref is None or self.last_ns is None or self.last_sample is None:
            t0, x, x_dot, x_ddot = self.pending[0]
            first: Sample = (x, x_dot, x_ddot)
            start = None
        else:
            t0, first, start = self.last_ns, self.last_sample, self.ref
            checker.ik.q_posture = self.ik.q_posture
        times_ns, samples = self.plan.after(t0)
        origin = self.plan.start_ns  # times in the verdict: from the plan's start
        verdict = checker.check([(t - origin) * 1e-9 for t in (t0, *times_ns)],
                                [first, *samples], self.q_measured, self.max_step, start)
        self.plan_checked = True
        if verdict.ok:
            self.plan_summary = verdict.reason()
            self.get_logger().info(self.plan_summary)
        else:
            self.plan_summary = 'refused'
            self._stop(verdict.reason())

    def _stop(self, why: str) -> None:
        """Stop for good: no more references; the controller holds. ERROR at once."""
        self.failure = why
        self.pending.clear()
        self.get_logger().error(why)
        self._diagnose()

    def _diagnose(self) -> None:
        report = (self.monitor or LoopMonitor(1.0)).report()
        if self.failure is not None:
            level, message = ERROR, self.failure
        elif self.q_measured is None:
            level, message = WARN, 'waiting for joint_states'
        elif self.plan is None and self.plan_config.require_plan:
            level, message = WARN, ('waiting for workspace_plan: no motion before the whole '
                                    'trajectory is checked')
        elif self.ref is None:
            level, message = WARN, 'waiting for workspace_reference'
        elif self.clip.recent(steady_ns()) is not None:
            level, message = WARN, str(self.clip.message)
        elif self.refusal.recent(steady_ns()) is not None:
            level, message = WARN, f'refused input: {self.refusal.message}'
        else:
            level, message = OK, 'tracking'
        age = ('none' if self.last_input_ns is None else
               f'{(steady_ns() - self.last_input_ns) * 1e-6:.1f}')
        self.diagnostics.publish(report, level, message, {
            'input_age_ms': age,
            'points': str(self.counts['points']),
            'damped_points': str(self.counts['damped']),
            'limited_points': str(self.counts['limited']),
            'max_task_error_m': f'{self.worst_task_error:.3e}',
            'sigma_min_m': 'none' if self.ref is None else f'{self.ref.sigma_min:.4f}',
            'plans': str(self.counts['plans']),
            'plan_check': self.plan_summary,
            'refused_points': str(self.counts['refused_points']),
        })


def main(args: list[str] | None = None) -> int:
    """Entry point of ``anat_ik``."""
    return run_node('anat_ik', IkNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
