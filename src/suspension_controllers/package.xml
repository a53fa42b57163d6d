<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>suspension_controllers</name>
  <version>0.1.0</version>
  <description>Active-suspension control laws (backstepping, immersion and invariance, adaptive variants, passive) and the controller node.</description>
  <maintainer email="rig@example.org">Active suspension rig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>parameter_schema</exec_depend>
  <exec_depend>rig_runtime</exec_depend>
  <exec_depend>quarter_car_plant</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>suspension_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- tools/generate_laws.py derives the generated control laws; the nodes do not need sympy. -->
  <test_depend>python3-sympy</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
