<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tentacle_experiments</name>
  <version>0.1.0</version>
  <description>Experiments of the tentacle SMA stack: bench and tentacle runs (graph and in process), identification programs and fitting from bags, the demo campaign and its report, fault and fidelity checks, and the tentacle command.</description>
  <maintainer email="maintainers@tentacle.invalid">tentacle maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tentacle_msgs</exec_depend>
  <exec_depend>tentacle_model</exec_depend>
  <exec_depend>tentacle_ros</exec_depend>
  <exec_depend>tentacle_control</exec_depend>
  <exec_depend>tentacle_driver</exec_depend>
  <exec_depend>tentacle_bag</exec_depend>
  <exec_depend>tentacle_bringup</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
