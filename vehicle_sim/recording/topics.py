"""The node's topics in one table: name (relative to the node namespace unless absolute),
message type, QoS and direction. The live node, the offline run and the replay all use it so a
bag recorded live and a bag written offline carry the same topic names, types and QoS.

QoS choices (see docs/NODE.md):
- command subscriptions: best effort, keep last 10, volatile. A best-effort reader matches both
  reliable and best-effort writers, so any controller can drive the node; for a plant that
  holds the last value a lost command sample is superseded by the next one anyway.
- published outputs: reliable, keep last 10, volatile: the defaults of `ros2 topic echo|hz`,
  rqt, PlotJuggler and Foxglove bridge, so they all match without options.
- /clock: reliable, keep last 1. rclpy/rclcpp time sources subscribe best effort depth 1;
  a reliable writer matches those and reliable readers (e.g. `ros2 topic echo /clock`).
- In bag metadata the recorded QoS is what a `ros2 bag play` should offer: reliable for all
  (a reliable writer matches best-effort and reliable readers).

This module does not import rclpy; `qos_profile()` imports it lazily.
"""
from dataclasses import dataclass, field

# rosbag2 writes "infinite" durations this way in metadata.yaml (v9) and MCAP channel metadata.
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def qos_dict(reliability='reliable', depth=10, durability='volatile', history='keep_last'):
    """A QoS profile in rosbag2 v9 `offered_qos_profiles` form (plain dict, YAML-ready)."""
    return {
        'history': history,
        'depth': int(depth),
        'reliability': reliability,
        'durability': durability,
        'deadline': dict(_INFINITE),
        'lifespan': dict(_INFINITE),
        'liveliness': 'automatic',
        'liveliness_lease_duration': dict(_INFINITE),
        'avoid_ros_namespace_conventions': False,
    }


QOS_COMMAND = qos_dict('best_effort', 10)      # subscriptions: accept reliable and best-effort writers
QOS_OUTPUT = qos_dict('reliable', 10)          # publications: what echo/hz/bag/Foxglove expect
QOS_CLOCK = qos_dict('reliable', 1)
QOS_RECORDED = qos_dict('reliable', 10)        # offered QoS written into bags (what `play` offers)
QOS_TF = qos_dict('reliable', 100)             # /tf: tf2_ros TransformBroadcaster's profile
# /tf_static and robot_description: latched, a late subscriber gets the last message (the
# tf2_ros StaticTransformBroadcaster and robot_state_publisher profile)
QOS_LATCHED = qos_dict('reliable', 1, 'transient_local')


@dataclass(frozen=True)
class TopicSpec:
    key: str               # stable identifier used in code ('odom', 'cmd_steering', ...)
    name: str              # relative to the node namespace, or absolute ('/clock')
    type_name: str         # ROS 2 type, 'pkg/msg/Name'
    direction: str         # 'in' (command to the plant), 'out' (published), 'rec' (bag only)
    qos: dict = field(default_factory=lambda: dict(QOS_OUTPUT))
    description: str = ''


# Outputs (published, and recorded as published).
OUTPUT_TOPICS = (
    TopicSpec('odom', 'odom', 'nav_msgs/msg/Odometry', 'out', QOS_OUTPUT,
              'pose of base_link in odom, twist in base_link (REP-105)'),
    TopicSpec('imu', 'imu', 'sensor_msgs/msg/Imu', 'out', QOS_OUTPUT,
              'frame imu_link: specific force incl. gravity reaction, angular rate, orientation'),
    TopicSpec('wheel_states', 'wheel_states', 'sensor_msgs/msg/JointState', 'out', QOS_OUTPUT,
              'wheel spin angle/rate/net torque, steer angles, suspension travel'),
    TopicSpec('tire_states', 'tire_states', 'sensor_msgs/msg/JointState', 'out', QOS_OUTPUT,
              'per corner: normal load, slip ratio, slip angle, Fx, Fy, Mz (named values in position[])'),
    TopicSpec('applied_inputs', 'applied_inputs', 'std_msgs/msg/Float64MultiArray', 'out', QOS_OUTPUT,
              '[steering_wheel_angle rad, throttle 0..1, brake 0..1] used by the step; '
              'recorded every step at the step start time'),
    TopicSpec('clock', '/clock', 'rosgraph_msgs/msg/Clock', 'out', QOS_CLOCK,
              'simulation time (when publish_clock)'),
    TopicSpec('diagnostics', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'out', QOS_OUTPUT,
              'timing, inputs, rejections, recording status at 1 Hz'),
)

