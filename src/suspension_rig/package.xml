<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>suspension_rig</name>
  <version>0.1.0</version>
  <description>Bring-up and tools of the active-suspension HIL rig: offline simulator, studies, rosbag2 MCAP recorder and player, scenario launcher, the rig command line.</description>
  <maintainer email="rig@example.org">Active suspension rig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>parameter_schema</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rig_runtime</exec_depend>
  <exec_depend>suspension_bags</exec_depend>
  <exec_depend>suspension_sim</exec_depend>
  <exec_depend>suspension_view</exec_depend>
  <exec_depend>road_profile</exec_depend>
  <exec_depend>quarter_car_plant</exec_depend>
  <exec_depend>suspension_controllers</exec_depend>
  <exec_depend>suspension_baselines</exec_depend>
  <exec_depend>suspension_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- The MCAP writer/readers (pip: mcap, mcap-ros2-support, rosbags) have no rosdep keys on every
       platform: docs/setup.md installs them with pip. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
