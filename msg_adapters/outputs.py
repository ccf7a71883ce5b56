"""ModelOutputs -> preallocated ROS messages, plus serialization helpers for the bag writer.

Messages are allocated once (OutputMessages.__init__) and refilled in place, so the 2 ms loop
allocates nothing but the CDR bytes. Stamps are simulation time (integer ns, exact:
step_count * step_ns). Frames: odom -> base_link (REP-105), imu_link with base_link axes.

Topics and layouts:
- odom (nav_msgs/Odometry): header.frame_id 'odom', child_frame_id 'base_link'; pose of
  base_link (the sprung-mass CG) in odom; twist in base_link axes. Covariances: the plant's
  state is exact, so the diagonals are a small variance (`pose_variance`, `twist_variance`,
  default 1e-9 m^2 / rad^2 / (m/s)^2 / (rad/s)^2) rather than 0: consumers that invert
  covariances (robot_localization, EKFs) do not divide by zero, and 0 or -1 (= unknown in
  REP-145) would say the opposite of "ground truth". Off-diagonals 0.
- imu (sensor_msgs/Imu): frame 'imu_link' (axes = base_link axes, at the configured IMU
  point), linear_acceleration = specific force (+9.81 on z at rest, REP-145),
  angular_velocity, orientation = base_link in odom; diagonal covariances (`imu_variance`).
- wheel_states (sensor_msgs/JointState), 12 joints:
  `<corner>_wheel` x4: position spin angle (rad), velocity spin rate (rad/s), effort net
  applied wheel torque = drive + brake torque (N m; the model's brake torque is signed,
  opposing spin, so this is "drive - |brake|" while rolling forward);
  `<corner>_steer` x4: position road-wheel steer angle (rad, + left), velocity its backward
  difference over the publish interval, effort NaN (not modelled as a joint torque);
  `<corner>_suspension` x4: position travel (m, + bump), velocity backward difference,
  effort NaN.  Corners: front_left, front_right, rear_left, rear_right.
- tire_states (sensor_msgs/JointState used as a stamped, named value list): 24 entries
  `<corner>_<quantity>` in `name`, the values in `position`, velocity/effort empty.
  Quantities (units): normal_load (N), slip_ratio (-, + driving), slip_angle (rad),
  fx, fy (N, contact frame), mz (N m). Chosen over Float64MultiArray (no stamp, labels only
  per dimension) and DiagnosticArray (values as strings): it is stamped with sim time, every
  value is named, values stay exact float64, and echo/PlotJuggler/Foxglove plot it by name.
- applied_inputs (std_msgs/Float64MultiArray): [steering_wheel_angle rad, throttle, brake]
  used by a step; one dim labelled 'steering_wheel_angle_rad,throttle,brake'. In bags it is
  written every step at the step's START time (t_k = k * step): replay applies the message
  logged at t_k before the step from t_k to t_k+1.
- clock (rosgraph_msgs/Clock), diagnostics (diagnostic_msgs/DiagnosticArray, see
  diagnostics_message()).
"""
import math
from operator import attrgetter

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from .cdr import canonical
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from .names import (BASE_FRAME, CORNERS, IMU_FRAME, ODOM_FRAME, STEER_JOINTS,  # noqa: F401
                    SUSPENSION_JOINTS, WHEEL_JOINTS, WHEEL_STATE_NAMES)
TIRE_QUANTITIES = ('normal_load', 'slip_ratio', 'slip_angle', 'fx', 'fy', 'mz')
TIRE_FIELDS = ('tire_normal_load', 'tire_slip_ratio', 'tire_slip_angle', 'tire_fx', 'tire_fy', 'tire_mz')
TIRE_STATE_NAMES = tuple(f'{c}_{q}' for c in CORNERS for q in TIRE_QUANTITIES)
APPLIED_INPUTS_LABEL = 'steering_wheel_angle_rad,throttle,brake'

_NS = 1_000_000_000


def set_stamp(stamp, t_ns):
    """Fill a builtin_interfaces/Time from integer nanoseconds (exact)."""
    t_ns = int(t_ns)
    stamp.sec = t_ns // _NS
    stamp.nanosec = t_ns % _NS
    return stamp


def time_msg(t_ns):
    return set_stamp(Time(), t_ns)


def sample_buffer(buffer, field):
    """``buffer`` for one sample (``field`` a vector), else a new array of a row per sample."""
    return buffer if field.ndim == 1 else np.empty((len(field),) + buffer.shape)


