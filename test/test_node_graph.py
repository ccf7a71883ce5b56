"""The node in a ROS graph (issue 14), with the real generated tf2_msgs types (make setup
builds them from interfaces/; no mocks): /tf and /tf_static, robot_description, /clock, the
time origin and /initialpose, recorded and replayed. Against the kinematic stand-in."""
import math
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')
pytest.importorskip('tf2_msgs.msg', reason='tf2_msgs not built (make setup builds interfaces/)')

from fake_model import node_factory as fake_factory  # noqa: E402
from test_node_harness import Harness, assert_replays_byte_for_byte, wait_for  # noqa: E402


def _stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _subscribe(h, msg_type, topic, qos):
    got = []
    h.client.create_subscription(msg_type, topic, got.append, qos)
    return got


def _latched():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def graph(request):
    h = Harness(getattr(request, 'param', {}), model_factory=fake_factory)
    try:
        assert h.connected()
        yield h
    finally:
        h.close()


def test_tf_carries_the_odom_pose_with_the_odom_stamp_and_clock_agrees(graph):
    """/tf odom -> base_link at the odom rate: for every odom stamp there is a /tf message with
    the same stamp and the same pose; /clock (on by default) ticks on the same grid."""
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from tf2_msgs.msg import TFMessage
    tfs = _subscribe(graph, TFMessage, '/tf', 100)
    odoms = _subscribe(graph, Odometry, 'odom', 100)
    clocks = _subscribe(graph, Clock, '/clock', 100)
    graph.drive(0.5, steering=1.0, throttle=0.5)
    assert wait_for(lambda: len(tfs) > 20 and len(odoms) > 20 and len(clocks) > 50)
    tf_by_stamp = {}
    for m in list(tfs):
        (t,) = m.transforms
        assert (t.header.frame_id, t.child_frame_id) == ('odom', 'base_link')
        tf_by_stamp[_stamp_ns(t.header.stamp)] = t.transform
    matched = 0
    for o in list(odoms):
        tr = tf_by_stamp.get(_stamp_ns(o.header.stamp))
        if tr is None:
            continue
        matched += 1
        p, q = o.pose.pose.position, o.pose.pose.orientation
        assert (tr.translation.x, tr.translation.y, tr.translation.z) == (p.x, p.y, p.z)
        assert (tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w) == (q.x, q.y, q.z, q.w)
    assert matched > 15
    clock_ns = {_stamp_ns(c.clock) for c in list(clocks)}
    step_ns = graph.node.step_ns
    assert all(t % step_ns == 0 for t in clock_ns)          # /clock on the step grid
    assert set(tf_by_stamp) & clock_ns                        # and shares its instants with /tf


def test_static_frames_and_robot_description_are_latched_for_late_subscribers(graph):
    """A subscriber that appears after start-up still gets /tf_static (base_link -> imu_link,
    rear_axle) and the URDF, whose movable joints are exactly the wheel_states names."""
    import xml.etree.ElementTree as ET
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage
    from msg_adapters.names import WHEEL_STATE_NAMES
    time.sleep(0.2)
    static = _subscribe(graph, TFMessage, '/tf_static', _latched())
    desc = _subscribe(graph, String, 'robot_description', _latched())
    assert wait_for(lambda: static and desc)
    children = {t.child_frame_id: t for t in static[0].transforms}
    assert set(children) == {'imu_link', 'rear_axle'}
    assert all(t.header.frame_id == 'base_link' for t in children.values())
    joints = [j.get('name') for j in ET.fromstring(desc[0].data).iter('joint')
              if j.get('type') != 'fixed']
    assert sorted(joints) == sorted(WHEEL_STATE_NAMES)
    ws = graph.last['wheel_states']
    assert list(ws.name) == list(WHEEL_STATE_NAMES)


@pytest.mark.parametrize('graph', [{'time_origin': 'wall'}], indirect=True)
def test_time_origin_wall_gives_stamps_near_wall_time(graph):
    """time_origin: wall: the first stamps are within 1 s of the wall clock at start-up (the
    node started less than a second before its first odometry arrived here)."""
    stamp = _stamp_ns(graph.last['odom'].header.stamp)
    assert abs(stamp - time.time_ns()) < 1_000_000_000 + graph.node.stepper.elapsed() * 1e9
    assert graph.node.time_origin_ns > 0 and (stamp - graph.node.time_origin_ns) % graph.node.step_ns == 0


def _send_initial_pose(h, x, y, yaw):
    from geometry_msgs.msg import PoseWithCovarianceStamped
    pub = h.client.create_publisher(PoseWithCovarianceStamped, '/initialpose', 10)
    assert wait_for(lambda: pub.get_subscription_count() > 0)
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = 'odom'
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    pub.publish(msg)


@pytest.mark.parametrize('graph', [{'initial_speed': 6.0}], indirect=True)
def test_initialpose_places_the_car_at_rest_there(graph):
    graph.drive(0.3, throttle=0.2)
    _send_initial_pose(graph, 50.0, -20.0, 1.0)
    assert wait_for(lambda: abs(graph.last['odom'].pose.pose.position.x - 50.0) < 0.01)
    o = graph.last['odom']
    assert o.pose.pose.position.y == pytest.approx(-20.0, abs=0.01)
    assert 2 * math.atan2(o.pose.pose.orientation.z, o.pose.pose.orientation.w) == pytest.approx(1.0, abs=1e-6)
    assert graph.node.model.initial_pose == (0.0, 0.0, 0.0)      # ~/reset still returns home


def test_a_recorded_initialpose_and_the_graph_topics_replay_step_for_step(tmp_path):
    """/initialpose and /tf, /tf_static, robot_description go into the bag; the replay places
    the car where the node did and reproduces every output byte for byte."""
    from rosbags.highlevel import AnyReader
    bag = tmp_path / 'rec'
    h = Harness({'record': str(bag), 'initial_speed': 8.0, 'initial_pose_keeps_speed': True},
                model_factory=fake_factory)
    try:
        assert h.connected()
        h.drive(0.4, steering=0.4, throttle=0.5)
        _send_initial_pose(h, 10.0, 5.0, -0.5)
        assert wait_for(lambda: abs(h.last['odom'].pose.pose.position.y - 5.0) < 0.5)
        h.drive(0.4, steering=-0.3, throttle=0.3)
    finally:
        h.close()
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        events = [reader.deserialize(raw, c.msgtype).data for c, t, raw in reader.messages()
                  if c.topic == '/vehicle/vehicle_sim/events']
    assert counts['/tf_static'] == 1 and counts['/vehicle/robot_description'] == 1
    assert counts['/tf'] == counts['/vehicle/odom'] and counts['/initialpose'] == 1
    assert len(events) == 1 and events[0].startswith('initialpose 10.0 5.0 ')
    assert float(events[0].split()[-1]) > 5.0                   # kept its speed
    assert_replays_byte_for_byte(bag, tmp_path / 'out')
