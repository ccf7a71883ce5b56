"""Turn a topic's messages into named scalar time series for comparison.

One rule for every message type, applied alike to the reference (read from the input bag) and
to the replay (its serialized output deserialized with the same rosbags machinery), so both
sides get the same names:

- a numeric field is a signal named by its dotted path: ``twist.twist.linear.x``;
- a numeric array is one signal per element, ``position[i]``, or ``position[<name>]`` when the
  message has a ``name`` list of the same length (sensor_msgs/JointState);
- a quaternion (fields x y z w) becomes ``<path>.roll``, ``.pitch`` and ``.yaw`` (rad, ZYX;
  yaw is unwrapped along the series so +-pi crossings do not count as errors);
- headers, strings, booleans, ``*covariance`` arrays and lists of sub-messages are skipped.

A signal's full name is ``<topic>:<path>``, e.g. ``/vehicle/odom:twist.twist.linear.x``; the
tolerance file matches these names with shell-style patterns.

Times: a message's time is its header stamp when the type has a header and the stamp is not
zero, else its log time (int ns).
"""
import math
from dataclasses import dataclass

import numpy as np

SKIPPED_FIELDS = frozenset(('header', 'layout', 'frame_id', 'child_frame_id'))
QUATERNION_FIELDS = ('x', 'y', 'z', 'w')


@dataclass
class Series:
    """One scalar signal: ``time_ns`` int64 (sorted), ``values`` float64, same length."""

    name: str
    topic: str
    path: str
    time_ns: np.ndarray
    values: np.ndarray


def _fields(msg):
    names = getattr(msg, '__dataclass_fields__', None)
    if names is not None:
        return list(names)
    getter = getattr(msg, 'get_fields_and_field_types', None)  # rclpy message
    if getter is not None:
        return list(getter())
    return []


def _is_quaternion(msg, names):
    return (len(names) == 4 and tuple(names) == QUATERNION_FIELDS) or (
        type(msg).__name__.endswith('Quaternion') and all(n in names for n in QUATERNION_FIELDS))


def quaternion_to_rpy(x, y, z, w):
    """Unit quaternion (x y z w) -> roll, pitch, yaw (rad, ZYX Tait-Bryan, REP-103)."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sin_pitch = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(sin_pitch)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quaternions_to_rpy(q):
    """quaternion_to_rpy of every row of ``q`` ((n, 4) float64, x y z w) -> (n, 3): the same
    operations in the same order, so the same bits where numpy's atan2 and asin are the C
    library's; the clamp of sin(pitch) as min/max do it (NaN -> 1.0)."""
    x, y, z, w = (q[:, i] for i in range(4))
    with np.errstate(invalid='ignore'):                          # NaN in, NaN out, as math
        sin_pitch = 2.0 * (w * y - z * x)
        sin_pitch = np.where(sin_pitch < 1.0, sin_pitch, 1.0)    # min(1.0, s)
        sin_pitch = np.where(sin_pitch > -1.0, sin_pitch, -1.0)  # max(-1.0, .)
        return np.column_stack((np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
                                np.arcsin(sin_pitch),
                                np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))))


def flatten(msg, prefix='', out=None):
    """Append (path, float) pairs of ``msg``'s numeric content to ``out`` (a dict); return it."""
    if out is None:
        out = {}
    names = _fields(msg)
    if _is_quaternion(msg, names):
        rpy = quaternion_to_rpy(*(float(getattr(msg, n)) for n in QUATERNION_FIELDS))
        for label, value in zip(('roll', 'pitch', 'yaw'), rpy):
            out[f'{prefix}{label}'] = value
        return out
    labels = getattr(msg, 'name', None)
    if not (isinstance(labels, (list, tuple)) and all(isinstance(s, str) for s in labels)):
        labels = None
    for name in names:
        if name in SKIPPED_FIELDS or name.endswith('covariance'):
            continue
        value = getattr(msg, name)
        path = f'{prefix}{name}'
        if isinstance(value, bool) or isinstance(value, str):
            continue
        if isinstance(value, (int, float, np.integer, np.floating)):
            out[path] = float(value)
        elif isinstance(value, np.ndarray) or (isinstance(value, (list, tuple)) and value
                                               and isinstance(value[0], (int, float))):
            arr = np.asarray(value)
            if arr.dtype.kind not in 'fiu' or arr.ndim != 1:
                continue
            use_labels = labels is not None and len(labels) == arr.size and name != 'name'
            for i, item in enumerate(arr.tolist()):
                out[f'{path}[{labels[i] if use_labels else i}]'] = float(item)
        elif _fields(value):
            flatten(value, f'{path}.', out)
    return out


def message_times(data):
    """Per-message time (int64 ns) of a reader.TopicData: header stamps if usable, else log."""
    stamps = data.stamp_ns
    if stamps is not None and len(stamps) and np.all(stamps > 0):
        return stamps
    return data.log_ns


def topic_series(data, origin_ns=0):
    """Flatten every message of a reader.TopicData into {full name: Series}.

    ``origin_ns`` is subtracted from the times. Names missing from some messages get NaN there.
    """
    times = message_times(data) - np.int64(origin_ns)
    columns = _decoded_columns(data)
    if columns is None:
        rows = [flatten(m) for m in data.messages]
        order = {}
        for row in rows:
            for key in row:
                order.setdefault(key, None)
        columns = {path: np.array([row.get(path, math.nan) for row in rows], dtype=np.float64)
                   for path in order}
    result = {}
    for path, values in columns.items():
        if path.endswith('.yaw') or path == 'yaw':
            finite = np.isfinite(values)
            values[finite] = np.unwrap(values[finite])
        name = f'{data.topic}:{path}'
        result[name] = Series(name, data.topic, path, times, values)
    return result


def _decoded_columns(data):
    """{path: values} of a topic the reader decoded straight to arrays (TopicData.values), the
    same names and numbers flatten() gives message by message; None when the topic was
    deserialized, or if the first message does not flatten to exactly the first row."""
    if getattr(data, 'values', None) is None or data.template is None or not len(data.values):
        return None
    values, columns = data.values, {}
    for path, index, is_quaternion in data.template.columns():
        if is_quaternion:
            rpy = quaternions_to_rpy(values[:, index])
            for j, label in enumerate(('roll', 'pitch', 'yaw')):
                columns[f'{path}.{label}'] = rpy[:, j].copy()
        else:
            columns[path] = values[:, index[0]].copy()
    first = flatten(data.messages[0])
    row = {path: float(v[0]) for path, v in columns.items()}
    if list(first) != list(row) or not all(
            first[k] == row[k] or (math.isnan(first[k]) and math.isnan(row[k])) for k in row):
        return None
    return columns
