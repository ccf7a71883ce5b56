"""Sensor realism (opt-in, default off): IMU noise and bias random walk, odometry noise, a
delay per output -- the plant's exact outputs turned into what sensors would report.

No ROS imports. ``SensorModel`` transforms the model's output arrays (ModelOutputs) right
before they are encoded: ``capture(out, k)`` after every step (and at the initial state,
k = 0), ``output(key, out, k, t_ns)`` when output ``key`` is published at step count k; it
returns the arrays to encode (attributes named as ModelOutputs') and their stamp.

Noise (all Gaussian, seeded: numpy PCG64 from (seed, output), drawn per published sample in
a fixed order, so the same schedule gives the same noise in the node, `vehicle-sim run` and
a replay; the settings and the seed go into the bag's metadata, `vehicle_sim.sensors`):
- IMU, per axis, in data-sheet units (Kalibr / IEEE 952 conventions), for a sample interval
  dt (the imu publish period):
  gyro:  w_meas = w + b_g + N_g / sqrt(dt) n,   b_g += K_g sqrt(dt) n'
  accel: f_meas = f + b_a + N_a / sqrt(dt) n,   b_a += K_a sqrt(dt) n'
  N = noise density (rad/s/sqrt(Hz), m/s^2/sqrt(Hz); angle / velocity random walk), K = bias
  random walk (rad/s^2/sqrt(Hz), m/s^3/sqrt(Hz)); the bias starts at 0 and is updated before
  each sample. The white part is the average of the sensor's white noise over its sample
  interval, so its one-sided PSD is 2 N^2 ... i.e. sigma^2 = N^2 / dt at any rate, and the Allan
  deviation at tau = dt is N / sqrt(dt). A bias instability (flicker floor) is not modelled.
  The IMU orientation stays exact.
- odometry (white, per axis, as Gazebo's p3d plugin): position (m), orientation (rad, a small
  rotation in base_link axes), linear velocity (m/s), angular velocity (rad/s), standard
  deviations.
- delay per output (odom, imu, wheel_states, tire_states), s, rounded to whole model steps:
  a message published at t carries the measurement of t - delay, stamped with that time
  (before the first delay has passed: the initial measurement, stamped 0).
Covariances in the messages follow the settings (``covariances()``): odom pose/twist
diagonals = the squared standard deviations, imu angular velocity / linear acceleration =
N^2 / dt; where a noise is 0 the node's small exact-state variance stays.
"""
from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import asdict, field, fields, make_dataclass

import numpy as np

from vehicle_sim.model.outputs import ModelOutputs

NS = 1_000_000_000
OUTPUT_KEYS = ('odom', 'imu', 'wheel_states', 'tire_states')
# the output arrays each message is made from (msg_adapters.outputs.OutputMessages.values_*)
KEY_FIELDS = {
    'odom': ('position', 'orientation', 'velocity', 'angular_velocity'),
    'imu': ('orientation', 'imu_angular_velocity', 'imu_specific_force'),
    'wheel_states': ('wheel_spin_angle', 'wheel_spin_rate', 'steer_angle', 'suspension_travel',
                     'wheel_drive_torque', 'wheel_brake_torque'),
    'tire_states': ('tire_normal_load', 'tire_slip_ratio', 'tire_slip_angle', 'tire_fx', 'tire_fy',
                    'tire_mz'),
}
_NORMALS = {'odom': 12, 'imu': 12, 'wheel_states': 0, 'tire_states': 0}   # draws per sample


# name -> (default, description, range): node parameters (vehicle_sim/node/params.py)
PARAMETERS = {
    'sensor_seed': (0, 'seed of the sensor noise (recorded in the bag: a replay draws the same noise)',
                    (0, 2 ** 31 - 1)),
    'imu_gyro_noise_density': (0.0, 'gyro white noise density (angle random walk), rad/s/sqrt(Hz); '
                               '0 = none', (0.0, 1.0)),
    'imu_gyro_random_walk': (0.0, 'gyro bias random walk, rad/s^2/sqrt(Hz); 0 = none', (0.0, 1.0)),
    'imu_accel_noise_density': (0.0, 'accelerometer white noise density (velocity random walk), '
                                'm/s^2/sqrt(Hz); 0 = none', (0.0, 10.0)),
    'imu_accel_random_walk': (0.0, 'accelerometer bias random walk, m/s^3/sqrt(Hz); 0 = none',
                              (0.0, 10.0)),
    'odom_position_noise': (0.0, 'odom position noise, standard deviation per axis, m', (0.0, 100.0)),
    'odom_orientation_noise': (0.0, 'odom orientation noise, standard deviation per axis, rad',
                               (0.0, 1.0)),
    'odom_linear_velocity_noise': (0.0, 'odom linear velocity noise, standard deviation, m/s',
                                   (0.0, 10.0)),
    'odom_angular_velocity_noise': (0.0, 'odom angular velocity noise, standard deviation, rad/s',
                                    (0.0, 10.0)),
    'odom_delay': (0.0, 'odom delay, s (whole steps; stamped with the measurement time)', (0.0, 1.0)),
    'imu_delay': (0.0, 'imu delay, s', (0.0, 1.0)),
    'wheel_states_delay': (0.0, 'wheel_states delay, s', (0.0, 1.0)),
    'tire_states_delay': (0.0, 'tire_states delay, s', (0.0, 1.0)),
}


