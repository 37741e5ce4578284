"""``anat_graph``: several ANAT nodes composed into one process, on one executor.

    anat_graph [--nodes anat_mock_plant,anat_controller,...] [--executor events|single]
               --ros-args -r __ns:=/anat1 --params-file my.yaml

Each node keeps its name, parameters, topics and services, exactly as when started
alone with ``ros2 run``; the ROS arguments (namespace, remaps, parameter files keyed by
node name) apply to all of them. In one process the 1 kHz loop's messages stay in the
process's DDS participant: a round trip takes a third of the time it takes between
processes here, which is what lets the loop hold 1 kHz (ros2_control composes its
controllers and hardware for the same reason).
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable, Sequence

from rclpy.node import Node

from anat_bringup.graph import ALL_NODES, GRAPH_EXECUTABLE, NODES, node_named
from anat_description.errors import AnatError
from anat_ros_util.node_main import process_options, run_nodes


def node_factories(names: Sequence[str]) -> list[tuple[str, Callable[[], Node]]]:
    """(name, class) of the named graph nodes, in the graph's start order.

    The robot side first (the mock plant or the serial bridge), then the controller, the
    IK and the trajectory.
    """
    wanted = [node_named(name) for name in names]
    order = sorted(ALL_NODES, key=lambda n: 0 if n.name == 'anat_serial_bridge' else 1)
    return [(node.name, getattr(importlib.import_module(node.module), node.node_class))
            for node in order if node in wanted]


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``anat_graph``."""
    parser = argparse.ArgumentParser(prog=GRAPH_EXECUTABLE,
                                     description=__doc__.splitlines()[0].strip('`'))
    parser.add_argument('--nodes', default=','.join(n.name for n in NODES),
                        help='comma-separated node names (default: the mock-plant graph, '
                        f'{",".join(n.name for n in NODES)}; anat_serial_bridge takes the '
                        "mock plant's place in front of a microcontroller)")
    options = process_options(GRAPH_EXECUTABLE, args, parser)
    try:
        factories = node_factories([n for n in options.nodes.split(',') if n])
    except AnatError as exc:
        parser.error(str(exc))
    return run_nodes(factories, args, options.executor, options.priority, options.cpus,
                     options.nice)


if __name__ == '__main__':
    raise SystemExit(main())
