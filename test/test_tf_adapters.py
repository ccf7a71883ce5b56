"""msg_adapters.tf: /tf (odom -> base_link, the odometry pose and stamp) and /tf_static (fixed
frames of the vehicle file, latched), with the real generated tf2_msgs types."""
import time
import uuid

import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable')
tf_adapters = pytest.importorskip('msg_adapters.tf', reason='tf2_msgs missing: run `make setup`',
                                  exc_type=ImportError)

from msg_adapters import outputs as mo  # noqa: E402
from vehicle_sim.recording.topics import GRAPH_TOPICS, qos_profile  # noqa: E402
from vehicle_sim.model import VehicleModel, load_vehicle_config  # noqa: E402
from vehicle_sim.robot_description import fixed_frames  # noqa: E402

pytestmark = pytest.mark.ros
STEP_NS = 2_000_000


@pytest.fixture(scope='module')
def turning_car():
    """The default car 0.4 s into a left turn from 15 m/s: pose off every axis."""
    model = VehicleModel('sedan_macpherson', initial_speed=15.0)
    model.set_inputs(0.8, 0.1, 0.0)
    for _ in range(200):
        model.step()
    return model


def test_tf_is_the_odometry_pose_with_the_odometry_stamp(turning_car):
    out, t_ns = turning_car.outputs, turning_car.step_count * STEP_NS
    odom = mo.OutputMessages().fill_odom(out, t_ns)
    tf = tf_adapters.TransformMessages().fill_tf(out, t_ns)
    (ts,) = tf.transforms
    assert (ts.header.frame_id, ts.child_frame_id) == (odom.header.frame_id, odom.child_frame_id) \
        == ('odom', 'base_link')
    assert ts.header.stamp == odom.header.stamp and (ts.header.stamp.sec, ts.header.stamp.nanosec) == (0, 400_000_000)
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    tr, ro = ts.transform.translation, ts.transform.rotation
    assert (tr.x, tr.y, tr.z, ro.x, ro.y, ro.z, ro.w) == (p.x, p.y, p.z, q.x, q.y, q.z, q.w)   # exact
    assert abs(ro.z) > 0.01 and abs(tr.y) > 0.01          # the car has turned: a real pose


def test_tf_message_is_reused_and_its_frames_are_parameters(turning_car):
    msgs = tf_adapters.TransformMessages(odom_frame='car1/odom', base_frame='car1/base_link')
    first = msgs.fill_tf(turning_car.outputs, 2)
    assert msgs.fill_tf(turning_car.outputs, 4) is first                  # preallocated
    assert first.transforms[0].header.stamp.nanosec == 4
    assert (first.transforms[0].header.frame_id, first.transforms[0].child_frame_id) == \
        ('car1/odom', 'car1/base_link')


def test_tf_cdr_decodes_with_the_jazzy_definition_of_tfmessage(turning_car):
    """The bytes the node publishes and records decode with rosbags' own ROS2_JAZZY copy of
    tf2_msgs/msg/TFMessage (an independent decoder and definition) to the same values."""
    from rosbags.typesys import Stores, get_typestore
    tf = tf_adapters.TransformMessages().fill_tf(turning_car.outputs, 123_456_789_000)
    decoded = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(mo.serialize(tf), 'tf2_msgs/msg/TFMessage')
    (ts,) = decoded.transforms
    assert (ts.header.stamp.sec, ts.header.stamp.nanosec) == (123, 456_789_000)
    assert ts.transform.rotation.w == tf.transforms[0].transform.rotation.w
    assert ts.transform.translation.x == tf.transforms[0].transform.translation.x


def test_tf_static_holds_the_imu_and_the_rear_axle_point_in_base_link():
    """imu_link at the configured IMU point; rear_axle on the ground under the rear-axle
    centre: sedan_macpherson's header says wheelbase 2.70 m and its CG is 0.993 m behind the
    front axle at 0.58 m, so rear_axle = (-(2.70 - 0.993), 0, -0.58) from base_link."""
    cfg = load_vehicle_config('sedan_macpherson')
    cfg['imu']['position'] = [-0.8, 0.05, 0.9]
    msg = tf_adapters.static_tf_message(fixed_frames(cfg), 7)
    by_child = {ts.child_frame_id: ts for ts in msg.transforms}
    assert sorted(by_child) == ['imu_link', 'rear_axle']
    for ts in msg.transforms:
        assert (ts.header.frame_id, ts.header.stamp.nanosec) == ('base_link', 7)
        ro = ts.transform.rotation
        assert (ro.x, ro.y, ro.z, ro.w) == (0.0, 0.0, 0.0, 1.0)           # base_link axes
    imu, rear = by_child['imu_link'].transform.translation, by_child['rear_axle'].transform.translation
    assert (imu.x, imu.y, imu.z) == pytest.approx((-0.8 + 0.993, 0.05, 0.9 - 0.58), abs=1e-12)
    assert (rear.x, rear.y, rear.z) == pytest.approx((-(2.70 - 0.993), 0.0, -0.58), abs=1e-3)


def test_tf_static_reaches_a_subscriber_that_joins_later(ros_context):
    """/tf_static is latched (transient local): a tf listener started after the broadcast
    still gets the fixed frames."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from tf2_msgs.msg import TFMessage

    topic = f'tf_static_{uuid.uuid4().hex[:8]}'
    (spec,) = [t for t in GRAPH_TOPICS if t.key == 'tf_static']
    assert (spec.name, spec.type_name) == ('/tf_static', 'tf2_msgs/msg/TFMessage')
    node = Node('vehicle_sim_tf_static_test', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received = []
    try:
        pub = node.create_publisher(TFMessage, topic, qos_profile(spec.qos))
        pub.publish(tf_adapters.static_tf_message(fixed_frames('sedan_macpherson'), 0))
        node.create_subscription(TFMessage, topic, received.append, qos_profile(spec.qos))
        deadline = time.monotonic() + 10.0
        while not received and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_node()
    assert received, 'the late subscriber got no /tf_static within 10 s'
    assert [t.child_frame_id for t in received[0].transforms] == ['imu_link', 'rear_axle']


@pytest.mark.parametrize('spec', GRAPH_TOPICS, ids=[t.key for t in GRAPH_TOPICS])
def test_graph_topics_are_publishable_and_recordable(spec):
    """Each ROS-graph topic's type is a real rclpy class here and has a bag schema (the
    recorder's ROS2_JAZZY message definitions), so the node can publish and record it."""
    from vehicle_sim.recording.writer import message_definition
    cls = mo.message_class(spec.type_name)
    assert mo.type_name(cls) == spec.type_name
    msgdef, rihs01 = message_definition(spec.type_name)
    assert msgdef and rihs01.startswith('RIHS01_')
