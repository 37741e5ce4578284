"""``anat_play BAG``: publish a bag's topics again, with their timing (``ros2 bag play``).

Each chosen topic gets a publisher with the QoS its recorded publishers offered (a
latched topic is published latched, with their history depth) and its messages go out
as the recorded CDR bytes, unchanged. Timing:

- real time (default): message k at ``(t_k - t_0) / rate`` after the start, on the
  steady clock;
- ``--lockstep``: paced by the running graph's /clock: every message recorded up to the
  clock's time + ``--lead`` goes out as the clock reaches it. A lockstep loop waits for
  its reference, so a recorded ``joint_reference`` drives the controller again exactly
  as in the recorded run (``anat_experiment --replay BAG`` does that).

It exits once everything is sent (after ``--linger`` seconds, so that late joiners of
latched topics and reliable readers get them), or stays until SIGINT with ``--stay``.
"""

from __future__ import annotations

import argparse
import signal
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg

from anat_experiment.bag import BagError, BagReader, QosSpec, message_class, run_bag_tool
from anat_ros_util.discovery import use_discovery_profile
from anat_ros_util.executors import DEFAULT_EXECUTOR, EXECUTORS, make_executor, spin_for
from anat_ros_util.qos import keep_last_qos

#: History of a replayed topic whose recorded publishers kept all (depth 0) [messages].
KEEP_ALL_DEPTH = 10000


class Schedule:
    """Recorded messages in time order and how many went out; pure (times are arguments).

    ``due(t_ns)`` returns the messages recorded up to bag time ``t_ns`` not sent yet.
    """

    def __init__(self, messages: Sequence[tuple[str, int, bytes]]) -> None:
        """``messages``: (topic, recorded time [ns], CDR bytes), any order."""
        self.messages = sorted(messages, key=lambda m: m[1])
        self.sent = 0

    @property
    def start_ns(self) -> int:
        """The first message's recorded time [ns] (0 if none)."""
        return self.messages[0][1] if self.messages else 0

    @property
    def done(self) -> bool:
        """Whether every message went out."""
        return self.sent >= len(self.messages)

    def due(self, t_ns: int) -> list[tuple[str, int, bytes]]:
        """The messages recorded at or before ``t_ns`` [ns] not yet sent (and mark them)."""
        first = self.sent
        while self.sent < len(self.messages) and self.messages[self.sent][1] <= t_ns:
            self.sent += 1
        return self.messages[first:self.sent]


def replay_qos(offered: Sequence[QosSpec]) -> QoSProfile:
    """A publisher like the recorded ones: reliable and latched if the first one was."""
    spec = offered[0] if offered else QosSpec(True, False, 10)
    return keep_last_qos(spec.depth if spec.depth > 0 else KEEP_ALL_DEPTH,
                         reliable=spec.reliable, latched=spec.transient_local)


