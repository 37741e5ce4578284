"""ROS 2 node: pseudo-inverse IK, eq. (3), from workspace points to joint points.

Event-driven: every workspace point is integrated once, in time order, with the CLIK
core, and the joint reference is published with the same stamps. The first point is
solved starting from the measured joint_states, so q_d(0) is the reachable configuration
nearest the robot's. Nothing here depends on when messages arrive.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import (
    JointTrajectory,
    JointTrajectoryPoint,
    MultiDOFJointTrajectory,
)

from anat_control.ik import ClikIntegrator, IkConfig, JointReference
from anat_description.errors import AnatError, ConfigError, InvalidInput
from anat_description.loop_monitor import LoopMonitor
from anat_description.node_utils import (
    DIAGNOSTICS_QOS,
    MODEL_SPECS,
    REFERENCE_QOS,
    STATE_QOS,
    declare_parameters,
    describe,
    duration_to_ns,
    model_from_parameters,
    ns_to_duration,
    ns_to_stamp,
    publish_status,
    refuse_invalid,
    run_node,
    stamp_to_ns,
)
from anat_description.validation import require_positive

_D = IkConfig()
IK_SPECS: dict[str, tuple[Any, Any]] = {
    'kp': (_D.kp, describe('task position gain [1/s^2]', low=1e-6, high=1e6)),
    'kd': (_D.kd, describe('task velocity gain [1/s]', low=1e-6, high=1e4)),
    'null_damping': (_D.null_damping, describe('self-motion damping [1/s]', low=0.0,
                                               high=1e4)),
    'null_posture': (_D.null_posture, describe('pull to the start posture [1/s^2]', low=0.0,
                                               high=1e4)),
    'sigma_threshold': (_D.sigma_threshold, describe('DLS starts below this singular value '
                                                     '[m]', low=1e-9, high=10.0)),
    'damping_max': (_D.damping_max, describe('DLS damping at a singular value of 0 [m]',
                                             low=1e-9, high=10.0)),
    'joint_weights': ([0.0], describe('W diagonal, one per active joint; [0.0] = none')),
    'max_step': (0.01, describe('longest integration step [s]; longer gaps between '
                                'points are sub-stepped', low=1e-5, high=0.1)),
}


def ik_config(values: dict[str, Any]) -> IkConfig:
    """Build a validated IkConfig from parameter values."""
    weights = [float(w) for w in values['joint_weights']]
    return IkConfig(
        kp=float(values['kp']), kd=float(values['kd']),
        null_damping=float(values['null_damping']),
        null_posture=float(values['null_posture']),
        sigma_threshold=float(values['sigma_threshold']),
        damping_max=float(values['damping_max']),
        joint_weights=None if weights == [0.0] else tuple(weights),
    )


class IkNode(Node):
    """workspace_reference + joint_states (for the start) -> joint_reference."""

    def __init__(self) -> None:
        """Parameters -> config -> core -> publishers/subscriptions -> timers."""
        super().__init__('anat_ik')
        values = declare_parameters(self, {**MODEL_SPECS, **IK_SPECS})
        self.max_step = require_positive('max_step', values['max_step'])
        self.anat = model_from_parameters(values)
        self.ik = ClikIntegrator(self.anat, ik_config(values))
        refuse_invalid(self, list(IK_SPECS), self._build, self._apply)
        self.ref: JointReference | None = None
        self.last_ns: int | None = None
        self.last_sample: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.q_measured: np.ndarray | None = None
        self.pending: deque[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = deque()
        self.failure: str | None = None
        self.counts = {'points': 0, 'damped': 0, 'limited': 0}
        self.worst_task_error = 0.0
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Its nominal period is the spacing of the points, known from the first two.
        self.monitor: LoopMonitor | None = None
        self.last_input_ns: int | None = None

        self.reference_pub = self.create_publisher(JointTrajectory, 'joint_reference',
                                                   REFERENCE_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                                     DIAGNOSTICS_QOS)
        # joint_states is only needed once, to seed the start; it is dropped after that.
        self.state_sub = self.create_subscription(JointState, 'joint_states',
                                                  self._on_joint_states, STATE_QOS)
        self.create_subscription(MultiDOFJointTrajectory, 'workspace_reference',
                                 self._on_workspace, REFERENCE_QOS)
        self.create_timer(1.0, self._diagnose, clock=self.steady)

    # Parameters ------------------------------------------------------------------
    def _build(self, values: dict[str, Any]) -> tuple[IkConfig, float]:
        config = ik_config(values)
        if config.joint_weights is not None and len(config.joint_weights) != self.anat.nq:
            raise ConfigError(f'joint_weights has {len(config.joint_weights)} values, '
                              f'expected {self.anat.nq}')
        return config, require_positive('max_step', values['max_step'])

    def _apply(self, built: tuple[IkConfig, float]) -> None:
        config, self.max_step = built
        posture = self.ik.q_posture
        self.ik = ClikIntegrator(self.anat, config)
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

    def _on_workspace(self, msg: MultiDOFJointTrajectory) -> None:
        base = stamp_to_ns(msg.header.stamp)
        self.last_input_ns = self.steady.now().nanoseconds
        for point in msg.points:
            if not (point.transforms and point.velocities and point.accelerations):
                self.get_logger().error('workspace point without transform, velocity and '
                                        'acceleration ignored', throttle_duration_sec=5.0)
                continue
            p, v, a = (point.transforms[0].translation, point.velocities[0].linear,
                       point.accelerations[0].linear)
            self.pending.append((base + duration_to_ns(point.time_from_start),
                                 np.array([p.x, p.y, p.z]), np.array([v.x, v.y, v.z]),
                                 np.array([a.x, a.y, a.z])))
        self._drain()

    # The integration -------------------------------------------------------------
    def _drain(self) -> None:
        """Integrate every pending point in time order and publish the new references."""
        if self.failure is not None or self.q_measured is None or not self.pending:
            return
        out = JointTrajectory(joint_names=list(self.anat.joint_names))
        first_ns: int | None = None
        while self.pending:
            t_ns, x, x_dot, x_ddot = self.pending.popleft()
            if self.last_ns is not None and t_ns <= self.last_ns:
                continue  # already integrated (a repeated or late message)
            try:
                self.ref = self._advance(t_ns, x, x_dot, x_ddot)
            except AnatError as exc:
                self.failure = str(exc)
                self.get_logger().error(f'IK stopped: {exc}')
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
                time_from_start=ns_to_duration(t_ns - first_ns)))
        if first_ns is not None:
            out.header = Header(stamp=ns_to_stamp(first_ns))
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
        self.counts['limited'] += int(ref.limited)
        self.worst_task_error = max(self.worst_task_error, ref.task_error)
        return ref

    def _diagnose(self) -> None:
        report = (self.monitor or LoopMonitor(1.0)).report()
        if self.failure is not None:
            level, message = b'\x02', self.failure
        elif self.q_measured is None:
            level, message = b'\x01', 'waiting for joint_states'
        elif self.ref is None:
            level, message = b'\x01', 'waiting for workspace_reference'
        else:
            level, message = b'\x00', 'tracking'
        age = ('none' if self.last_input_ns is None else
               f'{(self.steady.now().nanoseconds - self.last_input_ns) * 1e-6:.1f}')
        publish_status(self, self.diagnostics_pub, report, level, message, {
            'input_age_ms': age,
            'points': str(self.counts['points']),
            'damped_points': str(self.counts['damped']),
            'limited_points': str(self.counts['limited']),
            'max_task_error_m': f'{self.worst_task_error:.3e}',
            'sigma_min_m': 'none' if self.ref is None else f'{self.ref.sigma_min:.4f}',
        })


def main(args: list[str] | None = None) -> int:
    """Entry point of ``anat_ik``."""
    return run_node('anat_ik', IkNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
