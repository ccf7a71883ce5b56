"""Sensor realism (issue 15, opt-in; vehicle_sim/sensors.py): the noise statistics match the
configured data-sheet densities, delays shift content and stamps by whole steps, the seed
makes the noise reproducible (a replay of a bag recorded with noise and actuators on is
byte-identical), covariances follow, and with every setting off nothing changes.

Statistics: 60 s of simulated time at the default 100 Hz imu/odom rate = 6000 samples per
axis, 3 axes. A standard deviation estimated from n Gaussian samples has a relative standard
error of 1/sqrt(2 n): 0.53 % for n = 18000, so the 10 % tolerance is ~19 standard errors (a
wrong density by 10 % or more cannot pass, a right one fails with probability ~0). The
Allan deviation at tau = 0.1 s (clusters of 10 samples, 600 per axis, non-overlapping)
has a relative standard error 1/sqrt(2 (K - 1)) = 2.9 % per axis, 1.7 % over 3 axes: the
10 % tolerance is ~6 standard errors."""
import json
import math

import numpy as np
import pytest

from vehicle_sim.model.outputs import ModelOutputs
from vehicle_sim.sensors import SensorModel, SensorSettings, from_parameters, parse_options, PARAMETERS

H = 0.002
PERIOD = 5                    # steps: 100 Hz
DT = PERIOD * H
N_SAMPLES = 6000              # 60 s at 100 Hz
TOL = 0.10


def samples(settings, key, n=N_SAMPLES, truth=None):
    """n published samples of output `key` (each field stacked) for constant true outputs."""
    model = SensorModel(settings, H, {'odom': (PERIOD, 0), 'imu': (PERIOD, 0)})
    out = truth or ModelOutputs()
    model.capture(out, 0)
    got, stamps = [], []
    for k in range(1, n * PERIOD + 1):
        model.capture(out, k)
        if k % PERIOD == 0:
            arrays, stamp = model.output(key, out, k, k * 2_000_000)
            got.append({name: np.array(getattr(arrays, name)) for name in
                        ('imu_angular_velocity', 'imu_specific_force', 'velocity', 'angular_velocity',
                         'position', 'orientation') if hasattr(arrays, name)})
            stamps.append(stamp)
    return {name: np.array([g[name] for g in got]) for name in got[0]}, np.array(stamps)


def allan_deviation(x, m):
    """Non-overlapping Allan deviation of rate samples x (n, axes) at clusters of m samples."""
    k = len(x) // m
    means = x[:k * m].reshape(k, m, -1).mean(axis=1)
    return np.sqrt(0.5 * np.mean(np.diff(means, axis=0) ** 2))


def test_gyro_and_accelerometer_white_noise_match_their_densities_by_allan_deviation():
    n_g, n_a = 2.4e-4, 1.9e-3               # BMI088-like: 0.014 deg/s/sqrt(Hz), 190 ug/sqrt(Hz)
    s = SensorSettings(imu_gyro_noise_density=n_g, imu_accel_noise_density=n_a, sensor_seed=1)
    data, _ = samples(s, 'imu')
    truth = ModelOutputs()
    for field, density in (('imu_angular_velocity', n_g), ('imu_specific_force', n_a)):
        x = data[field] - getattr(truth, field)
        assert np.std(x) * math.sqrt(DT) == pytest.approx(density, rel=TOL), field   # sigma = N / sqrt(dt)
        tau = 10 * DT                                        # white noise: ADEV(tau) = N / sqrt(tau)
        assert allan_deviation(x, 10) * math.sqrt(tau) == pytest.approx(density, rel=TOL), field


def test_bias_random_walk_increments_match_the_configured_random_walk():
    """A pure bias random walk K: the increments between samples have variance K^2 dt (the
    rate random walk's PSD K^2 / (2 pi f)^2 in the rate, flat in its derivative)."""
    k_g, k_a = 3e-5, 4e-4
    s = SensorSettings(imu_gyro_random_walk=k_g, imu_accel_random_walk=k_a, sensor_seed=2)
    data, _ = samples(s, 'imu')
    for field, walk in (('imu_angular_velocity', k_g), ('imu_specific_force', k_a)):
        steps = np.diff(data[field], axis=0)
        assert np.std(steps) / math.sqrt(DT) == pytest.approx(walk, rel=TOL), field


def test_odometry_noise_matches_its_standard_deviations_including_the_orientation():
    s = SensorSettings(odom_position_noise=0.05, odom_orientation_noise=0.01,
                       odom_linear_velocity_noise=0.02, odom_angular_velocity_noise=0.003, sensor_seed=3)
    data, _ = samples(s, 'odom')
    assert np.std(data['position']) == pytest.approx(0.05, rel=TOL)
    assert np.std(data['velocity']) == pytest.approx(0.02, rel=TOL)
    assert np.std(data['angular_velocity']) == pytest.approx(0.003, rel=TOL)
    q = data['orientation']                                  # x y z w of a small rotation of identity
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    rotvec = 2.0 * q[:, :3] * (np.arcsin(np.linalg.norm(q[:, :3], axis=1)) /
                               np.linalg.norm(q[:, :3], axis=1))[:, None]
    assert np.std(rotvec) == pytest.approx(0.01, rel=TOL)


def test_the_same_seed_gives_the_same_noise_and_another_seed_other_noise():
    base = dict(imu_gyro_noise_density=1e-3, odom_linear_velocity_noise=0.1)
    a = samples(SensorSettings(sensor_seed=7, **base), 'imu', n=50)[0]['imu_angular_velocity']
    b = samples(SensorSettings(sensor_seed=7, **base), 'imu', n=50)[0]['imu_angular_velocity']
    c = samples(SensorSettings(sensor_seed=8, **base), 'imu', n=50)[0]['imu_angular_velocity']
    assert np.array_equal(a, b) and not np.any(a == c)


