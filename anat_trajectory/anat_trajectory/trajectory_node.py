"""ROS 2 node: publish the rectangle as a stamped stream of workspace points.

Points lie on a fixed time grid (one every 1/rate s) and are published ahead of the
clock by ``lookahead`` s, so downstream nodes always hold the reference for their own
current time. Each point applies at header.stamp + time_from_start.

When the timeline starts, the whole motion (the hold, every lap, the final hold point)
is published once, latched, on ``workspace_plan`` at ``plan_rate``: the IK checks the
joint path it implies against the robot's limits before it lets any of it move the
robot, and then checks that the stream follows that plan.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import PoseStamped, Transform, Twist, Vector3
from nav_msgs.msg import Path
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from anat_description.errors import ConfigError
from anat_ros_util.diagnostics import OK, DiagnosticsPublisher
from anat_ros_util.loop_monitor import LoopMonitor
from anat_ros_util.model_params import model_from_values
from anat_ros_util.node_main import run_node
from anat_ros_util.node_params import NodeParameters
from anat_ros_util.qos import LATCHED_QOS, REFERENCE_QOS
from anat_ros_util.stamps import steady_ns
from anat_trajectory.rectangle import Rectangle
from anat_trajectory.trajectory_params import TRAJECTORY_SPEC

#: The most points a plan may have (100 laps of 10 s at 100 Hz).
MAX_PLAN_POINTS = 100_000


class RectangleTrajectoryNode(Node):
    """Publishes workspace_reference (points), workspace_plan and workspace_path (latched)."""

    def __init__(self) -> None:
        """Parameters -> config -> core -> publishers -> timer."""
        super().__init__('anat_rectangle_trajectory')
        params = NodeParameters(self, TRAJECTORY_SPEC)
        config = params.config
        self.stream = config.stream
        self.rectangle = Rectangle(config.rectangle)
        if config.check_reach:
            self.rectangle.check_reachable(model_from_values(params.values).workspace())
        self.frame_id = config.frame_id
        self.wait_for = config.wait_for_subscribers
        self.period_ns = self.stream.period_ns
        if self.period_ns <= 0:
            raise ConfigError(f'rate = {self.stream.rate} is too high')
        self.anchor_ns: int | None = None
        self.next_ns = 0
        # [ns] sim time (use_sim_time, lockstep): the newest /clock heard. Until the first
        # one the ROS clock reads 0 whatever the loop's time is, so the timeline waits for
        # it: anchored at 0 instead, the motion would start a few ticks off the loop's
        # first, depending on which came first, and a run would not repeat.
        self.clock_ns: int | None = None
        # The profile of rclpy's own /clock subscription (TimeSource); dropped once the
        # timeline is anchored (the ROS clock has the time from then on).
        self.clock_sub = (self.create_subscription(
            ClockMsg, '/clock', self._on_clock,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
            if self.get_parameter('use_sim_time').value else None)
        self.monitor = LoopMonitor(1.0 / self.stream.publish_rate)
        self.points_sent = 0

        self.reference_pub = self.create_publisher(MultiDOFJointTrajectory,
                                                   'workspace_reference', REFERENCE_QOS)
        self.path_pub = self.create_publisher(Path, 'workspace_path', LATCHED_QOS)
        self.plan_pub = self.create_publisher(MultiDOFJointTrajectory, 'workspace_plan',
                                              LATCHED_QOS)
        plan_points = self.rectangle.t_end * self.stream.plan_rate
        if plan_points > MAX_PLAN_POINTS:
            raise ConfigError(
                f'the plan of {self.rectangle.t_end:g} s at plan_rate {self.stream.plan_rate:g}'
                f' Hz has {plan_points:.0f} points, more than {MAX_PLAN_POINTS}: use fewer '
                'laps or a lower plan_rate')
        self.diagnostics = DiagnosticsPublisher(self)
        # A steady (wall) timer: in lockstep the ROS clock stands still until the loop
        # runs, and the loop needs these points to run.
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / self.stream.publish_rate, self._publish, clock=self.steady)
        self.create_timer(1.0, self._diagnose, clock=self.steady)
        self.get_logger().info(
            f'rectangle {self.rectangle.config.width} x {self.rectangle.config.height} m, '
            f'{self.rectangle.config.laps} lap(s) of {self.rectangle.config.lap_duration} s, '
            f'points every {self.period_ns / 1e6:g} ms')

    def _on_clock(self, msg: ClockMsg) -> None:
        self.clock_ns = Time.from_msg(msg.clock).nanoseconds

    def _publish(self) -> None:
        """Publish every grid point up to now + lookahead, in one message."""
        now_ns = self.get_clock().now().nanoseconds
        self.monitor.tick(steady_ns() * 1e-9)
        if self.anchor_ns is None:
            # Discovery can take seconds on a loaded machine: the timeline starts only
            # once the receivers are matched, so nobody joins in the middle of a motion.
            if self.reference_pub.get_subscription_count() < self.wait_for:
                return
            if self.clock_sub is not None:
                if self.clock_ns is None:
                    return  # the loop's time is not known yet
                now_ns = max(now_ns, self.clock_ns)
                self.destroy_subscription(self.clock_sub)
                self.clock_sub = None
            self.anchor_ns = -(-now_ns // self.period_ns) * self.period_ns  # next grid time
            self.next_ns = self.anchor_ns
            self.plan_pub.publish(self._plan())
            self.path_pub.publish(self._path())
            self.get_logger().info(f'timeline anchored at t = {self.anchor_ns * 1e-9:.6f} s')
        horizon = now_ns + int(self.stream.lookahead * 1e9)
        msg = MultiDOFJointTrajectory(joint_names=['tool'])
        msg.header = Header(stamp=Time(nanoseconds=self.next_ns).to_msg(),
                            frame_id=self.frame_id)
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
            time_from_start=Duration(nanoseconds=t_ns - first_ns).to_msg())

    def _plan(self) -> MultiDOFJointTrajectory:
        """The whole motion at plan_rate from the anchor, its end point included."""
        anchor = self.anchor_ns or 0
        step_ns = int(round(1e9 / self.stream.plan_rate))
        end_ns = anchor + int(round(self.rectangle.t_end * 1e9))
        msg = MultiDOFJointTrajectory(joint_names=['tool'])
        msg.header = Header(stamp=Time(nanoseconds=anchor).to_msg(), frame_id=self.frame_id)
        msg.points = [self._point(t, anchor) for t in range(anchor, end_ns, step_ns)]
        msg.points.append(self._point(end_ns, anchor))
        return msg

    def _path(self) -> Path:
        """The whole planned motion; each pose stamped with the time it is reached.

        80 poses a lap and every corner, so that a line through them has the corners.
        """
        rect, anchor = self.rectangle, self.anchor_ns or 0
        per_lap = 80
        times = sorted({0.0, *rect.corner_times().tolist(),
                        *(rect.config.t_start + k * rect.config.lap_duration / per_lap
                          for k in range(rect.config.laps * per_lap + 1))})
        path = Path(header=Header(stamp=Time(nanoseconds=anchor).to_msg(), frame_id=self.frame_id))
        for t in times:
            x = rect.sample(t).x
            stamp = Time(nanoseconds=anchor + int(round(t * 1e9))).to_msg()
            pose = PoseStamped(header=Header(stamp=stamp, frame_id=self.frame_id))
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
        self.diagnostics.publish(report, OK, phase,
                                 {'points_sent': str(self.points_sent),
                                  'lookahead_s': f'{self.stream.lookahead:g}'})


def main(args: list[str] | None = None) -> int:
    """Entry point of ``anat_rectangle_trajectory``."""
    return run_node('anat_rectangle_trajectory', RectangleTrajectoryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
