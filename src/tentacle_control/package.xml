<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tentacle_control</name>
  <version>0.1.0</version>
  <description>Control laws (PID with anti-windup), reference trajectories, tracking metrics and the controller nodes.</description>
  <maintainer email="maintainers@tentacle.invalid">tentacle maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tentacle_msgs</exec_depend>
  <exec_depend>tentacle_model</exec_depend>
  <exec_depend>tentacle_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>tentacle_driver</test_depend>
  <test_depend>python3-yaml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
