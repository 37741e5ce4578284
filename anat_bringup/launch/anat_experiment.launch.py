"""The simulated rectangle experiment as a ROS 2 launch graph (real Jazzy installs).

    ros2 launch anat_bringup anat_experiment.launch.py mode:=lockstep namespace:=anat1
    ros2 launch anat_bringup anat_experiment.launch.py layout:=processes executor:=single
    ros2 launch anat_bringup anat_experiment.launch.py state_publisher:=robot_state_publisher

The same graph as ``anat_experiment``, from the same definition
(:func:`anat_bringup.graph.plan_graph`): the same four nodes and the state publisher,
each with its package's config/ YAML, then ``params_file`` if given, then the graph's
settings, among them the solved start configuration of the mock plant (the tool on the
rectangle's start corner). In lockstep the mock plant publishes /clock and the other
nodes use it. ``layout``: 'composed' (default) runs the plant and the controller in one
``anat_graph`` process, the IK and the trajectory in another and the state publisher in
a third, 'one_process' all in one, 'processes' one process per node.
``state_publisher``: 'anat' (anat_state_publisher, default), 'robot_state_publisher'
(ROS's own, where installed: the same parameters, topics and frames) or 'none'.
"""

import os
import tempfile

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from anat_bringup.graph import plan_graph

#: Who publishes robot_description, /tf and /tf_static: this workspace's node, ROS's
#: own (where robot_state_publisher is installed), or nobody.
STATE_PUBLISHERS = ('anat', 'robot_state_publisher', 'none')


def _shipped_config(package: str, node: str) -> str:
    """The installed config/ YAML of ``node``."""
    return os.path.join(get_package_share_directory(package), 'config', f'{node}.yaml')


def _nodes(context, *args, **kwargs):
    """The graph's nodes, with the launch arguments resolved."""
    params_file = LaunchConfiguration('params_file').perform(context)
    state_publisher = LaunchConfiguration('state_publisher').perform(context)
    if state_publisher not in STATE_PUBLISHERS:
        raise ValueError(f'state_publisher:={state_publisher} must be one of '
                         f'{list(STATE_PUBLISHERS)}')
    laps = LaunchConfiguration('laps').perform(context)
    plan = plan_graph(LaunchConfiguration('mode').perform(context),
                      rate=float(LaunchConfiguration('rate').perform(context)),
                      laps=int(laps) if laps else None,
                      namespace=LaunchConfiguration('namespace').perform(context),
                      params_file=params_file or None,
                      state_publisher=state_publisher != 'none')
    layout = LaunchConfiguration('layout').perform(context)
    generated = None
    if layout != 'processes':  # per-node settings in one process: as a parameters file
        with tempfile.NamedTemporaryFile('w', prefix='anat_graph_', suffix='.yaml',
                                         delete=False) as handle:
            yaml.safe_dump(plan.parameter_file(), handle, sort_keys=False)
        generated = handle.name
    priority = plan.loop_priority(int(LaunchConfiguration('loop_priority').perform(context)
                                      or 0))
    entries = plan.launch_entries(_shipped_config, layout=layout,
                                  executor=LaunchConfiguration('executor').perform(context),
                                  loop_priority=priority, generated_file=generated,
                                  robot_state_publisher=state_publisher == 'robot_state_publisher')
    return [Node(**entry) for entry in entries]


def generate_launch_description():
    """Declare the arguments and the graph."""
    return LaunchDescription([
        DeclareLaunchArgument('mode', default_value='realtime',
                              description="'realtime' or 'lockstep'"),
        DeclareLaunchArgument('rate', default_value='1000.0', description='control rate [Hz]'),
        DeclareLaunchArgument('namespace', default_value='', description='robot namespace'),
        DeclareLaunchArgument('laps', default_value='',
                              description="laps of the rectangle ('' = the parameters')"),
        DeclareLaunchArgument('params_file', default_value='',
                              description='ROS parameters YAML applied to the nodes'),
        DeclareLaunchArgument('layout', default_value='composed',
                              description="'composed', 'one_process' or 'processes'"),
        DeclareLaunchArgument('executor', default_value='events',
                              description="'events' (EventsExecutor) or 'single'"),
        DeclareLaunchArgument('loop_priority', default_value='50',
                              description='SCHED_FIFO priority of the loop processes in '
                              'real time, 0: none'),
        DeclareLaunchArgument('state_publisher', default_value='anat',
                              description="robot_description and tf: 'anat' "
                              "(anat_state_publisher), 'robot_state_publisher' (ROS's, where "
                              "installed) or 'none'"),
        OpaqueFunction(function=_nodes),
    ])
