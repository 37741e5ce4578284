"""``anat_record``: record the robot's topics into a rosbag2 bag (MCAP or sqlite3).

What ``ros2 bag record`` does, for a machine without it: a node (``anat_record``) that
subscribes with ``raw=True`` to the chosen topics, each with the QoS its publishers
offer (best effort if one of them is, transient-local if all are, so a latched topic is
read latched), picks up topics that appear later, and writes the CDR bytes unchanged
with rosbags (:mod:`anat_experiment.bag`). The receive time is the system clock, or with
``--use-sim-time`` (lockstep) the newest /clock received, as ``ros2 bag record
--use-sim-time`` stamps them. The /clock messages are read from their CDR bytes, as
they are recorded; the node's own clock (its TimeSource, a Python callback per /clock
message) is not used. SIGINT or SIGTERM stop it: what has arrived is written, then the bag
is closed with its ``metadata.yaml``. An unwritable folder or a full disk ends it with a
message and exit code 2 (nothing written) or 1 (the bag closed with what it got).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_endpoint_info import TopicEndpointInfo

from anat_experiment.bag import STORAGES, BagError, BagWriter, QosSpec, message_class, run_bag_tool
from anat_ros_util.discovery import use_discovery_profile
from anat_ros_util.executors import DEFAULT_EXECUTOR, EXECUTORS, make_executor, spin_for
from anat_ros_util.qos import keep_last_qos
from anat_ros_util.stamps import cdr_time_ns

#: Each subscription's queue: a whole burst of a latched history (the per-tick records
#: keep 10000) or a few seconds of a 1 kHz stream while the writer is busy.
QUEUE_DEPTH = 20000
#: Topics outside the robot's namespace that a run's bag holds (tf's topics are global,
#: as tf2_ros names them; a robot in a namespace has its frame_prefix).
GLOBAL_TOPICS = ('/diagnostics', '/clock', '/tf', '/tf_static')
#: How often the graph is looked at for new topics [s].
DISCOVERY_PERIOD = 0.25
#: On SIGINT: keep writing until nothing arrived for this long [s] (at most DRAIN_MAX).
DRAIN_QUIET = 0.3
DRAIN_MAX = 5.0


#: The topic whose messages give the receive times with --use-sim-time.
CLOCK_TOPIC = '/clock'


def in_selection(topic: str, namespace: str, topics: Sequence[str],
                 exclude: Sequence[str] = ()) -> bool:
    """Whether ``topic`` is recorded: one of ``topics`` if given, else the namespace's.

    The default is every topic under ``namespace`` ('' or '/': every topic) and the
    global ones (/diagnostics, /clock, /tf, /tf_static); ``exclude`` names topics left
    out either way.
    """
    if topic in exclude:
        return False
    if topics:
        return topic in topics
    ns = '/' + namespace.strip('/')
    return ns == '/' or topic.startswith(ns + '/') or topic in GLOBAL_TOPICS


def offered(infos: Sequence[TopicEndpointInfo]) -> list[QosSpec]:
    """The publishers' QoS profiles as plain values."""
    out = []
    for info in infos:
        qos = info.qos_profile
        out.append(QosSpec(reliable=qos.reliability == ReliabilityPolicy.RELIABLE,
                           transient_local=qos.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                           depth=int(qos.depth) if qos.history == HistoryPolicy.KEEP_LAST
                           else 0))  # unknown: discovery does not carry it
    return out


def matching_qos(specs: Sequence[QosSpec]) -> QoSProfile:
    """A subscription that matches every publisher: rosbag2's rule.

    Best effort if any publisher is (a reliable reader does not match a best-effort
    writer), transient-local only if all are (so their history is received), a deep
    keep-last queue.
    """
    return keep_last_qos(QUEUE_DEPTH, reliable=all(s.reliable for s in specs),
                         latched=bool(specs) and all(s.transient_local for s in specs))


