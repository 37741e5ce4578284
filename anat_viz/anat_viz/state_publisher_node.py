"""ROS 2 node: the robot's URDF on ``robot_description`` and its links on ``/tf``.

``anat_state_publisher`` behaves as ``robot_state_publisher`` (Jazzy) does, with its
topics, QoS, parameters and rules, so that either can run in the graph:

- ``robot_description`` (std_msgs/String; reliable, transient local, depth 1): the URDF
  it was given, for late joiners too;
- ``/tf_static`` (tf2_msgs/TFMessage; reliable, transient local, depth 1, as tf2_ros'
  static broadcaster): the fixed joints, once, stamped with the node's clock;
- ``/tf`` (reliable, volatile, depth 100, as tf2_ros' broadcaster): the moving joints
  named in a ``joint_states`` message (sensor-data QoS: best effort, depth 5), each
  stamped with the state it was computed from, at most every ``1 / publish_frequency``
  of state stamps (whole milliseconds); a state stamped before the last one sent is
  skipped, unless ``ignore_timestamp``; when the clock goes back (a bag played again)
  the next state is sent.

A state whose names and positions differ in length, or with a position that is not
finite, is refused with a warning (at most one a second) and sends nothing.
"""

from __future__ import annotations

import math

import pinocchio as pin
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Quaternion, TransformStamped, Vector3
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from anat_description.kinematic_tree import KinematicTree
from anat_ros_util.node_main import run_node
from anat_ros_util.node_params import NodeParameters
from anat_ros_util.qos import LATCHED_QOS, TF_QOS, TF_STATIC_QOS
from anat_ros_util.stamps import cdr_time_ns
from anat_viz.state_publisher_params import STATE_PUBLISHER_SPEC, StatePublisherConfig


def transform_stamped(stamp: TimeMsg, parent: str, child: str, pose: pin.SE3
                      ) -> TransformStamped:
    """``child``'s pose [m] in ``parent``'s frame as tf carries it, at ``stamp``."""
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = parent
    msg.child_frame_id = child
    p = pose.translation
    msg.transform.translation = Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2]))
    x, y, z, w = pin.Quaternion(pose.rotation).coeffs()  # Eigen's order: x, y, z, w
    msg.transform.rotation = Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))
    return msg


def header_stamp_ns(data: bytes) -> int | None:
    """The header stamp [ns] of a serialized message that starts with a Header, or None."""
    try:
        return cdr_time_ns(data)
    except ValueError:
        return None


