<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>road_profile</name>
  <version>0.1.0</version>
  <description>Road profiles under the tyre (bump, step, sine, ISO 8608 random road) and the road node publishing them (SI units).</description>
  <maintainer email="rig@example.org">Active suspension rig maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- the profiles' parameter specs (registry); pure, no ROS -->
  <exec_depend>parameter_schema</exec_depend>
  <!-- road_node uses quarter_car_plant's node helpers (ros_runtime, node_parameters, sampled_plant) -->
  <exec_depend>rig_runtime</exec_depend>
  <exec_depend>quarter_car_plant</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>suspension_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
