"""Replay one bag: read -> lockstep -> write the response bag -> compare -> plots.

`replay_bag(job)` never raises for a bad bag: it returns the bag's report entry (see
report.py) with status 'error' and a one-line message instead. It runs in a worker process
under ``--jobs N``, so its argument and result are plain picklable data.
"""
import json
import math
import os
import shutil
import time
from dataclasses import dataclass, field
from itertools import repeat
from pathlib import Path

import numpy as np

from vehicle_sim.recording.presets import DEFAULT_STORAGE_PRESET

from .errors import BagError, describe_exception, one_line
from .lockstep import (NS, ModelDivergedDuringReplay, applied_input_blocks,
                       command_input_blocks, event_step, reset_steps, run_lockstep, step_blocks,
                       step_ns)
from msg_adapters.inputs import FLOAT_CHANNELS as CHANNELS
from vehicle_sim.recording.topics import (EVENT_INITIAL_POSE, EVENT_RESET, EVENTS_TOPIC,
                                          STATE_KEYS as REFERENCE_KEYS, parse_event)

DEFAULT_VEHICLE = 'sedan_macpherson'
DEFAULT_INTEGRATOR = 'ab2'
DEFAULT_STEP = 0.002
DEFAULT_NAMESPACE = '/vehicle'
# metadata.yaml custom_data keys a recorder may set (all optional)
META_PREFIX = 'vehicle_sim.'


@dataclass
class ReplayJob:
    """Everything needed to replay one bag (picklable)."""

    input: str
    output: str                      # output bag directory
    label: str                       # unique name within the batch (plots/<label>/)
    report_dir: str
    vehicle: object = None           # name/path; None: bag metadata or DEFAULT_VEHICLE
    integrator: object = None
    tire_model: object = None        # transient | steady; None: as recorded, else the vehicle file's
    step: object = None
    initial_speed: object = None     # m/s; None: bag metadata, reference odom at t0, or 0
    initial_pose: object = None      # (x, y, yaw); None: likewise
    road: object = None              # road_from_spec spec; None: bag metadata or flat
    inputs: str = 'auto'             # 'auto', 'applied', 'commands'
    maps: dict = field(default_factory=dict)          # channel -> topic
    conventions: dict = field(default_factory=dict)   # channel -> 'angle'|'normalized'|'joy'
    namespace: str = DEFAULT_NAMESPACE
    tolerances: str = None           # tolerance file path (None: shipped defaults)
    plots: str = 'all'               # 'all', 'failed', 'none'
    duration: object = None          # replay only the first `duration` s (None: the whole bag)
    rates: dict = field(default_factory=dict)   # output key -> Hz (overrides reference/defaults;
                                                #   0 = not published)
    command_convention: object = None   # the node's input_convention (from --node-params)
    command_options: dict = field(default_factory=dict)   # CommandInputs keywords (same source)
    model_factory: str = None        # 'module:callable' or 'file.py:callable' (tests)
    vehicle_config: dict = None      # a vehicle config dict to use as is (sweep variants)
    storage_preset: str = DEFAULT_STORAGE_PRESET   # the response bag's (recording.presets)
    sensors: object = None           # vehicle_sim.sensors.SensorSettings; None: the bag's
    progress: bool = False


# -- helpers ---------------------------------------------------------------------------------
_FILES = {}           # per process: (loader, file, its mtime and size) -> what the loader made


def per_file_version(loader, path, *args, shared=False):
    """loader(*args), whose result depends only on the file at ``path``, once per version of
    that file and process: a batch replays many bags against one vehicle, tolerance and
    parameter file (parsing them was ~0.1 s per bag). A deep copy each time, or with
    ``shared`` the one result itself (for callers that never change it); a file that cannot
    be stat'ed is left to the loader (its error)."""
    import copy
    version = file_version(path)
    if version is None:
        return loader(*args)
    key = (loader, version, args)
    if key not in _FILES:
        if len(_FILES) >= 64:
            _FILES.clear()
        _FILES[key] = loader(*args)
    return _FILES[key] if shared else copy.deepcopy(_FILES[key])


def file_version(path):
    """(real path, mtime ns, size) of the file at ``path``, None if it cannot be stat'ed."""
    try:
        st = os.stat(path)
        return os.path.realpath(path), st.st_mtime_ns, st.st_size
    except (OSError, TypeError, ValueError):
        return None


def _vehicle_file(vehicle):
    from vehicle_sim.paths import vehicle_config_path
    try:
        return vehicle_config_path(vehicle)
    except (OSError, ValueError):           # unknown name: the loader says so
        return None


def vehicle_config(vehicle):
    """load_vehicle_config(vehicle), per_file_version."""
    from vehicle_sim.model import load_vehicle_config
    path = _vehicle_file(vehicle)
    if path is None:
        return load_vehicle_config(vehicle)
    return per_file_version(load_vehicle_config, path, vehicle)


_MODELS = {}          # per process: setup -> (model, lock), the models a worker has built
_MODELS_KEPT = 4


