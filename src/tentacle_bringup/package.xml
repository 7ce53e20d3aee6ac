<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tentacle_bringup</name>
  <version>0.1.0</version>
  <description>Launch files, parameter files and node graphs of the tentacle SMA stack, and their process starter.</description>
  <maintainer email="maintainers@tentacle.invalid">tentacle maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>tentacle_model</exec_depend>
  <exec_depend>tentacle_control</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- virtual_hosts: network namespaces for the two-host tests and benchmark -->
  <exec_depend>iproute2</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>tentacle_bag</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
