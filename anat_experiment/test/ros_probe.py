"""A separate ROS 2 process the integration tests use to look at a running graph.

    python ros_probe.py record SECONDS OUT.json   # first messages of every ANAT topic
    python ros_probe.py set NODE NAME JSON_VALUE  # a live parameter set; prints result
    python ros_probe.py graph SECONDS OUT.json    # topics and who publishes them
    python ros_probe.py inject SECONDS OUT.json   # bad joint_reference points; what the
                                                  # controller published and reported
    python ros_probe.py estop true|false          # call the controller's e-stop service
    python ros_probe.py lifecycle NODE TRANSITION # a lifecycle transition; the new state
    python ros_probe.py follow OUT.jsonl          # the plant's true state and the
                                                  # diagnostics, a line each, until stopped
    python ros_probe.py battery OUT.json          # every bad input of BATTERY in turn;
                                                  # the counters and efforts around each
    python ros_probe.py answer EFFORTS_JSON N     # answer each joint_states with EFFORTS
                                                  # (a stand-in controller); says when N
    python ros_probe.py default SECONDS OUT.json  # what users read, with the default
                                                  # profile only: the stamps received, and
                                                  # joint_states' endpoints' reliability
    python ros_probe.py late SECONDS OUT.json     # once /tf flows, robot_description and
                                                  # /tf_static as a late joiner gets them
    python ros_probe.py fjt PLAN.json OUT.json    # FollowJointTrajectory goals as PLAN
                                                  # says (cancel, preempt); their results

Every topic is subscribed with rclpy's default profile (reliable, volatile, depth 10),
as ``ros2 topic echo`` does, except workspace_path, which is latched: there the probe
asks for TRANSIENT_LOCAL, and the real-time best-effort topics (effort_command,
/clock): there it asks for BEST_EFFORT, as ``ros2 topic echo`` adapts to the publisher.
The environment (ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE) comes from the test.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import Parameter, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter as RclpyParameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from anat_ros_util.discovery import use_discovery_profile


def message_to_dict(msg: Any) -> Any:
    """A ROS message as plain JSON-ready data (nested messages, arrays as lists)."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return {name: message_to_dict(getattr(msg, name))
                for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ('ndarray', 'array'):
        return [message_to_dict(item) for item in msg]
    if isinstance(msg, bytes):
        return list(msg)
    if hasattr(msg, 'item'):
        return msg.item()
    return msg


TOPICS = {
    'workspace_reference': MultiDOFJointTrajectory,
    'workspace_path': Path,
    'joint_reference': JointTrajectory,
    'joint_states': JointState,
    'effort_command': JointState,
    'tool_position': PointStamped,
    'anat_controller/tracking_error': JointState,
    '/diagnostics': DiagnosticArray,
    '/clock': Clock,
}
KEEP = 200  # messages kept per topic
#: Best-effort topics in real time: a reliable reader would match nothing.
BEST_EFFORT = ('effort_command', '/clock')


def record(seconds: float, out: str) -> None:
    """Subscribe to every topic for ``seconds`` and write the messages as JSON."""
    node = Node('anat_test_probe')
    got: dict[str, list[Any]] = {name: [] for name in TOPICS}
    types: dict[str, str] = {}

    def keeper(name: str):
        def callback(msg: Any) -> None:  # keep up with the graph: convert at the end
            if len(got[name]) < KEEP or name == '/diagnostics':
                got[name].append(msg)
        return callback

    subscriptions = {}
    for name, msg_type in TOPICS.items():
        qos: Any = 10
        if name == 'workspace_path':
            qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        elif name in BEST_EFFORT:
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        subscriptions[name] = node.create_subscription(msg_type, name, keeper(name), qos)
    deadline = time.monotonic() + seconds
    look = 0.0
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        for name in [n for n, sub in subscriptions.items()
                     if len(got[n]) >= KEEP and n != '/diagnostics']:
            # Enough of a 1 kHz topic: its flow would only slow the probe down, and a
            # probe that falls behind loses the slower streams it is still reading.
            node.destroy_subscription(subscriptions.pop(name))
        if time.monotonic() > look:  # the graph may end before the window does
            look = time.monotonic() + 0.25
            for name, topic_types in node.get_topic_names_and_types():
                types[name] = topic_types[0]
    messages = {name: [message_to_dict(m) for m in kept] for name, kept in got.items()}
    with open(out, 'w', encoding='utf-8') as f:
        json.dump({'messages': messages, 'types': types}, f)
    node.destroy_node()


#: What a user is expected to read, each subscribed as most nodes do:
#: ``create_subscription(type, topic, callback, 10)`` (reliable, volatile, depth 10).
USER_TOPICS = {'joint_states': JointState, 'tool_position': PointStamped,
               'anat_controller/tracking_error': JointState, '/tf': TFMessage,
               'workspace_reference': MultiDOFJointTrajectory}


