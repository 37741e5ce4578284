"""Bags: the rosbags writer and reader (pure), and ``anat_record`` on a live graph.

Every bag written here is read back by a second, independent reader too:
``mcap`` + ``mcap-ros2-support`` (Foxglove's), which shares no code with rosbags.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pytest
import yaml
import yourdfpy
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from anat_bringup.graph import plan_graph
from anat_description.model import default_urdf_path
from anat_experiment.bag import BagError, BagReader, BagWriter, QosSpec, typestore
from anat_experiment.record_cli import in_selection, matching_qos
from anat_experiment.report import FIGURES, draw_figures, load_run, path_plane
from anat_ros_util.stamps import cdr_time_ns
from anat_trajectory.rectangle import Rectangle

from ros_helpers import (
    experiment,
    leftover_processes,
    new_domain_id,
    ros_env,
    run,
    started,
    stop,
    wait_for,
)

#: One worker runs this module's tests: they share its module fixtures.
pytestmark = pytest.mark.xdist_group('recorded_run')

JOINTS = ['joint1', 'joint2', 'joint3', 'joint4', 'joint5']


class Decoded(NamedTuple):
    """One message as the independent reader decoded it."""

    topic: str
    schema: str
    log_time_ns: int
    ros_msg: Any


def read_ros2_messages(path: str) -> list[Decoded]:
    """Every message of an MCAP file, decoded by mcap-ros2-support (not rosbags)."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [Decoded(channel.topic, schema.name, message.log_time, decoded)
                for schema, channel, message, decoded in reader.iter_decoded_messages()]


def joint_state_cdr(k: int) -> bytes:
    """A JointState serialized by rosbags (the same CDR rclpy produces), stamp k ms."""
    types = typestore()
    JointState = types.types['sensor_msgs/msg/JointState']
    Header = types.types['std_msgs/msg/Header']
    Time = types.types['builtin_interfaces/msg/Time']
    msg = JointState(header=Header(stamp=Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000),
                                   frame_id=''),
                     name=JOINTS, position=np.arange(5.0) + k, velocity=np.zeros(5),
                     effort=np.full(5, -1.5))
    return bytes(types.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_bag_round_trips_bytes_times_qos_and_custom_data(tmp_path, storage):
    """What is written is read back byte for byte, with its QoS and the run's parameters."""
    bag = tmp_path / 'bag'
    writer = BagWriter(bag, storage, {'laps': '2', 'mode': 'lockstep'})
    writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState', [QosSpec(False, False, 10)])
    writer.add_topic('/workspace_path', 'nav_msgs/msg/Path', [QosSpec(True, True, 1)])
    sent = [joint_state_cdr(k) for k in range(50)]
    for k, data in enumerate(sent):
        writer.write('/joint_states', 1_000_000 * k, data)
    writer.close()
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == storage and meta['version'] == 9
    assert meta['message_count'] == 50 and meta['duration']['nanoseconds'] == 49_000_000
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert topics['/joint_states']['message_count'] == 50
    assert topics['/joint_states']['topic_metadata']['type'] == 'sensor_msgs/msg/JointState'
    assert topics['/joint_states']['topic_metadata']['type_description_hash'].startswith(
        'RIHS01_')
    with BagReader(bag) as reader:
        assert reader.counts == {'/joint_states': 50, '/workspace_path': 0}
        assert reader.custom_data == {'laps': '2', 'mode': 'lockstep'}
        assert reader.offered_qos('/workspace_path') == [QosSpec(True, True, 1)]
        assert reader.offered_qos('/joint_states') == [QosSpec(False, False, 10)]
        raw = list(reader.raw())
        assert [bytes(r[3]) for r in raw] == sent
        assert [r[2] for r in raw] == [1_000_000 * k for k in range(50)]
        decoded = [m.msg for m in reader.messages()]
    assert decoded[7].name == JOINTS and list(decoded[7].position) == [7, 8, 9, 10, 11]
    if storage == 'mcap':  # the independent reader
        got = list(read_ros2_messages(str(bag / 'bag.mcap')))
        assert len(got) == 50
        assert [m.log_time_ns for m in got] == [1_000_000 * k for k in range(50)]
        assert list(got[7].ros_msg.position) == [7, 8, 9, 10, 11]
        assert got[7].ros_msg.header.stamp.nanosec == 7_000_000
        assert got[7].schema == 'sensor_msgs/msg/JointState'


def test_a_bag_is_never_overwritten_and_a_bad_folder_is_a_clear_error(tmp_path):
    """An existing folder, or one that cannot be made, is a BagError naming it."""
    (tmp_path / 'old').mkdir()
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path / 'old')
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a folder')
    with pytest.raises(BagError, match=r'cannot write the bag .*a_file/bag'):
        BagWriter(blocker / 'bag')
    with pytest.raises(BagError, match="storage 'zip' must be one of"):
        BagWriter(tmp_path / 'new', 'zip')
    writer = BagWriter(tmp_path / 'types')
    with pytest.raises(BagError, match='no message definition of my_msgs/msg/Thing'):
        writer.add_topic('/thing', 'my_msgs/msg/Thing')
    writer.close()


