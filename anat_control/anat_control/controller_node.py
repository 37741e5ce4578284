"""ROS 2 node: the hierarchical torque controller, eqs. (18)-(19), n down to 1.

realtime: a timer at ``rate`` on the ROS clock; each tick uses the newest joint_states
and the joint reference at the node's own current time. lockstep: each joint_states
message is answered with the command for its stamp, as soon as the reference for that
stamp is held, so a run does not depend on machine load.

Safe output: a torque leaves only through the checked, effort-limited output stage. With
no fresh reference the controller holds the last reference position (or the first
measured one) at rest; with no fresh state it sends nothing, and the plant's watchdog
takes over.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PointStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory

from anat_control.hierarchical import HierarchicalConfig
from anat_control.laws import LAWS, TorqueOutput, make_law
from anat_control.reference_buffer import ReferenceBuffer, ReferencePoint
from anat_description.errors import ConfigError, InvalidInput
from anat_description.loop_monitor import LoopMonitor
from anat_description.node_utils import (
    DIAGNOSTICS_QOS,
    MODEL_SPECS,
    RECORD_QOS,
    REFERENCE_QOS,
    STATE_QOS,
    declare_parameters,
    describe,
    duration_to_ns,
    model_from_parameters,
    ns_to_stamp,
    publish_status,
    refuse_invalid,
    run_node,
    stamp_to_ns,
)
from anat_description.validation import require_positive

MODES = ('realtime', 'lockstep')
_G = HierarchicalConfig()
SPECS: dict[str, tuple[Any, Any]] = {
    **MODEL_SPECS,
    'controller': ('hierarchical', describe(f'torque law, one of {sorted(LAWS)}',
                                            read_only=True)),
    'kp': (list(_G.kp), describe('Kp_i of eq. (19) [1/s^2], joint 1 first; each > 0')),
    'kd': (list(_G.kd), describe('Kd_i of eq. (19) [1/s], joint 1 first; each > 0')),
    'rate': (1000.0, describe('control rate [Hz] (realtime mode)', low=1.0, high=10000.0,
                              read_only=True)),
    'mode': ('realtime', describe("'realtime' (timer) or 'lockstep' (answers each state)",
                                  read_only=True)),
    'reference_timeout': (0.05, describe('age beyond the newest reference point after '
                                         'which the controller holds [s]', low=0.0,
                                         high=10.0)),
    'state_timeout': (0.05, describe('age of joint_states after which no command is sent '
                                     '[s] (realtime)', low=0.0, high=10.0)),
    'frame_id': ('base_link', describe('frame of tool_position', read_only=True)),
}
GAIN_NAMES = ('kp', 'kd', 'reference_timeout', 'state_timeout')


@dataclass(frozen=True)
class ControllerConfig:
    """The controller node's validated settings."""

    gains: HierarchicalConfig
    rate: float  # [Hz]
    mode: str
    reference_timeout: float  # [s]
    state_timeout: float  # [s]

    def __post_init__(self) -> None:
        """Check the fields; raise ConfigError naming field, value and rule."""
        require_positive('rate', self.rate)
        if self.mode not in MODES:
            raise ConfigError(f'mode = {self.mode!r} must be one of {list(MODES)}')
        require_positive('reference_timeout', self.reference_timeout, allow_zero=True)
        require_positive('state_timeout', self.state_timeout, allow_zero=True)


def controller_config(values: dict[str, Any], n: int) -> ControllerConfig:
    """Build the validated config for a model of ``n`` active joints."""
    gains = HierarchicalConfig(tuple(float(k) for k in values['kp']),
                               tuple(float(k) for k in values['kd'])).for_joints(n)
    return ControllerConfig(gains, float(values['rate']), str(values['mode']),
                            float(values['reference_timeout']), float(values['state_timeout']))


