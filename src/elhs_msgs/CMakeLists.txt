cmake_minimum_required(VERSION 3.8)
project(elhs_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/CylinderState.msg"
  "msg/ValveCommand.msg"
  "msg/ObserverEstimate.msg"
  "msg/ControllerStatus.msg"
  "msg/PlantGroundTruth.msg"
  "msg/BridgeStatus.msg"
  "msg/BoundedSample.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
