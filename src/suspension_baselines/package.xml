<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>suspension_baselines</name>
  <version>0.1.0</version>
  <description>The classic baselines of active suspension (skyhook, LQR) as law plugins of suspension_controllers.</description>
  <maintainer email="rig@example.org">Active suspension rig maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- the law plugin API (entry-point group suspension_controllers.laws) and nothing else of the rig -->
  <exec_depend>suspension_controllers</exec_depend>
  <exec_depend>quarter_car_plant</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- python-control (control.lqr) designs the LQR gain -->
  <exec_depend>python3-control</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
