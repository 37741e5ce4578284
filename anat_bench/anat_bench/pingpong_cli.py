"""``anat_pingpong``: the bare middleware's limit, a 1 kHz JointState ping-pong.

A timer publishes a 7-joint JointState at ``rate``; the other node answers each with one
JointState. A period is on time when its answer arrives before the next tick. Run both
nodes in one process (``--layout composed``) or the answering one in a second process
(``--layout processes``), on either executor; prints one JSON line with the figures.
This is the floor the ANAT loop is compared with in ``make bench``: the same messages,
no control work.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.timer import Timer
from sensor_msgs.msg import JointState

from anat_ros_util.discovery import use_discovery_profile
from anat_ros_util.executors import EXECUTORS, make_executor, spin_for
from anat_ros_util.qos import STATE_QOS

NAMES = [f'joint{i}' for i in range(1, 8)]


class Ping(Node):
    """Publishes at ``rate`` and times each answer on its own clock."""

    def __init__(self, rate: float, periods: int) -> None:
        """``periods`` pings, then done."""
        super().__init__('anat_ping')
        self.period_ns = int(1e9 / rate)
        self.periods = periods
        self.sent: dict[int, int] = {}  # sequence -> send time [ns, monotonic]
        self.rtt_ns: list[int] = []
        self.on_time = 0
        self.seq = 0
        self.pub = self.create_publisher(JointState, 'ping', STATE_QOS)
        self.create_subscription(JointState, 'pong', self._on_pong, STATE_QOS)
        self.timer: Timer | None = None

    def start(self) -> None:
        """Begin the pings (once the answering side is matched)."""
        self.timer = self.create_timer(self.period_ns * 1e-9, self._tick)

    def _tick(self) -> None:
        if self.seq >= self.periods:
            return
        self.seq += 1
        now = time.monotonic_ns()
        self.sent[self.seq] = now
        msg = JointState(name=NAMES, position=[0.1] * 7, velocity=[0.0] * 7,
                         effort=[float(self.seq)] * 7)
        msg.header.frame_id = str(self.seq)
        self.pub.publish(msg)

    def _on_pong(self, msg: JointState) -> None:
        now = time.monotonic_ns()
        seq = int(msg.header.frame_id)
        sent = self.sent.pop(seq, None)
        if sent is None:
            return
        self.rtt_ns.append(now - sent)
        if now - sent < self.period_ns:
            self.on_time += 1

    def done(self) -> bool:
        """All pings sent and answered or overdue."""
        return self.seq >= self.periods and (
            not self.sent or time.monotonic_ns() - max(self.sent.values()) > 10**9)

    def figures(self) -> dict[str, float]:
        """On-time fraction and round trip p50/p99/max [ms]."""
        rtt = np.asarray(self.rtt_ns, dtype=float) * 1e-6
        return {'periods': self.periods, 'answered': int(rtt.size),
                'on_time_fraction': self.on_time / self.periods,
                'rtt_p50_ms': float(np.percentile(rtt, 50)) if rtt.size else float('nan'),
                'rtt_p99_ms': float(np.percentile(rtt, 99)) if rtt.size else float('nan'),
                'rtt_max_ms': float(rtt.max()) if rtt.size else float('nan')}


class Pong(Node):
    """Answers each ping with one JointState."""

    def __init__(self) -> None:
        """Echo ping -> pong."""
        super().__init__('anat_pong')
        self.pub = self.create_publisher(JointState, 'pong', STATE_QOS)
        self.create_subscription(JointState, 'ping', self.pub.publish, STATE_QOS)


def run_ping(args: argparse.Namespace) -> dict[str, float]:
    """Ping in this process; Pong here (composed) or in a child process."""
    use_discovery_profile()
    rclpy.init(args=[])
    executor = make_executor(args.executor)
    child = None
    ping = Ping(args.rate, int(args.seconds * args.rate))
    nodes: list[Node] = [ping]
    try:
        if args.layout == 'composed':
            nodes.append(Pong())
        else:
            child = subprocess.Popen([sys.executable, '-m', 'anat_bench.pingpong_cli',
                                      '--role', 'pong', '--executor', args.executor],
                                     env=os.environ.copy(), stdin=subprocess.DEVNULL)
        for node in nodes:
            executor.add_node(node)
        deadline = time.monotonic() + 30.0
        while ping.pub.get_subscription_count() == 0 or ping.count_publishers('pong') == 0:
            spin_for(executor, 0.05)
            if time.monotonic() > deadline:
                raise RuntimeError('the pong side did not come up within 30 s')
        time.sleep(0.5)  # let the other side's discovery settle too
        ping.start()
        while not ping.done():
            spin_for(executor, 0.05)
        return {'layout': args.layout, 'executor': args.executor, **ping.figures()}
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        if child is not None:
            child.terminate()
            child.wait(timeout=10)


def run_pong(args: argparse.Namespace) -> None:
    """Answer pings until terminated."""
    use_discovery_profile()
    rclpy.init(args=[])
    executor = make_executor(args.executor)
    node = Pong()
    executor.add_node(node)
    try:
        while rclpy.ok():
            spin_for(executor, 0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``anat_pingpong``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0].strip('`'))
    parser.add_argument('--role', choices=('ping', 'pong'), default='ping')
    parser.add_argument('--layout', choices=('composed', 'processes'), default='composed')
    parser.add_argument('--executor', choices=EXECUTORS, default='events')
    parser.add_argument('--rate', type=float, default=1000.0, help='ping rate [Hz]')
    parser.add_argument('--seconds', type=float, default=5.0, help='length of the run [s]')
    args = parser.parse_args(argv)
    if args.role == 'pong':
        run_pong(args)
        return 0
    print(json.dumps(run_ping(args)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
