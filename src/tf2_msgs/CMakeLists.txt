cmake_minimum_required(VERSION 3.8)
# ROS 2 Jazzy's tf2_msgs/msg/TFMessage, for the PyPI wheels, which lack tf2_msgs.
# The .msg text is the upstream one, so the type hash is the one RViz, Foxglove and
# the ros2 CLI expect. Only TFMessage: qf publishes /tf and uses nothing else of tf2.
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

# the same fix of the wheels' CMake targets as qf_interfaces needs (one copy, there)
include(${CMAKE_CURRENT_SOURCE_DIR}/../qf_interfaces/cmake/relocate_imported_includes.cmake)
qf_relocate_imported_includes()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
