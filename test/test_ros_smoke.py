"""ROS 2 smoke test: a node in its own context publishes a Float64 and receives it back.

Proves that rclpy, the RMW and std_msgs work here (PyPI wheels or a Jazzy install) and that
the run is confined to localhost discovery (tools/hermetic / conftest safety net).
"""
import os
import time
import uuid

import pytest


def test_discovery_is_localhost_only():
    assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'
    assert 'ROS_STATIC_PEERS' not in os.environ or not os.environ['ROS_STATIC_PEERS']
    domain = int(os.environ['ROS_DOMAIN_ID'])
    assert 1 <= domain <= 101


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
