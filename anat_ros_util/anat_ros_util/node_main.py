"""The Jazzy ``main()`` of every ANAT node process: one node or several composed."""

from __future__ import annotations

import argparse
import gc
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from anat_description.errors import AnatError, ConfigError
from anat_ros_util.discovery import use_discovery_profile
from anat_ros_util.executors import DEFAULT_EXECUTOR, EXECUTORS, make_executor, spin
from anat_ros_util.scheduling import apply_affinity, apply_priority, check_priority, parse_cpus


def process_options(label: str, args: Sequence[str] | None,
                    parser: argparse.ArgumentParser | None = None) -> argparse.Namespace:
    """The process's own options (before ``--ros-args``): ``--executor`` and ``parser``'s."""
    parser = parser or argparse.ArgumentParser(prog=label)
    parser.add_argument('--executor', choices=EXECUTORS, default=DEFAULT_EXECUTOR,
                        help=f'the executor that spins the node(s) (default '
                        f'{DEFAULT_EXECUTOR})')
    parser.add_argument('--priority', type=int, default=0,
                        help='SCHED_FIFO priority of the process, 1-99 (default 0: the '
                        'normal scheduler)')
    parser.add_argument('--cpus', default='',
                        help="CPUs the process may run on, e.g. '1' or '0,2-3' (default all)")
    parser.add_argument('--nice', type=int, default=0,
                        help='run this much nicer than the caller, 0-19 (default 0): a '
                        'process beside the loop that yields the CPU to it')
    argv = list(sys.argv if args is None else args)
    return parser.parse_args(remove_ros_args(args=argv)[1:])


def run_nodes(factories: Sequence[tuple[str, Callable[[], Node]]],
              args: Sequence[str] | None = None, executor: str = DEFAULT_EXECUTOR,
              priority: int = 0, cpus: str = '', nice: int = 0) -> int:
    """Init, build every (name, factory) node in order, spin them on one executor, clean up.

    Returns 2 if a configuration is refused, with a message naming the node. The ROS
    arguments (remaps, namespace, parameter files) apply to every node of the process,
    as they would to each in its own process. ``priority`` and ``cpus``: see
    :mod:`anat_ros_util.scheduling`; the CPUs apply to every thread, the priority to the
    thread that spins, once the middleware's threads exist.
    """
    label = factories[0][0] if factories else 'anat'
    try:
        check_priority(priority)
        if not 0 <= nice <= 19:
            raise ConfigError(f'--nice {nice} must be within [0, 19]')
        if nice:
            os.nice(nice)
        cpu_set = parse_cpus(cpus) if cpus else ()
        # Without a priority the whole process keeps to its CPUs (every thread inherits
        # them); with one, only the spinning thread does (below), see scheduling.
        warnings = apply_affinity(cpu_set) if priority == 0 else []
    except AnatError as exc:
        print(f'[FATAL] [{label}]: {exc}', file=sys.stderr, flush=True)
        return 2
    for warning in warnings:
        print(f'[WARN] [{label}]: {warning}', file=sys.stderr, flush=True)
    # SIGINT and SIGTERM end the spin between two callbacks, never inside one (a
    # KeyboardInterrupt in the middle of a plant step or a publish is noise at best).
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    use_discovery_profile()
    rclpy.init(args=list(args) if args is not None else None,
               signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Node] = []
    try:
        for name, factory in factories:
            label = name  # the node being built, for the message of a refused configuration
            nodes.append(factory())
        # What start-up built lives as long as the process: out of the collector's
        # sight, a full collection stays short and does not stall a 1 kHz loop.
        gc.collect()
        gc.freeze()
        spinner = make_executor(executor)
        late = apply_affinity(cpu_set) + apply_priority(priority) if priority else []
        for warning in late:
            print(f'[WARN] [{label}]: {warning}', file=sys.stderr, flush=True)
        spin(spinner, nodes, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A signal can shut the context down in the middle of taking a message; that is
        # a shutdown, not a fault. Anything else is.
        if rclpy.ok():
            raise
    except (AnatError, ParameterException) as exc:
        # A refused configuration at start-up: say why and exit non-zero.
        print(f'[FATAL] [{label}]: {exc}', file=sys.stderr, flush=True)
        return 2
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_node(name: str, factory: Callable[[], Node], args: Sequence[str] | None = None
             ) -> int:
    """The ``main()`` of a one-node executable; ``--executor`` before ``--ros-args``."""
    options = process_options(name, args)
    return run_nodes([(name, factory)], args, options.executor, options.priority,
                     options.cpus, options.nice)