class _Settings:
    """The sensor model's settings (SensorSettings: one field per node parameter of the same
    name, PARAMETERS; units in its description). All zero: the exact outputs."""

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            lo, hi = PARAMETERS[f.name][2]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= v <= hi):
                raise ValueError(f'{f.name} must be a number in [{lo:g}, {hi:g}], got {v!r}')

    @property
    def enabled(self):
        return any(getattr(self, f.name) for f in fields(self) if f.name != 'sensor_seed')

    def to_json(self):
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text):
        data = json.loads(text) if isinstance(text, str) else dict(text)
        return cls(**data)

    @classmethod
    def from_mapping(cls, values):
        """From node parameters or KEY=VALUE options (unknown names refused; ints for the seed)."""
        unknown = sorted(set(values) - set(PARAMETERS))
        if unknown:
            raise ValueError(f'unknown sensor setting {unknown[0]!r}; known: {", ".join(PARAMETERS)}')
        return cls(**{k: (int(v) if k == 'sensor_seed' else float(v)) for k, v in values.items()})


SensorSettings = make_dataclass(
    'SensorSettings', [(name, type(default), field(default=default))
                       for name, (default, _, _) in PARAMETERS.items()], bases=(_Settings,), frozen=True)
SensorSettings.__module__ = __name__          # picklable (replay jobs go to worker processes)


def from_parameters(params, step, divisors):
    """The SensorModel of the node's parameters (PARAMETERS) and publish divisors
    ({key: steps}), or None when every setting is off."""
    settings = SensorSettings.from_mapping({name: params[name] for name in PARAMETERS})
    if not settings.enabled:
        return None
    return SensorModel(settings, step, {k: (div, 0) for k, div in divisors.items()
                                        if k in OUTPUT_KEYS and div})


def parse_options(items):
    """SensorSettings from ['NAME=VALUE', ...] (`vehicle-sim run/replay --sensor`), or None."""
    if not items:
        return None
    values = {}
    for item in items:
        name, sep, value = str(item).partition('=')
        if not sep:
            raise ValueError(f'--sensor {item!r}: expected NAME=VALUE')
        values[name.strip()] = value.strip()
    try:
        return SensorSettings.from_mapping(values)
    except (TypeError, ValueError) as err:
        raise ValueError(f'--sensor: {err}') from None