def default_qos(seconds: float, out: str) -> None:
    """Subscribe to USER_TOPICS with the default profile and count what arrives.

    effort_command is subscribed too, best effort as it is offered in real time.

    The stamps of every message received (a TFMessage's first transform's), until the
    graph's joint_states publisher is gone after some came (or ``seconds``); and the
    reliability of every publisher and subscription of joint_states, by node.
    """
    node = Node('anat_test_default_qos')
    stamps: dict[str, list[int]] = {name: [] for name in USER_TOPICS}

    def keeper(name: str):
        def callback(msg: Any) -> None:
            header = msg.transforms[0].header if name == '/tf' else msg.header
            stamps[name].append(header.stamp.sec * 1_000_000_000 + header.stamp.nanosec)
        return callback

    for name, msg_type in USER_TOPICS.items():
        node.create_subscription(msg_type, name, keeper(name), 10)
    # The drive's command stream, best effort (a listener the run's motion waits for).
    node.create_subscription(JointState, 'effort_command', lambda _: None,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    endpoints: dict[str, str] = {}
    deadline = time.monotonic() + seconds
    look = 0.0
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() > look:
            look = time.monotonic() + 0.25
            for info in [*node.get_publishers_info_by_topic('joint_states'),
                         *node.get_subscriptions_info_by_topic('joint_states')]:
                if info.node_name not in ('_NODE_NAME_UNKNOWN_', node.get_name()):
                    kind = 'publisher' if info.endpoint_type.name == 'PUBLISHER' else 'reader'
                    endpoints[f'{info.node_name} {kind}'] = info.qos_profile.reliability.name
            if stamps['joint_states'] and node.count_publishers('joint_states') == 0:
                break  # the graph is gone
    with open(out, 'w', encoding='utf-8') as f:
        json.dump({'stamps': stamps, 'endpoints': endpoints}, f)
    node.destroy_node()


def late_joiner(seconds: float, out: str) -> None:
    """Once a /tf message came, subscribe to robot_description and /tf_static, latched.

    A /tf message is sent after the description and the fixed joints, so subscribing
    then is joining late; both are read with the profile a late joiner needs (reliable,
    transient local), and written out as received.
    """
    node = Node('anat_test_late_joiner')
    tf: list[TFMessage] = []
    node.create_subscription(TFMessage, '/tf', tf.append, 10)
    deadline = time.monotonic() + seconds
    while not tf and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    description: list[String] = []
    static: list[TFMessage] = []
    node.create_subscription(String, 'robot_description', description.append, latched)
    node.create_subscription(TFMessage, '/tf_static', static.append, latched)
    while not (description and static) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    with open(out, 'w', encoding='utf-8') as f:
        json.dump({'tf_before': len(tf), 'robot_description': [d.data for d in description],
                   'tf_static': [message_to_dict(m) for m in static]}, f)
    node.destroy_node()


def _trajectory_goal(spec: dict[str, Any]) -> Any:
    """A FollowJointTrajectory goal from its JSON: names, points, tolerances, stamp."""
    from builtin_interfaces.msg import Duration
    from control_msgs.action import FollowJointTrajectory
    from control_msgs.msg import JointTolerance
    from trajectory_msgs.msg import JointTrajectoryPoint

    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = spec['joint_names']
    stamp = int(spec.get('stamp_ns', 0))
    goal.trajectory.header.stamp.sec, goal.trajectory.header.stamp.nanosec = divmod(
        stamp, 1_000_000_000)
    for point in spec['points']:
        sec, nanosec = divmod(int(round(point['t'] * 1e9)), 1_000_000_000)
        goal.trajectory.points.append(JointTrajectoryPoint(
            positions=point['positions'], velocities=point.get('velocities', []),
            accelerations=point.get('accelerations', []),
            time_from_start=Duration(sec=sec, nanosec=nanosec)))
    goal.goal_tolerance = [JointTolerance(name=t[0], position=t[1], velocity=t[2])
                           for t in spec.get('goal_tolerance', [])]
    goal.path_tolerance = [JointTolerance(name=t[0], position=t[1], velocity=t[2])
                           for t in spec.get('path_tolerance', [])]
    sec, nanosec = divmod(int(round(spec.get('goal_time_tolerance', 0.0) * 1e9)),
                          1_000_000_000)
    goal.goal_time_tolerance = Duration(sec=sec, nanosec=nanosec)
    return goal


def follow_joint_trajectory(plan_json: str, out: str) -> None:
    """Send the goals of PLAN (a JSON file) to anat_controller/follow_joint_trajectory.

    PLAN: {"goals": [GOAL, ...], "timeout": s, "linger": s}; each GOAL as
    :func:`_trajectory_goal` reads it, plus "after_end": sent once the goals before it
    ended, "after": seconds after the previous goal was accepted, "when_reference": once
    a joint_reference message came, "cancel_after": seconds after its acceptance, and
    "topic": published on anat_controller/joint_trajectory instead. Goals go once
    joint_states flows. The output: per goal, whether it was accepted, its final status
    and result, the feedback it got (count, first and last stamps, the last error), and
    the wall-clock times [monotonic s] of its acceptance, cancel and result; and every
    joint_states received (stamp [ns], arrival [monotonic s], positions, efforts), until
    "linger" s after the last result.
    """
    from action_msgs.msg import GoalStatus
    from control_msgs.action import FollowJointTrajectory
    from rclpy.action import ActionClient

    plan = json.loads(open(plan_json, encoding='utf-8').read())
    node = Node('anat_test_fjt_client')
    client = ActionClient(node, FollowJointTrajectory, 'anat_controller/follow_joint_trajectory')
    deadline = time.monotonic() + float(plan.get('timeout', 60.0))
    while not client.wait_for_server(timeout_sec=0.1):
        if time.monotonic() > deadline:
            raise SystemExit('no FollowJointTrajectory server')
    states: list[tuple[int, float, list[float], list[float]]] = []

    def on_state(msg: JointState) -> None:
        states.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                       time.monotonic(), list(msg.position), list(msg.effort)))
    node.create_subscription(JointState, 'joint_states', on_state, 10)
    references: list[JointTrajectory] = []
    node.create_subscription(JointTrajectory, 'joint_reference', references.append,
                             QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    topic_pub = node.create_publisher(JointTrajectory, 'anat_controller/joint_trajectory', 10)
    # A listener of the loop's command and of the workspace stream too, so that a run
    # can wait for this client (anat_experiment --wait-for-listeners).
    node.create_subscription(JointState, 'effort_command', lambda _: None,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(MultiDOFJointTrajectory, 'workspace_reference', lambda _: None, 10)
    while not states:  # the controller has a state to start from once the plant runs
        if time.monotonic() > deadline:
            raise SystemExit('no joint_states')
        rclpy.spin_once(node, timeout_sec=0.05)
    print('server', flush=True)
    status_names = {v: k for k, v in vars(GoalStatus).items() if k.startswith('STATUS_')}
    report: list[dict[str, Any]] = []
    pending: list[tuple[dict[str, Any], Any, Any]] = []  # (entry, handle, result future)

    def service() -> None:
        """Spin once; send the cancels that are due; note the results that came."""
        rclpy.spin_once(node, timeout_sec=0.005)
        for item in list(pending):
            entry, handle, result = item
            if 't_cancel' not in entry and time.monotonic() >= entry['cancel_at']:
                entry['t_cancel'] = time.monotonic()
                handle.cancel_goal_async()
            if result.done():
                answer = result.result()
                entry.update(t_result=time.monotonic(),
                             status=status_names.get(answer.status, str(answer.status)),
                             error_code=answer.result.error_code,
                             error_string=answer.result.error_string)
                pending.remove(item)

    last_accepted = time.monotonic()
    for spec in plan['goals']:
        entry: dict[str, Any] = {'feedback': 0, 'first_feedback': None, 'last_feedback': None,
                                 'last_error': None}

        def on_feedback(msg: Any, entry: dict[str, Any] = entry) -> None:
            fb = msg.feedback
            entry['feedback'] += 1
            entry['first_feedback'] = entry['first_feedback'] or time.monotonic()
            entry['last_feedback'] = time.monotonic()
            entry['last_stamp_ns'] = fb.header.stamp.sec * 1_000_000_000 + fb.header.stamp.nanosec
            entry['last_error'] = list(fb.error.positions)
            entry['joint_names'] = list(fb.joint_names)

        while pending and spec.get('after_end') and time.monotonic() < deadline:
            service()
        while time.monotonic() < last_accepted + float(spec.get('after', 0.0)):
            service()
        while spec.get('when_reference') and not references and time.monotonic() < deadline:
            service()
        entry['t_sent'] = time.monotonic()
        if spec.get('topic'):  # ~/joint_trajectory: no goal, no result
            topic_pub.publish(_trajectory_goal(spec).trajectory)
            entry['accepted'] = False
            report.append(entry)
            continue
        future = client.send_goal_async(_trajectory_goal(spec), feedback_callback=on_feedback)
        while not future.done() and time.monotonic() < deadline:
            service()
        handle = future.result()
        entry['accepted'] = bool(handle is not None and handle.accepted)
        entry['t_accepted'] = last_accepted = time.monotonic()
        entry['cancel_at'] = (entry['t_accepted'] + float(spec['cancel_after'])
                              if spec.get('cancel_after') is not None else float('inf'))
        report.append(entry)
        if entry['accepted']:
            pending.append((entry, handle, handle.get_result_async()))
    while pending and time.monotonic() < deadline:
        service()
    linger = time.monotonic() + float(plan.get('linger', 0.0))  # the states after the end
    while time.monotonic() < linger:
        rclpy.spin_once(node, timeout_sec=0.01)
    with open(out, 'w', encoding='utf-8') as f:
        json.dump({'goals': report, 'states': states}, f)
    client.destroy()
    node.destroy_node()


def set_parameter(node_name: str, name: str, value_json: str) -> None:
    """Call NODE/set_parameters once and print the result as JSON."""
    node = Node('anat_test_param_client')
    client = node.create_client(SetParameters, f'{node_name}/set_parameters')
    if not client.wait_for_service(timeout_sec=20.0):
        print(json.dumps({'error': 'no set_parameters service'}))
        return
    value = RclpyParameter(name, value=json.loads(value_json)).to_parameter_msg().value
    request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
        type=value.type, double_value=value.double_value,
        double_array_value=value.double_array_value, integer_value=value.integer_value,
        string_value=value.string_value))])
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
    result = future.result()
    out = [{'successful': r.successful, 'reason': r.reason} for r in result.results] \
        if result is not None else [{'error': 'no answer'}]
    print(json.dumps(out))
    node.destroy_node()


