"""The node with the real model (vehicle 'sedan_macpherson') driven over ROS topics."""
import math

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')

from test_node_harness import Harness  # noqa: E402


@pytest.fixture(scope='module')
def sim():
    h = Harness({'vehicle': 'sedan_macpherson', 'command_timeout': 1.0})
    try:
        assert h.connected(timeout=20.0), 'node and client did not connect'
        yield h
    finally:
        h.close()


def _reset(sim):
    from std_srvs.srv import Trigger
    assert sim.call(Trigger, '/vehicle/vehicle_sim/reset', Trigger.Request()).success


def _speed(sim):
    return sim.last['odom'].twist.twist.linear.x


def test_throttle_accelerates(sim):
    _reset(sim)
    sim.drive(0.3, brake=0.0)
    v0 = _speed(sim)
    sim.drive(2.0, throttle=0.6)
    assert _speed(sim) > v0 + 1.0
    imu = sim.last['imu']
    assert imu.linear_acceleration.x > 0.5 and 7.0 < imu.linear_acceleration.z < 12.0
    assert sim.node.diverged is None


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_steering_sign_gives_yaw_rate_sign(sim, sign):
    _reset(sim)
    sim.drive(1.5, throttle=0.6)
    sim.drive(1.0, steering=sign * 1.5, throttle=0.3)
    r = sim.last['odom'].twist.twist.angular.z
    assert sign * r > 0.02, f'yaw rate {r} for steering sign {sign}'
    ws = sim.last['wheel_states']
    steer = ws.position[ws.name.index('front_left_steer')]
    assert sign * steer > 0.0


def test_brake_stops(sim):
    _reset(sim)
    sim.drive(2.0, throttle=0.8)
    assert _speed(sim) > 1.5
    sim.drive(2.5, brake=1.0)
    assert abs(_speed(sim)) < 0.2
    tires = dict(zip(sim.last['tire_states'].name, sim.last['tire_states'].position))
    assert 1000.0 < tires['front_left_normal_load'] < 8000.0
    assert all(math.isfinite(v) for v in sim.node.model.outputs.position)