def test_a_full_disk_is_a_bag_error_not_a_traceback(tmp_path):
    """Writes that hit ENOSPC (the storage file on /dev/full) raise BagError with the reason."""
    if not Path('/dev/full').exists():
        pytest.fail('/dev/full is needed to simulate a full disk')
    writer = BagWriter(tmp_path / 'bag')
    writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    storage = writer._writer.storage
    storage.bio.close()
    storage.bio = open('/dev/full', 'wb')  # noqa: SIM115 - the storage owns it
    with pytest.raises(BagError, match='no space left on the device'):
        data = joint_state_cdr(0)
        for k in range(100_000):  # a chunk is flushed every MiB
            writer.write('/joint_states', k, data)
    with pytest.raises(BagError, match='no space left on the device'):
        writer.close()


def test_the_receive_time_is_read_from_the_clock_messages_bytes():
    """cdr_time_ns reads rclpy's serialized /clock, either byte order, to the nanosecond."""
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    for sec, nanosec in ((0, 0), (17, 999_999_999), (1_797_700_000, 123_456_789)):
        data = serialize_message(Clock(clock=Time(sec=sec, nanosec=nanosec)))
        assert cdr_time_ns(data) == sec * 1_000_000_000 + nanosec
    big_endian = bytes([0, 0, 0, 0]) + (5).to_bytes(4, 'big') + (7).to_bytes(4, 'big')
    assert cdr_time_ns(big_endian) == 5_000_000_007


def test_the_default_selection_and_the_qos_rule():
    """The namespace's topics plus /diagnostics, /clock and tf's; QoS matched like rosbag2's."""
    assert in_selection('/robot1/joint_states', 'robot1', ())
    assert in_selection('/tf', 'robot1', ()) and in_selection('/tf_static', 'robot1', ())
    assert not in_selection('/robot2/joint_states', 'robot1', ())
    assert in_selection('/diagnostics', 'robot1', ()) and in_selection('/clock', '/robot1', ())
    assert in_selection('/anything', '', ()) and in_selection('/anything', '/', ())
    assert in_selection('/a', '', ('/a',)) and not in_selection('/b', '', ('/a',))
    latched = matching_qos([QosSpec(True, True, 1), QosSpec(True, True, 10)])
    assert latched.durability.name == 'TRANSIENT_LOCAL' and latched.reliability.name == 'RELIABLE'
    mixed = matching_qos([QosSpec(True, True, 1), QosSpec(False, False, 10)])
    assert mixed.durability.name == 'VOLATILE' and mixed.reliability.name == 'BEST_EFFORT'