class StatePublisherNode(Node):
    """joint_states -> /tf; the URDF -> robot_description and /tf_static."""

    def __init__(self) -> None:
        """Parameters -> config -> tree -> publishers -> subscription."""
        super().__init__('anat_state_publisher')
        self.params = NodeParameters(self, STATE_PUBLISHER_SPEC)
        self.config = self.params.require(self._checked)
        self.tree = KinematicTree.from_urdf(self.config.robot_description)
        self.last_sent_ns: dict[str, int] = {}  # [ns] per joint, the stamp of its last /tf
        self.oldest_sent_ns: int | None = None  # [ns] the oldest of them (None: none sent)
        self.last_callback_ns = 0  # [ns] the node's clock at the last joint_states
        self.counts = {'states': 0, 'tf_sent': 0, 'refused': 0}
        self.description_pub = self.create_publisher(String, 'robot_description', LATCHED_QOS)
        self.tf_pub = self.create_publisher(TFMessage, '/tf', TF_QOS)
        self.tf_static_pub = self.create_publisher(TFMessage, '/tf_static', TF_STATIC_QOS)
        self._publish_description()
        # Raw: a state is deserialized only when /tf is due for its stamp (read from its
        # bytes), so the 1 kHz stream costs this process little.
        self.create_subscription(JointState, 'joint_states', self._on_raw,
                                 qos_profile_sensor_data, raw=True)
        self.params.on_change(self._apply)
        self.get_logger().info(
            f'robot {self.tree.model.name!r}: {len(self.tree.moving)} moving and '
            f'{len(self.tree.fixed)} fixed joints from {self.tree.root!r}'
            + (f'; left out (not 1-DOF): {list(self.tree.skipped)}' if self.tree.skipped
               else ''))

    @staticmethod
    def _checked(config: StatePublisherConfig) -> StatePublisherConfig:
        """The config, once its URDF builds a tree; ConfigError saying why not."""
        KinematicTree.from_urdf(config.robot_description)
        return config

    def _apply(self, config: StatePublisherConfig) -> None:
        description_changed = config.robot_description != self.config.robot_description
        self.config = config
        if description_changed:
            self.tree = KinematicTree.from_urdf(config.robot_description)
            self.last_sent_ns.clear()
            self.oldest_sent_ns = None
            self._publish_description()

    def _publish_description(self) -> None:
        """robot_description, then the fixed joints on /tf_static."""
        self.description_pub.publish(String(data=self.config.robot_description))
        stamp = self.get_clock().now().to_msg()
        prefix = self.config.frame_prefix
        self.tf_static_pub.publish(TFMessage(transforms=[
            transform_stamped(stamp, prefix + joint.parent, prefix + joint.child, pose)
            for joint, pose in self.tree.fixed_transforms()]))

    def _on_raw(self, data: bytes) -> None:
        self.counts['states'] += 1
        now_ns = self.get_clock().now().nanoseconds
        if self.last_callback_ns > now_ns:  # moved back in time: a bag played again
            self.last_sent_ns.clear()
            self.oldest_sent_ns = None
        self.last_callback_ns = now_ns
        if not self.config.ignore_timestamp and self.oldest_sent_ns is not None:
            stamp_ns = header_stamp_ns(data)
            # Not due for any joint it may name (each was sent at or after the oldest).
            if stamp_ns is not None and stamp_ns < (min(self.oldest_sent_ns, now_ns)
                                                    + self.config.publish_interval_ns):
                return
        try:
            msg = deserialize_message(data, JointState)
        except Exception as exc:  # noqa: BLE001 - bytes from the network: any failure
            self.counts['refused'] += 1
            self.get_logger().warning(f'joint_states refused: {exc}',
                                      throttle_duration_sec=1.0)
            return
        self._on_joint_states(msg, now_ns)

    def _on_joint_states(self, msg: JointState, now_ns: int) -> None:
        if len(msg.name) != len(msg.position) or not all(map(math.isfinite, msg.position)):
            self.counts['refused'] += 1
            self.get_logger().warning(
                f'joint_states refused: {len(msg.name)} names, {len(msg.position)} positions'
                if len(msg.name) != len(msg.position) else
                'joint_states refused: a position is not finite',
                throttle_duration_sec=1.0)
            return
        last = min((self.last_sent_ns.get(name, 0) for name in msg.name), default=now_ns)
        last = min(last, now_ns)
        stamp_ns = Time.from_msg(msg.header.stamp).nanoseconds
        if not (self.config.ignore_timestamp
                or stamp_ns >= last + self.config.publish_interval_ns):
            return
        positions = dict(sorted(zip(msg.name, msg.position, strict=True)))
        prefix = self.config.frame_prefix
        self.tf_pub.publish(TFMessage(transforms=[
            transform_stamped(msg.header.stamp, prefix + joint.parent, prefix + joint.child,
                              pose)
            for joint, pose in self.tree.moving_transforms(positions)]))
        self.counts['tf_sent'] += 1
        for name in msg.name:
            self.last_sent_ns[name] = stamp_ns
        self.oldest_sent_ns = min(self.last_sent_ns.values())


def main(args: list[str] | None = None) -> int:
    """Entry point of ``anat_state_publisher``."""
    return run_node('anat_state_publisher', StatePublisherNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
