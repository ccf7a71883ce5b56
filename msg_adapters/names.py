"""Names shared by the messages, the TF tree and the URDF (no ROS imports).

Corner order everywhere: front_left, front_right, rear_left, rear_right. The wheel_states
JointState, the URDF joints and robot_state_publisher meet on these joint names.
"""
CORNERS = ('front_left', 'front_right', 'rear_left', 'rear_right')
WHEEL_JOINTS = tuple(f'{c}_wheel' for c in CORNERS)            # spin, continuous
STEER_JOINTS = tuple(f'{c}_steer' for c in CORNERS)            # road-wheel steer, revolute
SUSPENSION_JOINTS = tuple(f'{c}_suspension' for c in CORNERS)  # travel, prismatic
WHEEL_STATE_NAMES = WHEEL_JOINTS + STEER_JOINTS + SUSPENSION_JOINTS

# Default frame names (REP-105); the node takes them as parameters.
ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'
IMU_FRAME = 'imu_link'
REAR_AXLE_FRAME = 'rear_axle'    # fixed: on the ground under the rear-axle centre
