# tf2_msgs/TFMessage, wire-identical to ROS 2 Jazzy's tf2_msgs (same package, message name and
# fields), for environments whose ROS has no tf2_msgs (the ros-jazzy-* wheels). The voxpose wrapper
# builds it only there; with an apt-installed Jazzy the real tf2_msgs is used.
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