class SensorModel:
    """Noise and delays of the outputs of one run. periods: {key: (period steps, phase)} of
    the outputs' publish schedule (publish at step counts k with (k - phase) % period == 0)."""

    def __init__(self, settings, step, periods):
        self.settings = s = settings
        self.step = float(step)
        self.step_ns = int(round(self.step * NS))
        self._plan = {}
        for index, key in enumerate(OUTPUT_KEYS):
            noisy = any(getattr(s, f.name) for f in fields(s) if f.name.startswith(key + '_'))
            if key not in periods or not noisy:       # '<key>_*': that output's noise or delay
                continue
            period, phase = (int(v) for v in periods[key])
            delay = int(round(getattr(s, f'{key}_delay') / self.step))
            rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(s.sensor_seed), index])))
            self._plan[key] = _Channel(key, period, phase, delay, period * self.step, rng)
        self._delayed = tuple(c for c in self._plan.values() if c.delay)
        self.imu_bias = np.zeros(6)          # gyro (3), accel (3), in imu axes
        self._normals = {key: np.zeros(_NORMALS[key]) for key in OUTPUT_KEYS}

    @property
    def keys(self):
        """The outputs this model measures (their publish schedule must stay as given)."""
        return tuple(self._plan)

    @property
    def delayed_keys(self):
        return tuple(c.key for c in self._delayed)

    def covariances(self, exact=1e-9):
        """{name: diagonal} for msg_adapters.outputs.OutputMessages(covariances=...): pose (6),
        twist (6), imu_angular_velocity (3), imu_linear_acceleration (3), where noisy; a
        noiseless element of a noisy group keeps the exact-state variance `exact`."""
        s, cov = self.settings, {}

        def group(name, *parts):
            if any(sd for sd, _ in parts):
                cov[name] = [sd ** 2 if sd else exact for sd, n in parts for _ in range(n)]
        group('pose', (s.odom_position_noise, 3), (s.odom_orientation_noise, 3))
        group('twist', (s.odom_linear_velocity_noise, 3), (s.odom_angular_velocity_noise, 3))
        imu = self._plan.get('imu')
        if imu is not None:
            group('imu_angular_velocity', (s.imu_gyro_noise_density / math.sqrt(imu.dt), 3))
            group('imu_linear_acceleration', (s.imu_accel_noise_density / math.sqrt(imu.dt), 3))
        return cov

    # -- the hook: after every step, and when a message is due ------------------------------
    def capture(self, out, k):
        """After the step that reached step count k (k = 0: the initial state): measure what
        the delayed outputs publish `delay` steps later."""
        for ch in self._delayed:
            if k == 0 or (k + ch.delay - ch.phase) % ch.period == 0:
                snap = _Snapshot(out, KEY_FIELDS[ch.key])
                self._measure(ch, snap)
                if k == 0:
                    ch.initial = snap
                if (k + ch.delay - ch.phase) % ch.period == 0:
                    ch.line.append((k, snap))

    def output(self, key, out, k, t_ns):
        """(arrays to encode, stamp ns) for output `key` published at step count k, time t_ns."""
        ch = self._plan.get(key)
        if ch is None:
            return out, t_ns
        if not ch.delay:
            snap = ch.scratch
            snap.copy_from(out)
            self._measure(ch, snap)
            return snap, t_ns
        want = k - ch.delay
        if want < 0 or ch.initial is None:      # before the first delay has passed
            return ch.initial or out, t_ns - k * self.step_ns
        line = ch.line
        while line and line[0][0] < want:
            line.popleft()
        if line and line[0][0] == want:
            ch.held = line.popleft()[1]
        return ch.held or ch.initial, t_ns - ch.delay * self.step_ns

    # -- the noise -------------------------------------------------------------------------
    def _measure(self, ch, dst):
        n = self._normals[ch.key]
        if not n.size:
            return
        n[:] = ch.rng.standard_normal(n.size)
        s, dt = self.settings, ch.dt
        if ch.key == 'imu':
            b = self.imu_bias
            b[:3] += s.imu_gyro_random_walk * math.sqrt(dt) * n[6:9]
            b[3:] += s.imu_accel_random_walk * math.sqrt(dt) * n[9:12]
            dst.imu_angular_velocity += b[:3] + (s.imu_gyro_noise_density / math.sqrt(dt)) * n[0:3]
            dst.imu_specific_force += b[3:] + (s.imu_accel_noise_density / math.sqrt(dt)) * n[3:6]
        else:                                   # odom
            dst.position += s.odom_position_noise * n[0:3]
            if s.odom_orientation_noise:
                _rotate(dst.orientation, s.odom_orientation_noise * n[3:6])
            dst.velocity += s.odom_linear_velocity_noise * n[6:9]
            dst.angular_velocity += s.odom_angular_velocity_noise * n[9:12]


class _Snapshot:
    """Copies of the output arrays one message is made from (attributes as ModelOutputs')."""

    def __init__(self, out, names):
        self._names = names
        for name in names:
            setattr(self, name, np.array(getattr(out, name), dtype=np.float64))

    def copy_from(self, out):
        for name in self._names:
            getattr(self, name)[...] = getattr(out, name)


class _Channel:
    """One output's schedule, noise stream and (delayed outputs) line of measured samples."""

    def __init__(self, key, period, phase, delay, dt, rng):
        self.key, self.period, self.phase, self.delay, self.dt, self.rng = key, period, phase, delay, dt, rng
        self.scratch = _Snapshot(ModelOutputs(), KEY_FIELDS[key])
        self.line = deque()                    # (step count measured, _Snapshot)
        self.initial = self.held = None


def _rotate(q, v):
    """q (x y z w, body -> world) <- q * exp(v / 2): a small rotation v (rad) in body axes."""
    angle = float(np.sqrt(v @ v))
    if angle == 0.0:
        return
    ax = v / angle
    s, c = math.sin(0.5 * angle), math.cos(0.5 * angle)
    bx, by, bz, bw = ax[0] * s, ax[1] * s, ax[2] * s, c
    x, y, z, w = q
    q[0] = w * bx + x * bw + y * bz - z * by
    q[1] = w * by - x * bz + y * bw + z * bx
    q[2] = w * bz + x * by - y * bx + z * bw
    q[3] = w * bw - x * bx - y * by - z * bz
