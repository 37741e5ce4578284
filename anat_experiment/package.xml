<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>anat_experiment</name>
  <version>0.1.0</version>
  <description>The ANAT rectangle experiment on the graph: anat_experiment (the runner and its process supervision), the offline loop, metrics, the paper's figures and report, bags (record, play), the law comparison, and the graph tests.</description>
  <maintainer email="dev@anat.invalid">ANAT developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>anat_description</exec_depend>
  <exec_depend>anat_ros_util</exec_depend>
  <exec_depend>anat_trajectory</exec_depend>
  <exec_depend>anat_control</exec_depend>
  <exec_depend>anat_hw_bridge</exec_depend>
  <exec_depend>anat_bringup</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbags (bags without rosbag2) is on PyPI only: requirements.txt installs it. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