def cached_model(vehicle, integrator, step, road, initial_speed, initial_pose, config=None,
                 tire_model=None):
    """build_model with the default factory, once per process and setup: a later bag with the
    same vehicle config, integrator, step, road and initial state gets the same model, reset()
    (back to the state its constructor left: the replay then runs bit for bit as on a fresh
    model, test_replay.py). Saves the static equilibrium (~1 s) per bag of a batch.
    ``config``: a vehicle config dict to use instead of loading ``vehicle`` (sweeps);
    ``tire_model``: instead of the config's. A vehicle file is known by its version
    (file_version): a hit neither loads nor copies it."""
    import json
    from vehicle_sim.model import VehicleModel, road_from_spec
    version = None
    if config is None:
        path = _vehicle_file(vehicle)
        version = None if path is None else file_version(path)
        if version is None:                 # no file to know it by: by its contents
            config = vehicle_config(vehicle)
    vehicle_id = config if version is None else ['file', version]
    key = json.dumps([vehicle_id, tire_model, integrator, float(step), road, float(initial_speed),
                      [float(v) for v in initial_pose]], sort_keys=True,
                     default=lambda o: o.tolist() if hasattr(o, 'tolist') else repr(o))
    hit = _MODELS.pop(key, None)
    if hit is not None:
        hit[0].reset()
    else:
        if config is None:
            config = vehicle_config(vehicle)
        if tire_model:
            config = dict(config, tire_model=str(tire_model))
        model = VehicleModel(config, integrator=integrator, step=step,
                             road=road_from_spec(road) if road else None,
                             initial_speed=initial_speed, initial_pose=initial_pose)
        hit = model, steering_lock_of(model)
        while len(_MODELS) >= _MODELS_KEPT:
            _MODELS.pop(next(iter(_MODELS)))
    _MODELS[key] = hit           # most recently used last
    return hit


def build_model(factory_spec, vehicle, integrator, step, road, initial_speed, initial_pose):
    """(model, steering_wheel_lock) from the node's model factory (or ``factory_spec``,
    'module:callable' / 'file.py:callable', as the node's model_factory parameter). A
    factory may return the model alone; the lock then comes from its config."""
    from vehicle_sim.node.factory import default_model_factory, load_factory
    factory = load_factory(factory_spec) if factory_spec else default_model_factory
    built = factory(vehicle, integrator, step, road, initial_speed, initial_pose)
    if isinstance(built, tuple):
        return built
    return built, steering_lock_of(built)


def steering_lock_of(model, default=8.0):
    """The vehicle's steering-wheel lock (rad), for normalized steering and clamping."""
    cfg = getattr(model, 'config', None) or getattr(model, 'cfg', None)
    try:
        return float(cfg['steering']['steering_wheel_lock'])
    except (TypeError, KeyError, ValueError):
        return default


def _metadata(custom):
    """Run setup recorded by the recorder in metadata.yaml custom_data (strings)."""
    import yaml
    from vehicle_sim.recording.writer import SAFE_LOADER
    meta = {}
    for key, value in custom.items():
        if key.startswith(META_PREFIX):
            try:
                meta[key[len(META_PREFIX):]] = yaml.load(value, Loader=SAFE_LOADER)
            except yaml.YAMLError:
                meta[key[len(META_PREFIX):]] = value
    return meta


def default_rates():
    """{key: Hz} for the output topics: the node's defaults (its shipped parameter file)."""
    from vehicle_sim.paths import config_dir
    from .node_params import shipped_rates
    return dict(per_file_version(shipped_rates, config_dir() / 'node_params.yaml', shared=True))


def _schedule_for(path, key, reference, t0_ns, h_ns, rates, forced=None, by_log_time=False):
    """The plant.Stream of output ``key``: ``forced`` Hz if given, else the reference's own
    step grid (period, phase) if it has one (by_log_time: its log times, not its stamps -- a
    delayed sensor output is stamped with its measurement time), else the default rate."""
    from vehicle_sim.plant import rate_period, stream
    if forced is not None:
        period, exact = rate_period(forced, NS / h_ns)
        if not exact:
            raise BagError(path, f'--rate {key}={forced:g} does not divide the step rate '
                                 f'{NS / h_ns:g} Hz')
        return stream(key, period, initial=True)
    if reference is not None and len(reference.messages) >= 2:
        from .signals import message_times
        rel = (reference.log_ns if by_log_time else message_times(reference)) - np.int64(t0_ns)
        if np.all(rel % h_ns == 0) and np.all(rel >= 0):
            steps = rel // h_ns
            diffs = np.diff(steps)
            diffs = diffs[diffs > 0]
            if len(diffs):
                period = int(np.median(diffs))
                if period >= 1:
                    return stream(key, period, phase=int(steps[0] % period),
                                  initial=bool(steps[0] == 0))
    return stream(key, rate_period(rates.get(key, 100.0), NS / h_ns)[0], initial=True)


def _prepare_output_dir(path):
    path = Path(path)
    if path.exists():
        entries = list(path.iterdir()) if path.is_dir() else None
        if entries is None or any(p.name != 'metadata.yaml' and p.suffix != '.mcap' for p in entries):
            raise BagError(path, 'output path exists and is not a bag written by replay; '
                                 'choose another --out')
        shutil.rmtree(path)
    path.parent.mkdir(parents=True, exist_ok=True)


def _parse_convention(channel, value):
    v = str(value).lower()
    if v in ('joy',):
        return 'joy'
    if v.endswith('normalized') or v == 'normalised':
        return 'normalized'
    if v in ('angle', 'float64', 'float32', 'rad', 'pedal', 'raw'):
        return 'angle'
    raise ValueError(f'--convention {channel}={value}: expected angle, normalized or joy')


