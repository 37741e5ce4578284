"""The controller's FollowJointTrajectory before its first joint_states (in process)."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
import rclpy
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionClient
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

import anat_control.trajectory_action_node as action_node
from anat_control.controller_node import ControllerNode
from anat_control.joint_trajectory import INVALID_GOAL
from anat_ros_util.executors import make_executor, spin_until
from anat_ros_util.stamps import set_stamp


@pytest.fixture()
def rig() -> Iterator[tuple[ControllerNode, ActionClient, object]]:
    """The controller in real time and an action client, on one executor (domain 93)."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(args=['--ros-args', '-p', 'mode:=realtime'], domain_id=93)
    node = ControllerNode()
    client_node = Node('fjt_test_client')
    client = ActionClient(client_node, FollowJointTrajectory,
                          'anat_controller/follow_joint_trajectory')
    executor = make_executor('single', rclpy.get_default_context())
    executor.add_node(node)
    executor.add_node(client_node)
    try:
        yield node, client, executor
    finally:
        executor.shutdown()
        client.destroy()
        client_node.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown()


def send(node: ControllerNode, client: ActionClient, executor) -> object:
    """A one-point goal 2 s ahead at the model's neutral posture; its accepted handle."""
    spin_until(executor, lambda: client.server_is_ready(), 'the action server')
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = list(node.anat.joint_names)
    goal.trajectory.points = [JointTrajectoryPoint(positions=list(node.anat.neutral()),
                                                   time_from_start=Duration(sec=2))]
    future = client.send_goal_async(goal)
    spin_until(executor, future.done, 'the goal response')
    handle = future.result()
    assert handle.accepted
    return handle


def test_a_goal_before_the_first_state_waits_for_it(rig):
    """No joint_states yet: the goal waits, and the first state starts it."""
    node, client, executor = rig
    send(node, client, executor)
    assert node.trajectory.waiting is not None and node.policy.source is None
    msg = JointState(name=list(node.anat.joint_names), position=list(node.anat.neutral()),
                     velocity=[0.0] * node.anat.nq, effort=[0.0] * node.anat.nq)
    set_stamp(msg.header.stamp, node.get_clock().now().nanoseconds)
    node._on_joint_states(msg)
    assert node.trajectory.waiting is None
    assert node.trajectory.goal_running and node.policy.source is not None


def test_a_goal_that_no_state_comes_for_is_aborted(rig, monkeypatch):
    """No joint_states within STATE_WAIT: ABORTED with INVALID_GOAL, saying why."""
    monkeypatch.setattr(action_node, 'STATE_WAIT', 0.1)
    node, client, executor = rig
    handle = send(node, client, executor)
    result = handle.get_result_async()
    spin_until(executor, result.done, 'the result')
    answer = result.result()
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.error_code == INVALID_GOAL
    assert 'no joint_states within 0.1 s' in answer.result.error_string


def test_an_empty_trajectory_stops_and_succeeds(rig):
    """A goal without points: the robot holds where it is, and the goal succeeds."""
    node, client, executor = rig
    msg = JointState(name=list(node.anat.joint_names), position=list(node.anat.neutral()),
                     velocity=[0.0] * node.anat.nq, effort=[0.0] * node.anat.nq)
    set_stamp(msg.header.stamp, node.get_clock().now().nanoseconds)
    node._on_joint_states(msg)
    spin_until(executor, lambda: client.server_is_ready(), 'the action server')
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = list(node.anat.joint_names)
    future = client.send_goal_async(goal)
    spin_until(executor, future.done, 'the goal response')
    result = future.result().get_result_async()
    spin_until(executor, result.done, 'the result')
    answer = result.result()
    assert answer.status == GoalStatus.STATUS_SUCCEEDED and answer.result.error_code == 0
    assert 'empty trajectory' in answer.result.error_string
    hold = node.policy.source.at(node.get_clock().now().nanoseconds)
    assert list(hold.q) == list(node.anat.neutral()) and not hold.v.any()
    assert not node.trajectory.goal_running
