"""The node's parameters as data: one table (`SPECS`) of name, default (its type), range,
choices, description and whether it can be changed at run time.

From the table come the rclpy declarations and ParameterDescriptors (`declare`, what
`ros2 param describe` shows), the frozen `Settings` object the node reads (attributes, no
string lookups in the stepping loop; a run-time change swaps in a new one) and the
parameter table of docs/NODE.md (`python -m vehicle_sim.node.params --write docs/NODE.md`;
test/test_node_params.py fails when the two differ). config/node_params.yaml lists the same
names with the defaults. No rclpy import at module level.
"""
import dataclasses
import math
import sys
from dataclasses import dataclass

from msg_adapters.inputs import CONVENTIONS
from vehicle_sim import sensors
from vehicle_sim.recording.presets import DEFAULT_STORAGE_PRESET, STORAGE_PRESETS

RATE_KEYS = ('odom', 'imu', 'wheel_states', 'tire_states', 'applied_inputs', 'clock')


@dataclass(frozen=True)
class ParamSpec:
    """One parameter. The type is the default's (bool, int, float, str, or a tuple of floats
    for a double array); `dynamic`: can be set at run time (else read-only after start-up)."""

    name: str
    default: object
    description: str
    range: tuple = None         # (from, to), inclusive; int or float as the type
    choices: tuple = None       # the allowed strings
    dynamic: bool = False

    @property
    def type(self):
        return type(self.default)

    @property
    def read_only(self):
        return not self.dynamic


def _rate(key, default, note=''):
    return ParamSpec(f'{key}_rate', default, f'{key} publish rate, Hz; 0 = off; must divide the '
                     f'step rate (1/step_size){note}', range=(0.0, 2000.0), dynamic=True)


