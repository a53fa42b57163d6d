<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>suspension_bags</name>
  <version>0.1.0</version>
  <description>rosbag2 MCAP bags of the rig: the format (write, read, repair), playback plans, the recorded road; the recorder and player nodes.</description>
  <maintainer email="rig@example.org">Active suspension rig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>parameter_schema</exec_depend>
  <exec_depend>rig_runtime</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>suspension_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