PUBLISHER = r"""
import sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('bag_test_publisher')
latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
status = node.create_publisher(String, '/robot/status', latched)
status.publish(String(data='published before the recorder started'))
print('latched', flush=True)
sys.stdin.readline()  # the recorder runs
states = node.create_publisher(JointState, '/robot/joint_states', 1000)  # appears later
deadline = time.monotonic() + 30.0
while states.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.05)  # the recorder discovers the topic and subscribes
time.sleep(0.2)  # and its side of the match is complete too
for k in range(int(sys.argv[1])):
    msg = JointState(name=['joint1'], position=[float(k)])
    msg.header.stamp.sec, msg.header.stamp.nanosec = k // 1000, (k % 1000) * 1_000_000
    states.publish(msg)
    time.sleep(0.002)
print('sent', flush=True)
sys.stdin.readline()
node.destroy_node()
rclpy.shutdown()
"""


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_anat_record_picks_up_topics_and_a_signal_leaves_a_complete_bag(tmp_path, sig):
    """A latched topic is read latched, a later topic is picked up, a signal finalizes.

    The recorder starts after the latched message went out, and the joint_states topic
    appears after the recorder: both are in the bag, every message, readable by both
    readers; the signal came while messages might still be on their way.
    """
    domain = new_domain_id()
    env = ros_env(domain)
    n = 400
    publisher = subprocess.Popen([sys.executable, '-c', PUBLISHER, str(n)], env=env,
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                 start_new_session=True)
    try:
        assert publisher.stdout.readline().strip() == 'latched'
        bag = tmp_path / 'bag'
        with started(['-m', 'anat_experiment.record_cli', str(bag), '--namespace', 'robot',
                      '--meta', 'run=test'], domain, tmp_path / 'record.log') as recorder:
            wait_for(lambda: 'recording /robot/status' in (tmp_path / 'record.log').read_text(),
                     30.0, 'the recorder to subscribe to the latched topic')
            publisher.stdin.write('\n')
            publisher.stdin.flush()
            assert publisher.stdout.readline().strip() == 'sent'
            os.killpg(recorder.pid, sig)  # at once: the last messages may be in flight
            recorder.wait(timeout=20)
            assert recorder.returncode == 0, (tmp_path / 'record.log').read_text()
    finally:
        if publisher.poll() is None:
            publisher.stdin.write('\n')
            publisher.stdin.flush()
        stop(publisher)
    log = (tmp_path / 'record.log').read_text()
    assert 'recording /robot/status' in log and 'recording /robot/joint_states' in log
    with BagReader(bag) as reader:
        assert reader.custom_data == {'run': 'test'}
        assert reader.counts['/robot/joint_states'] == n
        assert reader.counts['/robot/status'] == 1
        # Discovery carries reliability and durability, not the history's depth.
        assert reader.offered_qos('/robot/status') == [QosSpec(True, True, 0)]
    got = list(read_ros2_messages(str(bag / 'bag.mcap')))
    states = [m.ros_msg for m in got if m.topic == '/robot/joint_states']
    assert [s.position[0] for s in states] == [float(k) for k in range(n)]
    status = [m.ros_msg.data for m in got if m.topic == '/robot/status']
    assert status == ['published before the recorder started']


def test_anat_record_refuses_an_unwritable_folder_with_a_message(tmp_path):
    """No traceback: a message naming the folder and exit code 2."""
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    result = run(['-m', 'anat_experiment.record_cli', str(blocker / 'bag')], new_domain_id(), 60)
    assert result.returncode == 2, result.stderr
    assert 'anat_record: cannot write the bag' in result.stderr
    assert 'Traceback' not in result.stderr


def test_anat_experiment_refuses_an_unwritable_out_folder(tmp_path):
    """--out under a file: a message and exit code 2, nothing started."""
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    result = run(['-m', 'anat_experiment.experiment_cli', '--out', str(blocker / 'out'),
                  '--domain-id', str(new_domain_id())], new_domain_id(), 60)
    assert result.returncode == 2, result.stderr
    assert 'cannot create the folder' in result.stderr and 'Traceback' not in result.stderr



