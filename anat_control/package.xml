<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>anat_control</name>
  <version>0.1.0</version>
  <description>Pseudo-inverse IK and the hierarchical torque controller of the ANAT.</description>
  <maintainer email="dev@anat.invalid">ANAT developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>anat_description</exec_depend>
  <exec_depend>anat_ros_util</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <!-- The tests close loops on the mock plant's core along the rectangle. -->
  <test_depend>anat_trajectory</test_depend>
  <test_depend>anat_hw_bridge</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
