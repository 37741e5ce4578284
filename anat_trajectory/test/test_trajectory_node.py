"""The trajectory node in sim time: its timeline starts at the loop's time, never at 0."""

from __future__ import annotations

import os
import time

import pytest
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from trajectory_msgs.msg import MultiDOFJointTrajectory

from anat_ros_util.executors import make_executor, spin_for
from anat_ros_util.qos import REFERENCE_QOS
from anat_trajectory.trajectory_node import RectangleTrajectoryNode

#: [ns] the loop's time when it first publishes /clock: 12.3 ms, off the 1 ms grid.
CLOCK_NS = 12_300_000


@pytest.fixture()
def sim_time_ros():
    """rclpy on a domain no graph test uses; every node with use_sim_time; shut down after."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(args=['--ros-args', '-p', 'use_sim_time:=true', '-p', 'rate:=1000.0'],
               domain_id=98)
    try:
        yield
    finally:
        rclpy.try_shutdown()


def test_the_timeline_waits_for_the_loops_clock(sim_time_ros):
    """use_sim_time: matched, the node publishes nothing until it hears /clock.

    Then the first point lies on the first grid time at or after that clock (13 ms for
    12.3 ms): the motion starts where the loop is, however late its clock came.
    """
    node = RectangleTrajectoryNode()
    ticks = [0]
    tick = node.monitor.tick

    def counted(t: float) -> None:  # the publish timer's calls
        ticks[0] += 1
        tick(t)
    node.monitor.tick = counted  # type: ignore[method-assign]
    probe = Node('timeline_probe')
    got: list[MultiDOFJointTrajectory] = []
    probe.create_subscription(MultiDOFJointTrajectory, 'workspace_reference', got.append,
                              REFERENCE_QOS)
    clock_pub = probe.create_publisher(
        ClockMsg, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    executor = make_executor('single', rclpy.get_default_context())
    executor.add_node(node)
    executor.add_node(probe)
    try:
        deadline = time.monotonic() + 30.0
        while node.reference_pub.get_subscription_count() < 1:
            assert time.monotonic() < deadline, 'the probe never matched'
            spin_for(executor, 0.05)
        matched = ticks[0]
        while ticks[0] < matched + 5:  # matched, and the timer ran 5 times since
            assert time.monotonic() < deadline, 'the publish timer never ran'
            spin_for(executor, 0.05)
        assert not got and node.anchor_ns is None
        msg = ClockMsg()
        msg.clock = Time(nanoseconds=CLOCK_NS).to_msg()
        while not got:
            assert time.monotonic() < deadline, 'no workspace_reference after /clock'
            clock_pub.publish(msg)
            spin_for(executor, 0.05)
        first = Time.from_msg(got[0].header.stamp).nanoseconds
        assert first == 13_000_000 == node.anchor_ns, first
        assert node.clock_sub is None  # anchored: the ROS clock has the time from here on
    finally:
        executor.shutdown()
        node.destroy_node()
        probe.destroy_node()