# A lockstep run of anat_experiment with its bag, shared by the tests below ----------
PERIOD_NS = 1_000_000  # 1 kHz


@pytest.fixture(scope='module')
def recorded_run(tmp_path_factory) -> dict[str, Any]:
    """One short lockstep lap at 1 kHz, recorded (the default): out folder and metrics."""
    base = tmp_path_factory.mktemp('recorded')
    params = base / 'short.yaml'
    params.write_text(json.dumps({'/**/anat_rectangle_trajectory': {'ros__parameters': {
        'lap_duration': 2.0, 'start_delay': 0.3}}}))
    out = base / 'run'
    result, metrics = experiment(out, new_domain_id(), '--mode', 'lockstep', '--params',
                                 str(params), bag=True, timeout=300.0)
    assert result.returncode == 0, result.stdout + result.stderr
    return {'out': out, 'metrics': metrics, 'stdout': result.stdout}


def stamps(messages: list[Decoded], topic: str) -> list[int]:
    """Header stamps [ns] of a topic's messages, in bag order."""
    return [m.ros_msg.header.stamp.sec * 1_000_000_000 + m.ros_msg.header.stamp.nanosec
            for m in messages if m.topic == topic]


def contiguous(times: list[int]) -> bool:
    """Whether the distinct times are every period from the first to the last."""
    unique = sorted(set(times))
    return bool(unique) and unique == list(range(unique[0], unique[-1] + 1, PERIOD_NS))


def test_the_experiment_bag_holds_every_message_of_the_lockstep_run(recorded_run):
    """Read by the independent reader: types, every tick of every per-tick stream, times.

    At 1 kHz in lockstep nothing is lost: the controller's records have every tick of
    the motion, the plant's streams every step from their first to their last, each
    state within the motion was answered; receive times are simulation times, at or
    just after each message's stamp.
    """
    out, metrics = recorded_run['out'], recorded_run['metrics']
    bag = out / 'bag'
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap'
    got = read_ros2_messages(str(bag / 'bag.mcap'))
    types = {m.topic: m.schema for m in got}
    assert types['/joint_states'] == types['/effort_command'] == 'sensor_msgs/msg/JointState'
    assert types['/anat_controller/tracking_error'] == 'sensor_msgs/msg/JointState'
    assert types['/anat_mock_plant/true_joint_states'] == 'sensor_msgs/msg/JointState'
    assert types['/tool_position'] == 'geometry_msgs/msg/PointStamped'
    assert types['/joint_reference'] == 'trajectory_msgs/msg/JointTrajectory'
    assert types['/workspace_reference'] == 'trajectory_msgs/msg/MultiDOFJointTrajectory'
    assert types['/workspace_path'] == 'nav_msgs/msg/Path'
    assert types['/diagnostics'] == 'diagnostic_msgs/msg/DiagnosticArray'
    assert types['/clock'] == 'rosgraph_msgs/msg/Clock'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert all(counts[topic] == sum(1 for m in got if m.topic == topic) for topic in types)
    path = next(m.ros_msg for m in got if m.topic == '/workspace_path')
    begin = path.header.stamp.sec * 1_000_000_000 + path.header.stamp.nanosec
    end = (path.poses[-1].header.stamp.sec * 1_000_000_000
           + path.poses[-1].header.stamp.nanosec)
    motion = list(range(begin, end + 1, PERIOD_NS))
    assert len(motion) == metrics['expected_ticks'] == metrics['ticks']
    for topic in ('/anat_controller/tracking_error', '/tool_position'):
        # (A state the plant sent again while it waited may be answered twice.)
        assert sorted({t for t in stamps(got, topic) if begin <= t <= end}) == motion, topic
    for topic in ('/joint_states', '/anat_mock_plant/true_joint_states'):
        assert contiguous(stamps(got, topic)), topic
    assert set(motion) <= set(stamps(got, '/effort_command'))
    clock = [m.ros_msg.clock.sec * 1_000_000_000 + m.ros_msg.clock.nanosec
             for m in got if m.topic == '/clock']
    assert contiguous(clock) and clock[-1] >= end
    for m in got:
        if m.topic == '/anat_controller/tracking_error':
            stamp = m.ros_msg.header.stamp.sec * 1_000_000_000 + m.ros_msg.header.stamp.nanosec
            assert -PERIOD_NS <= m.log_time_ns - stamp <= 1_000_000_000, (stamp, m.log_time_ns)
    # The payloads as rosbags reads them are the same values.
    with BagReader(bag) as reader:
        ours = [m.msg for m in reader.messages(['/anat_controller/tracking_error'])]
        assert reader.custom_data['mode'] == 'lockstep'
        assert reader.custom_data['control_rate_hz'] == '1000'
    theirs = [m.ros_msg for m in got if m.topic == '/anat_controller/tracking_error']
    assert len(ours) == len(theirs) > 0
    assert all(list(a.position) == list(b.position) and list(a.effort) == list(b.effort)
               for a, b in zip(ours, theirs, strict=True))
    assert not leftover_processes(str(out))


def quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def pose_of(t: Any) -> np.ndarray:
    """The 4x4 pose of a geometry_msgs/Transform as rosbags decodes it."""
    out = np.eye(4)
    r = t.rotation
    out[:3, :3] = quaternion_matrix(r.x, r.y, r.z, r.w)
    out[:3, 3] = t.translation.x, t.translation.y, t.translation.z
    return out


def test_the_bag_shows_the_robot_and_tf_gives_the_tool_point(recorded_run):
    """The bag, read with rosbags' Jazzy type store only, holds what a viewer needs.

    robot_description is the URDF the graph runs, byte for byte (offered latched);
    /tf_static its fixed joint, latched. At every /tf stamp (20 Hz of state stamps, as
    robot_state_publisher sends), the tool point chained from /tf and /tf_static along
    the URDF's tree as yourdfpy reads it (no Pinocchio) equals the controller's
    tool_position of the same stamp within 1e-9 m.
    """
    bag = recorded_run['out'] / 'bag'
    urdf_text = default_urdf_path().read_bytes()
    tree = yourdfpy.URDF.load(str(default_urdf_path()), load_meshes=False,
                              load_collision_meshes=False)
    parent_of = {j.child: j.parent for j in tree.robot.joints}
    with BagReader(bag) as reader:
        qos = {t: reader.offered_qos(t) for t in ('/robot_description', '/tf_static')}
        described = [m.msg for m in reader.messages(['/robot_description'])]
        static = [m.msg for m in reader.messages(['/tf_static'])]
        tf = [m.msg for m in reader.messages(['/tf'])]
        tool = {m.msg.header.stamp.sec * 1_000_000_000 + m.msg.header.stamp.nanosec:
                m.msg.point for m in reader.messages(['/tool_position'])}
    assert [d.data.encode() for d in described] == [urdf_text]
    assert all(q and all(s.reliable and s.transient_local for s in q) for q in qos.values()), qos
    fixed = {t.child_frame_id: (t.header.frame_id, pose_of(t.transform))
             for t in static[0].transforms}
    assert set(fixed) == {j.child for j in tree.robot.joints if j.type == 'fixed'}
    assert len(tf) > 20
    stamps_seen = []
    for message in tf:
        (stamp,) = {t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec
                    for t in message.transforms}
        stamps_seen.append(stamp)
        poses = {**fixed, **{t.child_frame_id: (t.header.frame_id, pose_of(t.transform))
                             for t in message.transforms}}
        pose, link = np.eye(4), 'tool'
        while link != tree.base_link:
            parent, step = poses[link]
            assert parent == parent_of[link], (link, parent)
            pose, link = step @ pose, parent
        p = tool[stamp]
        assert np.abs(pose[:3, 3] - [p.x, p.y, p.z]).max() < 1e-9, stamp
    assert all(b - a >= 50_000_000 for a, b in zip(stamps_seen, stamps_seen[1:], strict=False))