# -- input resolution ------------------------------------------------------------------------
def _resolve_commands(job, bag, node_convention=None):
    """[(handler key, topic)], CommandInputs convention name, description per channel."""
    from msg_adapters.inputs import MOTION_CHANNELS
    from vehicle_sim.recording.topics import MOTION_COMMANDS, command_topics, resolve
    ns = job.namespace
    conventions = {ch: _parse_convention(ch, v) for ch, v in job.conventions.items()}
    node_convention = str(node_convention or '')   # the node's input_convention, if known
    mapped = [ch for ch in dict.fromkeys(MOTION_CHANNELS.values()) if ch in job.maps]
    if mapped and node_convention not in MOTION_COMMANDS:   # e.g. --map ackermann=/drive
        msgtype = bag.topics.get(job.maps[mapped[0]])      # twist: Twist or TwistStamped
        candidates = [c for c, ch in MOTION_CHANNELS.items() if ch == mapped[0]]
        node_convention = next((c for c in candidates if command_topics(c)[0].type_name == msgtype),
                               candidates[0])
    if node_convention in MOTION_COMMANDS:          # one topic, its own message type
        spec, = command_topics(node_convention)
        topic = job.maps.get(spec.key[len('cmd_'):]) or resolve(spec.name, ns)
        if topic not in bag.topics:
            raise BagError(bag.path, f'{node_convention} command topic {topic} is not in the bag; '
                                     f'topics: {", ".join(sorted(bag.topics)) or "(none)"}')
        _check_command_type(bag, topic, (spec.type_name,))
        return [(spec.key, topic, spec.key[len('cmd_'):])], node_convention
    if node_convention == 'joy' and not (set(job.maps) & set(CHANNELS)):
        conventions.setdefault('joy', 'joy')
    elif node_convention.endswith('normalized'):
        conventions.setdefault('steering', 'normalized')
    joy_topic = job.maps.get('joy') or resolve('cmd/joy', ns)
    wants_joy = 'joy' in job.maps or 'joy' in conventions.values()
    chosen = []
    for ch in CHANNELS:
        topic = job.maps.get(ch) or resolve(f'cmd/{ch}', ns)
        if topic in bag.topics:
            chosen.append((f'cmd_{ch}', topic, ch))
        elif ch in job.maps:
            raise BagError(bag.path, f'command topic {topic} (--map {ch}=...) is not in the bag; '
                                     f'topics: {", ".join(sorted(bag.topics)) or "(none)"}')
    if wants_joy or (not chosen and joy_topic in bag.topics):
        if joy_topic not in bag.topics:
            raise BagError(bag.path, f'joy command topic {joy_topic} is not in the bag; '
                                     f'topics: {", ".join(sorted(bag.topics)) or "(none)"}')
        _check_command_type(bag, joy_topic, JOY_TYPES)
        return [('cmd_joy', joy_topic, 'joy')], 'joy'
    for _, topic, _ in chosen:
        _check_command_type(bag, topic, SCALAR_COMMAND_TYPES)
    if not chosen:
        looked = ', '.join(resolve(f'cmd/{ch}', ns) for ch in CHANNELS)
        raise BagError(bag.path, f'no command topics: none of {looked} (or {joy_topic}, '
                                 f'{resolve("applied_inputs", ns)}) is in the bag; topics: '
                                 f'{", ".join(sorted(bag.topics)) or "(none)"}; use --map')
    normalized = conventions.get('steering') == 'normalized'
    return chosen, ('float64_normalized' if normalized else 'float64')


def _initial_state(path, meta, odom, t0_ns, options=None):
    """(initial_speed, initial_pose, road, source) for the model.

    From the command line (``options``: initial_speed, initial_pose, road), else the bag
    metadata where the recorder wrote it; else from the reference odometry at t0
    (`vehicle-sim run` publishes the initial state at t = 0): forward speed, x, y and yaw;
    else at rest at the origin. The road defaults to flat.
    """
    source = {}
    options = {k: v for k, v in (options or {}).items() if v is not None}
    meta = dict(meta, **options)
    speed, pose = meta.get('initial_speed'), meta.get('initial_pose')
    first = None
    if odom is not None and len(odom.messages):
        from .signals import message_times, quaternion_to_rpy
        if int(message_times(odom)[0]) == t0_ns:
            first = odom.messages[0]
    if speed is not None:
        source['initial_speed'] = 'option' if 'initial_speed' in options else 'metadata'
    elif first is not None:
        speed, source['initial_speed'] = float(first.twist.twist.linear.x), 'reference odom at t0'
    else:
        speed, source['initial_speed'] = 0.0, 'default'
    if pose is not None:
        source['initial_pose'] = 'option' if 'initial_pose' in options else 'metadata'
    elif first is not None:
        p, q = first.pose.pose.position, first.pose.pose.orientation
        yaw = quaternion_to_rpy(float(q.x), float(q.y), float(q.z), float(q.w))[2]
        pose, source['initial_pose'] = (float(p.x), float(p.y), yaw), 'reference odom at t0'
    else:
        pose, source['initial_pose'] = (0.0, 0.0, 0.0), 'default'
    road = meta.get('road')
    source['road'] = ('option' if 'road' in options else 'metadata' if road is not None
                      else 'default')
    try:
        speed = float(speed)
        pose = tuple(float(v) for v in pose)
        if len(pose) != 3 or not all(math.isfinite(v) for v in pose + (speed,)):
            raise ValueError
    except (TypeError, ValueError):
        raise BagError(path, f'bad initial state in the bag metadata: speed {speed!r}, '
                             f'pose {pose!r}') from None
    return speed, pose, road, source


