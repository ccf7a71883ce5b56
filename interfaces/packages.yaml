# Interface packages a ROS 2 Jazzy install has (apt: ros-jazzy-tf2-msgs, ros-jazzy-ackermann-msgs,
# ros-jazzy-autoware-control-msgs) but the PyPI wheels lack. Only the upstream .msg files are
# vendored (interfaces/<name>/msg/, unchanged, with the upstream LICENSE beside them);
# tools/build_interfaces.py writes package.xml + CMakeLists.txt from this table and builds
# them with the rosidl generator wheels into a wheel-based venv (`make setup`).
# A real Jazzy install never runs this: there the packages come from apt (package.xml exec_depend).
# Same .msg text => same RIHS01 type hash as the apt packages, so the types interoperate.
tf2_msgs:
  version: 0.36.4
  license: BSD-3-Clause
  description: tf2 transform messages (only the .msg part of tf2_msgs)
  source: https://github.com/ros2/geometry2 tf2_msgs/msg, branch jazzy, commit c016de4a4041ff6945aae1c287f2b3ebb86ce33a
ackermann_msgs:
  version: 2.0.2
  license: BSD-3-Clause
  description: ROS 2 messages for robots using Ackermann steering
  source: https://github.com/ros-drivers/ackermann_msgs msg, branch ros2, commit d23a40a9b4da01e70ab28ebe7f5cb865ef99d025
autoware_control_msgs:
  version: 1.12.0
  license: Apache-2.0
  description: Autoware control messages
  source: https://github.com/autowarefoundation/autoware_msgs autoware_control_msgs/msg, branch main, commit f54db16ea4825616e5f5eace7335742559071d3c
