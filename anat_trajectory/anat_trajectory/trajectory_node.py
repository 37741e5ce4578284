"""ROS 2 node: publish the rectangle as a stamped stream of workspace points.

Points lie on a fixed time grid (one every 1/rate s) and are published ahead of the
clock by ``lookahead`` s, so downstream nodes always hold the reference for their own
current time. Each point applies at header.stamp + time_from_start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Transform, Twist, Vector3
from nav_msgs.msg import Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from anat_description.errors import ConfigError
from anat_description.loop_monitor import LoopMonitor
from anat_description.node_utils import (
    DIAGNOSTICS_QOS,
    LATCHED_QOS,
    MODEL_SPECS,
    REFERENCE_QOS,
    declare_parameters,
    describe,
    model_from_parameters,
    ns_to_duration,
    ns_to_stamp,
    publish_status,
    run_node,
)
from anat_description.validation import require_positive
from anat_trajectory.rectangle import Rectangle, RectangleConfig, rectangle_config

_D = RectangleConfig()
SPECS: dict[str, tuple[Any, Any]] = {
    **MODEL_SPECS,
    'center': (list(_D.center), describe('rectangle center [m], base frame', read_only=True)),
    'u': (list(_D.u), describe('first in-plane direction (width)', read_only=True)),
    'v': (list(_D.v), describe('second in-plane direction (height)', read_only=True)),
    'width': (_D.width, describe('size along u [m]', low=1e-4, high=10.0, read_only=True)),
    'height': (_D.height, describe('size along v [m]', low=1e-4, high=10.0,
                                   read_only=True)),
    'lap_duration': (_D.lap_duration, describe('time of one lap [s]', low=0.01, high=3600.0,
                                               read_only=True)),
    'laps': (_D.laps, describe('number of laps', low=1, high=100000, integer=True,
                               read_only=True)),
    'start_corner': (_D.start_corner, describe('0..3: (-u,-v), (+u,-v), (+u,+v), (-u,+v)',
                                               low=0, high=3, integer=True, read_only=True)),
    'start_delay': (1.0, describe('hold at the start corner before moving [s]', low=0.0,
                                  high=3600.0, read_only=True)),
    'rate': (1000.0, describe('points per second of the reference stream [Hz]', low=1.0,
                              high=10000.0, read_only=True)),
    'lookahead': (0.5, describe('how far ahead of the clock points are published [s]',
                                low=0.0, high=10.0, read_only=True)),
    'publish_rate': (100.0, describe('messages per second (wall clock) [Hz]', low=1.0,
                                     high=1000.0, read_only=True)),
    'frame_id': ('base_link', describe('frame of the points', read_only=True)),
    'wait_for_subscribers': (1, describe('start the timeline once this many subscribers are '
                                         'matched on workspace_reference', low=0, high=100,
                                         integer=True, read_only=True)),
    'check_reach': (True, describe('refuse a rectangle the model cannot reach',
                                   read_only=True)),
}


@dataclass(frozen=True)
class StreamConfig:
    """The node's own settings; the rectangle validates itself."""

    start_delay: float  # [s]
    rate: float  # [Hz]
    lookahead: float  # [s]
    publish_rate: float  # [Hz]

    def __post_init__(self) -> None:
        """Check the fields; raise ConfigError naming field, value and rule."""
        require_positive('start_delay', self.start_delay, allow_zero=True)
        require_positive('rate', self.rate)
        require_positive('lookahead', self.lookahead, allow_zero=True)
        require_positive('publish_rate', self.publish_rate)


