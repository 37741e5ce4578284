"""anat_ros_util.executors: one slice of a spin delivers every message that is waiting."""

from __future__ import annotations

import os

import pytest
import rclpy
from rclpy.node import Node
from std_msgs.msg import Int32

from anat_ros_util.executors import EXECUTORS, make_executor, spin_for
from anat_ros_util.qos import reliable_qos


@pytest.fixture()
def context():
    """An rclpy context of its own, on a domain no graph test uses, shut down after."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=99)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize('name', EXECUTORS)
def test_one_slice_delivers_every_waiting_message(context, name):
    """50 messages published, then one spin_for: all 50 arrive, in order (one node)."""
    node = Node('slice_test', context=context)
    got: list[int] = []
    node.create_subscription(Int32, 'numbers', lambda m: got.append(m.data), reliable_qos(100))
    pub = node.create_publisher(Int32, 'numbers', reliable_qos(100))
    executor = make_executor(name, context)
    executor.add_node(node)
    try:
        for k in range(50):
            pub.publish(Int32(data=k))
        spin_for(executor, 0.5)
        assert got == list(range(50))
        spin_for(executor, 0.05)  # nothing waiting: it returns, having delivered nothing
        assert got == list(range(50))
    finally:
        executor.remove_node(node)
        node.destroy_node()