def test_the_bags_markers_show_the_rectangle_and_the_trace(recorded_run):
    """workspace_markers, read with rosbags: the planned path has the rectangle's corners.

    Each corner of the run's rectangle lies within 1e-6 m of a point of the last
    planned_path line; the tool trace's points are tool_position points of the run, and
    the tool sphere sits on the last of them.
    """
    out = recorded_run['out']
    plan = plan_graph('lockstep', params_file=out.parent / 'short.yaml')
    corners = Rectangle(plan.config('anat_rectangle_trajectory').rectangle).corners
    with BagReader(out / 'bag') as reader:
        arrays = [m.msg for m in reader.messages(['/workspace_markers'])]
        tool = {(p.x, p.y, p.z) for p in (m.msg.point for m in reader.messages(
            ['/tool_position']))}
    markers = {m.ns: m for m in arrays[-1].markers}
    planned = np.array([(p.x, p.y, p.z) for p in markers['planned_path'].points])
    assert markers['planned_path'].header.frame_id == 'base_link'
    for corner in corners:
        assert np.linalg.norm(planned - corner, axis=1).min() < 1e-6, corner
    trace = [(p.x, p.y, p.z) for p in markers['tool_trace'].points]
    assert len(trace) > 10 and set(trace) <= tool
    position = markers['tool'].pose.position
    assert (position.x, position.y, position.z) == trace[-1]


RVIZ = Path(__file__).resolve().parents[2] / 'anat_bringup' / 'config' / 'anat.rviz'


def rviz_topics(tree: Any) -> list[str]:
    """Every topic an RViz config names (the Value of each '... Topic' mapping)."""
    if isinstance(tree, list):
        return [t for item in tree for t in rviz_topics(item)]
    if not isinstance(tree, dict):
        return []
    found = [v['Value'] for k, v in tree.items() if k.endswith('Topic') and isinstance(v, dict)]
    return found + [t for v in tree.values() for t in rviz_topics(v)]


def test_the_rviz_config_names_only_what_the_run_has(recorded_run):
    """anat_bringup's RViz config: the model, tf, the markers and the tool point.

    It parses; each topic it names is one the run recorded; its fixed frame is a link of
    the URDF that /tf reaches; the marker namespaces it enables are the markers'.
    """
    config = yaml.safe_load(RVIZ.read_text(encoding='utf-8'))
    manager = config['Visualization Manager']
    displays = {d['Class']: d for d in manager['Displays']}
    assert {'rviz_default_plugins/RobotModel', 'rviz_default_plugins/TF',
            'rviz_default_plugins/MarkerArray',
            'rviz_default_plugins/PointStamped'} <= set(displays)
    with BagReader(recorded_run['out'] / 'bag') as reader:
        recorded = set(reader.topics)
        frames = {t.child_frame_id for m in reader.messages(['/tf', '/tf_static'])
                  for t in m.msg.transforms}
        markers = {m.ns for a in reader.messages(['/workspace_markers']) for m in a.msg.markers}
    topics = rviz_topics(manager)
    assert sorted(topics) == ['/robot_description', '/tool_position', '/workspace_markers']
    assert set(topics) <= recorded, set(topics) - recorded
    links = {link.name for link in yourdfpy.URDF.load(
        str(default_urdf_path()), load_meshes=False, load_collision_meshes=False).robot.links}
    fixed = manager['Global Options']['Fixed Frame']
    assert fixed in links and links - {fixed} <= frames
    assert set(displays['rviz_default_plugins/MarkerArray']['Namespaces']) == markers