SCALAR_COMMAND_TYPES = ('std_msgs/msg/Float64', 'std_msgs/msg/Float32')
JOY_TYPES = ('sensor_msgs/msg/Joy',)


def _check_command_type(bag, topic, allowed):
    bag.check_type(topic)
    msgtype = bag.topics[topic]
    if msgtype not in allowed:
        raise BagError(bag.path, f'command topic {topic} has type {msgtype}, expected '
                                 f'{" or ".join(allowed)} (input conventions of msg_adapters)')


def _applied_inputs(path, data):
    from msg_adapters.outputs import applied_inputs_from_msg
    if data.values is not None:        # decoded straight from the CDR (reader.read(decode=))
        values = data.values
        if not np.all(np.isfinite(values)):
            raise BagError(path, f'{data.topic}: non-finite applied inputs')
        return values
    values = np.empty((len(data.messages), 3))
    for i, msg in enumerate(data.messages):
        try:
            values[i] = applied_inputs_from_msg(msg)
        except Exception as err:
            raise BagError(path, f'{data.topic}: message {i} is not an applied-inputs '
                                     f'record: {one_line(err)}') from None
    if not np.all(np.isfinite(values)):
        raise BagError(path, f'{data.topic}: non-finite applied inputs')
    return values


# -- main ------------------------------------------------------------------------------------
def replay_bag(job):
    """Replay one bag; return its report entry (dict). Never raises for bag problems."""
    started = time.perf_counter()
    entry = {'input': job.input, 'output': None, 'status': 'error', 'exit_code': 2,
             'error': None, 'storage': None, 'vehicle': None, 'integrator': None, 'step_s': None,
             'input_source': None, 'commands': {}, 'setup': None, 't0_ns': None, 'steps': 0,
             'sim_duration_s': 0.0, 'wall_time_s': 0.0, 'sim_seconds_per_wall_second': None,
             'output_messages': {}, 'identical_payloads': {}, 'signals_compared': 0,
             'signals_failed': 0, 'failed_signals': [], 'signals': []}
    try:
        _replay(job, entry)
    except BagError as err:
        entry['error'] = err.problem if str(err.path) == str(job.input) else str(err)
    except ModelDivergedDuringReplay as err:
        entry['error'] = one_line(err)
    except OSError as err:          # the response bag cannot be written (disk full ...)
        entry['error'] = one_line(err)
    except Exception as err:  # noqa: BLE001 -- one bag's failure must not stop the batch
        if os.environ.get('VEHICLE_SIM_DEBUG'):
            raise
        entry['error'] = f'internal error: {describe_exception(err)}'
    if entry['error'] is not None:
        entry['status'], entry['exit_code'] = 'error', 2
    entry['wall_time_s'] = time.perf_counter() - started
    return entry


@dataclass
class _Plan:
    """What one replay reads and how it times it (filled by _read_bag and _time_base)."""

    meta: dict
    vehicle: object
    integrator: str
    step: float
    h_ns: int
    use_applied: bool
    applied_topic: str
    command_plan: list          # [(handler key, topic, channel)]
    convention: object          # CommandInputs convention, None for applied inputs
    references: dict            # output key -> topic present in the bag
    data: dict                  # topic -> reader.TopicData
    t0: int = 0
    n_steps: int = 0
    reset_ns: list = field(default_factory=list)   # log times of recorded ~/reset calls
    placements_ns: list = field(default_factory=list)  # (log time, pose, speed) of /initialpose

    def resets(self):
        """Step indices the recorded resets precede."""
        return reset_steps(self.reset_ns, self.t0, self.h_ns, self.n_steps)

    def placements(self):
        """{step index: (pose, speed)} of the recorded /initialpose placements."""
        steps = ((event_step(t, self.t0, self.h_ns), place) for t, *place in self.placements_ns)
        return {k: tuple(place) for k, place in steps if k < self.n_steps}


def _replay(job, entry):
    from .tolerances import default_tolerances_path, load_tolerances
    tolerances = per_file_version(load_tolerances, job.tolerances or default_tolerances_path(),
                                  job.tolerances, shared=True)    # read only (frozen rules)
    plan = _read_bag(job, entry)
    _time_base(job, plan)
    if job.duration is not None:
        plan.n_steps = min(plan.n_steps, max(1, int(round(float(job.duration) * NS / plan.h_ns))))
    model, lock = _build_model(job, plan, entry)
    step_inputs, describe_inputs = _step_inputs(job, plan, lock, entry, model)
    entry['t0_ns'] = plan.t0
    entry['steps'] = int(plan.n_steps)
    entry['sim_duration_s'] = plan.n_steps * plan.h_ns / NS
    try:
        captured = _run(job, plan, model, step_inputs, entry)
    finally:
        describe_inputs()
    if not plan.references:
        entry['status'], entry['exit_code'] = 'no_reference', 0
        return
    _compare(job, plan, captured, tolerances, entry)


