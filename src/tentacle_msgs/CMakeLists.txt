cmake_minimum_required(VERSION 3.8)
project(tentacle_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/DutyCycle.msg"
  "msg/Strain.msg"
  "msg/AxisStatus.msg"
  "msg/BenchStatus.msg"
  "msg/HallVoltages.msg"
  "msg/ForcPoint.msg"
  "msg/WireResistance.msg"
  "srv/InverseHysteresis.srv"
  "action/RunProgram.action"
  "action/FirmwareForc.action"
  DEPENDENCIES std_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
