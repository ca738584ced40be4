cmake_minimum_required(VERSION 3.8)
project(fxts_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/SegwayState.msg"
  "msg/VoltageCommand.msg"
  "msg/PlannerReference.msg"
  "msg/ControllerStatus.msg"
  "msg/RecorderStatus.msg"
  "msg/StateCovariance.msg"
  "srv/Reposition.srv"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
