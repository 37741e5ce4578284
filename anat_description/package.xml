<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>anat_description</name>
  <version>0.1.0</version>
  <description>URDF, physical parameters (assumed) and Pinocchio model of the ANAT trunk robot.</description>
  <maintainer email="dev@anat.invalid">ANAT developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
