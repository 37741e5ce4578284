"""The interface packages the graph needs beyond the ROS wheels: tf2_msgs, control_msgs.

``make setup`` generates them from the upstream Jazzy definitions in third_party/ where
they are missing (third_party/build.py). What a real Jazzy graph checks when it matches
a publisher with a subscriber is the type's name and its hash (RIHS01), so each hash
the generation wrote is checked against one computed without it: tf2_msgs against the
rosbags Jazzy type store's own (it carries the upstream definitions), control_msgs by
rosbags from the upstream definition texts.
"""

from __future__ import annotations

import json
import os
import re
import sys
from functools import cache
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

ROOT = Path(__file__).resolve().parents[1]
CONTROL_MSGS = ROOT / 'third_party' / 'control_msgs'


def generated_hashes(package: str, kind: str, name: str) -> dict[str, str]:
    """The type hashes rosidl wrote for ``package/kind/name``, by type name.

    From the package's share folder: in a prefix of AMENT_PREFIX_PATH (a sourced Jazzy
    install), or the venv's own (where the ROS wheels and third_party/build.py put it).
    """
    prefixes = [*os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep), sys.prefix]
    paths = [Path(prefix) / 'share' / package / kind / f'{name}.json'
             for prefix in prefixes if prefix]
    path = next((path for path in paths if path.exists()), paths[-1])
    return {entry['type_name']: entry['hash_string']
            for entry in json.loads(path.read_text(encoding='utf-8'))['type_hashes']}


@cache
def control_msgs_typestore():
    """The Jazzy type store with the upstream control_msgs messages and FollowJointTrajectory.

    Built once for the module's cases (read only by them).
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted((CONTROL_MSGS / 'msg').glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(encoding='utf-8'),
                                        f'control_msgs/msg/{path.stem}'))
    action = (CONTROL_MSGS / 'action' / 'FollowJointTrajectory.action').read_text(
        encoding='utf-8')
    # A type named without its package in an action is a message of the same package.
    action = re.sub(r'^([A-Z]\w*)', r'control_msgs/msg/\1', action, flags=re.MULTILINE)
    parts = re.split(r'^---$', action, flags=re.MULTILINE)
    for suffix, text in zip(('Goal', 'Result', 'Feedback'), parts, strict=True):
        types.update(get_types_from_msg(text, f'control_msgs/action/FollowJointTrajectory_'
                                        f'{suffix}'))
    store.register(types)
    return store


def test_tf2_msgs_hash_is_jazzys():
    """TFMessage as generated has the hash of the Jazzy type store's upstream definition."""
    import tf2_msgs.msg  # noqa: F401 - importable: generated or installed
    store = get_typestore(Stores.ROS2_JAZZY)
    for name in ('TFMessage', 'TF2Error'):
        hashes = generated_hashes('tf2_msgs', 'msg', name)
        assert hashes[f'tf2_msgs/msg/{name}'] == store.hash_rihs01(f'tf2_msgs/msg/{name}')


@pytest.mark.parametrize('name', sorted(p.stem for p in (CONTROL_MSGS / 'msg').glob('*.msg')))
def test_control_msgs_message_hashes_are_the_upstream_definitions(name):
    """Each control_msgs message: the generated hash equals the upstream text's."""
    import control_msgs.msg  # noqa: F401
    store = control_msgs_typestore()
    full = f'control_msgs/msg/{name}'
    assert generated_hashes('control_msgs', 'msg', name)[full] == store.hash_rihs01(full)


def test_follow_joint_trajectory_is_the_upstream_action():
    """FollowJointTrajectory's goal, result and feedback hash as upstream's; codes as JTC's."""
    from control_msgs.action import FollowJointTrajectory
    store = control_msgs_typestore()
    hashes = generated_hashes('control_msgs', 'action', 'FollowJointTrajectory')
    for suffix in ('Goal', 'Result', 'Feedback'):
        full = f'control_msgs/action/FollowJointTrajectory_{suffix}'
        assert hashes[full] == store.hash_rihs01(full), suffix
    codes = FollowJointTrajectory.Result
    assert (codes.SUCCESSFUL, codes.INVALID_GOAL, codes.INVALID_JOINTS,
            codes.OLD_HEADER_TIMESTAMP, codes.PATH_TOLERANCE_VIOLATED,
            codes.GOAL_TOLERANCE_VIOLATED) == (0, -1, -2, -3, -4, -5)


def test_a_tf_message_serialized_by_rclpy_decodes_with_rosbags():
    """rclpy's CDR of a TFMessage decodes with rosbags' Jazzy store (no generated code)."""
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import serialize_message
    from tf2_msgs.msg import TFMessage
    transform = TransformStamped()
    transform.header.frame_id, transform.child_frame_id = 'base_link', 'link1'
    transform.header.stamp.sec, transform.header.stamp.nanosec = 3, 250
    transform.transform.translation.z = 0.125
    transform.transform.rotation.w = 1.0
    raw = serialize_message(TFMessage(transforms=[transform]))
    decoded = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(raw, 'tf2_msgs/msg/TFMessage')
    (one,) = decoded.transforms
    assert (one.header.frame_id, one.child_frame_id) == ('base_link', 'link1')
    assert (one.header.stamp.sec, one.header.stamp.nanosec) == (3, 250)
    assert (one.transform.translation.z, one.transform.rotation.w) == (0.125, 1.0)
