"""vehicle_sim: real-time 15-DOF multibody vehicle plant (after SAE 953763).

`vehicle_sim.model` is the physics (no ROS); `vehicle_sim.node` the rclpy shell;
`vehicle-sim` (vehicle_sim.cli) the offline command line.
"""
__version__ = '0.1.0'  # keep equal to package.xml <version> (test_install_layout checks)
