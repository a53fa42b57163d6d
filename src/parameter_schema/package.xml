<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>parameter_schema</name>
  <version>0.1.0</version>
  <description>The one schema of a rig parameter (type, default, unit, range, choices, description), used by the node parameter tables, the road profiles and the control laws' gains. Pure Python, no ROS dependency, so the pure core can use it.</description>
  <maintainer email="rig@example.org">Active suspension rig maintainers</maintainer>
  <license>Apache-2.0</license>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
