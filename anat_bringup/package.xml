<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>anat_bringup</name>
  <version>0.1.0</version>
  <description>The ANAT graph defined once: its nodes, processes and parameters, anat_graph (nodes composed into one process), the launch file, graph-level configs and the parameter docs.</description>
  <maintainer email="dev@anat.invalid">ANAT developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>anat_description</exec_depend>
  <exec_depend>anat_ros_util</exec_depend>
  <exec_depend>anat_trajectory</exec_depend>
  <exec_depend>anat_control</exec_depend>
  <exec_depend>anat_hw_bridge</exec_depend>
  <exec_depend>anat_viz</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
