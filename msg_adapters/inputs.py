"""Command messages -> model inputs (steering-wheel angle rad, throttle 0..1, brake 0..1).

Duck-typed: only attribute access (`msg.data`, `msg.axes`, `msg.buttons`), so the same code
takes rclpy messages (live node) and messages deserialized by rosbags (replay).

Conventions (`input_convention` parameter; topics in vehicle_sim.recording.topics):
- 'float64' (default) / 'float32': std_msgs Float64 / Float32 on cmd/steering (steering-wheel
  angle, rad, + = left), cmd/throttle (0..1), cmd/brake (0..1).
- 'float64_normalized' / 'float32_normalized': as above but cmd/steering is normalized
  -1..1 (+1 = full left), mapped linearly to +-steering_lock (the vehicle's
  steering.steering_wheel_lock), as CARLA and Chrono do.
- 'joy': sensor_msgs/Joy on cmd/joy; axis indices, ranges and an optional deadman button
  by parameters (JoyMapping).
Motion conventions (targets, not pedals; msg_adapters.motion turns them into steering-wheel
angle and pedals every step from the measured motion, see `applied(measured=...)`):
- 'twist' / 'twist_stamped': geometry_msgs Twist / TwistStamped on cmd_vel (nav2): linear.x
  target speed m/s, angular.z target yaw rate rad/s (+ = left).
- 'ackermann': ackermann_msgs/AckermannDriveStamped on cmd/ackermann (F1TENTH): drive.speed
  m/s, drive.steering_angle road-wheel rad (+ = left), steering_angle_velocity rad/s and
  acceleration m/s^2 as limits where > 0 (0 = as fast as possible, as the message defines);
  jerk is not used.
- 'autoware': autoware_control_msgs/Control on control_cmd: longitudinal.velocity m/s,
  lateral.steering_tire_angle rad; |steering_tire_rotation_rate| rad/s and |acceleration|
  m/s^2 are limits as Ackermann's (steer rate; speed-reference ramp with its feed-forward)
  where the controller defined them (is_defined_*) and they are > 0; else as fast as possible.
  No reverse gear: a negative target speed means stop. A road-wheel angle beyond the lock
  (steering_wheel_lock / steering_ratio) and a speed above MAX_SPEED are out of range.

Validation, per message (every case counted in `counts[channel][reason]`):
- non-numeric / wrong layout ('wrong_type'), NaN ('nan'), +-inf ('inf'): REJECTED -- the
  value is not applied, the last valid value is held.
- out of range ('out_of_range'): CLAMPED to the range and applied (like a pedal stop) with
  out_of_range='clamp' (default); REJECTED with out_of_range='reject'.
- more than `max_rate` messages/s on a channel (token bucket, burst `max_rate/10`+1): REJECTED
  ('rate'); a plant stepped at 500 Hz cannot use more, and it bounds the callback cost.
- Joy with the deadman button released: steering applied, throttle 0, brake `safe_brake`
  (counted as 'deadman', not a rejection).
Only accepted (incl. clamped) messages refresh a channel's receive time (`last_time`).
"""
import math
from dataclasses import dataclass

from .motion import MotionController, MotionTarget

FLOAT_CHANNELS = ('steering', 'throttle', 'brake')     # one scalar topic each
MOTION_CHANNELS = {'twist': 'twist', 'twist_stamped': 'twist', 'ackermann': 'ackermann',
                   'autoware': 'control'}              # convention -> its one channel
CHANNELS = FLOAT_CHANNELS + ('joy',) + tuple(dict.fromkeys(MOTION_CHANNELS.values()))
REJECT_REASONS = ('wrong_type', 'nan', 'inf', 'out_of_range', 'rate', 'deserialize')
INFO_REASONS = ('clamped', 'deadman')
MOTION_CONVENTIONS = tuple(MOTION_CHANNELS)
CONVENTIONS = ('float64', 'float32', 'float64_normalized', 'float32_normalized', 'joy') + MOTION_CONVENTIONS
MAX_SPEED = 100.0            # m/s, largest target speed accepted (clamped or rejected above)
OUT_OF_RANGE_POLICIES = ('clamp', 'reject')


