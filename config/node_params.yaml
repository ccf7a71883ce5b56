# vehicle_sim_node parameters with their defaults (docs/NODE.md).
# Use: vehicle_sim_node --ros-args --params-file config/node_params.yaml
# (ros2 run vehicle_sim vehicle_sim_node --ros-args --params-file $(ros2 pkg prefix vehicle_sim)/share/vehicle_sim/config/node_params.yaml)
/**:
  ros__parameters:
    vehicle: sedan_macpherson      # config/vehicles/<name>.yaml or a path (read-only)
    integrator: ab2                # euler | ab2 | ab3 | rk4 | am-pece (read-only)
    tire_model: ""                 # transient | steady (the paper's steady-slip Gim); "" = the vehicle file's (read-only)
    step_size: 0.002               # s, one step per step_size of wall clock (read-only)
    road: ""                       # road_from_spec() spec; "" = flat ground (read-only)
    initial_speed: 0.0             # m/s (read-only)
    initial_x: 0.0                 # m (read-only)
    initial_y: 0.0                 # m (read-only)
    initial_yaw: 0.0               # rad (read-only)
    odom_rate: 100.0               # Hz, must divide 1/step_size; 0 = off
    imu_rate: 100.0
    wheel_states_rate: 100.0
    tire_states_rate: 100.0
    applied_inputs_rate: 100.0     # live topic; bags hold every step regardless
    clock_rate: 500.0              # only when publish_clock
    run_mode: realtime             # realtime | fast | lockstep (read-only)
    real_time_factor: 0.0          # fast: simulated s per wall s; 0 = as fast as possible (read-only)
    control_period: 0.01           # lockstep: simulated s per command set (whole steps) (read-only)
    publish_clock: true            # /clock for nodes with use_sim_time:=true
    time_origin: zero              # zero | wall: sim time starts at 0 or at the wall time of start-up (read-only)
    publish_tf: true               # /tf odom -> base_link at the odom rate, odom stamp
    odom_frame: odom               # (read-only)
    base_frame: base_link          # sprung-mass CG (read-only)
    imu_frame: imu_link            # (read-only)
    initial_pose_keeps_speed: false  # /initialpose: keep the forward speed (false: at rest)
    command_timeout: 0.5           # s without any valid command -> throttle 0, brake timeout_brake; 0 = off
    timeout_brake: 0.5             # 0..1
    record: ""                     # bag directory; "" = no recording (read-only)
    storage_preset_profile: none   # none (rosbag2's default: uncompressed) | zstd_fast | zstd_small
    input_convention: float64      # float64 | float32 | float64_normalized | float32_normalized | joy | twist | twist_stamped | ackermann | autoware (read-only)
    out_of_range: clamp            # clamp | reject (read-only)
    max_command_rate: 1000.0       # messages/s per command topic before rejection (read-only)
    joy_steering_axis: 0
    joy_throttle_axis: 5
    joy_brake_axis: 2
    joy_steering_range: [0.0, 1.0]   # [value at centre, value at full left]
    joy_throttle_range: [1.0, -1.0]  # [released, fully pressed]
    joy_brake_range: [1.0, -1.0]
    joy_deadband: 0.0
    joy_deadman_button: -1         # -1 = no deadman
    max_catchup_steps: 250          # 0.5 s at 2 ms
    spin_margin: 0.0003            # s
    realtime_priority: -1          # SCHED_FIFO priority of the stepping thread; -1 = auto (10 where allowed), 0 = off (read-only)
    fifo_spin_margin: 0.0          # s spun before each deadline under SCHED_FIFO (read-only)
    cpu_affinity: -1               # pin the stepping thread to this CPU; -1 = any (read-only)
    sched_slice: 0.0001            # EEVDF slice of the stepping thread, s; 0 = kernel default (read-only)
    pose_variance: 1.0e-9
    twist_variance: 1.0e-9
    imu_variance: 1.0e-9
    timing_report: ""              # JSON timing statistics written at shutdown (read-only)
    # sensor realism, opt-in (docs/NODE.md "Actuator and sensor realism"; read-only; 0 = off)
    sensor_seed: 0                 # noise seed (recorded in the bag)
    imu_gyro_noise_density: 0.0    # rad/s/sqrt(Hz)
    imu_gyro_random_walk: 0.0      # rad/s^2/sqrt(Hz), bias random walk
    imu_accel_noise_density: 0.0   # m/s^2/sqrt(Hz)
    imu_accel_random_walk: 0.0     # m/s^3/sqrt(Hz), bias random walk
    odom_position_noise: 0.0       # m, standard deviation per axis
    odom_orientation_noise: 0.0    # rad
    odom_linear_velocity_noise: 0.0   # m/s
    odom_angular_velocity_noise: 0.0  # rad/s
    odom_delay: 0.0                # s (whole steps; stamped with the measurement time)
    imu_delay: 0.0
    wheel_states_delay: 0.0
    tire_states_delay: 0.0