def _read_bag(job, entry):
    """Open the bag, decide the input source, read the topics replay needs."""
    from vehicle_sim.recording.topics import output_topic, resolve
    from .reader import open_bag
    ns = job.namespace
    with open_bag(job.input) as bag:
        entry['storage'] = bag.storage
        meta = _metadata(bag.custom_data)
        vehicle = job.vehicle or meta.get('vehicle') or DEFAULT_VEHICLE
        integrator = str(job.integrator or meta.get('integrator') or DEFAULT_INTEGRATOR)
        try:
            step = float(job.step or meta.get('step') or DEFAULT_STEP)
            h_ns = step_ns(step)
        except (TypeError, ValueError) as err:
            raise BagError(job.input, f'bad step: {one_line(err)}') from None
        entry.update(vehicle=str(vehicle), integrator=integrator, step_s=step)
        applied_topic = resolve(output_topic('applied_inputs').name, ns)
        if job.inputs == 'applied' and applied_topic not in bag.topics:
            raise BagError(job.input, f'--inputs applied: {applied_topic} is not in the bag')
        use_applied = job.inputs == 'applied' or (
            job.inputs == 'auto' and applied_topic in bag.topics and not job.maps
            and not job.conventions)
        if use_applied:
            command_plan, convention, wanted = [], None, [applied_topic]
        else:
            command_plan, convention = _resolve_commands(
                job, bag, job.command_convention or meta.get('input_convention'))
            wanted = [topic for _, topic, _ in command_plan]
        references = {key: resolve(output_topic(key).name, ns) for key in REFERENCE_KEYS}
        references = {k: t for k, t in references.items() if t in bag.topics}
        events_topic = resolve(EVENTS_TOPIC.name, ns)
        extra = [events_topic] if events_topic in bag.topics else []
        data = bag.read(wanted + list(references.values()) + extra, keep_raw=references.values(),
                        decode=_array_decoders(applied_topic if use_applied else None, references,
                                               {t: bag.topics[t] for t in wanted}))
    events = data.pop(events_topic, None)
    reset_ns, placements_ns = [], []
    for t, m in (zip(events.log_ns.tolist(), events.messages) if events is not None else ()):
        kind, payload = parse_event(getattr(m, 'data', ''))
        if kind == EVENT_RESET:
            reset_ns.append(int(t))
        elif kind == EVENT_INITIAL_POSE and payload is not None:
            placements_ns.append((int(t), *payload))
    return _Plan(meta, vehicle, integrator, step, h_ns, use_applied, applied_topic, command_plan,
                 convention, references, data, reset_ns=reset_ns, placements_ns=placements_ns)


def _array_decoders(applied_topic, references, commands):
    """reader.read(decode=...): the applied inputs and the reference outputs in the fixed
    layout the node and `vehicle-sim run` write, and scalar command topics ({topic: type}),
    are decoded straight to arrays."""
    from msg_adapters.cdr import ScalarPayloads
    from msg_adapters.encode import default_template
    from vehicle_sim.recording.topics import output_topic
    wanted = dict(references, **({'applied_inputs': applied_topic} if applied_topic else {}))
    decoders = {topic: (type_name, ScalarPayloads(type_name)) for topic, type_name in commands.items()
                if type_name in SCALAR_COMMAND_TYPES}
    decoders.update({topic: (output_topic(key).type_name, default_template(key))
                     for key, topic in wanted.items()})
    return decoders


def _time_base(job, plan):
    """Simulation time 0 (bag time t0) and the number of steps."""
    h_ns, data = plan.h_ns, plan.data
    if plan.use_applied:
        applied = data.get(plan.applied_topic)
        if applied is None:
            raise BagError(job.input, f'{plan.applied_topic} has no messages')
        plan.t0 = int(applied.log_ns[0])
        plan.n_steps = (int(applied.log_ns[-1]) - plan.t0) // h_ns + 1
        return
    empty = [topic for _, topic, _ in plan.command_plan if topic not in data]
    if len(empty) == len(plan.command_plan):
        raise BagError(job.input, f'command topics {", ".join(empty)} have no messages')
    plan.t0 = min(int(d.log_ns[0]) for d in data.values())
    last = max(int(d.log_ns[-1]) for d in data.values())
    plan.n_steps = (last - plan.t0) // h_ns + 1     # the last message is applied for one step


def _build_model(job, plan, entry):
    from vehicle_sim.recording.topics import output_topic, resolve
    odom = plan.data.get(resolve(output_topic('odom').name, job.namespace))
    speed, pose, road, source = _initial_state(
        job.input, plan.meta, odom, plan.t0,
        {'initial_speed': job.initial_speed, 'initial_pose': job.initial_pose, 'road': job.road})
    source['vehicle'] = ('option' if job.vehicle else 'metadata' if plan.meta.get('vehicle')
                         else 'default')
    entry['setup'] = {'vehicle': str(plan.vehicle), 'integrator': plan.integrator,
                      'step_s': plan.step, 'initial_speed': speed, 'initial_pose': list(pose),
                      'road': road, 'source': source}
    # bit for bit only where the bag was made: model.jit.float_platform()
    from vehicle_sim.model.jit import float_platform
    here, recorded = float_platform(), plan.meta.get('platform')
    entry['setup']['platform'] = {'recorded': None if recorded is None else str(recorded),
                                  'replay': here, 'same': recorded == here}
    try:
        if job.model_factory:
            return build_model(job.model_factory, plan.vehicle, plan.integrator, plan.step, road,
                               speed, pose)
        tire_model = job.tire_model or plan.meta.get('tire_model')
        if tire_model:
            entry['setup']['tire_model'] = str(tire_model)
        return cached_model(plan.vehicle, plan.integrator, plan.step, road, speed, pose,
                            config=job.vehicle_config, tire_model=tire_model)
    except (FileNotFoundError, ValueError, KeyError, TypeError) as err:
        raise BagError(job.input, f'cannot build the model (vehicle {plan.vehicle!r}): '
                                  f'{describe_exception(err)}') from None