@dataclass
class JoyMapping:
    """Gamepad mapping. An axis value v maps linearly: `range = (v_at_zero, v_at_full)`;
    swap the two to invert an axis. Steering: v_at_full is full LEFT (+1 normalized), and
    the mapped value is symmetric (-1..1). Pedals are clipped to 0..1 after mapping (a
    trigger's travel past the range is not an error). axis -1 = not used (value 0).
    Defaults: ROS `joy` with an Xbox-style pad: left stick x (axes[0], +1 left) steers, right
    trigger (axes[5], 1 released .. -1 pressed) throttle, left trigger (axes[2]) brake.
    """
    steering_axis: int = 0
    throttle_axis: int = 5
    brake_axis: int = 2
    steering_range: tuple = (0.0, 1.0)
    throttle_range: tuple = (1.0, -1.0)
    brake_range: tuple = (1.0, -1.0)
    deadband: float = 0.0            # |normalized steering| below this -> 0
    deadman_button: int = -1         # -1: no deadman

    def validate(self):
        for name in FLOAT_CHANNELS:
            lo, hi = getattr(self, name + '_range')
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo == hi:
                raise ValueError(f'joy {name}_range must be two different finite values, got {(lo, hi)}')
        if not 0.0 <= self.deadband < 1.0:
            raise ValueError(f'joy deadband must be in [0, 1), got {self.deadband}')


def _number(value):
    """float(value) for real numbers (not bool/str/sequences), else None."""
    if isinstance(value, bool) or value is None:
        return None
    try:
        return float(value) if hasattr(value, '__float__') and not isinstance(value, (str, bytes)) else None
    except (TypeError, ValueError, OverflowError):
        return None


