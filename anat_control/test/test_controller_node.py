"""The controller node in process: a command whose state went stale meanwhile is not sent."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
import rclpy
from sensor_msgs.msg import JointState

import anat_control.controller_node as controller_node
from anat_control.controller_node import ControllerNode
from anat_ros_util.stamps import set_stamp


@pytest.fixture()
def realtime_ros() -> Iterator[None]:
    """rclpy on a domain no graph test uses (96), the controller in real time; shut down after."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(args=['--ros-args', '-p', 'mode:=realtime'], domain_id=96)
    try:
        yield
    finally:
        rclpy.try_shutdown()


@pytest.mark.parametrize('stall_s', [0.0, 2.0])
def test_a_command_whose_state_arrived_more_than_state_timeout_ago_is_not_sent(
        realtime_ros, monkeypatch, stall_s):
    """The process stalls for ``stall_s`` between a state and its command (in the law).

    Without a stall the state is answered (the safe hold: no reference yet); after a
    2 s stall, far beyond state_timeout (50 ms) on the node's own clock, no command is
    published, the drop is counted, and the command it would have been is not taken
    as acting.
    """
    now = [10 ** 12]  # [ns] the node's steady clock, advanced by hand
    monkeypatch.setattr(controller_node, 'steady_ns', lambda: now[0])
    node = ControllerNode()
    try:
        sent: list[list[float]] = []
        publish = node.command_pub.publish

        def record(msg: JointState) -> None:
            sent.append(list(msg.effort))
            publish(msg)
        monkeypatch.setattr(node.command_pub, 'publish', record)
        step = node.core.step

        def stalled(*args, **kwargs):  # SIGSTOP in the middle of the computation
            now[0] += int(stall_s * 1e9)
            return step(*args, **kwargs)
        monkeypatch.setattr(node.core, 'step', stalled)
        msg = JointState(name=list(node.anat.joint_names),
                         position=list(node.anat.neutral()), velocity=[0.0] * node.anat.nq,
                         effort=[0.0] * node.anat.nq)
        set_stamp(msg.header.stamp, node.get_clock().now().nanoseconds)
        node._on_joint_states(msg)
        if stall_s == 0.0:
            assert len(sent) == 1 and node.last_tau is not None
            assert node.counts['late_commands_dropped'] == 0
        else:
            assert sent == [] and node.last_tau is None
            assert node.counts['late_commands_dropped'] == 1
    finally:
        node.destroy_node()