def _wheel_states_but_differences(v, out):
    """wheel_states values (v: one sample (36,) or rows (n, 36)) but for the steer and
    suspension velocities: positions, spin rates, efforts (drive + brake torque)."""
    v[..., 0:4] = out.wheel_spin_angle
    v[..., 4:8] = out.steer_angle
    v[..., 8:12] = out.suspension_travel
    v[..., 12:16] = out.wheel_spin_rate
    v[..., 24:28] = out.wheel_drive_torque
    v[..., 24:28] += out.wheel_brake_torque


def _diag(n, variance):
    cov = np.zeros((n, n))
    np.fill_diagonal(cov, variance)
    return cov.ravel()


# Numeric layout of each output message: what OutputMessages.values() returns for a key, in
# order, and where fill() puts it: (attribute path of a sub-message, its float fields) or
# (attribute path of a float64 sequence, its fixed length). One source for the rclpy message
# and for the in-place CDR templates of msg_adapters.encode. Entries follow the message's
# field order (the order vehicle_sim.replay.signals flattens a message in).
LAYOUTS = {
    'odom': (('pose.pose.position', 'xyz'), ('pose.pose.orientation', 'xyzw'),
             ('twist.twist.linear', 'xyz'), ('twist.twist.angular', 'xyz')),
    'imu': (('orientation', 'xyzw'), ('angular_velocity', 'xyz'), ('linear_acceleration', 'xyz')),
    'wheel_states': (('position', 12), ('velocity', 12), ('effort', 12)),
    'tire_states': (('position', len(TIRE_STATE_NAMES)),),
    'applied_inputs': (('data', 3),),
    'clock': (),
}
# attribute path of each message's builtin_interfaces/Time (None: unstamped)
STAMPS = {'odom': 'header.stamp', 'imu': 'header.stamp', 'wheel_states': 'header.stamp',
          'tire_states': 'header.stamp', 'applied_inputs': None, 'clock': 'clock'}


def _getter(path):
    """Getter of a dotted attribute path; a numeric part indexes a sequence ('transforms.0')."""
    if not path:
        return lambda m: m
    if not any(part.isdigit() for part in path.split('.')):
        return attrgetter(path)
    parts = [int(p) if p.isdigit() else p for p in path.split('.')]

    def get(m):
        for part in parts:
            m = m[part] if isinstance(part, int) else getattr(m, part)
        return m
    return get


def stamp_getter(key, stamps=None):
    """Getter of the Time field of output key ``key`` (None: unstamped)."""
    path = (stamps or STAMPS)[key]
    return _getter(path) if path else None


def compile_layout(layout):
    """assign(msg, values): put a flat float sequence into a message laid out as ``layout``."""
    steps, i = [], 0
    for path, fields in layout:
        if isinstance(fields, int):
            parent, _, attr = path.rpartition('.')
            steps.append((_getter(parent), attr, i, i + fields, True))
            i += fields
        else:
            steps.append((_getter(path), fields, i, i + len(fields), False))
            i += len(fields)

    def assign(msg, values):
        values = values.tolist() if hasattr(values, 'tolist') else list(values)
        for get, attrs, a, b, is_seq in steps:
            obj = get(msg)
            if is_seq:
                setattr(obj, attrs, values[a:b])
            else:
                for name, v in zip(attrs, values[a:b]):
                    setattr(obj, name, v)
        return msg
    assign.size = i
    return assign


