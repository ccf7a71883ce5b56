rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    vehicle_sim.initial_pose: '[0.0, 0.0, 0.0]'
    vehicle_sim.initial_speed: '15.0'
    vehicle_sim.integrator: ab2
    vehicle_sim.platform: x86_64 znver3+12eeeaba glibc-2.36 numpy-2.4.6 
      numba-0.68.1
    vehicle_sim.road: flat
    vehicle_sim.step: '0.002'
    vehicle_sim.vehicle: sedan_macpherson
  duration:
    nanoseconds: 4000000000
  files:
  - duration:
      nanoseconds: 4000000000
    message_count: 1407
    path: ecu_commands.db3
    starting_time:
      nanoseconds_since_epoch: 1767607200000000000
  message_count: 1407
  relative_file_paths:
  - ecu_commands.db3
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1767607200000000000
  storage_identifier: sqlite3
  topics_with_message_count:
  - message_count: 201
    topic_metadata:
      name: /ecu/steer_cmd
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Float32
      type_description_hash: 
        RIHS01_7170d3d8f841f7be3172ce5f4f59f3a4d7f63b0447e8b33327601ad64d83d6e2
  - message_count: 201
    topic_metadata:
      name: /ecu/accel_pedal
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Float32
      type_description_hash: 
        RIHS01_7170d3d8f841f7be3172ce5f4f59f3a4d7f63b0447e8b33327601ad64d83d6e2
  - message_count: 201
    topic_metadata:
      name: /ecu/brake_pedal
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Float32
      type_description_hash: 
        RIHS01_7170d3d8f841f7be3172ce5f4f59f3a4d7f63b0447e8b33327601ad64d83d6e2
  - message_count: 201
    topic_metadata:
      name: /vehicle/odom
      offered_qos_profiles: []
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 201
    topic_metadata:
      name: /vehicle/imu
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 201
    topic_metadata:
      name: /vehicle/wheel_states
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 201
    topic_metadata:
      name: /vehicle/tire_states
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
