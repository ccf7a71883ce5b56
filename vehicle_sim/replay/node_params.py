"""The live node's parameter file (config/node_params.yaml format) as replay settings.

`vehicle-sim replay --node-params FILE` takes the file the node ran with, so a replay rebuilds
the same plant (vehicle, integrator, step, road, initial state), publishes at the same rates
and reads commands with the same conventions (input convention, Joy mapping, out-of-range
policy, rate limit). The node's defaults file (shipped config/node_params.yaml) gives the
default publish rates.
"""
from pathlib import Path

from vehicle_sim.recording.topics import STATE_KEYS as OUTPUT_KEYS

from .errors import one_line
JOY_FIELDS = {'joy_steering_axis': 'steering_axis', 'joy_throttle_axis': 'throttle_axis',
              'joy_brake_axis': 'brake_axis', 'joy_steering_range': 'steering_range',
              'joy_throttle_range': 'throttle_range', 'joy_brake_range': 'brake_range',
              'joy_deadband': 'deadband', 'joy_deadman_button': 'deadman_button'}


def load_node_params(path):
    """{parameter: value} from a ROS 2 parameter file (``/**:`` or ``<node>:`` with
    ``ros__parameters``), or a flat mapping. Raises ValueError naming the file."""
    import yaml
    from vehicle_sim.model.config import read_small_text
    path = Path(path)
    try:
        data = yaml.safe_load(read_small_text(path, 'parameter file'))
    except OSError as err:
        raise ValueError(f'{path}: cannot read: {err.strerror or err}') from None
    except ValueError as err:
        raise ValueError(f'{path}: {err}') from None
    except yaml.YAMLError as err:
        raise ValueError(f'{path}: not valid YAML: {one_line(err)}') from None
    if not isinstance(data, dict):
        raise ValueError(f'{path}: expected a mapping of node name -> ros__parameters')
    for value in data.values():
        if isinstance(value, dict) and isinstance(value.get('ros__parameters'), dict):
            return dict(value['ros__parameters'])
    if any(isinstance(v, dict) for v in data.values()):
        raise ValueError(f'{path}: no ros__parameters section')
    return dict(data)


def shipped_rates():
    """Default publish rates (Hz) of the node: its shipped parameter file, else 100 Hz."""
    rates = dict.fromkeys(OUTPUT_KEYS, 100.0)
    try:
        from vehicle_sim.paths import config_dir
        params = load_node_params(config_dir() / 'node_params.yaml')
    except (FileNotFoundError, ValueError):
        return rates
    for key in OUTPUT_KEYS:
        value = params.get(f'{key}_rate')
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
            rates[key] = float(value)
    return rates


def job_settings(params):
    """ReplayJob keyword values from node parameters (only those the file sets).

    Returns a dict with any of: vehicle, integrator, step, road, initial_speed, initial_pose,
    rates, command_convention ('float64'... as the node's input_convention), command_options
    (CommandInputs keywords: out_of_range, max_rate, joy), sensors (SensorSettings).
    """
    out = {}
    for name, key in (('vehicle', 'vehicle'), ('integrator', 'integrator'), ('tire_model', 'tire_model'),
                      ('step_size', 'step'), ('initial_speed', 'initial_speed')):
        if params.get(name) not in (None, ''):
            out[key] = params[name]
    if 'road' in params:
        out['road'] = params['road'] or 'flat'
    if any(k in params for k in ('initial_x', 'initial_y', 'initial_yaw')):
        out['initial_pose'] = tuple(float(params.get(k, 0.0))
                                    for k in ('initial_x', 'initial_y', 'initial_yaw'))
    rates = {k: float(params[f'{k}_rate']) for k in OUTPUT_KEYS if f'{k}_rate' in params}
    if rates:
        out['rates'] = rates
    if params.get('input_convention'):
        out['command_convention'] = str(params['input_convention'])
    options = {}
    if 'out_of_range' in params:
        options['out_of_range'] = params['out_of_range']
    if 'max_command_rate' in params:
        options['max_rate'] = float(params['max_command_rate'])
    joy = {field: (tuple(params[name]) if name.endswith('_range') else params[name])
           for name, field in JOY_FIELDS.items() if name in params}
    if joy:
        options['joy'] = joy
    if options:
        out['command_options'] = options
    from vehicle_sim.sensors import PARAMETERS, SensorSettings
    sensor = {name: params[name] for name in PARAMETERS if name in params}
    if sensor:
        out['sensors'] = SensorSettings.from_mapping(sensor)
    return out
