<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fxts_analysis</name>
  <version>0.1.0</version>
  <description>The analysis of fxts (no ROS): scenarios, summaries, the safety verdict, plots and reports, the single-process loop, sweeps and studies.</description>
  <maintainer email="fxts@example.com">fxts maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>fxts_kernels</exec_depend>
  <exec_depend>segway_sim</exec_depend>
  <exec_depend>fxts_controller</exec_depend>
  <exec_depend>fxts_planner</exec_depend>
  <exec_depend>fxts_estimator</exec_depend>
  <exec_depend>fxts_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
