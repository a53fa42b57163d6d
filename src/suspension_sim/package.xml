<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>suspension_sim</name>
  <version>0.1.0</version>
  <description>The rig's offline side, no rclpy: simulator, batch, metrics, the paper's cases and claims, studies, campaigns on Dask, figures and tables.</description>
  <maintainer email="rig@example.org">Active suspension rig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>quarter_car_plant</exec_depend>
  <exec_depend>road_profile</exec_depend>
  <exec_depend>suspension_controllers</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- dask[distributed] and pyarrow (campaigns, pip) have no rosdep keys on every platform:
       docs/setup.md installs them with pip. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