class ControllerNode(Node):
    """joint_states + joint_reference -> effort_command, tool_position, ~/tracking_error."""

    def __init__(self) -> None:
        """Parameters -> config -> core -> publishers/subscriptions -> timers."""
        super().__init__('anat_controller')
        values = declare_parameters(self, SPECS)
        self.anat = model_from_parameters(values)
        self.law_name = str(values['controller'])
        self.config = controller_config(values, self.anat.nq)
        self.output = TorqueOutput(make_law(self.law_name, self.anat.model, self.config.gains),
                                   self.anat.model)
        refuse_invalid(self, GAIN_NAMES,
                       lambda v: controller_config({**values, **v}, self.anat.nq),
                       self._apply)
        self.fk_data = self.anat.model.createData()
        self.frame_id = str(values['frame_id'])
        self.buffer = ReferenceBuffer(int(self.config.reference_timeout * 1e9))
        self.names = list(self.anat.joint_names)
        self.state: tuple[int, np.ndarray, np.ndarray] | None = None  # (stamp ns, q, v)
        self.pending_ns: int | None = None
        self.hold_q: np.ndarray | None = None
        self.holding = False
        self.counts = {'ticks': 0, 'holds': 0, 'no_state': 0, 'saturated': 0, 'refused': 0}
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.monitor = LoopMonitor(1.0 / self.config.rate)

        self.command_pub = self.create_publisher(JointState, 'effort_command', STATE_QOS)
        self.tool_pub = self.create_publisher(PointStamped, 'tool_position', RECORD_QOS)
        self.error_pub = self.create_publisher(JointState, '~/tracking_error', RECORD_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                                     DIAGNOSTICS_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, STATE_QOS)
        self.create_subscription(JointTrajectory, 'joint_reference', self._on_reference,
                                 REFERENCE_QOS)
        if self.config.mode == 'realtime':
            self.create_timer(1.0 / self.config.rate, self._on_timer)
        self.create_timer(1.0, self._diagnose, clock=self.steady)

    def _apply(self, config: ControllerConfig) -> None:
        self.config = config
        self.output = TorqueOutput(make_law(self.law_name, self.anat.model, config.gains),
                                   self.anat.model)
        self.buffer.timeout_ns = int(config.reference_timeout * 1e9)
        self.get_logger().info(f'gains now kp = {list(config.gains.kp)}, '
                               f'kd = {list(config.gains.kd)}')

    # Inputs ----------------------------------------------------------------------
    def _on_joint_states(self, msg: JointState) -> None:
        try:
            q = self.anat.reorder(list(msg.name), np.asarray(msg.position, dtype=float))
            v = self.anat.reorder(list(msg.name), np.asarray(msg.velocity, dtype=float))
        except InvalidInput as exc:
            self.counts['refused'] += 1
            self.get_logger().error(f'joint_states refused: {exc}', throttle_duration_sec=5.0)
            return
        self.state = (stamp_to_ns(msg.header.stamp), q, v)
        if self.config.mode == 'lockstep':
            self.pending_ns = self.state[0]
            self._try_lockstep()

    def _on_reference(self, msg: JointTrajectory) -> None:
        try:
            index = [self.anat.index(name) for name in msg.joint_names]
            if sorted(index) != list(range(self.anat.nq)):
                raise InvalidInput(f'joint_reference names {list(msg.joint_names)}; expected '
                                   f'{self.names}')
        except InvalidInput as exc:
            self.counts['refused'] += 1
            self.get_logger().error(f'joint_reference refused: {exc}',
                                    throttle_duration_sec=5.0)
            return
        base = stamp_to_ns(msg.header.stamp)
        for point in msg.points:
            if len(point.positions) != len(index):
                self.counts['refused'] += 1
                self.get_logger().error('joint_reference point without one position per '
                                        'joint refused', throttle_duration_sec=5.0)
                continue
            arrays = []
            for field in (point.positions, point.velocities, point.accelerations):
                values = np.zeros(self.anat.nq)  # velocities, accelerations: 0 if absent
                if len(field) == len(index):
                    values[index] = field
                arrays.append(values)
            try:
                self.buffer.add(ReferencePoint(base + duration_to_ns(point.time_from_start),
                                               *arrays))
            except InvalidInput as exc:
                self.counts['refused'] += 1
                self.get_logger().error(str(exc), throttle_duration_sec=5.0)
        if self.config.mode == 'lockstep':
            self._try_lockstep()

    # Ticks -----------------------------------------------------------------------
    def _try_lockstep(self) -> None:
        """Answer the pending state once the reference covers its stamp."""
        if self.pending_ns is not None and self.buffer.covers(self.pending_ns):
            t_ns, self.pending_ns = self.pending_ns, None
            self._tick(t_ns)

    def _on_timer(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if self.state is None or now_ns - self.state[0] > self.config.state_timeout * 1e9:
            self.counts['no_state'] += 1
            return  # no command: the plant's watchdog brakes
        self._tick(now_ns)

    def _tick(self, t_ns: int) -> None:
        """One control step at time ``t_ns``: reference, law, publish."""
        if self.state is None:
            return
        stamp_ns, q, v = self.state
        # Loop statistics in the loop's own time: wall clock in real time, simulation
        # time in lockstep (where the wall-clock pace is the plant's to report).
        self.monitor.tick((self.steady.now().nanoseconds if self.config.mode == 'realtime'
                           else t_ns) * 1e-9)
        ref = self.buffer.at(t_ns)
        if ref is None:
            ref = self._hold(q)
        else:
            self.holding = False
        try:
            command = self.output.compute(q, v, ref.q, ref.v, ref.a)
        except InvalidInput as exc:
            self.counts['refused'] += 1
            self.get_logger().error(f'no command: {exc}', throttle_duration_sec=5.0)
            return
        self.counts['ticks'] += 1
        self.counts['saturated'] += int(command.saturated.any())
        stamp = ns_to_stamp(t_ns)
        self.command_pub.publish(JointState(header=Header(stamp=stamp), name=self.names,
                                            effort=command.tau.tolist()))
        self.error_pub.publish(JointState(
            header=Header(stamp=stamp), name=self.names, position=(ref.q - q).tolist(),
            velocity=(ref.v - v).tolist(), effort=command.tau.tolist()))
        x = self.anat.tool_position(self.fk_data, q)
        self.tool_pub.publish(PointStamped(
            header=Header(stamp=ns_to_stamp(stamp_ns), frame_id=self.frame_id),
            point=Point(x=float(x[0]), y=float(x[1]), z=float(x[2]))))
        self.buffer.prune(t_ns)

    def _hold(self, q: np.ndarray) -> ReferencePoint:
        """Safe hold: rest at the last reference position, or where the robot is."""
        if not self.holding:
            self.holding = True
            self.counts['holds'] += 1
            newest = self.buffer.newest_ns
            last = self.buffer.at(newest) if newest is not None else None
            self.hold_q = last.q.copy() if last is not None else q.copy()
            self.get_logger().warning('no fresh joint_reference: holding position')
        zero = np.zeros(self.anat.nq)
        hold_q = self.hold_q if self.hold_q is not None else q
        return ReferencePoint(0, hold_q, zero, zero)

    def _diagnose(self) -> None:
        report = self.monitor.report()
        if self.state is None:
            level, message = b'\x01', 'waiting for joint_states'
        elif self.holding:
            level, message = b'\x01', 'holding: no fresh joint_reference'
        else:
            level, message = b'\x00', f'{self.law_name} control'
        now_ns = self.get_clock().now().nanoseconds
        state_age = 'none' if self.state is None else f'{(now_ns - self.state[0]) * 1e-6:.1f}'
        newest = self.buffer.newest_ns
        lead = 'none' if newest is None else f'{(newest - now_ns) * 1e-6:.1f}'
        publish_status(self, self.diagnostics_pub, report, level, message, {
            'mode': self.config.mode,
            'state_age_ms': state_age,
            'reference_lead_ms': lead,
            **{k: str(v) for k, v in self.counts.items()},
        })


def main(args: list[str] | None = None) -> int:
    """Entry point of ``anat_controller``."""
    return run_node('anat_controller', ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
