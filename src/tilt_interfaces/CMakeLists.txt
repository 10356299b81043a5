cmake_minimum_required(VERSION 3.8)
project(tilt_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

# The .msg/.srv files below are the one source of truth for the suite's messages;
# tilt_msgs_py.definitions reads the same files for ROS-free (MCAP) use.
set(msg_files
  "msg/ModelBatch.msg"
  "msg/OptimizerProgress.msg"
  "msg/NetworkDescription.msg"
  "msg/RunConfig.msg"
  "msg/RunResult.msg"
  "msg/StateCommand.msg"
  "msg/ControlCommand.msg"
)
set(srv_files
  "srv/EvaluateModel.srv"
  "srv/PredictForward.srv"
  "srv/SolveInverse.srv"
  "srv/RunCase.srv"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  ${srv_files}
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
