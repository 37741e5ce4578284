"""The rclpy node toolbox every ANAT node package shares (nav2_util is the model).

Pure modules (no rclpy): :mod:`~anat_ros_util.params` (declarative parameter specs),
:mod:`~anat_ros_util.model_params`, :mod:`~anat_ros_util.loop_monitor`,
:mod:`~anat_ros_util.param_files`. rclpy adapters: :mod:`~anat_ros_util.qos`,
:mod:`~anat_ros_util.node_params`, :mod:`~anat_ros_util.diagnostics`,
:mod:`~anat_ros_util.node_main`.
"""