class CommandInputs:
    """Last valid command per channel, validation and counts.

    steering_lock: steering-wheel angle magnitude limit, rad (the vehicle's
      steering.steering_wheel_lock); angles are clamped to +-lock and normalized steering
      maps to it.
    Handlers `on_steering/on_throttle/on_brake/on_joy/on_twist/on_ackermann/on_control(msg,
    now)` return True if the message was applied; `now` is the receive time in s (any
    monotonic clock; the live node uses time.monotonic(), replay the bag time).
    Motion conventions (MOTION_CONVENTIONS) also need `geometry` (motion.VehicleGeometry),
    `step` (the model step, s: the controller advances by it per `applied(measured=...)` call)
    and optionally `gains` (motion.SpeedGains).
    """

    def __init__(self, convention='float64', steering_lock=8.0, out_of_range='clamp',
                 joy=None, max_rate=1000.0, safe_brake=1.0, geometry=None, step=None, gains=None):
        if convention not in CONVENTIONS:
            raise ValueError(f'input_convention {convention!r}: expected one of {CONVENTIONS}')
        if out_of_range not in OUT_OF_RANGE_POLICIES:
            raise ValueError(f'out_of_range {out_of_range!r}: expected one of {OUT_OF_RANGE_POLICIES}')
        if not (math.isfinite(steering_lock) and steering_lock > 0.0):
            raise ValueError(f'steering_lock must be > 0, got {steering_lock}')
        self.convention = convention
        self.motion = None                 # MotionController for the motion conventions
        self.target = None                 # MotionTarget: the newest accepted motion command
        if convention in MOTION_CHANNELS:
            if geometry is None:
                raise ValueError(f'input_convention {convention!r} needs the vehicle geometry')
            if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0.0):
                raise ValueError(f'input_convention {convention!r} needs the model step > 0, got {step!r}')
            self.motion = MotionController(geometry, gains)
            self.step = float(step)
            steering_lock = geometry.steering_wheel_lock
        self.normalized = convention.endswith('normalized')
        self.steering_lock = float(steering_lock)
        self.out_of_range = out_of_range
        self.joy = joy or JoyMapping()
        self.joy.validate()
        self.max_rate = float(max_rate)
        self.safe_brake = float(safe_brake)
        self.steering = 0.0
        self.throttle = 0.0
        self.brake = 0.0
        self.last_time = {c: None for c in CHANNELS}
        self.counts = {c: dict.fromkeys(REJECT_REASONS + INFO_REASONS, 0) for c in CHANNELS}
        self.received = dict.fromkeys(CHANNELS, 0)
        self.accepted = dict.fromkeys(CHANNELS, 0)
        self.deadman_released = False
        self.last_reason = ''              # reason of the most recent count (for log lines)
        burst = self.max_rate / 10.0 + 1.0
        self._bucket = {c: [burst, None] for c in CHANNELS}   # [tokens, last refill time]
        self._burst = burst

    # -- handlers ---------------------------------------------------------------------------
    def handler(self, key):
        """Handler for a command topic key ('cmd_steering', ... 'cmd_joy', see recording.topics)."""
        return {'cmd_steering': self.on_steering, 'cmd_throttle': self.on_throttle,
                'cmd_brake': self.on_brake, 'cmd_joy': self.on_joy, 'cmd_twist': self.on_twist,
                'cmd_ackermann': self.on_ackermann, 'cmd_control': self.on_control}[key]

    def on_steering(self, msg, now):
        lo, hi = (-1.0, 1.0) if self.normalized else (-self.steering_lock, self.steering_lock)
        value = self._scalar('steering', msg, now, lo, hi)
        if value is None:
            return False
        self.steering = value * self.steering_lock if self.normalized else value
        return True

    def on_throttle(self, msg, now):
        value = self._scalar('throttle', msg, now, 0.0, 1.0)
        if value is None:
            return False
        self.throttle = value
        return True

    def on_brake(self, msg, now):
        value = self._scalar('brake', msg, now, 0.0, 1.0)
        if value is None:
            return False
        self.brake = value
        return True

    def on_joy(self, msg, now):
        ch = 'joy'
        self.received[ch] += 1
        if not self._rate_ok(ch, now):
            return False
        try:
            axes = list(msg.axes)
            buttons = list(msg.buttons)
        except (AttributeError, TypeError):
            self._count(ch, 'wrong_type')
            return False
        m = self.joy
        raw = []
        for axis in (m.steering_axis, m.throttle_axis, m.brake_axis):
            if axis < 0:
                raw.append(None)
                continue
            if axis >= len(axes):
                self._count(ch, 'wrong_type')     # layout does not match the mapping
                return False
            v = _number(axes[axis])
            if v is None:
                self._count(ch, 'wrong_type')
                return False
            if math.isnan(v) or math.isinf(v):
                self._count(ch, 'nan' if math.isnan(v) else 'inf')
                return False
            raw.append(v)
        deadman_ok = True
        if m.deadman_button >= 0:
            if m.deadman_button >= len(buttons):
                self._count(ch, 'wrong_type')
                return False
            deadman_ok = bool(buttons[m.deadman_button])
        steer = 0.0 if raw[0] is None else _map(raw[0], m.steering_range)
        if abs(steer) > 1.0:
            if self.out_of_range == 'reject':
                self._count(ch, 'out_of_range')
                return False
            self._count(ch, 'clamped')
            steer = max(-1.0, min(1.0, steer))
        if abs(steer) < m.deadband:
            steer = 0.0
        throttle = 0.0 if raw[1] is None else min(1.0, max(0.0, _map(raw[1], m.throttle_range)))
        brake = 0.0 if raw[2] is None else min(1.0, max(0.0, _map(raw[2], m.brake_range)))
        self.steering = steer * self.steering_lock
        if deadman_ok:
            self.throttle, self.brake = throttle, brake
        else:
            self._count(ch, 'deadman')
            self.throttle, self.brake = 0.0, self.safe_brake
        self.deadman_released = not deadman_ok
        self._accept(ch, now)
        return True

    def on_twist(self, msg, now):
        """geometry_msgs Twist, or TwistStamped (its .twist), for 'twist' / 'twist_stamped'."""
        twist = getattr(msg, 'twist', None) if self.convention == 'twist_stamped' else msg
        values = self._fields('twist', msg, now, lambda: (twist.linear.x, twist.angular.z))
        if values is None:
            return False
        speed = self._limit('twist', values[0], -math.inf, MAX_SPEED)
        if speed is None:
            return False
        self.target = MotionTarget(speed=speed, yaw_rate=values[1])
        self._accept('twist', now)
        return True

    def on_ackermann(self, msg, now):
        """ackermann_msgs/AckermannDriveStamped (its .drive)."""
        def read():
            d = msg.drive
            return d.speed, d.steering_angle, d.steering_angle_velocity, d.acceleration
        values = self._fields('ackermann', msg, now, read)
        if values is None:
            return False
        return self._steer_target('ackermann', now, *values[:3], accel_limit=values[3])

    def on_control(self, msg, now):
        """autoware_control_msgs/Control."""
        def read():
            lat, lon = msg.lateral, msg.longitudinal
            # limits where the controller filled them in: magnitudes (the signed values say
            # which way, the targets already do)
            rate = abs(lat.steering_tire_rotation_rate) if lat.is_defined_steering_tire_rotation_rate else 0.0
            accel = abs(lon.acceleration) if lon.is_defined_acceleration else 0.0
            return lon.velocity, lat.steering_tire_angle, rate, accel
        values = self._fields('control', msg, now, read)
        if values is None:
            return False
        return self._steer_target('control', now, *values[:3], accel_limit=values[3])

    def _steer_target(self, ch, now, speed, steer, steer_rate, accel_limit=0.0):
        """Range checks of a road-wheel-angle command, then it becomes the target."""
        lock = self.motion.geometry.max_steer
        checked = [self._limit(ch, speed, -math.inf, MAX_SPEED), self._limit(ch, steer, -lock, lock),
                   self._limit(ch, steer_rate, 0.0, math.inf), self._limit(ch, accel_limit, 0.0, math.inf)]
        if None in checked:
            return False
        self.target = MotionTarget(speed=checked[0], steer=checked[1], steer_rate=checked[2],
                                   accel_limit=checked[3])
        self._accept(ch, now)
        return True

    # -- state ------------------------------------------------------------------------------
    def command_channels(self):
        """Channels this convention listens on."""
        if self.convention in MOTION_CHANNELS:
            return (MOTION_CHANNELS[self.convention],)
        return ('joy',) if self.convention == 'joy' else FLOAT_CHANNELS

    def newest_time(self):
        """Receive time of the newest accepted command on any channel (None if never)."""
        times = [t for t in (self.last_time[c] for c in self.command_channels()) if t is not None]
        return max(times) if times else None

    def ages(self, now):
        """{channel: seconds since its last accepted message, or None if never}."""
        return {c: (None if self.last_time[c] is None else now - self.last_time[c])
                for c in self.command_channels()}

    def timed_out(self, now, timeout):
        """True if no command was accepted on any channel for `timeout` s (or never).
        timeout <= 0 disables the watchdog."""
        if timeout <= 0.0:
            return False
        newest = self.newest_time()
        return newest is None or now - newest > timeout

    def applied(self, now, timeout, timeout_throttle=0.0, timeout_brake=None, measured=None):
        """(steering_wheel_angle, throttle, brake, timed_out) to apply at `now`.
        On timeout: steering held, throttle `timeout_throttle` (0), brake `timeout_brake`
        (default safe_brake).
        Motion conventions: `measured` (the model's outputs before the step: velocity[0] the
        forward speed m/s, angular_velocity[2] the yaw rate rad/s, base_link axes) runs the
        controller for one step of `step` s and applies its result; without it the last
        result is returned and nothing changes (e.g. for diagnostics). On timeout a step clears
        the controller's integrators and speed reference."""
        if self.timed_out(now, timeout):
            if self.motion is not None and measured is not None:   # a step, not a look
                self.motion.reset_speed()
            brake = self.safe_brake if timeout_brake is None else timeout_brake
            return self.steering, timeout_throttle, brake, True
        if self.motion is not None and measured is not None and self.target is not None:
            self.steering, self.throttle, self.brake = self.motion.step(
                self.target, measured.velocity[0], measured.angular_velocity[2], self.step)
        return self.steering, self.throttle, self.brake, False

    def reset(self):
        """Forget held commands (back to zero) and receive times; counts are kept."""
        self.steering = self.throttle = self.brake = 0.0
        self.last_time = {c: None for c in CHANNELS}
        self.target = None
        if self.motion is not None:
            self.motion.reset()

    def count(self, channel, reason):
        """Count a rejection found outside the handlers (e.g. 'deserialize' in the node)."""
        self.received[channel] += 1
        self._count(channel, reason)

    def rejected_total(self):
        return sum(n for c in CHANNELS for r, n in self.counts[c].items() if r in REJECT_REASONS)

    def rejected_by_reason(self):
        """{'steering.nan': n, ...} for every nonzero count (rejections and infos)."""
        return {f'{c}.{r}': n for c in CHANNELS for r, n in self.counts[c].items() if n}

    # -- internals --------------------------------------------------------------------------
    def _count(self, channel, reason):
        self.counts[channel][reason] += 1
        self.last_reason = reason

    def _accept(self, channel, now):
        self.last_time[channel] = now
        self.accepted[channel] += 1

    def _rate_ok(self, channel, now):
        bucket = self._bucket[channel]
        if bucket[1] is not None:
            bucket[0] = min(self._burst, bucket[0] + max(0.0, now - bucket[1]) * self.max_rate)
        bucket[1] = now
        if bucket[0] < 1.0:
            self._count(channel, 'rate')
            return False
        bucket[0] -= 1.0
        return True

    def _fields(self, channel, msg, now, read):
        """Rate check, then `read()` (a tuple of the message's numeric fields) as floats;
        None (counted) if the rate is exceeded or a field is missing, non-numeric, NaN or inf."""
        self.received[channel] += 1
        if not self._rate_ok(channel, now):
            return None
        try:
            values = [_number(v) for v in read()]
        except (AttributeError, TypeError):
            values = [None]
        if None in values:
            self._count(channel, 'wrong_type')
            return None
        for v in values:
            if not math.isfinite(v):
                self._count(channel, 'nan' if math.isnan(v) else 'inf')
                return None
        return values

    def _limit(self, channel, v, lo, hi):
        """v within [lo, hi]; else clamped (counted 'clamped') or None (counted
        'out_of_range') by the out_of_range policy."""
        if lo <= v <= hi:
            return v
        if self.out_of_range == 'reject':
            self._count(channel, 'out_of_range')
            return None
        self._count(channel, 'clamped')
        return lo if v < lo else hi

    def _scalar(self, channel, msg, now, lo, hi):
        self.received[channel] += 1
        if not self._rate_ok(channel, now):
            return None
        v = _number(getattr(msg, 'data', None))
        if v is None:
            self._count(channel, 'wrong_type')
            return None
        if math.isnan(v):
            self._count(channel, 'nan')
            return None
        if math.isinf(v):
            self._count(channel, 'inf')
            return None
        v = self._limit(channel, v, lo, hi)
        if v is not None:
            self._accept(channel, now)
        return v


def _map(value, value_range):
    v0, v1 = value_range
    return (value - v0) / (v1 - v0)