def _step_inputs(job, plan, steering_lock, entry, model):
    """(per-step input blocks, a function that fills entry['commands'] once they are used)
    from the applied inputs or through the command adapters (a motion convention's controller
    reads the model's outputs before every step, as in the node)."""
    from msg_adapters.inputs import MOTION_CONVENTIONS, CommandInputs
    from vehicle_sim.vehicle_geometry import motion_options
    blocks = step_blocks(plan.t0, plan.h_ns, plan.n_steps)
    if plan.use_applied:
        applied = plan.data[plan.applied_topic]
        entry['input_source'] = 'applied_inputs'
        entry['commands'] = {'applied_inputs': {
            'topic': plan.applied_topic, 'type': applied.msgtype, 'convention': 'applied',
            'samples': len(applied), 'rejected': 0}}
        return (applied_input_blocks(_applied_inputs(job.input, applied), applied.log_ns, blocks),
                lambda: None)
    options = dict(job.command_options)
    if options.get('joy') is not None:
        from msg_adapters.inputs import JoyMapping
        options['joy'] = JoyMapping(**options['joy'])
    try:
        options.update(motion_options(plan.convention, plan.vehicle, plan.step))
        cmd = CommandInputs(plan.convention, steering_lock=steering_lock, **options)
    except (TypeError, ValueError, KeyError) as err:
        raise BagError(job.input, f'command adapter settings: {one_line(err)}') from None
    from msg_adapters.cdr import Scalar
    events, described = [], {}
    for key, topic, ch in plan.command_plan:
        d = plan.data.get(topic)
        if d is not None:        # decoded to values (scalars), or message objects
            msgs = d.messages if d.values is None else map(Scalar, d.values[:, 0].tolist())
            events.extend(zip(d.log_ns.tolist(), repeat(key), msgs))
    step_inputs = command_input_blocks(
        cmd, events, blocks, plan.t0, resets=plan.resets(),
        measured=(lambda: model.outputs) if plan.convention in MOTION_CONVENTIONS else None)

    def describe():          # rejections counted over the messages the replay fed
        for key, topic, ch in plan.command_plan:
            d = plan.data.get(topic)
            label = (plan.convention if plan.convention in MOTION_CONVENTIONS else
                     'joy' if ch == 'joy' else 'pedal' if ch != 'steering' else
                     'normalized' if plan.convention.endswith('normalized') else 'angle')
            rejected = sum(n for r, n in cmd.counts[ch].items() if r not in ('clamped', 'deadman'))
            described[ch] = {'topic': topic, 'type': plan.data[topic].msgtype if d else None,
                             'convention': label, 'samples': 0 if d is None else len(d),
                             'rejected': int(rejected)}
        if plan.convention != 'joy' and plan.convention not in MOTION_CONVENTIONS:
            for ch in CHANNELS:
                described.setdefault(ch, None)   # not in the bag: held at 0
        entry['commands'] = described
    entry['input_source'] = 'commands'
    return step_inputs, describe


def _run(job, plan, model, step_inputs, entry):
    """Lockstep into a new bag; returns {topic: (type, times, payloads)} for the references."""
    from msg_adapters.encode import OutputEncoder
    from msg_adapters.outputs import OutputMessages
    from vehicle_sim.plant import APPLIED_LOG, Plant, stream
    from vehicle_sim.recording import BagWriter
    from vehicle_sim.recording.topics import QOS_RECORDED, output_topic, resolve
    from .progress import Progress
    rates = default_rates()
    out_path = Path(job.output)
    _prepare_output_dir(out_path)
    writer = BagWriter(out_path, storage_preset=job.storage_preset)
    captured, route = {}, {}     # route: stream name -> (writer handle, reference capture)
    streams = [stream(APPLIED_LOG, 1, at_start=True)]    # the inputs each step used, at its start
    sensors = _sensor_settings(job, plan)
    try:
        spec = output_topic('applied_inputs')
        route[APPLIED_LOG] = (writer.add_topic(resolve(spec.name, job.namespace), spec.type_name,
                                               QOS_RECORDED), None)
        for key in REFERENCE_KEYS:
            spec = output_topic(key)
            topic = resolve(spec.name, job.namespace)
            if job.rates.get(key) == 0:
                continue                 # off, as a node rate of 0
            streams.append(_schedule_for(
                job.input, key, plan.data.get(topic), plan.t0, plan.h_ns, rates, job.rates.get(key),
                by_log_time=bool(sensors and getattr(sensors, f'{key}_delay'))))
            if topic in plan.data:
                captured[topic] = _ReferenceCapture(spec.type_name, plan.data[topic])
            route[key] = (writer.add_topic(topic, spec.type_name, QOS_RECORDED), captured.get(topic))
        sink = _Sink(writer, route)

        progress = (Progress(plan.n_steps, label=Path(job.input).name, min_total=25_000)
                    if job.progress else None)
        t_run = time.perf_counter()
        try:
            frames = json.loads(plan.meta.get('frames') or '{}')   # custom frame names
            sensor_model = None
            if sensors is not None:       # the recording's noise and delays (SensorModel)
                from vehicle_sim.sensors import SensorModel
                sensor_model = SensorModel(sensors, plan.step, {s.key: (s.period, s.phase)
                                                                for s in streams[1:]})
                entry['sensors'] = json.loads(sensors.to_json())
            encoder = (_output_encoder(frames) if sensor_model is None else OutputEncoder(
                OutputMessages(**frames, covariances=sensor_model.covariances())))
            plant = Plant(model, encoder, streams, plan.h_ns, plan.t0, sensors=sensor_model)
            run_lockstep(plant, step_inputs, sink, progress=progress, resets=plan.resets(),
                         placements=plan.placements())
        finally:
            if progress is not None:
                progress.close()
        run_wall = time.perf_counter() - t_run
    except BaseException as exc:       # Ctrl-C, a full disk: the response bag says it is cut short
        status = f'interrupted: {type(exc).__name__} after {writer.message_count} messages'
        try:
            writer.close(status)
        except Exception:              # noqa: BLE001 -- the first error is the one to report
            pass
        raise
    else:
        writer.close()
    finally:
        entry['output'] = str(out_path)
        entry['output_messages'] = writer.topic_counts()
    sim_s = plan.n_steps * plan.h_ns / NS
    entry['sim_seconds_per_wall_second'] = sim_s / run_wall if run_wall > 0 else None
    return {topic: capture.result() for topic, capture in captured.items()}


