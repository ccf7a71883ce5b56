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
  source: https://github.com/ros2/geometry2 tf2_msgs/msg, branch jazzy at commit 646342c6164e837d69460e3d28e7a025396544f6
ackermann_msgs:
  version: 2.0.2
  license: BSD-3-Clause
  description: ROS 2 messages for robots using Ackermann steering
  source: https://github.com/ros-drivers/ackermann_msgs msg, branch ros2 at commit f61ddd8978bc1604b8beab958bb057ed344225d0
autoware_control_msgs:
  version: 1.12.0
  license: Apache-2.0
  description: Autoware control messages
  source: https://github.com/autowarefoundation/autoware_msgs autoware_control_msgs/msg, branch main at commit 7025d8f7df0ead43037d86f8a4ffda8b397d0293
