"""The simulated rectangle experiment as a ROS 2 launch graph (real Jazzy installs).

    ros2 launch anat_control anat_experiment.launch.py mode:=lockstep namespace:=anat1

Same four nodes as ``anat_experiment``, each with its package's config/ YAML. In
lockstep the mock plant publishes /clock and the other nodes use it. The mock plant
starts at mid-range unless ``initial_positions`` is set; ``anat_experiment`` computes
the configuration that puts the tool on the rectangle's start corner.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _config(package: str, node: str) -> str:
    """The installed config/ YAML of ``node``."""
    return os.path.join(get_package_share_directory(package), 'config', f'{node}.yaml')


def _nodes(context, *args, **kwargs):
    """The four nodes, with the launch arguments resolved."""
    mode = LaunchConfiguration('mode').perform(context)
    rate = float(LaunchConfiguration('rate').perform(context))
    namespace = LaunchConfiguration('namespace').perform(context)
    sim_time = mode == 'lockstep'
    return [
        Node(package='anat_hw_bridge', executable='anat_mock_plant', name='anat_mock_plant',
             namespace=namespace,
             parameters=[_config('anat_hw_bridge', 'anat_mock_plant'),
                         {'mode': mode, 'rate': rate, 'use_sim_time': False}]),
        Node(package='anat_control', executable='anat_controller', name='anat_controller',
             namespace=namespace,
             parameters=[_config('anat_control', 'anat_controller'),
                         {'mode': mode, 'rate': rate, 'use_sim_time': sim_time}]),
        Node(package='anat_control', executable='anat_ik', name='anat_ik',
             namespace=namespace,
             parameters=[_config('anat_control', 'anat_ik'), {'use_sim_time': sim_time}]),
        Node(package='anat_trajectory', executable='anat_rectangle_trajectory',
             name='anat_rectangle_trajectory', namespace=namespace,
             parameters=[_config('anat_trajectory', 'anat_rectangle_trajectory'),
                         {'rate': rate, 'use_sim_time': sim_time}]),
    ]


def generate_launch_description():
    """Declare the arguments and the graph."""
    return LaunchDescription([
        DeclareLaunchArgument('mode', default_value='realtime',
                              description="'realtime' or 'lockstep'"),
        DeclareLaunchArgument('rate', default_value='1000.0', description='control rate [Hz]'),
        DeclareLaunchArgument('namespace', default_value='', description='robot namespace'),
        OpaqueFunction(function=_nodes),
    ])