class OutputMessages:
    """Preallocated output messages filled from a ModelOutputs.

    fill_<key>(out, t_ns) refills and returns the message for topic key <key> (see
    vehicle_sim.recording.topics): odom, imu, wheel_states, tire_states, applied_inputs,
    clock. `fill(key, out, t_ns)` dispatches by key. `values(key, out, t_ns)` is the numeric
    content alone (float64 vector in LAYOUTS order; what fill() writes into the message).
    """

    layouts, stamps = LAYOUTS, STAMPS

    def __init__(self, odom_frame=ODOM_FRAME, base_frame=BASE_FRAME, imu_frame=IMU_FRAME,
                 pose_variance=1e-9, twist_variance=1e-9, imu_variance=1e-9, covariances=None):
        """covariances: {'pose' | 'twist' (6) | 'imu_angular_velocity' |
        'imu_linear_acceleration' (3): diagonal} replacing those variances (sensor noise,
        vehicle_sim.sensors.SensorModel.covariances())."""
        cov = covariances or {}
        self.odom = Odometry()
        self.odom.header.frame_id = odom_frame
        self.odom.child_frame_id = base_frame
        self.odom.pose.covariance = _diag(6, cov.get('pose', pose_variance))
        self.odom.twist.covariance = _diag(6, cov.get('twist', twist_variance))

        self.imu = Imu()
        self.imu.header.frame_id = imu_frame
        self.imu.orientation_covariance = _diag(3, imu_variance)
        self.imu.angular_velocity_covariance = _diag(3, cov.get('imu_angular_velocity', imu_variance))
        self.imu.linear_acceleration_covariance = _diag(3, cov.get('imu_linear_acceleration', imu_variance))

        self.wheel_states = JointState()
        self.wheel_states.header.frame_id = base_frame
        self.wheel_states.name = list(WHEEL_STATE_NAMES)
        self._ws = np.zeros(36)       # position, velocity, effort (LAYOUTS order)
        self._ws[24:36] = math.nan    # the efforts of steer and suspension joints
        self._ws_prev = None          # (t_ns, steer+suspension positions) for backward differences

        self.tire_states = JointState()
        self.tire_states.header.frame_id = base_frame
        self.tire_states.name = list(TIRE_STATE_NAMES)
        self._tire = np.zeros((4, len(TIRE_QUANTITIES)))

        self.applied_inputs = Float64MultiArray()
        self.applied_inputs.layout.dim = [MultiArrayDimension(label=APPLIED_INPUTS_LABEL, size=3, stride=3)]
        self.applied_inputs.data = [0.0, 0.0, 0.0]

        self.clock = Clock()
        self._odom = np.zeros(13)
        self._imu = np.zeros(10)
        self._none = np.zeros(0)
        self._values = {'odom': self.values_odom, 'imu': self.values_imu,
                        'wheel_states': self.values_wheel_states,
                        'tire_states': self.values_tire_states,
                        'applied_inputs': self.values_applied_inputs,
                        'clock': self.values_clock}
        self._assign = {key: compile_layout(layout) for key, layout in LAYOUTS.items()}
        self._stamp = {key: stamp_getter(key) for key in STAMPS}

    def message(self, key):
        """The preallocated message of output key ``key``."""
        return getattr(self, key)

    def values(self, key, out, t_ns):
        return self._values[key](out, t_ns)

    def fill(self, key, out, t_ns):
        msg = getattr(self, key)
        stamp = self._stamp[key]
        if stamp is not None:
            set_stamp(stamp(msg), t_ns)
        return self._assign[key](msg, self._values[key](out, t_ns))

    def reset(self):
        """Forget the previous sample used for backward differences (after a model reset)."""
        self._ws_prev = None

    # values_<key>(out, t_ns): ``out`` a ModelOutputs (one sample: a vector of the layout,
    # written into the preallocated buffer) or ModelOutputs.of_rows (a sample per row, in
    # time order, t_ns (n,) int64: an (n, size) array), the same numbers either way
    def values_odom(self, out, t_ns=None):
        v = sample_buffer(self._odom, out.position)
        v[..., 0:3], v[..., 3:7] = out.position, out.orientation
        v[..., 7:10], v[..., 10:13] = out.velocity, out.angular_velocity
        return v

    def values_imu(self, out, t_ns=None):
        v = sample_buffer(self._imu, out.orientation)
        v[..., 0:4], v[..., 4:7], v[..., 7:10] = out.orientation, out.imu_angular_velocity, out.imu_specific_force
        return v

    def values_wheel_states(self, out, t_ns):
        """The steer and suspension velocities are backward differences over the previous
        sample (the last call's included): 0 at the first after a reset and where the time
        does not advance."""
        if out.steer_angle.ndim == 1:         # the node's path: one sample, in place
            v, t_ns = self._ws, int(t_ns)
            _wheel_states_but_differences(v, out)
            prev = self._ws_prev
            if prev is not None and t_ns > prev[0]:
                v[16:24] = (v[4:12] - prev[1]) * (_NS / (t_ns - prev[0]))
            else:
                v[16:24] = 0.0
            self._ws_prev = (t_ns, v[4:12].copy())
            return v
        t = np.asarray(t_ns, dtype=np.int64)
        v = np.full((len(t), 36), math.nan)
        _wheel_states_but_differences(v, out)
        pos = v[:, 4:12]
        # the previous sample of each row: the row before, the first row's from the last call
        prev_t, prev = np.empty_like(t), np.empty((len(t), 8))
        prev_t[1:], prev[1:] = t[:-1], pos[:-1]
        if self._ws_prev is None:
            prev_t[0], prev[0] = t[0], 0.0       # "does not advance": no difference
        else:
            prev_t[0], prev[0] = self._ws_prev
        moved = t > prev_t
        if moved.all():                          # as usual: no mask to apply
            v[:, 16:24] = (pos - prev) * (_NS / (t - prev_t))[:, None]
        else:
            v[:, 16:24] = 0.0
            dt = t[moved] - prev_t[moved]
            v[moved, 16:24] = (pos[moved] - prev[moved]) * (_NS / dt)[:, None]
        self._ws_prev = (int(t[-1]), pos[-1].copy())
        return v

    def values_tire_states(self, out, t_ns=None):
        tire = self._tire if out.tire_fx.ndim == 1 else np.empty((len(out.tire_fx),) + self._tire.shape)
        for j, field in enumerate(TIRE_FIELDS):
            tire[..., j] = getattr(out, field)
        return tire.reshape(tire.shape[:-2] + (-1,))     # corner-major: matches TIRE_STATE_NAMES

    def values_applied_inputs(self, out, t_ns=None):
        v = np.array([out.applied_steering_wheel_angle, out.applied_throttle, out.applied_brake],
                     dtype=np.float64)
        return v if v.ndim == 1 else v.T

    def values_clock(self, out, t_ns=None):
        return np.zeros((len(t_ns), 0)) if isinstance(t_ns, np.ndarray) else self._none

    def fill_odom(self, out, t_ns):
        return self.fill('odom', out, t_ns)

    def fill_imu(self, out, t_ns):
        return self.fill('imu', out, t_ns)

    def fill_wheel_states(self, out, t_ns):
        return self.fill('wheel_states', out, t_ns)

    def fill_tire_states(self, out, t_ns):
        return self.fill('tire_states', out, t_ns)

    def fill_applied_inputs(self, out, t_ns=None):
        return self.fill('applied_inputs', out, t_ns)

    def set_applied_inputs(self, steering_wheel_angle, throttle, brake):
        self.applied_inputs.data = [float(steering_wheel_angle), float(throttle), float(brake)]
        return self.applied_inputs

    def fill_clock(self, out, t_ns):
        return self.fill('clock', out, t_ns)