def test_the_report_from_the_bag_equals_metrics_json(recorded_run, tmp_path):
    """anat_report's numbers are metrics.json's; report.md says them; the PNGs are drawn."""
    out, metrics = recorded_run['out'], recorded_run['metrics']
    result = run(['-m', 'anat_experiment.report', str(out / 'bag'), '--out',
                  str(tmp_path / 'report')], new_domain_id(), 120)
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / 'report' / 'report.json').read_text())
    for key, value in report.items():
        assert metrics[key] == value, key
    assert {'max_abs_joint_error_rad', 'rms_joint_error_rad', 'max_workspace_error_m',
            'max_abs_joint_error_true_rad', 'ticks'} <= set(report)
    text = (tmp_path / 'report' / 'report.md').read_text()
    for k, name in enumerate(metrics['joints']):
        assert f"| {name} | {metrics['max_abs_joint_error_rad'][k]:.4e}" in text
    assert f"max {metrics['max_workspace_error_m'] * 1e3:.4f} mm" in text
    for figure in FIGURES:
        assert f'({figure})' in text
        for folder in (tmp_path / 'report', out):  # anat_experiment drew them too
            png = (folder / figure).read_bytes()
            assert png.startswith(b'\x89PNG\r\n\x1a\n') and len(png) > 20_000, figure


def test_the_figures_plot_the_bags_data(recorded_run):
    """Each figure's series are the recorded data over the motion: extents match."""
    run_data = load_run(recorded_run['out'] / 'bag')
    metrics = recorded_run['metrics']
    records = run_data.records
    figures = draw_figures(run_data)
    begin, end = records.t_begin, records.t_end
    # Figure 7: the errors' extremes are the metrics' maxima, the bound is drawn.
    for k, ax in enumerate(figures['fig7_errors.png'].axes):
        error = ax.lines[0].get_ydata()
        assert np.max(np.abs(error)) == metrics['max_abs_joint_error_rad'][k]
        assert [line.get_ydata()[0] for line in ax.lines[1:]] == [0.075, -0.075]
        assert ax.lines[0].get_xdata()[0] == 0.0
        assert ax.lines[0].get_xdata()[-1] == pytest.approx((end - begin) * 1e-9)
    # Figure 6: desired and measured joint positions.
    window = [t for t in run_data.measured_q if begin <= t <= end]
    measured = np.array([run_data.measured_q[t] for t in sorted(window)])
    desired = np.array([records.desired_q.values[t] for t in records.desired_q.times
                        if begin <= t <= end])
    for k, ax in enumerate(figures['fig6_joints.png'].axes):
        np.testing.assert_array_equal(ax.lines[0].get_ydata(), desired[:, k])
        np.testing.assert_array_equal(ax.lines[1].get_ydata(), measured[:, k])
    # Figure 5: the rectangle in its own (tilted) plane, and x, y, z over time.
    plane, *over_time = figures['fig5_workspace.png'].axes
    tool = np.array([records.tool[t] for t in sorted(records.tool) if begin <= t <= end])
    desired = np.array([records.desired_x.values[t] for t in records.desired_x.times
                        if begin <= t <= end])
    center, axes = path_plane(desired)
    assert abs(float(np.cross(*axes) @ np.array([1.0, 0.0, -1.0]))) == pytest.approx(
        np.sqrt(2.0), abs=1e-6)  # the default plane: normal along x - z
    np.testing.assert_allclose(plane.lines[1].get_xydata(), (tool - center) @ axes.T)
    spans = np.ptp(plane.lines[0].get_xydata(), axis=0)
    assert spans == pytest.approx([0.16, 0.12], abs=1e-6)  # its shape kept: width x height
    assert np.ptp(tool[:, 1]) == pytest.approx(0.16, abs=2e-3)  # u is the base y axis
    for k, ax in enumerate(over_time):
        np.testing.assert_array_equal(ax.lines[1].get_ydata(), tool[:, k])