_ENCODERS = {}        # per process: the frame names -> OutputEncoder of the exact outputs


def _output_encoder(frames):
    """The OutputEncoder of the exact outputs (no sensor model) with these frame names, its
    templates built once per process (~1.3 ms), restarted for each bag."""
    from msg_adapters.encode import OutputEncoder
    from msg_adapters.outputs import OutputMessages
    key = json.dumps(frames, sort_keys=True)
    encoder = _ENCODERS.get(key)
    if encoder is None:
        if len(_ENCODERS) >= 8:
            _ENCODERS.clear()
        encoder = _ENCODERS[key] = OutputEncoder(OutputMessages(**frames))
    encoder.restart()
    return encoder


def _sensor_settings(job, plan):
    """The sensor settings of the replay: --sensor, else the bag's (metadata), else None."""
    from vehicle_sim.sensors import SensorSettings
    settings = job.sensors
    if settings is None and plan.meta.get('sensors'):
        try:
            settings = SensorSettings.from_json(plan.meta['sensors'])
        except (TypeError, ValueError) as err:
            raise BagError(job.input, f'bad vehicle_sim.sensors metadata: {one_line(err)}') from None
    return settings if settings is not None and settings.enabled else None


class _Sink:
    """run_lockstep's sink: each stream's messages to its topic of the new bag and to its
    reference capture (route: stream name -> (writer handle, _ReferenceCapture or None)),
    one message at a time (buffered, appended in batches) or an OutputBatch at once."""

    def __init__(self, writer, route):
        self._writer, self._route = writer, route
        self._write = writer.buffered()          # close() writes what it holds

    def __call__(self, name, t_ns, payload):
        handle, capture = self._route[name]
        self._write(handle, t_ns, payload)
        if capture is not None:
            capture.add(t_ns, payload)

    def batch(self, batch):
        route = self._route
        self._writer.write_columns([(route[name][0], keys, t, rows) for name, keys, t, rows in batch.parts])
        for name, _, t, rows in batch.parts:
            if route[name][1] is not None:
                route[name][1].add_rows(t, rows)


class _ReferenceCapture:
    """The replayed messages of one reference topic that the comparison needs: for every
    reference time (header stamp and log time), the replayed sample at or just before it and
    the one at or just after it, which is all linear interpolation and the byte-for-byte check
    use. Memory follows the reference, not the replayed time span. Samples come in time
    order, one at a time (add) or as rows (add_rows); they are selected a batch at a time
    by sorted search (one at a time: QUEUE of them)."""

    QUEUE = 1024

    def __init__(self, type_name, reference):
        from .signals import message_times
        self.type_name = type_name
        # int64 each (a union of int64 and uint64 arrays would be float64: ns lost)
        stamps = np.asarray(message_times(reference)).astype(np.int64)
        logged = np.asarray(reference.log_ns).astype(np.int64)
        if np.array_equal(stamps, logged) and np.all(stamps[1:] > stamps[:-1]):
            self.ref = stamps               # the union already: sorted, each time once
        else:
            self.ref = np.union1d(stamps, logged)
        self._kept = []              # (times (n,) int64, payloads: (n, size) uint8 or n bytes)
        self._pending = None         # the newest sample, not kept (yet)
        self._right = 0              # searchsorted(ref, time of the newest sample, 'right')
        self._queue = []             # samples of add(), not yet selected

    def add(self, t_ns, payload):
        self._queue.append((t_ns, payload))
        if len(self._queue) >= self.QUEUE:
            self._select_queue()

    def add_rows(self, times, payloads):
        """Samples at ``times`` ((n,) int64 ns) with ``payloads`` (an (n, size) uint8 array,
        a row per payload, or a sequence of n)."""
        self._select_queue()
        self._select(np.asarray(times, dtype=np.int64), payloads)

    def _select_queue(self):
        if self._queue:
            times, payloads = zip(*self._queue)
            self._queue = []
            self._select(np.array(times, dtype=np.int64), payloads)

    def _select(self, t, payloads):
        if not len(t):
            return
        ref = self.ref
        right, left = np.searchsorted(ref, t, 'right'), np.searchsorted(ref, t, 'left')
        # the first sample after a reference time: one in (previous sample, t]
        keep = right > np.concatenate(([self._right], right[:-1]))
        # the newest sample before a reference time: one in [t, next sample)
        keep[:-1] |= left[1:] > left[:-1]
        pending, self._pending = self._pending, None
        if pending is not None and left[0] > np.searchsorted(ref, pending[0], 'left'):
            self._kept.append(([pending[0]], [pending[1]]))
        last = keep[-1]
        keep[-1] = False
        sel = np.flatnonzero(keep)
        if len(sel):
            self._kept.append((t[sel], payloads[sel] if isinstance(payloads, np.ndarray)
                               else [payloads[i] for i in sel.tolist()]))
        if last:
            self._kept.append((t[-1:], [payloads[-1]]))
        else:
            self._pending = (int(t[-1]), payloads[-1])
        self._right = int(right[-1])

    def result(self):
        """(type name, times (a list of int ns), payloads (msg_adapters.cdr.PayloadColumn)) of
        the kept samples, in time order: rows kept as they are, no bytes object per sample."""
        from msg_adapters.cdr import PayloadColumn, payload_rows
        self._select_queue()
        if self._pending is not None and np.searchsorted(self.ref, self._pending[0], 'left') < len(self.ref):
            self._kept.append(([self._pending[0]], [self._pending[1]]))
        self._pending = None
        times = [t for part, _ in self._kept for t in np.asarray(part, dtype=np.int64).tolist()]
        size = len(self._kept[0][1][0]) if self._kept else 0
        rows = [kept if isinstance(kept, np.ndarray) else payload_rows(kept, size)
                for _, kept in self._kept]
        if rows and all(r is not None and r.shape[1] == size for r in rows):
            column = PayloadColumn(np.concatenate(rows).ravel(),
                                   np.arange(len(times) + 1, dtype=np.int64) * size)
        else:                               # none, or payloads of more than one length
            column = PayloadColumn.of([p for _, kept in self._kept for p in kept])
        self._kept = [(times, column)]
        return self.type_name, times, column


