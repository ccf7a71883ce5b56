"""Build small bags for the sample set (tools/make_sample_bags.py) and the replay tests.

- `write_bag`: arbitrary messages (rosbags dataclasses) into a rosbag2 bag, MCAP or sqlite3,
  with rosbags' writer (as a foreign tool such as an ECU logger would).
- `write_ros1_bag`: the same into a ROS 1 bag (ROS 1 Noetic definitions).
- `record_run`: drive a model with per-step inputs and record it the way the live node and
  `vehicle-sim run` do (commands as Float64 on change, applied inputs every step at the step
  start, outputs at the node's rates), through the same lockstep code replay uses.
Everything is deterministic: the same arguments give the same bytes.
"""
from pathlib import Path

import numpy as np

from msg_adapters.inputs import FLOAT_CHANNELS as CHANNELS

from .lockstep import NS, StepInputs, run_lockstep, step_ns, step_start_times


def jazzy():
    """A fresh ROS 2 Jazzy typestore (not msg_adapters.cdr's shared one: tests register
    made-up types into it)."""
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def write_bag(path, messages, storage='mcap', typestore=None, custom_data=None):
    """messages: iterable of (topic, type name, log_ns, message object or CDR bytes);
    custom_data: metadata.yaml custom_data entries (e.g. the vehicle_sim.* run setup)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    store = typestore or jazzy()
    plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}[storage]
    writer = Writer(Path(path), version=9, storage_plugin=plugin)
    for key, value in (custom_data or {}).items():
        writer.set_custom_data(key, value)
    writer.open()
    conns = {}
    try:
        for topic, type_name, log_ns, msg in messages:
            conn = conns.get(topic)
            if conn is None:
                conn = conns[topic] = writer.add_connection(topic, type_name, typestore=store)
            data = msg if isinstance(msg, (bytes, bytearray, memoryview)) else \
                store.serialize_cdr(msg, type_name)
            writer.write(conn, int(log_ns), bytes(data))
    finally:
        writer.close()
    return Path(path)


def write_ros1_bag(path, messages):
    """messages: iterable of (topic, type name 'pkg/msg/T', log_ns, field dict)."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS1_NOETIC)
    writer = Writer(Path(path))
    writer.open()
    conns = {}
    try:
        for topic, type_name, log_ns, fields in messages:
            conn = conns.get(topic)
            if conn is None:
                conn = conns[topic] = writer.add_connection(topic, type_name, typestore=store)
            msg = store.types[type_name](**fields)
            writer.write(conn, int(log_ns), bytes(store.serialize_ros1(msg, type_name)))
    finally:
        writer.close()
    return Path(path)


def scalar_messages(topic, type_name, times_ns, values, typestore=None):
    """[(topic, type, t, std_msgs Float32/Float64 message)] for a command stream."""
    store = typestore or jazzy()
    cls = store.types[type_name]
    return [(topic, type_name, int(t), cls(data=float(v))) for t, v in zip(times_ns, values)]


def record_run(path, model, inputs, step=0.002, t0_ns=0, namespace='/vehicle', rates=None,
               commands=True):
    """Record a run of ``model`` driven by ``inputs`` (StepInputs) like the live node does.

    Writes (MCAP, via recording.writer.BagWriter): cmd/steering|throttle|brake as
    std_msgs/Float64 whenever the value changes (log time = step start), applied_inputs every
    step at its start time, and odom/imu/wheel_states/tire_states at ``rates`` (Hz; default
    the node's). Returns the path.
    """
    from msg_adapters.encode import OutputEncoder
    from vehicle_sim.recording import BagWriter
    from vehicle_sim.recording.topics import QOS_RECORDED, output_topic, resolve
    from .pipeline import REFERENCE_KEYS, _schedule_for, default_rates

    h_ns = step_ns(step)
    rates = dict(default_rates(), **(rates or {}))
    writer = BagWriter(Path(path))
    try:
        cmd_handles = {}
        if commands:
            store = jazzy()
            f64 = store.types['std_msgs/msg/Float64']
            for ch in CHANNELS:
                cmd_handles[ch] = writer.add_topic(resolve(f'cmd/{ch}', namespace),
                                                   'std_msgs/msg/Float64', QOS_RECORDED)
            starts = step_start_times(t0_ns, h_ns, len(inputs))
            for ch in CHANNELS:
                values = getattr(inputs, ch)
                changed = np.flatnonzero(np.r_[True, values[1:] != values[:-1]])
                for i in changed.tolist():
                    writer.write(cmd_handles[ch], int(starts[i]),
                                 bytes(store.serialize_cdr(f64(data=float(values[i])),
                                                           'std_msgs/msg/Float64')))
        from vehicle_sim.plant import APPLIED_LOG, Plant, stream
        applied = output_topic('applied_inputs')
        handles = {APPLIED_LOG: writer.add_topic(resolve(applied.name, namespace),
                                                 applied.type_name, QOS_RECORDED)}
        streams = [stream(APPLIED_LOG, 1, at_start=True)]
        for key in REFERENCE_KEYS:
            spec = output_topic(key)
            handles[key] = writer.add_topic(resolve(spec.name, namespace), spec.type_name,
                                            QOS_RECORDED)
            streams.append(_schedule_for(path, key, None, t0_ns, h_ns, rates))
        write = writer.write
        run_lockstep(Plant(model, OutputEncoder(), streams, h_ns, t0_ns), inputs,
                     lambda name, t_ns, payload: write(handles[name], t_ns, payload))
    finally:
        writer.close()
    return Path(path)


def step_inputs_from_functions(duration, step, steering=0.0, throttle=0.0, brake=0.0):
    """StepInputs from constants or functions of time t (s, step start), sampled every step."""
    n = int(round(duration / step))
    t = np.arange(n) * step

    def sample(spec):
        if callable(spec):
            return np.array([float(spec(x)) for x in t.tolist()])
        return np.full(n, float(spec))
    return StepInputs(sample(steering), sample(throttle), sample(brake))
