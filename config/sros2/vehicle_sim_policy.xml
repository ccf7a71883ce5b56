<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access-control policy for vehicle_sim (docs/NODE.md, Security and exposure).
     Two enclaves: the plant, and the one enclave allowed to drive it. With the governance
     that `ros2 security create_keystore` writes (no unauthenticated participants, read and
     write access control on every topic), a participant of any other enclave, or none,
     cannot publish commands, call ~/reset or ~/pause, or set parameters.
     Names are relative to the profile's namespace (/vehicle, the node's default); a node
     started with another namespace needs its own copy with ns changed.
     test/test_node_exposure.py checks this file against the node's interface. -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/vehicle/vehicle_sim">
      <profiles>
        <profile ns="/vehicle" node="vehicle_sim">
          <topics subscribe="ALLOW">
            <topic>cmd/steering</topic>
            <topic>cmd/throttle</topic>
            <topic>cmd/brake</topic>
            <topic>cmd/joy</topic>
            <topic>cmd_vel</topic>
            <topic>cmd/ackermann</topic>
            <topic>control_cmd</topic>
            <topic>/initialpose</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>odom</topic>
            <topic>imu</topic>
            <topic>wheel_states</topic>
            <topic>tire_states</topic>
            <topic>applied_inputs</topic>
            <topic>robot_description</topic>
            <topic>/clock</topic>
            <topic>/diagnostics</topic>
            <topic>/tf</topic>
            <topic>/tf_static</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~reset</service>
            <service>~pause</service>
            <service>~step</service>
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/vehicle/controller">
      <profiles>
        <profile ns="/vehicle" node="controller">
          <topics publish="ALLOW">
            <topic>cmd/steering</topic>
            <topic>cmd/throttle</topic>
            <topic>cmd/brake</topic>
            <topic>cmd/joy</topic>
            <topic>cmd_vel</topic>
            <topic>cmd/ackermann</topic>
            <topic>control_cmd</topic>
            <topic>/initialpose</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>odom</topic>
            <topic>imu</topic>
            <topic>wheel_states</topic>
            <topic>tire_states</topic>
            <topic>applied_inputs</topic>
            <topic>robot_description</topic>
            <topic>/clock</topic>
            <topic>/diagnostics</topic>
            <topic>/tf</topic>
            <topic>/tf_static</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services request="ALLOW">
            <service>vehicle_sim/reset</service>
            <service>vehicle_sim/pause</service>
            <service>vehicle_sim/step</service>
            <service>vehicle_sim/describe_parameters</service>
            <service>vehicle_sim/get_parameter_types</service>
            <service>vehicle_sim/get_parameters</service>
            <service>vehicle_sim/list_parameters</service>
            <service>vehicle_sim/set_parameters</service>
            <service>vehicle_sim/set_parameters_atomically</service>
          </services>
          <services reply="ALLOW">  <!-- the controller node's own parameter services -->
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
