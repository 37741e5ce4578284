"""anat_state_publisher as robot_state_publisher: the URDF, /tf_static, /tf by stamps."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator

import numpy as np
import pytest
import rclpy
import yourdfpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from anat_description.model import default_urdf_path
from anat_ros_util.executors import make_executor, spin_for, spin_until
from anat_ros_util.qos import LATCHED_QOS, STATE_QOS, TF_QOS, TF_STATIC_QOS
from anat_viz.state_publisher_node import StatePublisherNode

URDF = default_urdf_path()
JOINTS = [f'joint{i}' for i in range(1, 8)]


@pytest.fixture()
def ros() -> Iterator[None]:
    """rclpy on a domain no other test uses; shut down after."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(domain_id=95)
    try:
        yield
    finally:
        rclpy.try_shutdown()


class Rig:
    """The node under test and a probe node on one executor."""

    def __init__(self, node: StatePublisherNode) -> None:
        """A probe that records /tf and publishes joint_states beside ``node``."""
        self.node = node
        self.probe = Node('state_publisher_probe')
        self.tf: list[TFMessage] = []
        self.probe.create_subscription(TFMessage, '/tf', self.tf.append, TF_QOS)
        self.state_pub = self.probe.create_publisher(JointState, 'joint_states', STATE_QOS)
        self.executor = make_executor('single', rclpy.get_default_context())
        self.executor.add_node(node)
        self.executor.add_node(self.probe)

    def until(self, done: Callable[[], bool], what: str) -> None:
        """Spin until ``done()``; TimeoutError naming ``what`` after 30 s."""
        spin_until(self.executor, done, what)

    def late_joiner(self, msg_type: type, topic: str, qos: object) -> list:
        """A subscription made now; returns the list it fills."""
        got: list = []
        self.probe.create_subscription(msg_type, topic, got.append, qos)
        return got

    def send(self, stamp_ns: int, q: np.ndarray, names: list[str] | None = None) -> None:
        """Publish a joint_states stamped ``stamp_ns`` with positions ``q``."""
        msg = JointState(name=names or JOINTS, position=[float(x) for x in q])
        msg.header.stamp = Time(nanoseconds=stamp_ns).to_msg()
        self.state_pub.publish(msg)

    def close(self) -> None:
        """Stop the executor and destroy both nodes."""
        self.executor.shutdown()
        self.probe.destroy_node()
        self.node.destroy_node()


@pytest.fixture()
def rig(ros) -> Iterator[Rig]:
    """The node with the shipped URDF; closed after."""
    rig = Rig(StatePublisherNode())
    try:
        yield rig
    finally:
        rig.close()