def test_a_replayed_reference_reproduces_the_runs_metrics(recorded_run, tmp_path):
    """anat_experiment --replay BAG: the loop driven by anat_play of the recorded reference.

    No trajectory, no IK: the bag's joint_reference (and workspace topics, for the
    metrics) on the new run's /clock. Lockstep answers each state with the reference at
    its stamp, so the tracking is the recorded run's, number for number.
    """
    out, metrics = recorded_run['out'], recorded_run['metrics']
    result, replayed = experiment(tmp_path / 'replay', new_domain_id(), '--mode', 'lockstep',
                                  '--replay', str(out / 'bag'), '--layout', 'processes',
                                  timeout=300.0)
    assert result.returncode == 0, result.stdout + result.stderr
    logs = {p.name for p in (tmp_path / 'replay' / 'logs').iterdir()}
    assert 'anat_play.log' in logs and 'anat_ik.log' not in logs
    assert 'anat_rectangle_trajectory.log' not in logs
    assert replayed['laps'] == metrics['laps'] and replayed['ticks'] == metrics['ticks']
    for key in ('max_abs_joint_error_rad', 'rms_joint_error_rad', 'max_workspace_error_m',
                'rms_workspace_error_m', 'max_abs_joint_error_true_rad',
                'max_workspace_error_true_m'):
        assert replayed[key] == pytest.approx(metrics[key], rel=1e-9, abs=1e-15), key


def test_replay_is_lockstep_only(tmp_path, recorded_run):
    """In real time a recorded reference's times have passed: refused with the reason."""
    result = run(['-m', 'anat_experiment.experiment_cli', '--out', str(tmp_path / 'rt'),
                  '--mode', 'realtime', '--replay', str(recorded_run['out'] / 'bag'),
                  '--domain-id', str(new_domain_id())], new_domain_id(), 60)
    assert result.returncode == 2 and '--replay runs in lockstep' in result.stderr


LISTENER = r"""
import json, sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('bag_test_listener')
got = []
node.create_subscription(JointState, '/robot/joint_states',
                         lambda m: got.append((time.monotonic(), m.position[0])), 100)
print('ready', flush=True)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.01)
print(json.dumps(got), flush=True)
"""


def test_anat_play_keeps_the_recorded_timing_in_real_time(tmp_path):
    """Messages recorded 100 ms apart come out 100 ms apart (and 50 ms at --rate 2)."""
    bag = tmp_path / 'bag'
    writer = BagWriter(bag)
    writer.add_topic('/robot/joint_states', 'sensor_msgs/msg/JointState',
                     [QosSpec(True, False, 10)])
    types = typestore()
    JointState = types.types['sensor_msgs/msg/JointState']
    Header = types.types['std_msgs/msg/Header']
    Time = types.types['builtin_interfaces/msg/Time']
    for k in range(10):
        msg = JointState(header=Header(stamp=Time(sec=0, nanosec=0), frame_id=''),
                         name=['joint1'], position=np.array([float(k)]),
                         velocity=np.zeros(0), effort=np.zeros(0))
        writer.write('/robot/joint_states', 5_000_000_000 + 100_000_000 * k,
                     bytes(types.serialize_cdr(msg, 'sensor_msgs/msg/JointState')))
    writer.close()
    for rate, spacing in ((1.0, 0.1), (2.0, 0.05)):
        domain = new_domain_id()
        listener = subprocess.Popen([sys.executable, '-c', LISTENER, '15'],
                                    env=ros_env(domain), stdout=subprocess.PIPE, text=True,
                                    start_new_session=True)
        try:
            assert listener.stdout.readline().strip() == 'ready'
            played = run(['-m', 'anat_experiment.play_cli', str(bag), '--rate', str(rate),
                          '--wait-for-subscribers', '1', '--delay', '0.5',
                          '--linger', '0.5'], domain, 60)
            assert played.returncode == 0, played.stderr
            got = json.loads(listener.stdout.readline())
        finally:
            stop(listener)
        assert [p for _, p in got] == [float(k) for k in range(10)]
        gaps = np.diff([t for t, _ in got])
        assert np.median(gaps) == pytest.approx(spacing, abs=0.01), gaps
        assert got[-1][0] - got[0][0] == pytest.approx(9 * spacing, abs=0.05)
