"""ROS 2 smoke test: a node in its own context publishes a Float64 and receives it back.

Proves that rclpy, the RMW and std_msgs work here (PyPI wheels or a Jazzy install) and that
the run is confined to localhost discovery (tools/hermetic / conftest safety net).
"""
import json
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


CONFINED_ENV = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS', 'ROS_DOMAIN_ID')


@pytest.mark.parametrize('hostile', [
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': '10.0.0.1', 'ROS_DOMAIN_ID': '0'},
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': '10.0.0.1'},
], ids=['subnet', 'localhost_with_peers'])
def test_discovery_is_localhost_only(hostile):
    """Importing conftest (as pytest does, before any rclpy import) confines a LAN-facing
    environment to localhost discovery without static peers. In a fresh interpreter, so the
    environment this test process already got cannot hide a broken safety net."""
    env = {k: v for k, v in os.environ.items() if k not in CONFINED_ENV}
    env.update(hostile)
    code = ('import json, os, sys; sys.path.insert(0, sys.argv[1]); import conftest; '
            f'print(json.dumps({{k: os.environ.get(k) for k in {CONFINED_ENV!r}}}))')
    done = subprocess.run([sys.executable, '-c', code, str(HERE)], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    confined = json.loads(done.stdout.strip().splitlines()[-1])
    assert confined['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert not confined['ROS_STATIC_PEERS']
    assert 1 <= int(confined['ROS_DOMAIN_ID']) <= 101


@pytest.mark.ros
def test_float64_roundtrip(ros_context):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    topic = f'smoke_{uuid.uuid4().hex[:8]}'
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    node = Node('vehicle_sim_smoke', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received = []
    try:
        node.create_subscription(Float64, topic, lambda msg: received.append(msg.data), qos)
        publisher = node.create_publisher(Float64, topic, qos)
        deadline = time.monotonic() + 10.0
        # Publish until discovery has matched publisher and subscription and a sample arrived.
        while not received and time.monotonic() < deadline:
            publisher.publish(Float64(data=3.25))
            executor.spin_once(timeout_sec=0.05)
        assert received, 'no Float64 received within 10 s on loopback'
        assert received[0] == 3.25
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_node()