def graph(seconds: float, out: str) -> None:
    """Write the topics and, per topic, the namespaces of the nodes that publish it."""
    node = Node('anat_test_graph')
    deadline = time.monotonic() + seconds
    result: dict[str, set[str]] = {}
    while time.monotonic() < deadline:  # looked at all along: a graph may end early
        rclpy.spin_once(node, timeout_sec=0.25)
        for name, _ in node.get_topic_names_and_types():
            result.setdefault(name, set()).update(
                f'{i.node_namespace}|{i.node_name}'
                for i in node.get_publishers_info_by_topic(name)
                if i.node_name != '_NODE_NAME_UNKNOWN_')  # not discovered in full yet
    with open(out, 'w', encoding='utf-8') as f:
        json.dump({name: sorted(found) for name, found in result.items()}, f)
    node.destroy_node()


def inject(seconds: float, out: str) -> None:
    """Publish joint_reference messages with one bad point of each kind, for ``seconds``.

    Writes the controller's last diagnostics values and every effort it commanded.
    """
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectoryPoint

    node = Node('anat_test_injector')
    names = ['joint1', 'joint2', 'joint3', 'joint4', 'joint5']
    publisher = node.create_publisher(  # as the IK's: the controller asks for it
        JointTrajectory, 'joint_reference',
        QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    efforts: list[list[float]] = []
    values: dict[str, str] = {}
    node.create_subscription(JointState, 'effort_command',
                             lambda m: efforts.append(list(m.effort)),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if 'anat_controller' in status.name:
                values.update({kv.key: kv.value for kv in status.values})

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    bad = [  # (time_from_start [s], positions, velocities)
        (0.1, [5.0, 0.0, 0.0, 0.0, 0.0], []),  # 5 m on a 0.5 m stroke
        (-0.1, [0.25, 0.0, 0.0, 0.0, 0.0], []),  # before the message's stamp
        (0.1, [0.25, 0.0, 0.0, 0.0], []),  # one position short
        (0.1, [0.25, 0.0, 0.0, 0.0, 0.0], [0.0, 50.0, 0.0, 0.0, 0.0]),  # 50 rad/s
    ]
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        msg = JointTrajectory(joint_names=names)
        msg.header.stamp = node.get_clock().now().to_msg()
        for t, q, v in bad:
            sec = int(t // 1)
            msg.points.append(JointTrajectoryPoint(
                positions=q, velocities=v,
                time_from_start=Duration(sec=sec, nanosec=int(round((t - sec) * 1e9)))))
        publisher.publish(msg)
        rclpy.spin_once(node, timeout_sec=0.2)
    with open(out, 'w', encoding='utf-8') as f:
        json.dump({'diagnostics': values, 'efforts': efforts}, f)
    node.destroy_node()


def estop(on: bool) -> None:
    """Call anat_controller/emergency_stop (SetBool) once; print the answer as JSON."""
    from std_srvs.srv import SetBool

    node = Node('anat_test_estop')
    client = node.create_client(SetBool, 'anat_controller/emergency_stop')
    if not client.wait_for_service(timeout_sec=20.0):
        print(json.dumps({'error': 'no emergency_stop service'}))
        return
    future = client.call_async(SetBool.Request(data=on))
    rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
    result = future.result()
    print(json.dumps({'success': result.success, 'message': result.message, 't':
                      time.monotonic()} if result is not None else {'error': 'no answer'}))
    node.destroy_node()


def lifecycle(node_name: str, transition: str) -> None:
    """Ask ``node_name``'s lifecycle for ``transition`` (e.g. 'configure'); print the answer.

    As ``ros2 lifecycle set NODE TRANSITION``: ChangeState on ``NODE/change_state``, then
    GetState; JSON with the success and the state's label.
    """
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    ids = {'configure': Transition.TRANSITION_CONFIGURE,
           'cleanup': Transition.TRANSITION_CLEANUP,
           'activate': Transition.TRANSITION_ACTIVATE,
           'deactivate': Transition.TRANSITION_DEACTIVATE}
    node = Node('anat_test_lifecycle')
    change = node.create_client(ChangeState, f'{node_name}/change_state')
    get = node.create_client(GetState, f'{node_name}/get_state')
    if not (change.wait_for_service(timeout_sec=20.0) and get.wait_for_service(timeout_sec=20.0)):
        print(json.dumps({'error': 'no lifecycle services'}))
        return
    future = change.call_async(ChangeState.Request(transition=Transition(id=ids[transition])))
    rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
    changed = future.result()
    future = get.call_async(GetState.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
    state = future.result()
    print(json.dumps({'success': None if changed is None else bool(changed.success),
                      'state': None if state is None else state.current_state.label,
                      't': time.monotonic()}))
    node.destroy_node()


def estop_topic() -> None:
    """Publish emergency_stop true until the controller says it is latched.

    Default QoS, as ``ros2 topic pub``; prints what emergency_stop_active said.
    """
    from std_msgs.msg import Bool

    node = Node('anat_test_estop_topic')
    publisher = node.create_publisher(Bool, 'emergency_stop', 10)
    seen: list[bool] = []
    node.create_subscription(Bool, 'anat_controller/emergency_stop_active',
                             lambda m: seen.append(bool(m.data)),
                             QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and not (seen and seen[-1]):
        publisher.publish(Bool(data=True))
        rclpy.spin_once(node, timeout_sec=0.2)
    print(json.dumps({'seen': seen}))
    node.destroy_node()


def follow(out: str, state_topic: str = 'anat_mock_plant/true_joint_states') -> None:
    """Write each state, command and diagnostics status as a JSON line, flushed.

    The states are ``state_topic``'s: by default the mock plant's true state.

    Every line carries ``t``, when this probe's callback ran, ``rx``, when its
    middleware received the message, and ``src``, when the sender's middleware wrote
    it, all on CLOCK_MONOTONIC, which every process of the machine shares, so a test can
    line the samples up with what it did and when. ``src`` is an observer's figure for a
    test on one host (when a node published), never a node's freshness judgement.
    """
    node = Node('anat_test_follower')
    with open(out, 'w', encoding='utf-8') as f:
        def times(info: dict[str, Any]) -> dict[str, float]:
            """t, rx and src of a message (see above) on CLOCK_MONOTONIC.

            A stall of this probe's executor (they come right after a peer dies) moves
            neither rx nor src; a stall of its middleware's receive thread moves rx, not
            src.
            """
            offset = time.monotonic() - time.time()
            return {'t': time.monotonic(), 'rx': info['received_timestamp'] * 1e-9 + offset,
                    'src': info['source_timestamp'] * 1e-9 + offset}

        def on_state(msg: JointState, info: dict[str, Any]) -> None:
            f.write(json.dumps({**times(info),
                                's': msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                                'q': list(msg.position), 'v': list(msg.velocity),
                                'e': list(msg.effort)}) + '\n')
            f.flush()

        def on_diagnostics(msg: DiagnosticArray, info: dict[str, Any]) -> None:
            for status in msg.status:
                f.write(json.dumps({**times(info),
                                    'name': status.name,
                                    'level': int.from_bytes(status.level, 'little')
                                    if isinstance(status.level, bytes) else int(status.level),
                                    'message': status.message,
                                    'values': {v.key: v.value for v in status.values}})
                        + '\n')
            f.flush()

        def on_command(msg: JointState, info: dict[str, Any]) -> None:
            f.write(json.dumps({**times(info),
                                's': msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                                'c': list(msg.effort)}) + '\n')
            f.flush()

        node.create_subscription(JointState, state_topic, on_state, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))  # matches either
        node.create_subscription(JointState, 'effort_command', on_command, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 100)
        f.write(json.dumps({'ready': time.monotonic(), 'rx': time.monotonic()}) + '\n')
        f.flush()
        try:
            rclpy.spin(node)
        except KeyboardInterrupt:
            pass


def _names() -> list[str]:
    return ['joint1', 'joint2', 'joint3', 'joint4', 'joint5']


def _state(now_ns: int, names: list[str] | None = None, q: list[float] | None = None,
           v: list[float] | None = None, e: list[float] | None = None,
           stamp_offset_s: float = 0.0, zero_stamp: bool = False) -> JointState:
    """A JointState (joint_states or effort_command) with the given fields."""
    msg = JointState(name=_names() if names is None else names)
    msg.header.frame_id = 'anat_test_battery'  # told apart from the controller's commands
    t_ns = 0 if zero_stamp else now_ns + int(stamp_offset_s * 1e9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(max(t_ns, 0), 1_000_000_000)
    msg.position = [0.25, 0.3, -0.3, -0.3, -0.3] if q is None else q
    msg.velocity = [0.0] * 5 if v is None else v
    msg.effort = [] if e is None else e
    return msg


def _reference(now_ns: int, names: list[str] | None = None, q: list[float] | None = None,
               v: list[float] | None = None, a: list[float] | None = None,
               t: float = 0.2) -> JointTrajectory:
    """A joint_reference message with one point ``t`` s after its stamp."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectoryPoint

    msg = JointTrajectory(joint_names=_names() if names is None else names)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
    sec = int(t // 1)
    msg.points.append(JointTrajectoryPoint(
        positions=[0.25, 0.3, -0.3, -0.3, -0.3] if q is None else q,
        velocities=[] if v is None else v, accelerations=[] if a is None else a,
        time_from_start=Duration(sec=sec, nanosec=int(round((t - sec) * 1e9)))))
    return msg


def _workspace(now_ns: int, x: tuple[float, float, float], velocity: bool = True
               ) -> MultiDOFJointTrajectory:
    """A workspace_reference message with one point (NaN allowed), 0.2 s ahead."""
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Transform, Twist, Vector3
    from trajectory_msgs.msg import MultiDOFJointTrajectoryPoint

    msg = MultiDOFJointTrajectory(joint_names=['tool'])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
    msg.points.append(MultiDOFJointTrajectoryPoint(
        transforms=[Transform(translation=Vector3(x=x[0], y=x[1], z=x[2]))],
        velocities=[Twist()] if velocity else [], accelerations=[Twist()],
        time_from_start=Duration(sec=0, nanosec=200_000_000)))
    return msg


NAN, INF = float('nan'), float('inf')
TWICE = ['joint1', 'joint1', 'joint3', 'joint4', 'joint5']
UNKNOWN = ['joint1', 'joint2', 'joint3', 'joint4', 'jointX']
MISSING = ['joint1', 'joint2', 'joint3', 'joint4']
#: (case, topic, node whose counter must grow, counter, message factory of now [ns]).
BATTERY: list[tuple[str, str, str, str, Any]] = [
    ('state_nan_position', 'joint_states', 'anat_controller', 'refused_non_finite',
     lambda n: _state(n, q=[NAN, 0.3, -0.3, -0.3, -0.3])),
    ('state_inf_velocity', 'joint_states', 'anat_controller', 'refused_non_finite',
     lambda n: _state(n, v=[0.0, INF, 0.0, 0.0, 0.0])),
    ('state_name_twice', 'joint_states', 'anat_controller', 'refused_names',
     lambda n: _state(n, names=TWICE)),
    ('state_unknown_name', 'joint_states', 'anat_controller', 'refused_names',
     lambda n: _state(n, names=UNKNOWN)),
    ('state_missing_joint', 'joint_states', 'anat_controller', 'refused_names',
     lambda n: _state(n, names=MISSING, q=[0.25, 0.3, -0.3, -0.3], v=[0.0] * 4)),
    ('state_short_position', 'joint_states', 'anat_controller', 'refused_length',
     lambda n: _state(n, q=[0.25, 0.3, -0.3, -0.3])),
    ('state_long_velocity', 'joint_states', 'anat_controller', 'refused_length',
     lambda n: _state(n, v=[0.0] * 6)),
    ('state_no_velocity', 'joint_states', 'anat_controller', 'refused_length',
     lambda n: _state(n, v=[])),
    ('state_stamp_future', 'joint_states', 'anat_controller', 'refused_stamps',
     lambda n: _state(n, stamp_offset_s=1000.0)),
    ('state_stamp_past', 'joint_states', 'anat_controller', 'refused_stamps',
     lambda n: _state(n, stamp_offset_s=-100.0)),
    ('state_stamp_zero', 'joint_states', 'anat_controller', 'refused_stamps',
     lambda n: _state(n, zero_stamp=True)),
    ('reference_beyond_stroke', 'joint_reference', 'anat_controller',
     'refused_position_limit', lambda n: _reference(n, q=[5.0, 0.0, 0.0, 0.0, 0.0])),
    ('reference_beyond_joint2_limit', 'joint_reference', 'anat_controller',
     'refused_position_limit', lambda n: _reference(n, q=[0.25, 3.5, 0.0, 0.0, 0.0])),
    ('reference_negative_time', 'joint_reference', 'anat_controller',
     'refused_negative_time', lambda n: _reference(n, t=-0.1)),
    ('reference_short_positions', 'joint_reference', 'anat_controller', 'refused_length',
     lambda n: _reference(n, q=[0.25, 0.0, 0.0, 0.0])),
    ('reference_long_velocities', 'joint_reference', 'anat_controller', 'refused_length',
     lambda n: _reference(n, v=[0.0] * 6)),
    ('reference_too_fast', 'joint_reference', 'anat_controller', 'refused_velocity_limit',
     lambda n: _reference(n, v=[0.0, 50.0, 0.0, 0.0, 0.0])),
    ('reference_nan_position', 'joint_reference', 'anat_controller', 'refused_non_finite',
     lambda n: _reference(n, q=[0.25, NAN, 0.0, 0.0, 0.0])),
    ('reference_inf_acceleration', 'joint_reference', 'anat_controller',
     'refused_non_finite', lambda n: _reference(n, a=[0.0, 0.0, INF, 0.0, 0.0])),
    ('reference_name_twice', 'joint_reference', 'anat_controller', 'refused_names',
     lambda n: _reference(n, names=TWICE)),
    ('reference_unknown_name', 'joint_reference', 'anat_controller', 'refused_names',
     lambda n: _reference(n, names=UNKNOWN)),
    ('reference_missing_joint', 'joint_reference', 'anat_controller', 'refused_names',
     lambda n: _reference(n, names=MISSING, q=[0.25, 0.0, 0.0, 0.0])),
    ('command_nan', 'effort_command', 'anat_mock_plant', 'refused_non_finite',
     lambda n: _state(n, e=[NAN, 0.0, 0.0, 0.0, 0.0])),
    ('command_inf', 'effort_command', 'anat_mock_plant', 'refused_non_finite',
     lambda n: _state(n, e=[63.0, -INF, 0.0, 0.0, 0.0])),
    ('command_name_twice', 'effort_command', 'anat_mock_plant', 'refused_names',
     lambda n: _state(n, names=TWICE, e=[63.0, 0.0, 0.0, 0.0, 0.0])),
    ('command_unknown_name', 'effort_command', 'anat_mock_plant', 'refused_names',
     lambda n: _state(n, names=UNKNOWN, e=[63.0, 0.0, 0.0, 0.0, 0.0])),
    ('command_missing_joint', 'effort_command', 'anat_mock_plant', 'refused_names',
     lambda n: _state(n, names=MISSING, e=[63.0, 0.0, 0.0, 0.0])),
    ('command_short_effort', 'effort_command', 'anat_mock_plant', 'refused_length',
     lambda n: _state(n, e=[63.0, 0.0, 0.0, 0.0])),
    ('command_no_effort', 'effort_command', 'anat_mock_plant', 'refused_length',
     lambda n: _state(n, e=[])),
    ('command_stamp_future', 'effort_command', 'anat_mock_plant', 'refused_stamps',
     lambda n: _state(n, e=[0.0] * 5, stamp_offset_s=100.0)),
    ('command_stamp_past', 'effort_command', 'anat_mock_plant', 'refused_stamps',
     lambda n: _state(n, e=[0.0] * 5, stamp_offset_s=-100.0)),
    ('command_stamp_zero', 'effort_command', 'anat_mock_plant', 'refused_stamps',
     lambda n: _state(n, e=[0.0] * 5, zero_stamp=True)),
    ('workspace_nan_point', 'workspace_reference', 'anat_ik', 'refused_points',
     lambda n: _workspace(n, (NAN, 0.0, 0.25))),
    ('workspace_point_without_velocity', 'workspace_reference', 'anat_ik',
     'refused_points', lambda n: _workspace(n, (0.4, 0.0, 0.25), velocity=False)),
]


#: Bad messages per case of BATTERY, published back to back.
BURST = 5


def battery(out: str) -> None:
    """Publish each bad input of BATTERY in turn (BURST messages each).

    For each case, writes the target node's counter in its last report before and in
    its report after that counts the whole burst (a node reports a refusal at once and
    a burst within SOON_NS), that report's level and message,
    every report of that node until one names the refusal (a transient ERROR may come
    first), and the efforts commanded and applied meanwhile, until the controller's
    first command after the bad input; at the end, whether every node
    reported again after the last case. The loop's publishers use the default profile,
    as ``ros2 topic pub`` does (its best-effort subscriptions hear a reliable
    publisher); the references' are transient-local, as the nodes' are.
    """
    node = Node('anat_test_battery')
    reports: dict[str, tuple[float, dict[str, str], int, str]] = {}
    commanded: list[list[float]] = []
    applied: list[list[float]] = []

    messages: list[tuple[float, str, int, str]] = []  # (arrival, node, level, message)

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            level = (int.from_bytes(status.level, 'little')
                     if isinstance(status.level, bytes) else int(status.level))
            key = status.name.rsplit('/', 1)[-1]
            reports[key] = (time.monotonic(), {kv.key: kv.value for kv in status.values},
                            level, status.message)
            messages.append((time.monotonic(), key, level, status.message))

    velocities: list[list[float]] = []

    def on_true(msg: JointState) -> None:
        applied.append(list(msg.effort))
        velocities.append(list(msg.velocity))

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 100)
    def on_command(msg: JointState) -> None:
        if msg.header.frame_id != 'anat_test_battery':  # the controller's, not ours
            commanded.append(list(msg.effort))

    node.create_subscription(JointState, 'effort_command', on_command,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(JointState, 'anat_mock_plant/true_joint_states', on_true, 100)
    errors: list[list[float]] = []
    node.create_subscription(JointState, 'anat_controller/tracking_error',
                             lambda m: errors.append(list(m.position)), 100)
    latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publishers = {
        'joint_states': node.create_publisher(JointState, 'joint_states', 10),
        'effort_command': node.create_publisher(JointState, 'effort_command', 10),
        # The references are subscribed latched (a late joiner gets the plan ahead):
        # their publishers must be transient-local to be heard, as the nodes' are.
        'joint_reference': node.create_publisher(JointTrajectory, 'joint_reference', latched),
        'workspace_reference': node.create_publisher(MultiDOFJointTrajectory,
                                                     'workspace_reference', latched),
    }

    def spin_until(condition: Any, timeout: float) -> bool:
        """Spin until ``condition()`` holds (True) or ``timeout`` [s] passed (False)."""
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                return False
            rclpy.spin_once(node, timeout_sec=0.02)
        return True

    def report_after(target: str, since: float, timeout: float = 5.0) -> Any:
        spin_until(lambda: target in reports and reports[target][0] > since, timeout)
        got = reports.get(target)
        return got if got is not None and got[0] > since else None

    targets = {target for _, _, target, _, _ in BATTERY}
    # Discovery: every publisher of ours matched, a report of every node heard, and the
    # loop's streams too (the plant sends its true state only to a listener it knows).
    spin_until(lambda: all(p.get_subscription_count() > 0 for p in publishers.values())
               and targets <= set(reports) and bool(applied and commanded and errors), 60.0)
    errors.clear()
    results = []
    for case, topic, target, counter, make in BATTERY:
        before = report_after(target, 0.0)
        counted = int((before[1].get(counter) if before is not None else None) or 0)
        c0, a0 = len(commanded), len(applied)
        for _ in range(BURST):
            publishers[topic].publish(make(node.get_clock().now().nanoseconds))
            rclpy.spin_once(node, timeout_sec=0.0)
        sent = time.monotonic()
        c_sent, a_sent = len(commanded), len(applied)
        # The target reports the first refusal at once and the whole burst within its
        # SOON_NS: the first report after the burst that counts all of it (else, after
        # the timeout, the newest: the test finds what it lacks).
        spin_until(lambda since=sent, who=target, key=counter, n=counted:
                   who in reports and reports[who][0] > since
                   and int(reports[who][1].get(key) or 0) >= n + BURST, 5.0)
        after = report_after(target, sent)
        # A report of the target naming the refusal (a transient ERROR may come first),
        # and a command of the controller's and a state of the drive's after the bad
        # input: the good inputs kept flowing.
        spin_until(lambda since=sent, who=target, seen=c_sent, states=a_sent: any(
            key == who and t > since and level >= 1 and 'refused' in text
            for t, key, level, text in messages) and len(commanded) > seen
            and len(applied) > states, 10.0)
        said = [(level, text) for t, key, level, text in messages
                if key == target and t > sent]
        results.append({
            'reports': said,
            'case': case, 'target': target, 'counter': counter,
            'before': None if before is None else before[1].get(counter),
            'after': None if after is None else after[1].get(counter),
            'level': None if after is None else after[2],
            'message': None if after is None else after[3],
            'commanded': commanded[c0:], 'applied': applied[a0:],
        })
    done = time.monotonic()
    # Every node reports again after the last case: alive.
    spin_until(lambda: all(k in reports and reports[k][0] > done for k in targets), 10.0)
    with open(out, 'w', encoding='utf-8') as f:
        json.dump({'cases': results, 'velocities': velocities, 'errors': errors,
                   'last': {k: {'after_cases': v[0] > done, 'level': v[2],
                                'message': v[3]} for k, v in reports.items()}}, f)
    node.destroy_node()


def answer(efforts_json: str, after: int) -> None:
    """Answer each joint_states with ``efforts`` on effort_command, stamped with its stamp.

    A stand-in controller for a lockstep bridge (which takes a command for the newest
    state's stamp only). Prints ``answering`` once it has answered ``after`` states.
    """
    node = Node('anat_test_answer')
    efforts = [float(e) for e in json.loads(efforts_json)]
    publisher = node.create_publisher(JointState, 'effort_command', 10)
    answered = [0]

    def on_state(msg: JointState) -> None:
        publisher.publish(JointState(header=msg.header, name=_names(), effort=efforts))
        answered[0] += 1
        if answered[0] == after:
            print('answering', flush=True)

    node.create_subscription(JointState, 'joint_states', on_state, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))  # matches either
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass


def main() -> None:
    """Dispatch on the first argument."""
    use_discovery_profile()
    rclpy.init(args=[])
    try:
        command = sys.argv[1]
        if command == 'record':
            record(float(sys.argv[2]), sys.argv[3])
        elif command == 'set':
            set_parameter(sys.argv[2], sys.argv[3], sys.argv[4])
        elif command == 'graph':
            graph(float(sys.argv[2]), sys.argv[3])
        elif command == 'inject':
            inject(float(sys.argv[2]), sys.argv[3])
        elif command == 'estop':
            estop(sys.argv[2] == 'true')
        elif command == 'estop_topic':
            estop_topic()
        elif command == 'lifecycle':
            lifecycle(sys.argv[2], sys.argv[3])
        elif command == 'follow':
            follow(*sys.argv[2:4])
        elif command == 'battery':
            battery(sys.argv[2])
        elif command == 'answer':
            answer(sys.argv[2], int(sys.argv[3]))
        elif command == 'default':
            default_qos(float(sys.argv[2]), sys.argv[3])
        elif command == 'late':
            late_joiner(float(sys.argv[2]), sys.argv[3])
        elif command == 'fjt':
            follow_joint_trajectory(sys.argv[2], sys.argv[3])
        else:
            raise SystemExit(f'unknown command {command!r}')
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
