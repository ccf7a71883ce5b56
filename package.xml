<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vehicle_sim</name>
  <version>0.1.0</version>
  <description>
    Real-time 15-DOF multibody vehicle plant (after SAE 953763): a ROS 2 node that
    integrates the model at a fixed 2 ms step, records MCAP, and runs offline for
    scenario runs, bag replay and validation.
  </description>
  <maintainer email="vehicle_sim@example.com">vehicle_sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- Not in the PyPI wheels: a wheel venv builds these three from interfaces/ (make setup). -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>ackermann_msgs</exec_depend>
  <exec_depend>autoware_control_msgs</exec_depend>
  <!-- launch/vehicle_sim.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- mcap, mcap-ros2-support and rosbags have no rosdep keys: colcon users
       `pip install mcap mcap-ros2-support rosbags` (see README.md).
       scipy (validation only) and matplotlib (plots only) are optional. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>urdfdom_py</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