def _compare(job, plan, captured, tolerances, entry):
    from .compare import compare_topics
    from msg_adapters.cdr import deserialize_lenient, typestore
    from .reader import LazyMessages, TopicData
    from .signals import topic_series
    store = typestore()
    ref_series, rep_series = {}, {}
    for topic, (type_name, times, payloads) in captured.items():
        ref = plan.data[topic]
        series = topic_series(ref, plan.t0)
        ref_series.update(series)
        identical = _identical_payloads(ref, times, payloads)
        entry['identical_payloads'][topic] = identical
        if identical is not None and identical[0] == identical[1] == len(ref) == len(payloads) \
                and np.array_equal(ref.log_ns, times):
            rep_series.update(series)      # byte-identical messages: identical signals
            continue
        stamps = np.array(times, dtype=np.int64)
        template = ref.template         # the reference's decoder, where it decoded the topic
        decoded = template.decode(payloads) if template is not None else None
        if decoded is None:             # another layout: message by message
            msgs = [deserialize_lenient(p, type_name, store) for p in payloads]
            values = template = None
        else:                           # as the reader: arrays, a message only where looked at
            msgs = LazyMessages(payloads, lambda raw, t=type_name: deserialize_lenient(raw, t, store))
            values = decoded[0]
        rep_series.update(topic_series(TopicData(topic, type_name, stamps, stamps.copy(), msgs,
                                                 values=values, template=template), plan.t0))
    results, traces = compare_topics(ref_series, rep_series, tolerances)
    failed = [r['name'] for r in results if r['verdict'] != 'pass']
    entry.update(signals=results, signals_compared=len(results), signals_failed=len(failed),
                 failed_signals=failed)
    entry['status'], entry['exit_code'] = ('fail', 1) if failed else ('pass', 0)
    if job.plots != 'none' and results:
        from .report import matplotlib_status, write_plots
        if matplotlib_status()[0]:
            write_plots(job.report_dir, job.label, results, traces, which=job.plots)


def _identical_payloads(ref, times, payloads):
    """[identical, compared]: reference messages (by log time) whose CDR bytes equal the
    replay's (``times``: a list; ``payloads``: a PayloadColumn; of two replayed samples at one
    time, the later)."""
    if ref.raw is None:
        return None
    replayed = np.asarray(times, dtype=np.int64)
    order = np.argsort(replayed, kind='stable')
    at = np.searchsorted(replayed[order], ref.log_ns, side='right') - 1   # the last at or before
    found = at >= 0
    found[found] = replayed[order[at[found]]] == ref.log_ns[found]
    mine = order[at[found]]
    theirs = np.flatnonzero(found)
    rows, mine_rows = ref.raw.rows(), payloads.rows()
    if rows is not None and mine_rows is not None and rows.shape[1] == mine_rows.shape[1]:
        if len(theirs) < len(rows):
            rows = rows[theirs]
        if not np.array_equal(mine, np.arange(len(mine_rows))):
            mine_rows = mine_rows[mine]      # (all replayed at the reference's times: as is)
        identical = _equal_rows(rows, mine_rows)
    else:                       # payloads of more than one length: one by one
        identical = sum(ref.raw[i] == payloads[j] for i, j in zip(theirs.tolist(), mine.tolist()))
    return [identical, len(theirs)]


def _equal_rows(a, b):
    """How many rows of two uint8 arrays, (n, size) and n * size, are equal: compared as the
    widest words that divide a row (byte by byte, the reduction per row costs ~8 times more)."""
    size = a.shape[1]
    word = next(w for w in (8, 4, 2, 1) if size % w == 0) if size else 1
    a, b = (np.ascontiguousarray(x).reshape(len(a), size).view(f'<u{word}') for x in (a, b))
    return int(np.count_nonzero((a == b).all(axis=1)))