class BagRecorder(Node):
    """Subscribes to the selected topics as they appear and writes them to ``bag``."""

    def __init__(self, bag: BagWriter, namespace: str = '', topics: Sequence[str] = (),
                 use_sim_time: bool = False, exclude: Sequence[str] = ()) -> None:
        """Record ``topics`` (default: the namespace's and the global ones) into ``bag``."""
        super().__init__('anat_record')
        self.bag = bag
        self.use_sim_time = use_sim_time
        self.sim_ns = 0  # [ns] the newest /clock, with use_sim_time (0 before the first)
        self.namespace = namespace
        self.topics = tuple(topics)
        self.exclude = tuple(exclude)
        self.subscribed: dict[str, object] = {}
        self.failure: str | None = None
        self.last_arrival = time.monotonic()
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DISCOVERY_PERIOD, self.discover, clock=self.steady)
        if use_sim_time and not in_selection(CLOCK_TOPIC, namespace, self.topics, self.exclude):
            # The times come from /clock even when it is not recorded.
            self.create_subscription(message_class('rosgraph_msgs/msg/Clock'), CLOCK_TOPIC,
                                     self._on_clock, keep_last_qos(10, reliable=False),
                                     raw=True)
        self.discover()

    def discover(self) -> None:
        """Subscribe to every selected topic that has a publisher and no subscription."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscribed or not in_selection(topic, self.namespace, self.topics,
                                                            self.exclude):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: the offered QoS is not known yet
            msgtype = types[0]
            specs = offered(infos)
            try:
                cls = message_class(msgtype)
                self.bag.add_topic(topic, msgtype, specs)
            except (BagError, ImportError, AttributeError, ValueError) as exc:
                self.get_logger().warning(f'{topic} [{msgtype}] not recorded: {exc}')
                self.subscribed[topic] = None  # not asked again
                continue
            self.subscribed[topic] = self.create_subscription(
                cls, topic, self._writer_of(topic), matching_qos(specs), raw=True)
            self.get_logger().info(f'recording {topic} [{msgtype}]')

    def _writer_of(self, topic: str) -> Callable[[bytes], None]:
        """The raw subscription's callback for ``topic``."""
        if topic == CLOCK_TOPIC and self.use_sim_time:
            def write_clock(data: bytes) -> None:
                self._on_clock(data)
                self._write(topic, data)
            return write_clock

        def write(data: bytes) -> None:
            self._write(topic, data)
        return write

    def _on_clock(self, data: bytes) -> None:
        try:
            self.sim_ns = cdr_time_ns(data)
        except ValueError:
            self.get_logger().error('a /clock message too short to hold a time; ignored')

    def _write(self, topic: str, data: bytes) -> None:
        if self.failure is not None:
            return
        self.last_arrival = time.monotonic()
        try:
            self.bag.write(topic, self.sim_ns if self.use_sim_time else time.time_ns(), data)
        except BagError as exc:
            self.failure = str(exc)
            self.get_logger().error(f'{exc}; recording stopped')


def default_bag_name() -> str:
    """rosbag2's default folder name, with this tool's prefix."""
    return time.strftime('anat_bag_%Y_%m_%d-%H_%M_%S')


def parse_meta(pairs: Sequence[str]) -> dict[str, str]:
    """['laps=2', ...] -> {'laps': '2'}; BagError for an item without '='."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition('=')
        if not sep or not key:
            raise BagError(f'--meta {pair!r} must be KEY=VALUE')
        out[key] = value
    return out


def record(args: argparse.Namespace, ros_args: Sequence[str]) -> int:
    """Open the bag, record until SIGINT/SIGTERM, close it; the exit code."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if args.nice:
        os.nice(args.nice)  # below the graph's processes: it catches up from its queues
    try:
        bag = BagWriter(Path(args.bag or default_bag_name()), args.storage,
                        parse_meta(args.meta))
    except BagError as exc:
        print(f'anat_record: {exc}', file=sys.stderr)
        return 2
    use_discovery_profile()
    rclpy.init(args=['anat_record', *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = BagRecorder(bag, args.namespace, args.topics, args.use_sim_time, args.exclude)
        spinner = make_executor(args.executor)
        spinner.add_node(node)
        while not stop.is_set() and node.failure is None and rclpy.ok():
            spin_for(spinner)
        # Write what has arrived: the graph may have stopped a moment ago.
        deadline = time.monotonic() + DRAIN_MAX
        while (node.failure is None and rclpy.ok() and time.monotonic() < deadline
               and time.monotonic() - node.last_arrival < DRAIN_QUIET):
            spin_for(spinner, 0.05)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        failure = node.failure if node is not None else None
        try:
            bag.close()
        except BagError as exc:
            failure = failure or str(exc)
    counts = ', '.join(f'{topic} {n}' for topic, n in sorted(bag.counts.items()))
    print(f'anat_record: {sum(bag.counts.values())} messages in {bag.path} ({counts})',
          file=sys.stderr)
    if failure is not None:
        print(f'anat_record: {failure}', file=sys.stderr)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``anat_record``; ROS arguments after ``--ros-args``."""
    parser = argparse.ArgumentParser(prog='anat_record',
                                     description=__doc__.splitlines()[0].strip('`'))
    parser.add_argument('bag', nargs='?', default=None,
                        help='the bag folder to create (default anat_bag_<date>-<time>)')
    parser.add_argument('--storage', default='mcap', choices=list(STORAGES),
                        help='storage plugin (default mcap)')
    parser.add_argument('--topics', nargs='*', default=[],
                        help="topics to record (default: every topic of --namespace, "
                        "'/diagnostics' and '/clock')")
    parser.add_argument('--exclude', nargs='*', default=[], metavar='TOPIC',
                        help='topics not to record')
    parser.add_argument('--nice', type=int, default=0,
                        help='run this much nicer than the caller (a recorder beside a '
                        'real-time graph on few cores)')
    parser.add_argument('--namespace', default='', help="the robot's namespace")
    parser.add_argument('--use-sim-time', action='store_true',
                        help='stamp arrivals with /clock (lockstep runs)')
    parser.add_argument('--meta', nargs='*', default=[], metavar='KEY=VALUE',
                        help="custom_data of the bag's metadata.yaml (the run's parameters)")
    parser.add_argument('--executor', choices=EXECUTORS, default=DEFAULT_EXECUTOR,
                        help=f'executor (default {DEFAULT_EXECUTOR})')
    return run_bag_tool(parser, record, argv)


if __name__ == '__main__':
    raise SystemExit(main())