def test_a_delay_publishes_the_measurement_of_that_many_steps_before_stamped_with_its_time():
    s = SensorSettings(odom_delay=0.013)                     # 6.5 steps -> 6 (whole steps)
    model = SensorModel(s, H, {'odom': (PERIOD, 0)})
    out = ModelOutputs()
    model.capture(out, 0)
    for k in range(1, 41):
        out.position[0] = k                                  # the step count as a signal
        model.capture(out, k)
        if k % PERIOD == 0:
            arrays, stamp = model.output('odom', out, k, k * 2_000_000)
            if k < 6:                                        # before the delay: the first measurement
                assert (arrays.position[0], stamp) == (0.0, 0)
            else:
                assert (arrays.position[0], stamp) == (k - 6, (k - 6) * 2_000_000)


def test_covariances_follow_the_noise_settings_and_stay_exact_elsewhere():
    s = SensorSettings(imu_gyro_noise_density=2e-4, odom_linear_velocity_noise=0.02)
    cov = SensorModel(s, H, {'odom': (PERIOD, 0), 'imu': (PERIOD, 0)}).covariances(exact=1e-9)
    assert cov == {'twist': [0.02 ** 2] * 3 + [1e-9] * 3,
                   'imu_angular_velocity': [pytest.approx(2e-4 ** 2 / DT, rel=1e-12)] * 3}
    from msg_adapters.outputs import OutputMessages
    msgs = OutputMessages(covariances=cov)
    assert np.diag(np.reshape(msgs.imu.angular_velocity_covariance, (3, 3))) == pytest.approx([4e-6] * 3)
    assert np.reshape(msgs.imu.linear_acceleration_covariance, (3, 3))[0, 0] == 1e-9
    assert np.reshape(msgs.odom.twist.covariance, (6, 6))[0, 0] == pytest.approx(4e-4)


def test_with_every_setting_off_there_is_no_sensor_model():
    params = {name: default for name, (default, _, _) in PARAMETERS.items()}
    assert from_parameters(params, H, {'odom': 5, 'imu': 5}) is None
    assert not SensorSettings().enabled and parse_options([]) is None


@pytest.mark.parametrize('item, message', [('imu_gyro_noise_density', 'NAME=VALUE'),
                                           ('gyro=1', 'unknown sensor setting'),
                                           ('odom_delay=-1', 'must be a number in')])
def test_bad_sensor_options_are_refused_with_the_reason(item, message):
    with pytest.raises(ValueError, match=message):
        parse_options([item])


def test_a_bag_run_with_noise_and_actuators_replays_byte_for_byte_and_another_seed_does_not(tmp_path):
    """`vehicle-sim run` (real model, actuators on via the vehicle file) with noise and delays
    records the settings and seed; `vehicle-sim replay` draws the same noise: every output
    payload identical. With --sensor overriding the seed the imu and odom payloads differ."""
    import yaml
    from vehicle_sim.cli import main as cli_main
    from vehicle_sim.paths import vehicle_config_path
    raw = yaml.safe_load(vehicle_config_path('sedan_macpherson').read_text())
    raw['actuators'] = {'steering': {'dead_time': 0.03, 'time_constant': 0.1, 'rate_limit': 8.0},
                        'throttle': {'dead_time': 0.05, 'time_constant': 0.2}}
    vehicle = tmp_path / 'actuated.yaml'
    vehicle.write_text(yaml.safe_dump(raw))
    noise = ['imu_gyro_noise_density=2e-4', 'imu_accel_random_walk=1e-3', 'odom_linear_velocity_noise=0.02',
             'odom_delay=0.013', 'imu_delay=0.004', 'sensor_seed=5']
    bag = tmp_path / 'bag'
    assert cli_main(['run', 'step-steer', '--steering-wheel-angle', '1.0', '--vehicle', str(vehicle),
                     '--out', str(bag), '--decimate', '5'] + [a for n in noise for a in ('--sensor', n)]) == 0
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    custom = meta['rosbag2_bagfile_information']['custom_data']
    assert json.loads(custom['vehicle_sim.sensors'])['sensor_seed'] == 5
    assert cli_main(['replay', str(bag), '--out', str(tmp_path / 'rep'), '--plots', 'none']) == 0
    entry = json.loads((tmp_path / 'rep' / 'report.json').read_text())['bags'][0]
    for topic, (same, compared) in entry['identical_payloads'].items():
        assert compared > 100 and same == compared, topic
    cli_main(['replay', str(bag), '--out', str(tmp_path / 'other'), '--plots', 'none',
              '--sensor', 'sensor_seed=6', *[a for n in noise[:-1] for a in ('--sensor', n)]])
    other = json.loads((tmp_path / 'other' / 'report.json').read_text())['bags'][0]['identical_payloads']
    assert other['/vehicle/imu'][0] == 0 and other['/vehicle/odom'][0] < other['/vehicle/odom'][1] / 2


def test_a_node_parameter_file_with_sensor_settings_gives_the_replay_those_settings():
    from vehicle_sim.replay.node_params import job_settings
    got = job_settings({'imu_gyro_noise_density': 2e-4, 'sensor_seed': 4, 'odom_rate': 50.0})
    assert got['sensors'] == SensorSettings(imu_gyro_noise_density=2e-4, sensor_seed=4)
    assert 'sensors' not in job_settings({'odom_rate': 50.0})
