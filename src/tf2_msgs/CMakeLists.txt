# ROS 2's tf2_msgs/msg/TFMessage, built here because the PyPI wheels of ROS 2 Jazzy do not ship the
# tf2_msgs package. The definition is upstream's, field for field, so the type (and its type hash)
# is the one every ROS 2 tool, rosbags and Foxglove know. A full ROS install has the real package:
# the docker image ignores this one (COLCON_IGNORE written by its Dockerfile).
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
