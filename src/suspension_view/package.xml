<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>suspension_view</name>
  <version>0.1.0</version>
  <description>The rig's live view: a Foxglove WebSocket server for the running graph (view_node) and for recorded bags.</description>
  <maintainer email="rig@example.org">Active suspension rig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>parameter_schema</exec_depend>
  <exec_depend>rig_runtime</exec_depend>
  <exec_depend>suspension_bags</exec_depend>
  <exec_depend>quarter_car_plant</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>suspension_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- foxglove-sdk (pip) has no rosdep key: docs/setup.md installs it with pip. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