# The plant in a ROS graph (docs/ROS_GRAPH.md): messages from msg_adapters.tf and
# vehicle_sim.robot_description. tf2_msgs is not in the PyPI wheels (make setup builds it).
GRAPH_TOPICS = (
    TopicSpec('tf', '/tf', 'tf2_msgs/msg/TFMessage', 'out', QOS_TF,
              'odom -> base_link: the odom pose, with the odom stamp'),
    TopicSpec('tf_static', '/tf_static', 'tf2_msgs/msg/TFMessage', 'out', QOS_LATCHED,
              'base_link -> imu_link, rear_axle: once at start-up'),
    TopicSpec('robot_description', 'robot_description', 'std_msgs/msg/String', 'out', QOS_LATCHED,
              'URDF of the vehicle file; joint names = wheel_states names'),
)

# The outputs that carry the plant's state: what `vehicle-sim run` writes besides the
# applied inputs, and what a replay compares.
STATE_KEYS = ('odom', 'imu', 'wheel_states', 'tire_states')

# Recorded only (not published): the node's service calls that change the run, as
# std_msgs/String 'reset' / 'pause' / 'resume' logged at the simulation time they took
# effect ('reset': before the step starting then). Replay applies 'reset'.
EVENTS_TOPIC = TopicSpec('events', 'vehicle_sim/events', 'std_msgs/msg/String', 'rec', QOS_RECORDED,
                         "service calls that changed the run: 'reset', 'pause', 'resume'")
EVENT_RESET, EVENT_PAUSE, EVENT_RESUME = 'reset', 'pause', 'resume'

# Command inputs per input convention (msg_adapters.inputs picks the converter).
_FLOAT_COMMANDS = (('cmd_steering', 'cmd/steering', 'steering-wheel angle, rad, + = left'),
                   ('cmd_throttle', 'cmd/throttle', 'accelerator pedal 0..1'),
                   ('cmd_brake', 'cmd/brake', 'brake pedal 0..1'))

# Motion conventions (msg_adapters.motion: targets -> pedals by the built-in controller): one topic each
MOTION_COMMANDS = {
    'twist': ('cmd_twist', 'cmd_vel', 'geometry_msgs/msg/Twist',
              'nav2: linear.x target speed m/s, angular.z target yaw rate rad/s (+ = left)'),
    'twist_stamped': ('cmd_twist', 'cmd_vel', 'geometry_msgs/msg/TwistStamped',
                      'nav2 (stamped): twist.linear.x speed m/s, twist.angular.z yaw rate rad/s'),
    'ackermann': ('cmd_ackermann', 'cmd/ackermann', 'ackermann_msgs/msg/AckermannDriveStamped',
                  'F1TENTH: drive.speed m/s, drive.steering_angle road-wheel rad, its velocity, '
                  'acceleration limit'),
    'autoware': ('cmd_control', 'control_cmd', 'autoware_control_msgs/msg/Control',
                 'Autoware: longitudinal velocity + acceleration, lateral steering_tire_angle + rate'),
}

INPUT_CONVENTIONS = ('float64', 'float32', 'float64_normalized', 'float32_normalized', 'joy') + tuple(MOTION_COMMANDS)


def command_topics(convention='float64'):
    """Command topics (direction 'in') for an input convention (see INPUT_CONVENTIONS)."""
    if convention not in INPUT_CONVENTIONS:
        raise ValueError(f'unknown input_convention {convention!r}; expected one of {INPUT_CONVENTIONS}')
    if convention in MOTION_COMMANDS:
        key, name, type_name, text = MOTION_COMMANDS[convention]
        return (TopicSpec(key, name, type_name, 'in', QOS_COMMAND, text),)
    if convention == 'joy':
        return (TopicSpec('cmd_joy', 'cmd/joy', 'sensor_msgs/msg/Joy', 'in', QOS_COMMAND,
                          'gamepad: steering/throttle/brake axes (mapping by parameters)'),)
    type_name = 'std_msgs/msg/Float32' if convention.startswith('float32') else 'std_msgs/msg/Float64'
    specs = []
    for key, name, text in _FLOAT_COMMANDS:
        if key == 'cmd_steering' and convention.endswith('normalized'):
            text = 'normalized steering -1..1 (+1 = full left lock)'
        specs.append(TopicSpec(key, name, type_name, 'in', QOS_COMMAND, text))
    return tuple(specs)


