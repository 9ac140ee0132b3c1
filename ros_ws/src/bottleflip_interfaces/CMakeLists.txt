cmake_minimum_required(VERSION 3.8)
project(bottleflip_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GripperEvent.msg"
  "msg/ReleaseState.msg"
  "msg/ThrowOutcome.msg"
  "msg/CapDetection.msg"
  "msg/ThrowCorrection.msg"
  "srv/PlanThrow.srv"
  "srv/PlanRelease.srv"
  "srv/PlanSwing.srv"
  "srv/PlanGrasp.srv"
  "srv/ExecuteTrajectory.srv"
  "srv/ResetScene.srv"
  "srv/Throw.srv"
  "srv/StartRecording.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs sensor_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