S = ParamSpec
SPECS = (
    S('vehicle', 'sedan_macpherson', 'vehicle config: name in config/vehicles or a YAML path'),
    S('integrator', 'ab2', 'fixed-step integrator: euler, ab2, ab3, rk4, am-pece'),
    S('tire_model', '', "tire: transient | steady (the paper's steady-slip Gim); '' = the vehicle "
      "file's", choices=('', 'transient', 'steady')),
    S('step_size', 0.002, 'model step, s (one step per step_size of wall clock)', range=(0.0005, 0.02)),
    S('road', '', "road spec for road_from_spec ('' = flat ground)"),
    S('initial_speed', 0.0, 'initial forward speed, m/s', range=(0.0, 100.0)),
    S('initial_x', 0.0, 'initial x of base_link in odom, m', range=(-1e6, 1e6)),
    S('initial_y', 0.0, 'initial y of base_link in odom, m', range=(-1e6, 1e6)),
    S('initial_yaw', 0.0, 'initial yaw, rad', range=(-math.pi, math.pi)),
    _rate('odom', 100.0),
    _rate('imu', 100.0),
    _rate('wheel_states', 100.0),
    _rate('tire_states', 100.0),
    _rate('applied_inputs', 100.0, ' (bags hold applied_inputs at every step regardless)'),
    _rate('clock', 500.0, ' (only when publish_clock)'),
    S('run_mode', 'realtime', "'realtime' (one step per step_size of wall clock), 'fast' (as fast as "
      "the CPU allows, or at real_time_factor) or 'lockstep' (one control_period per command "
      "received, or per ~/step request)", choices=('realtime', 'fast', 'lockstep')),
    S('real_time_factor', 0.0, "run_mode 'fast': simulated s per wall s (0 = as fast as possible)",
      range=(0.0, 1e4)),
    S('control_period', 0.01, "run_mode 'lockstep': simulated time per command, s (a whole number "
      'of steps)', range=(0.0005, 10.0)),
    S('publish_clock', True, 'publish simulation time on /clock (nodes with use_sim_time:=true '
      'follow the plant)', dynamic=True),
    S('time_origin', 'zero', "simulation time at start-up: 'zero' (0 s) or 'wall' (the wall-clock "
      "time, so nodes on wall time see plausible stamps)", choices=('zero', 'wall')),
    S('publish_tf', True, '/tf odom -> base_link at the odom rate, with the odom stamp', dynamic=True),
    S('odom_frame', 'odom', 'odometry frame (REP-105)'),
    S('base_frame', 'base_link', 'vehicle frame: the sprung-mass CG, design axes (docs/ROS_GRAPH.md)'),
    S('imu_frame', 'imu_link', 'IMU frame (fixed to base_frame, on /tf_static)'),
    S('initial_pose_keeps_speed', False, '/initialpose keeps the current forward speed (false: the '
      'car is placed at rest)', dynamic=True),
    S('command_timeout', 0.5, 'seconds without any valid command before the safe state (throttle 0, '
      'brake timeout_brake) is applied; 0 = never', range=(0.0, 3600.0), dynamic=True),
    S('timeout_brake', 0.5, 'brake pedal applied on command timeout (and Joy deadman release), 0..1',
      range=(0.0, 1.0), dynamic=True),
    S('record', '', 'bag directory to record to (rosbag2 MCAP); empty = no recording'),
    S('storage_preset_profile', DEFAULT_STORAGE_PRESET, "how the recording's MCAP chunks are "
      "written, as rosbag2's presets: none (its default: uncompressed), zstd_fast, zstd_small",
      choices=tuple(STORAGE_PRESETS)),
    S('input_convention', 'float64', 'command message convention', choices=tuple(CONVENTIONS)),
    S('out_of_range', 'clamp', "out-of-range commands: 'clamp' (apply the limit) or 'reject'",
      choices=('clamp', 'reject')),
    S('max_command_rate', 1000.0, 'per command topic, messages/s beyond which messages are rejected '
      '(counted)', range=(1.0, 1e6)),
    S('joy_steering_axis', 0, 'Joy axis index for steering (-1 = unused)', range=(-1, 64)),
    S('joy_throttle_axis', 5, 'Joy axis index for throttle (-1 = unused)', range=(-1, 64)),
    S('joy_brake_axis', 2, 'Joy axis index for brake (-1 = unused)', range=(-1, 64)),
    S('joy_steering_range', (0.0, 1.0), 'Joy steering axis [value at centre, value at full left]'),
    S('joy_throttle_range', (1.0, -1.0), 'Joy throttle axis [value released, value fully pressed]'),
    S('joy_brake_range', (1.0, -1.0), 'Joy brake axis [value released, value fully pressed]'),
    S('joy_deadband', 0.0, 'Joy normalized steering deadband', range=(0.0, 0.99)),
    S('joy_deadman_button', -1, 'Joy button that must be held (-1 = none)', range=(-1, 64)),
    S('max_catchup_steps', 250, 'max model steps run in one tick when behind (0.5 s at 2 ms; more '
      'are dropped and counted)', range=(1, 5000), dynamic=True),
    S('spin_margin', 0.0003, 'the stepping thread sleeps until this long before a deadline, then '
      'spins, s (jitter vs CPU; normal scheduling only)', range=(0.0, 0.002), dynamic=True),
    S('realtime_priority', -1, 'SCHED_FIFO priority for the stepping thread (1..98), with sleeps to '
      'absolute deadlines and no spin; -1 = auto (priority 10 where root/CAP_SYS_NICE or an rtprio '
      'limit allows it, else normal scheduling); 0 = normal scheduling (EEVDF slice + spin_margin)',
      range=(-1, 98)),
    S('fifo_spin_margin', 0.0, 'under SCHED_FIFO: spin this long before each deadline, s (the FIFO '
      'wake-up is prompt; 0 = no spin)', range=(0.0, 0.002)),
    S('cpu_affinity', -1, 'pin the stepping thread to this CPU (an isolated core); -1 = any',
      range=(-1, 1023)),
    S('sched_slice', 0.0001, 'EEVDF slice requested for the stepping thread under normal '
      'scheduling, s (Linux >= 6.12, no privileges; short = preempts busy threads on wake-up; '
      '0 = kernel default)', range=(0.0, 0.1)),
    S('pose_variance', 1e-9, 'odom pose covariance diagonal (exact state; not zero so EKFs can '
      'invert it)', range=(0.0, 1e6)),
    S('twist_variance', 1e-9, 'odom twist covariance diagonal', range=(0.0, 1e6)),
    S('imu_variance', 1e-9, 'imu covariance diagonals', range=(0.0, 1e6)),
    S('model_factory', '', "advanced/tests: 'module:function' or 'file.py:function' building (model, "
      "steering_wheel_lock) from (vehicle, integrator, step, road, initial_speed, initial_pose); "
      "'' = vehicle_sim.model.VehicleModel"),
    S('timing_report', '', "write timing statistics as JSON to this file at shutdown ('' = no)"),
) + tuple(S(name, default, text, range=bounds)      # sensor realism, opt-in (vehicle_sim/sensors.py)
          for name, (default, text, bounds) in sensors.PARAMETERS.items())
del S
BY_NAME = {spec.name: spec for spec in SPECS}
DYNAMIC = frozenset(spec.name for spec in SPECS if spec.dynamic)

# The node reads this: one attribute per parameter, typed as the table says.
Settings = dataclasses.make_dataclass(
    'Settings', [(spec.name, spec.type) for spec in SPECS], frozen=True,
    namespace={'__doc__': 'The node parameters\' values (vehicle_sim.node.params.SPECS).'})


def check(name, value):
    """The value in the parameter's type (a double array as a tuple); ValueError when it is not
    one of its choices. Ranges are the descriptor's (rclpy refuses what lies outside)."""
    spec = BY_NAME[name]
    if spec.type is tuple:
        value = tuple(float(v) for v in value)
    elif spec.type is float:
        value = float(value)
    if spec.choices is not None and value not in spec.choices:
        raise ValueError(f'{name} {value!r}: expected one of {", ".join(spec.choices)}')
    return value