def matrix(t) -> np.ndarray:
    """The 4x4 pose of a geometry_msgs/Transform."""
    x, y, z, w = t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w
    out = np.eye(4)
    out[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                   [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                   [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    out[:3, 3] = t.translation.x, t.translation.y, t.translation.z
    return out


def test_a_late_joiner_gets_the_urdf_and_the_fixed_joints(rig):
    """robot_description is the shipped URDF byte for byte; /tf_static its fixed joint."""
    description = rig.late_joiner(String, 'robot_description', LATCHED_QOS)
    static = rig.late_joiner(TFMessage, '/tf_static', TF_STATIC_QOS)
    rig.until(lambda: description and static, 'robot_description and /tf_static')
    assert description[0].data.encode() == URDF.read_bytes()
    (t,) = static[0].transforms
    assert (t.header.frame_id, t.child_frame_id) == ('link7', 'tool')
    urdf = yourdfpy.URDF.load(str(URDF), load_meshes=False, load_collision_meshes=False)
    np.testing.assert_allclose(matrix(t.transform), urdf.get_transform('tool', 'link7'),
                               atol=1e-12)


def test_tf_holds_each_moving_joint_at_the_state_it_was_computed_from(rig):
    """Per joint, the child link's pose in its parent's, as yourdfpy computes it at q.

    Each transform is stamped with the state's stamp; chained from base_link with the
    static tool joint, the tool point equals yourdfpy's.
    """
    static = rig.late_joiner(TFMessage, '/tf_static', TF_STATIC_QOS)
    urdf = yourdfpy.URDF.load(str(URDF), load_meshes=False, load_collision_meshes=False)
    rng = np.random.default_rng(7)
    low = np.array([urdf.joint_map[n].limit.lower for n in JOINTS])
    high = np.array([urdf.joint_map[n].limit.upper for n in JOINTS])
    q = rng.uniform(low, high)
    rig.until(lambda: rig.node.tf_pub.get_subscription_count() and static, 'a match')
    rig.send(1_000_000_000, q)
    rig.until(lambda: rig.tf, '/tf')
    urdf.update_cfg(dict(zip(JOINTS, q, strict=True)))
    poses = {}
    for t in rig.tf[0].transforms:
        assert Time.from_msg(t.header.stamp).nanoseconds == 1_000_000_000
        np.testing.assert_allclose(matrix(t.transform),
                                   urdf.get_transform(t.child_frame_id, t.header.frame_id),
                                   atol=1e-12)
        poses[t.child_frame_id] = (t.header.frame_id, matrix(t.transform))
    assert sorted(poses) == [f'link{i}' for i in range(1, 8)]
    for t in static[0].transforms:
        poses[t.child_frame_id] = (t.header.frame_id, matrix(t.transform))
    pose, link = np.eye(4), 'tool'
    while link != 'base_link':
        link, step = poses[link]
        pose = step @ pose
    np.testing.assert_allclose(pose[:3, 3], urdf.get_transform('tool', 'base_link')[:3, 3],
                               atol=1e-12)


def test_tf_is_sent_at_most_every_publish_interval_of_stamps(rig):
    """20 Hz: of states stamped every 10 ms for 0.3 s, those at 0, 50, ... 250 ms.

    A state stamped before the last one sent is skipped; a state that is not finite,
    or whose names and positions differ in length, is refused.
    """
    rig.until(lambda: rig.node.tf_pub.get_subscription_count(), 'a match')
    q = np.zeros(7)
    base = 5_000_000_000
    for k in range(31):
        rig.send(base + k * 10_000_000, q)
        rig.until(lambda k=k: rig.node.counts['states'] == k + 1, f'state {k}')
    rig.send(base - 1_000_000_000, q)  # back in the stamps
    rig.send(base + 400_000_000, np.full(7, np.nan))
    rig.send(base + 500_000_000, q[:6])
    rig.until(lambda: rig.node.counts['states'] == 34, 'the last states')
    spin_for(rig.executor, 0.2)
    stamps = [Time.from_msg(m.transforms[0].header.stamp).nanoseconds - base for m in rig.tf]
    assert stamps == [k * 50_000_000 for k in range(7)]
    assert rig.node.counts['refused'] == 2


def test_frame_prefix_and_a_new_description_at_run_time(rig):
    """frame_prefix names every frame; a new URDF is published with its fixed joints."""
    description = rig.late_joiner(String, 'robot_description', LATCHED_QOS)
    static = rig.late_joiner(TFMessage, '/tf_static', TF_STATIC_QOS)
    rig.until(lambda: description and static, 'the first description')
    renamed = URDF.read_text(encoding='utf-8').replace('"tool"', '"flange"')
    result = rig.node.set_parameters([Parameter('frame_prefix', value='anat1/'),
                                      Parameter('robot_description', value=renamed)])
    assert all(r.successful for r in result), result
    rig.until(lambda: len(description) == 2 and len(static) == 2, 'the new description')
    assert description[1].data == renamed
    (t,) = static[1].transforms
    assert (t.header.frame_id, t.child_frame_id) == ('anat1/link7', 'anat1/flange')
    rig.until(lambda: rig.node.tf_pub.get_subscription_count(), 'a match')
    rig.send(1_000_000_000, np.zeros(7))
    rig.until(lambda: rig.tf, '/tf')
    assert {t.header.frame_id for t in rig.tf[0].transforms} == {
        'anat1/base_link', *(f'anat1/link{i}' for i in range(1, 7))}


def test_a_description_that_does_not_parse_is_refused_and_the_old_one_stays(rig):
    """set robot_description to text that is no URDF: refused with the reason."""
    (result,) = rig.node.set_parameters([Parameter('robot_description', value='<robot>')])
    assert not result.successful and 'URDF' in result.reason, result
    assert rig.node.config.robot_description.encode() == URDF.read_bytes()


def test_the_stamp_is_read_from_the_bytes_as_rclpy_writes_them():
    """header_stamp_ns of a serialized JointState is its stamp; too short: None."""
    from rclpy.serialization import serialize_message

    from anat_viz.state_publisher_node import header_stamp_ns

    msg = JointState(name=JOINTS, position=[0.1] * 7)
    msg.header.stamp = Time(nanoseconds=1_234_567_890_123).to_msg()
    assert header_stamp_ns(serialize_message(msg)) == 1_234_567_890_123
    big = bytes([0, 0, 0, 0]) + (5).to_bytes(4, 'big') + (7).to_bytes(4, 'big')
    assert header_stamp_ns(big) == 5_000_000_007
    assert header_stamp_ns(b'\x00\x01\x00\x00') is None
