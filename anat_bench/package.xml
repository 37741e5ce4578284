<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>anat_bench</name>
  <version>0.1.0</version>
  <description>The ANAT benchmark (make bench), section by section: the cores, the middleware ping-pong, the real-time loop, lockstep speed, the serial link and the firmware under simavr.</description>
  <maintainer email="dev@anat.invalid">ANAT developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>anat_description</exec_depend>
  <exec_depend>anat_ros_util</exec_depend>
  <exec_depend>anat_control</exec_depend>
  <exec_depend>anat_hw_bridge</exec_depend>
  <exec_depend>anat_bringup</exec_depend>
  <exec_depend>anat_experiment</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-serial</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