class RectangleTrajectoryNode(Node):
    """Publishes workspace_reference (points) and workspace_path (latched)."""

    def __init__(self) -> None:
        """Parameters -> config -> core -> publishers -> timer."""
        super().__init__('anat_rectangle_trajectory')
        values = declare_parameters(self, SPECS)
        self.stream = StreamConfig(float(values['start_delay']), float(values['rate']),
                                   float(values['lookahead']), float(values['publish_rate']))
        self.rectangle = Rectangle(rectangle_config(values, t_start=self.stream.start_delay))
        if values['check_reach']:
            anat = model_from_parameters(values)
            self.rectangle.check_reachable(anat.workspace())
        self.frame_id = str(values['frame_id'])
        self.wait_for = int(values['wait_for_subscribers'])
        self.period_ns = int(round(1e9 / self.stream.rate))
        if self.period_ns <= 0:
            raise ConfigError(f'rate = {self.stream.rate} is too high')
        self.anchor_ns: int | None = None
        self.next_ns = 0
        self.monitor = LoopMonitor(1.0 / self.stream.publish_rate)
        self.points_sent = 0

        self.reference_pub = self.create_publisher(MultiDOFJointTrajectory,
                                                   'workspace_reference', REFERENCE_QOS)
        self.path_pub = self.create_publisher(Path, 'workspace_path', LATCHED_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                                     DIAGNOSTICS_QOS)
        # A steady (wall) timer: in lockstep the ROS clock stands still until the loop
        # runs, and the loop needs these points to run.
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / self.stream.publish_rate, self._publish, clock=self.steady)
        self.create_timer(1.0, self._diagnose, clock=self.steady)
        self.get_logger().info(
            f'rectangle {self.rectangle.config.width} x {self.rectangle.config.height} m, '
            f'{self.rectangle.config.laps} lap(s) of {self.rectangle.config.lap_duration} s, '
            f'points every {self.period_ns / 1e6:g} ms')

    def _publish(self) -> None:
        """Publish every grid point up to now + lookahead, in one message."""
        now_ns = self.get_clock().now().nanoseconds
        self.monitor.tick(self.steady.now().nanoseconds * 1e-9)
        if self.anchor_ns is None:
            # Discovery can take seconds on a loaded machine: the timeline starts only
            # once the receivers are matched, so nobody joins in the middle of a motion.
            if self.reference_pub.get_subscription_count() < self.wait_for:
                return
            self.anchor_ns = -(-now_ns // self.period_ns) * self.period_ns  # next grid time
            self.next_ns = self.anchor_ns
            self.path_pub.publish(self._path())
        horizon = now_ns + int(self.stream.lookahead * 1e9)
        msg = MultiDOFJointTrajectory(joint_names=['tool'])
        msg.header = Header(stamp=ns_to_stamp(self.next_ns), frame_id=self.frame_id)
        first = self.next_ns
        while self.next_ns <= horizon:
            msg.points.append(self._point(self.next_ns, first))
            self.next_ns += self.period_ns
        if msg.points:
            self.reference_pub.publish(msg)
            self.points_sent += len(msg.points)

    def _seconds(self, t_ns: int) -> float:
        """Rectangle time [s] of ROS time ``t_ns``: zero at the anchor."""
        return (t_ns - (self.anchor_ns or 0)) * 1e-9

    def _point(self, t_ns: int, first_ns: int) -> MultiDOFJointTrajectoryPoint:
        s = self.rectangle.sample(self._seconds(t_ns))
        return MultiDOFJointTrajectoryPoint(
            transforms=[Transform(translation=Vector3(x=s.x[0], y=s.x[1], z=s.x[2]))],
            velocities=[Twist(linear=Vector3(x=s.x_dot[0], y=s.x_dot[1], z=s.x_dot[2]))],
            accelerations=[Twist(linear=Vector3(x=s.x_ddot[0], y=s.x_ddot[1],
                                                z=s.x_ddot[2]))],
            time_from_start=ns_to_duration(t_ns - first_ns))

    def _path(self) -> Path:
        """The whole planned motion; each pose stamped with the time it is reached."""
        rect, anchor = self.rectangle, self.anchor_ns or 0
        per_lap = 80
        times = [0.0] + [rect.config.t_start + k * rect.config.lap_duration / per_lap
                         for k in range(rect.config.laps * per_lap + 1)]
        path = Path(header=Header(stamp=ns_to_stamp(anchor), frame_id=self.frame_id))
        for t in times:
            x = rect.sample(t).x
            pose = PoseStamped(header=Header(stamp=ns_to_stamp(anchor + int(round(t * 1e9))),
                                             frame_id=self.frame_id))
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (
                float(x[0]), float(x[1]), float(x[2]))
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        return path

    def _diagnose(self) -> None:
        report = self.monitor.report()
        now = self.get_clock().now()
        t = self._seconds(now.nanoseconds) if self.anchor_ns is not None else math.nan
        phase = ('waiting' if self.anchor_ns is None else
                 'holding' if t < self.rectangle.config.t_start else
                 'moving' if t < self.rectangle.t_end else 'done')
        publish_status(self, self.diagnostics_pub, report, b'\x00', phase,
                       {'points_sent': str(self.points_sent),
                        'lookahead_s': f'{self.stream.lookahead:g}'})


def main(args: list[str] | None = None) -> int:
    """Entry point of ``anat_rectangle_trajectory``."""
    return run_node('anat_rectangle_trajectory', RectangleTrajectoryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