def run_setup(vehicle, integrator, step, initial_speed, initial_pose, road, input_convention=None,
              frames=None, tire_model=None, sensors=None):
    """metadata.yaml custom_data entries (`vehicle_sim.*`) that let `vehicle-sim replay`
    rebuild the plant that made a bag (step s, initial_speed m/s, initial_pose (x, y, yaw));
    frames: the message frame names ({odom_frame, base_frame, imu_frame}), written only where
    they differ from the defaults (REP-105 names); sensors: vehicle_sim.sensors.SensorSettings
    (noise settings and seed), written when enabled; platform: model.jit.float_platform()."""
    import json
    from vehicle_sim.model.jit import float_platform
    setup = {'vehicle': str(vehicle), 'integrator': str(integrator), 'step': repr(float(step)),
             'initial_speed': repr(float(initial_speed)),
             'initial_pose': json.dumps([float(v) for v in initial_pose]),
             'road': (road or 'flat') if isinstance(road, str) or not road else json.dumps(road)}
    setup['platform'] = float_platform()     # where the same inputs give the same bits
    if input_convention is not None:
        setup['input_convention'] = str(input_convention)
    if tire_model not in (None, 'transient'):           # the default stays unwritten
        setup['tire_model'] = str(tire_model)
    custom = {k: v for k, v in (frames or {}).items() if DEFAULT_FRAMES.get(k) != v}
    if custom:
        setup['frames'] = json.dumps(custom, sort_keys=True)
    if sensors is not None and sensors.enabled:
        setup['sensors'] = sensors.to_json()
    return {f'vehicle_sim.{key}': value for key, value in setup.items()}


DEFAULT_FRAMES = {'odom_frame': 'odom', 'base_frame': 'base_link', 'imu_frame': 'imu_link'}

# /initialpose (RViz "2D Pose Estimate", Autoware, F1TENTH): recorded as received, plus an event
INITIAL_POSE_TOPIC = TopicSpec('initialpose', '/initialpose', 'geometry_msgs/msg/PoseWithCovarianceStamped',
                               'in', QOS_RECORDED, 'place the car at this pose (x, y, yaw)')
EVENT_INITIAL_POSE = 'initialpose'


def initial_pose_event(pose, speed):
    """Event text of a placement: 'initialpose x y yaw speed' (repr floats: exact)."""
    return ' '.join([EVENT_INITIAL_POSE] + [repr(float(v)) for v in (*pose, speed)])


def parse_event(text):
    """An events-topic text -> (kind, payload): ('reset', None), ('pause', None),
    ('initialpose', ((x, y, yaw), speed)), or (text, None) for anything else."""
    kind, _, rest = str(text).partition(' ')
    if kind == EVENT_INITIAL_POSE:
        try:
            x, y, yaw, speed = (float(v) for v in rest.split())
            return kind, ((x, y, yaw), speed)
        except ValueError:
            return text, None
    return kind, None


def output_topic(key):
    """The output TopicSpec with this key."""
    for spec in OUTPUT_TOPICS:
        if spec.key == key:
            return spec
    raise KeyError(key)


def resolve(name, namespace='/vehicle'):
    """Absolute topic name: `name` if absolute, else under `namespace` ('' or '/' = root)."""
    if name.startswith('/'):
        return name
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{ns}/{name}'


def qos_profile(qos):
    """rclpy QoSProfile from a qos_dict (lazy rclpy import: this module stays ROS-free)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST if qos['history'] == 'keep_last' else HistoryPolicy.KEEP_ALL,
        depth=qos['depth'],
        reliability=(ReliabilityPolicy.RELIABLE if qos['reliability'] == 'reliable'
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if qos['durability'] == 'transient_local'
                    else DurabilityPolicy.VOLATILE),
    )
