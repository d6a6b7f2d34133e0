cmake_minimum_required(VERSION 3.8)
project(qf_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/VirtualLeaderCommand.msg"
  "msg/CommandRelay.msg"
  "msg/ControlInput.msg"
  "msg/AgentStatus.msg"
  "msg/GroundStationStatus.msg"
  "msg/LockstepAck.msg"
  "msg/LockstepSubscribers.msg"
  "srv/Reconfigure.srv"
  "srv/Membership.srv"
  "action/Takeoff.action"
  "action/GoTo.action"
  "action/FollowPath.action"
  "action/Land.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs action_msgs
)

include(cmake/relocate_imported_includes.cmake)
qf_relocate_imported_includes()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
