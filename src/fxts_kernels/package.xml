<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fxts_kernels</name>
  <version>0.1.0</version>
  <description>The numerical step of fxts (no ROS): the Segway's equations, RK4, the barrier QP and the moving reference in one plain module, compiled by numba as it is where numba is installed.</description>
  <maintainer email="fxts@example.com">fxts maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- numba is optional (pinned in requirements.txt and docker/requirements-docker.txt): without it the
       kernels run as plain Python, bit-identical. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
