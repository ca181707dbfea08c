cmake_minimum_required(VERSION 3.16)
project(vsfuzzy_msgs C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/JointControlState.msg"
  "msg/ControllerState.msg"
  "msg/TipDisturbance.msg"
  "msg/PlannerStatus.msg"
  "msg/JointAcceleration.msg"
  "msg/ReferenceInterval.msg"
  "msg/ModelEstimates.msg"
  "srv/ResetSim.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)

if(BUILD_TESTING)
  # The Python tests (messages over real DDS, the ROS linters) through ctest, so that
  # `colcon test --packages-select vsfuzzy_msgs` runs them.
  find_package(ament_cmake_pytest REQUIRED)
  ament_add_pytest_test(test_msgs_over_dds test/test_msgs_over_dds.py TIMEOUT 120)
  ament_add_pytest_test(test_flake8 test/test_flake8.py)
  ament_add_pytest_test(test_pep257 test/test_pep257.py)
endif()
ament_package()

# ROS 2 wheels from PyPI export imported targets whose include directories point at the wheel
# builder's machine; CMake's generate step rejects them.  The fix only removes directories that do
# not exist, so a build against /opt/ros/jazzy from apt is unaffected.
include(cmake/drop_missing_include_dirs.cmake)
