"""anat_markers: the planned path through its corners, the measured trace, the tool."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
import rclpy
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from visualization_msgs.msg import Marker, MarkerArray

from anat_ros_util.executors import make_executor, spin_until
from anat_ros_util.qos import LATCHED_QOS, RECORD_QOS
from anat_viz.markers_node import PLANNED, TOOL, TRACE, MarkersNode

MS = 1_000_000  # [ns]


@pytest.fixture()
def rig() -> Iterator[tuple]:
    """The node, a probe publishing the path and tool points; shut down after."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(domain_id=94)
    node = MarkersNode()
    probe = Node('markers_probe')
    executor = make_executor('single', rclpy.get_default_context())
    executor.add_node(node)
    executor.add_node(probe)
    try:
        yield node, probe, executor
    finally:
        executor.shutdown()
        probe.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown()


def by_ns(msg: MarkerArray) -> dict[str, Marker]:
    """The markers of a message by namespace."""
    return {m.ns: m for m in msg.markers}


def test_markers_draw_the_path_the_trace_and_the_tool(rig):
    """A late joiner gets the newest markers: the path's poses, the trace, the tool point.

    The trace keeps the points trace_period apart in stamp, within trace_duration of the
    newest; a NaN point is not drawn.
    """
    node, probe, executor = rig
    path_pub = probe.create_publisher(Path, 'workspace_path', LATCHED_QOS)
    tool_pub = probe.create_publisher(PointStamped, 'tool_position', RECORD_QOS)
    path = Path()
    path.header.frame_id = 'base_link'
    corners = [(0.3, 0.0, 0.2), (0.3, 0.1, 0.2), (0.4, 0.1, 0.3), (0.4, 0.0, 0.3)]
    for x, y, z in [*corners, corners[0]]:
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
        path.poses.append(pose)
    path_pub.publish(path)
    node.set_parameters([Parameter('trace_duration', value=0.05),
                         Parameter('trace_period', value=0.01)])
    spin_until(executor, lambda: node.path is not None, 'the path')
    spin_until(executor, lambda: tool_pub.get_subscription_count() > 0, 'a match')
    for k in range(100):  # 1 kHz for 0.1 s
        msg = PointStamped()
        msg.header.stamp = Time(nanoseconds=k * MS).to_msg()
        msg.point.x, msg.point.y, msg.point.z = (float('nan'), 0.0, 0.0) if k == 99 else (
            0.001 * k, 0.0, 0.25)
        tool_pub.publish(msg)
    spin_until(executor, lambda: len(node.trace) == 6, 'the trace')
    got: list[MarkerArray] = []
    probe.create_subscription(MarkerArray, 'workspace_markers', got.append, LATCHED_QOS)
    spin_until(executor, lambda: got and len(by_ns(got[-1])[TRACE].points) == 6, 'the markers')
    markers = by_ns(got[-1])
    planned, trace, tool = markers[PLANNED], markers[TRACE], markers[TOOL]
    assert planned.type == trace.type == Marker.LINE_STRIP and tool.type == Marker.SPHERE
    assert all(m.header.frame_id == 'base_link' for m in markers.values())
    assert [(p.x, p.y, p.z) for p in planned.points] == [*corners, corners[0]]
    assert [round(p.x, 6) for p in trace.points] == [0.04, 0.05, 0.06, 0.07, 0.08, 0.09]
    assert (tool.action, tool.pose.position.x) == (Marker.ADD, pytest.approx(0.09))