def applied_inputs_from_msg(msg):
    """(steering_wheel_angle, throttle, brake) from an applied_inputs message (duck-typed)."""
    data = list(msg.data)
    if len(data) != 3:
        raise ValueError(f'applied_inputs needs 3 values, got {len(data)}')
    return float(data[0]), float(data[1]), float(data[2])


# -- diagnostics -----------------------------------------------------------------------------
OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


def diagnostics_message(t_ns, statuses, hardware_id='vehicle_sim'):
    """DiagnosticArray from [(name, level, message, {key: value}), ...]; values str()'d
    (floats with repr precision trimmed to 6 significant digits)."""
    arr = DiagnosticArray()
    set_stamp(arr.header.stamp, t_ns)
    for name, level, message, values in statuses:
        st = DiagnosticStatus(level=bytes([int(level)]) if isinstance(level, int) else level,
                              name=name, message=message, hardware_id=hardware_id)
        st.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
        arr.status.append(st)
    return arr


def _fmt(v):
    if isinstance(v, float):
        return f'{v:.6g}'
    return str(v)


# -- serialization ---------------------------------------------------------------------------
def serialize(msg):
    """Canonical CDR bytes of an rclpy message (zero padding, exact size: see cdr.py), for
    bags. Works without rclpy.init() (the offline run uses it)."""
    return canonical(serialize_message(msg), type_name(msg))


def serialize_raw(msg):
    """rclpy's own CDR bytes (fast; padding bytes unspecified): for publishing, and for a
    ProcessBagWriter topic added with canonicalize=True, which canonicalises in the writer
    process."""
    return serialize_message(msg)


def deserialize(data, msg_class):
    return deserialize_message(data, msg_class)


def type_name(msg_or_class):
    """'pkg/msg/Name' of an rclpy message instance or class."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    module = cls.__module__.split('.')        # e.g. nav_msgs.msg._odometry
    return f'{module[0]}/msg/{cls.__name__}'


def message_class(type_name_):
    """rclpy message class from 'pkg/msg/Name'."""
    import importlib
    pkg, kind, name = type_name_.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
