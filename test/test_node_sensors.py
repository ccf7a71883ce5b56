"""Sensor realism in the node (issue 15): parameters turn noise and delays on, the messages
carry them and their covariances, the bag records the settings and seed, and a replay of
the recording reproduces every output byte for byte. Against the kinematic stand-in."""
import math

import numpy as np
import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')

from fake_model import node_factory as fake_factory  # noqa: E402
from test_node_harness import Harness, assert_replays_byte_for_byte, wait_for  # noqa: E402

GYRO = 2.4e-4          # rad/s/sqrt(Hz)
ODOM_DELAY = 0.02      # s


def _stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_node_sensor_noise_and_delay_are_published_recorded_and_replayed_byte_for_byte(tmp_path):
    bag = tmp_path / 'rec'
    h = Harness({'record': str(bag), 'imu_gyro_noise_density': GYRO, 'odom_delay': ODOM_DELAY,
                 'odom_linear_velocity_noise': 0.05, 'sensor_seed': 11, 'initial_speed': 5.0},
                model_factory=fake_factory)
    try:
        assert h.connected()
        got = []
        h.client.create_subscription(type(h.last['imu']), 'imu', got.append, 10)
        h.drive(0.6, steering=0.3, throttle=0.3)
        assert wait_for(lambda: len(got) > 20)
        imu, odom = h.last['imu'], h.last['odom']
    finally:
        h.close()
    # 100 Hz imu: sigma = N / sqrt(0.01 s); the covariance says so
    cov = np.reshape(imu.angular_velocity_covariance, (3, 3))
    assert cov[0, 0] == pytest.approx(GYRO ** 2 / 0.01, rel=1e-12)
    assert np.reshape(odom.twist.covariance, (6, 6))[0, 0] == pytest.approx(0.05 ** 2)
    rates = np.array([m.angular_velocity.x for m in got])
    assert np.std(rates) > 0.3 * GYRO / math.sqrt(0.01)     # noisy (the stand-in has no roll rate)
    # odom delayed by 20 ms: published (bag log time) 20 ms after its stamp, the measurement time
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        lags = [t - _stamp_ns(reader.deserialize(raw, c.msgtype).header.stamp)
                for c, t, raw in reader.messages() if c.topic == '/vehicle/odom']
    assert len(lags) > 20 and set(lags[3:]) == {int(ODOM_DELAY * 1e9)}
    meta = (bag / 'metadata.yaml').read_text()
    assert 'vehicle_sim.sensors' in meta and '"sensor_seed": 11' in meta.replace("\\", "")
    assert_replays_byte_for_byte(bag, tmp_path / 'out')


def test_node_without_sensor_parameters_has_no_sensor_model(tmp_path):
    h = Harness({'record': str(tmp_path / 'rec')}, model_factory=fake_factory)
    try:
        assert h.node.sensors is None
    finally:
        h.close()
    assert 'vehicle_sim.sensors' not in (tmp_path / 'rec' / 'metadata.yaml').read_text()
