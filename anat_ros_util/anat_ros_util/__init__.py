"""The rclpy node toolbox every ANAT node package shares (nav2_util is the model).

Pure modules (no rclpy): :mod:`~anat_ros_util.params` (declarative parameter specs),
:mod:`~anat_ros_util.model_params`, :mod:`~anat_ros_util.loop_monitor`,
:mod:`~anat_ros_util.param_files`, :mod:`~anat_ros_util.stamps`,
:mod:`~anat_ros_util.throttle`, :mod:`~anat_ros_util.scheduling`. rclpy adapters, by
design (the thin nodes' shared glue, listed in ``test/test_core_imports.py``):
:mod:`~anat_ros_util.qos`, :mod:`~anat_ros_util.node_params`,
:mod:`~anat_ros_util.diagnostics`, :mod:`~anat_ros_util.executors`,
:mod:`~anat_ros_util.node_main`.
"""
