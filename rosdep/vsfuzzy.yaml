# rosdep keys of the vsfuzzy packages that rosdistro's rosdep/python.yaml does not define: libraries
# published on PyPI only, named after rosdistro's `python3-<name>-pip` convention.  Point rosdep at
# this file to resolve them (README, "With an apt-installed ROS 2 Jazzy"):
#   echo "yaml file://$PWD/rosdep/vsfuzzy.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-vsfuzzy.list
#   rosdep update && rosdep install --from-paths src --ignore-src -y
# The versions the project is tested with are pinned in requirements/python.txt.
python3-can-pip:
  debian:
    pip:
      packages: ['python-can[multicast]']
  ubuntu:
    pip:
      packages: ['python-can[multicast]']
python3-canopen-pip:
  debian:
    pip:
      packages: [canopen]
  ubuntu:
    pip:
      packages: [canopen]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
python3-optuna-pip:
  debian:
    pip:
      packages: [optuna]
  ubuntu:
    pip:
      packages: [optuna]
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
