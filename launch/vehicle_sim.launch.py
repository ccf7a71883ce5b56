"""The plant and its robot model: vehicle_sim_node + robot_state_publisher.

    ros2 launch vehicle_sim vehicle_sim.launch.py [vehicle:=sedan_macpherson] [record:=DIR]
        [use_sim_time:=true] [namespace:=vehicle] [params_file:=FILE]

- vehicle_sim_node (namespace `namespace`) with `params_file` (default: the installed
  config/node_params.yaml), then `vehicle` and `record` on top. It publishes odom, imu,
  wheel_states, /tf (odom -> base_link), /tf_static, robot_description and /clock.
- robot_state_publisher in the same namespace, fed with the URDF of the same vehicle file
  (vehicle_sim.robot_description.urdf, the text the node publishes) and with wheel_states as its
  joint_states, so /tf carries base_link -> every wheel (steer, travel, spin). Its own copy of
  robot_description is remapped away: the node is the one publisher of <namespace>/robot_description.
- use_sim_time (default true): robot_state_publisher (and any node you add) follows the plant's
  /clock, and the plant publishes /clock. false: consumers run on wall time, so the plant starts its
  simulation time at the wall-clock time of start-up (time_origin: wall) and stamps stay plausible.
  The plant itself never takes use_sim_time: it is the clock.
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'vehicle_sim'


def _default_params_file():
    from vehicle_sim.paths import config_dir
    return os.path.join(str(config_dir()), 'node_params.yaml')


def _nodes(context):
    from vehicle_sim.robot_description import urdf

    def arg(name):
        return LaunchConfiguration(name).perform(context)

    vehicle, record, namespace = arg('vehicle'), arg('record'), arg('namespace')
    use_sim_time = arg('use_sim_time') == 'true'        # the argument's choices: true | false
    params_file = arg('params_file') or _default_params_file()
    plant_overrides = {'vehicle': vehicle, 'record': record}
    if use_sim_time:
        plant_overrides['publish_clock'] = True          # whatever the params file says
    else:
        plant_overrides['time_origin'] = 'wall'
    return [
        Node(package=PACKAGE, executable='vehicle_sim_node', name='vehicle_sim',
             namespace=namespace, output='screen',
             parameters=[params_file, plant_overrides]),
        Node(package='robot_state_publisher', executable='robot_state_publisher',
             name='robot_state_publisher', namespace=namespace, output='screen',
             parameters=[{'robot_description': urdf(vehicle), 'use_sim_time': use_sim_time}],
             remappings=[('joint_states', 'wheel_states'),
                         ('robot_description', 'robot_state_publisher/robot_description')]),
    ]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('vehicle', default_value='sedan_macpherson',
                              description='vehicle file: a name in config/vehicles or a path'),
        DeclareLaunchArgument('record', default_value='',
                              description='bag directory to record to; empty = no recording'),
        DeclareLaunchArgument('use_sim_time', default_value='true', choices=['true', 'false'],
                              description='consumers follow the plant /clock (true) or wall time'),
        DeclareLaunchArgument('namespace', default_value='vehicle',
                              description='namespace of the plant and its robot_state_publisher'),
        DeclareLaunchArgument('params_file', default_value='',
                              description='node parameters (default: installed config/node_params.yaml)'),
        OpaqueFunction(function=_nodes),
    ])
