# Default comparison tolerances for `vehicle-sim replay` (docs/REPLAY.md).
#
# Purpose: regression check of the plant's response, run to run. A replay of a bag with the
# same model version reproduces it exactly (every error is 0). These limits are meant to pass
# differences an engineer would call numerically identical (another CPU, BLAS or numpy
# version) and to fail any change of behaviour one would notice on a plot. They are absolute,
# in the signal's SI unit, and apply to the whole run (RMS) and to its worst instant (max).
#
# Signal names are '<topic>:<field path>' (see vehicle_sim/replay/signals.py):
#   /vehicle/odom:pose.pose.position.x   /vehicle/odom:pose.pose.orientation.yaw
#   /vehicle/imu:linear_acceleration.y   /vehicle/wheel_states:velocity[front_left_wheel]
#   /vehicle/tire_states:position[rear_right_fy]
# Keys per rule: match (a pattern or a list of them: '*' any characters, '?' one character,
# everything else literal, brackets included; the first rule that matches wins), rms, max, nrms
# (RMS / reference peak-to-peak, dimensionless), atol (max error at or below this passes
# outright), skip (true: not compared). A limit left out is not checked.
version: 1

# Signals no rule matches: 1 % normalised RMS error.
default:
  nrms: 0.01
  atol: 1.0e-9

rules:
  # -- odometry (nav_msgs/Odometry), base_link in odom ----------------------------------
  - match: ["*:pose.pose.position.x", "*:pose.pose.position.y"]
    rms: 0.05        # m
    max: 0.20        # m
  - match: "*:pose.pose.position.z"
    rms: 0.002       # m
    max: 0.01        # m
  - match: "*orientation.roll"          # odom and imu orientation
    rms: 0.001       # rad (0.06 deg)
    max: 0.005       # rad
  - match: "*orientation.pitch"
    rms: 0.001       # rad
    max: 0.005       # rad
  - match: "*orientation.yaw"
    rms: 0.005       # rad (0.3 deg), unwrapped
    max: 0.02        # rad
  - match: "*:twist.twist.linear.x"
    rms: 0.02        # m/s
    max: 0.10        # m/s
  - match: ["*:twist.twist.linear.y", "*:twist.twist.linear.z"]
    rms: 0.01        # m/s
    max: 0.05        # m/s
  - match: "*:twist.twist.angular.?"
    rms: 0.005       # rad/s
    max: 0.02        # rad/s
  # -- IMU (sensor_msgs/Imu) ---------------------------------------------------------------
  - match: "*:linear_acceleration.?"
    rms: 0.05        # m/s^2
    max: 0.5         # m/s^2
  - match: "*:angular_velocity.?"
    rms: 0.005       # rad/s
    max: 0.02        # rad/s
  # -- wheel states (sensor_msgs/JointState) -----------------------------------------------
  - match: "*:position[*_wheel]"        # spin angle, accumulates over the run
    rms: 0.2         # rad (6 cm of rolling at 0.31 m radius)
    max: 0.7         # rad
  - match: "*:velocity[*_wheel]"        # spin rate
    rms: 0.1         # rad/s
    max: 0.5         # rad/s
  - match: "*:effort[*_wheel]"          # net applied wheel torque, drive + brake
    rms: 5.0         # N m
    max: 25.0        # N m
  - match: "*:position[*_steer]"        # road-wheel steer angle
    rms: 2.0e-4      # rad (0.01 deg)
    max: 1.0e-3      # rad
  - match: "*:velocity[*_steer]"        # backward difference over the publish interval
    rms: 0.01        # rad/s
    max: 0.05        # rad/s
  - match: "*:position[*_suspension]"   # travel, + bump
    rms: 5.0e-4      # m
    max: 2.0e-3      # m
  - match: "*:velocity[*_suspension]"
    rms: 0.005       # m/s
    max: 0.03        # m/s
  - match: ["*:effort[*_steer]", "*:effort[*_suspension]"] # NaN by design (steer/suspension joints have no torque)
    skip: true
  # -- tire states (sensor_msgs/JointState, values in position[]) --------------------------
  - match: "*:position[*_normal_load]"
    rms: 25.0        # N
    max: 100.0       # N
  - match: "*:position[*_slip_ratio]"
    rms: 0.002       # -
    max: 0.01        # -
  - match: "*:position[*_slip_angle]"
    rms: 5.0e-4      # rad
    max: 2.0e-3      # rad
  - match: ["*:position[*_fx]", "*:position[*_fy]"]
    rms: 25.0        # N
    max: 100.0       # N
  - match: "*:position[*_mz]"
    rms: 2.0         # N m
    max: 10.0        # N m