def settings_from(values):
    """Settings from {name: value} (the defaults for names not given)."""
    merged = {spec.name: spec.default for spec in SPECS}
    merged.update(values)
    return Settings(**{name: check(name, value) for name, value in merged.items()})


def updated(settings, values):
    """A copy of `settings` with {name: value} changed (checked as at start-up)."""
    return dataclasses.replace(settings, **{n: check(n, v) for n, v in values.items()})


def descriptor(spec):
    """The rcl_interfaces ParameterDescriptor of a spec."""
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    ParameterType)
    ptype = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
             float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING,
             tuple: ParameterType.PARAMETER_DOUBLE_ARRAY}[spec.type]
    desc = ParameterDescriptor(name=spec.name, type=ptype, description=spec.description,
                               read_only=spec.read_only,
                               additional_constraints=('one of ' + ', '.join(c or '""' for c in spec.choices)
                                                       if spec.choices else ''))
    if spec.range is not None and spec.type is float:
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.range[0]),
                                                        to_value=float(spec.range[1]), step=0.0)]
    elif spec.range is not None and spec.type is int:
        desc.integer_range = [IntegerRange(from_value=spec.range[0], to_value=spec.range[1], step=1)]
    return desc


def declare(node):
    """Declare every parameter on an rclpy node; returns the Settings of their values.
    A double given as an integer (`-p initial_speed:=10`, `[1, 0]`) is taken as a double."""
    from rclpy.parameter import Parameter
    overrides = node._parameter_overrides          # rclpy keeps the command-line values here
    for spec in SPECS:
        override = overrides.get(spec.name)
        if override is not None and spec.type is float and override.type_ == Parameter.Type.INTEGER:
            overrides[spec.name] = Parameter(spec.name, Parameter.Type.DOUBLE, float(override.value))
        elif (override is not None and spec.type is tuple
              and override.type_ == Parameter.Type.INTEGER_ARRAY):
            overrides[spec.name] = Parameter(spec.name, Parameter.Type.DOUBLE_ARRAY,
                                             [float(v) for v in override.value])
        default = list(spec.default) if spec.type is tuple else spec.default
        node.declare_parameter(spec.name, default, descriptor(spec))
    return settings_from({spec.name: node.get_parameter(spec.name).value for spec in SPECS})


# -- docs/NODE.md ----------------------------------------------------------------------------
DOCS_BEGIN = '<!-- parameter table: generated by python -m vehicle_sim.node.params --write docs/NODE.md -->'
DOCS_END = '<!-- end of the parameter table -->'


def _fmt(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, tuple):
        return '[' + ', '.join(_fmt(v) for v in value) + ']'
    if isinstance(value, str):
        return f'`"{value}"`' if value == '' else f'`{value}`'
    return f'{value:g}' if isinstance(value, float) else str(value)


def docs_table():
    """The markdown table of SPECS (between DOCS_BEGIN and DOCS_END in docs/NODE.md)."""
    rows = [DOCS_BEGIN, '| name | type | default | range / choices | run time | meaning |',
            '|---|---|---|---|---|---|']
    types = {bool: 'bool', int: 'int', float: 'double', str: 'string', tuple: 'double[]'}
    for spec in SPECS:
        limits = (' '.join(_fmt(c) for c in spec.choices) if spec.choices else
                  f'{_fmt(spec.range[0])} .. {_fmt(spec.range[1])}' if spec.range else '')
        rows.append(f'| `{spec.name}` | {types[spec.type]} | {_fmt(spec.default)} | {limits} | '
                    f'{"yes" if spec.dynamic else "no"} | {spec.description.replace("|", "/")} |')
    rows.append(DOCS_END)
    return '\n'.join(rows) + '\n'


def replace_docs_table(text):
    """`text` (docs/NODE.md) with its generated table replaced by docs_table()."""
    try:
        a = text.index(DOCS_BEGIN)
        b = text.index(DOCS_END, a) + len(DOCS_END) + 1
    except ValueError:
        raise ValueError('docs: no generated parameter table (markers missing)') from None
    return text[:a] + docs_table() + text[b:]


def main(argv=None):
    import argparse
    from pathlib import Path
    parser = argparse.ArgumentParser(prog='python -m vehicle_sim.node.params',
                                     description='print the node parameter table, or write it '
                                                 'into a markdown file between its markers')
    parser.add_argument('--write', metavar='FILE', help='e.g. docs/NODE.md')
    args = parser.parse_args(argv)
    if not args.write:
        sys.stdout.write(docs_table())
        return 0
    path = Path(args.write)
    path.write_text(replace_docs_table(path.read_text(encoding='utf-8')), encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