class BagPlayer(Node):
    """Publishes a bag's messages on time (real time) or on the graph's /clock (lockstep)."""

    def __init__(self, reader: BagReader, topics: Sequence[str] = (), rate: float = 1.0,
                 lockstep: bool = False, lead: float = 0.2, delay: float = 0.0,
                 wait_for: int = 0) -> None:
        """Load the chosen ``topics`` (default all) of ``reader``; publishers for each.

        Real time: the first message goes out ``delay`` [s] after start-up (as ``ros2 bag
        play --delay``), counted from when every topic has ``wait_for`` subscribers.
        """
        super().__init__('anat_play')
        if rate <= 0.0:
            raise BagError(f'--rate {rate:g} must be > 0')
        if delay < 0.0:
            raise BagError(f'--delay {delay:g} must be >= 0')
        self.delay_ns = int(delay * 1e9)
        self.wait_for = int(wait_for)
        available = reader.topics
        missing = [t for t in topics if t not in available]
        if missing:
            raise BagError(f'topics {missing} are not in the bag (it has {sorted(available)})')
        chosen = [t for t in (topics or sorted(available))
                  if not (lockstep and t.endswith('/clock'))]  # the graph owns its clock
        self.publishers_by_topic: dict[str, Publisher] = {}
        for topic in chosen:
            self.publishers_by_topic[topic] = self.create_publisher(
                message_class(available[topic]), topic, replay_qos(reader.offered_qos(topic)))
        self.schedule = Schedule([(topic, t_ns, bytes(data))
                                  for topic, _, t_ns, data in reader.raw(chosen)])
        self.rate = rate
        self.lead_ns = int(lead * 1e9)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.started_ns: int | None = None
        self.finished_at: float | None = None
        if lockstep:
            self.create_subscription(ClockMsg, '/clock', self._on_clock,
                                     QoSProfile(depth=10,
                                                reliability=ReliabilityPolicy.BEST_EFFORT))
        else:
            self.create_timer(0.001, self._on_timer, clock=self.steady)
        self.get_logger().info(
            f'{len(self.schedule.messages)} messages on {len(chosen)} topics, '
            + ('on /clock' if lockstep else f'in real time x {rate:g}'))

    def _publish(self, bag_ns: int) -> None:
        for topic, _, data in self.schedule.due(bag_ns):
            self.publishers_by_topic[topic].publish(data)
        if self.schedule.done and self.finished_at is None:
            self.finished_at = time.monotonic()
            self.get_logger().info('every message sent')

    def _on_timer(self) -> None:
        now = self.steady.now().nanoseconds
        if self.started_ns is None:
            if any(pub.get_subscription_count() < self.wait_for
                   for pub in self.publishers_by_topic.values()):
                return
            self.started_ns = now + self.delay_ns
        if now < self.started_ns:
            return
        self._publish(self.schedule.start_ns + int((now - self.started_ns) * self.rate))

    def _on_clock(self, msg: ClockMsg) -> None:
        self._publish(Time.from_msg(msg.clock).nanoseconds + self.lead_ns)


def play(args: argparse.Namespace, ros_args: Sequence[str]) -> int:
    """Open the bag, play it, exit when done (or on SIGINT/SIGTERM)."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    reader = BagReader(Path(args.bag))
    use_discovery_profile()
    rclpy.init(args=['anat_play', *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = BagPlayer(reader, args.topics, args.rate, args.lockstep, args.lead,
                         args.delay, args.wait_for_subscribers)
        spinner = make_executor(args.executor)
        spinner.add_node(node)
        while not stop.is_set() and rclpy.ok():
            spin_for(spinner, 0.05)
            if (not args.stay and node.finished_at is not None
                    and time.monotonic() - node.finished_at > args.linger):
                break
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        reader.close()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``anat_play``; ROS arguments after ``--ros-args``."""
    parser = argparse.ArgumentParser(prog='anat_play',
                                     description=__doc__.splitlines()[0].strip('`'))
    parser.add_argument('bag', help='the bag folder (metadata.yaml inside)')
    parser.add_argument('--topics', nargs='*', default=[], help='topics to play (default all)')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='real time: speed factor (default 1)')
    parser.add_argument('--lockstep', action='store_true',
                        help="pace by the graph's /clock instead of the wall clock")
    parser.add_argument('--lead', type=float, default=0.2,
                        help='lockstep: send what was recorded up to this far past the clock '
                        '[s] (default 0.2)')
    parser.add_argument('--delay', type=float, default=0.0,
                        help='real time: wait this long before the first message [s] '
                        '(default 0)')
    parser.add_argument('--wait-for-subscribers', type=int, default=0, metavar='N',
                        help='real time: start once every played topic has N subscribers')
    parser.add_argument('--linger', type=float, default=1.0,
                        help='seconds to stay after the last message (default 1)')
    parser.add_argument('--stay', action='store_true',
                        help='stay (latched topics keep their history) until SIGINT')
    parser.add_argument('--executor', choices=EXECUTORS, default=DEFAULT_EXECUTOR,
                        help=f'executor (default {DEFAULT_EXECUTOR})')
    return run_bag_tool(parser, play, argv)


if __name__ == '__main__':
    raise SystemExit(main())
