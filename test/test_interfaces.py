"""The interface packages the ROS wheels lack (tf2_msgs, ackermann_msgs, autoware_control_msgs)
are real generated types: built from the vendored upstream .msg files by tools/build_interfaces.py
(`make setup`) in a wheel venv, or installed from apt on a Jazzy install. Not mocks: they are
published and received over rclpy (DDS on loopback) here.
"""
import time
import uuid
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parent.parent
TABLE = yaml.safe_load((REPO / 'interfaces' / 'packages.yaml').read_text())
VENDORED = [(pkg, p) for pkg in TABLE for p in sorted((REPO / 'interfaces' / pkg / 'msg').glob('*.msg'))]

pytestmark = pytest.mark.ros
# .msg primitive -> the IDL name rosidl_generator_py reports
_IDL_PRIMITIVE = {'float64': 'double', 'float32': 'float', 'bool': 'boolean'}


def _message_class(pkg, name):
    import importlib
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except ImportError as exc:
        pytest.fail(f'{pkg}.msg.{name} is not importable ({exc}): in a venv run `make setup` '
                    f'(tools/build_interfaces.py); on Jazzy install ros-jazzy-{pkg.replace("_", "-")}')


@pytest.mark.parametrize('pkg,path', VENDORED, ids=[f'{k}/{p.stem}' for k, p in VENDORED])
def test_generated_class_has_the_fields_of_the_vendored_msg(pkg, path):
    """Each vendored .msg is a generated rclpy class whose fields (names and types, in order)
    are those the .msg declares, as rosidl's own parser reads them."""
    from rosidl_adapter.parser import parse_message_file
    spec = parse_message_file(pkg, str(path))
    cls = _message_class(pkg, path.stem)
    expected = {}
    for f in spec.fields:
        base = (_IDL_PRIMITIVE.get(f.type.type, f.type.type) if f.type.is_primitive_type()
                else f'{f.type.pkg_name}/{f.type.type}')
        expected[f.name] = f'sequence<{base}>' if f.type.is_dynamic_array() else base
    assert list(cls.get_fields_and_field_types().items()) == list(expected.items())   # order = CDR layout
    for const in spec.constants:
        assert getattr(cls, const.name) == const.value


def _roundtrip(context, samples):
    """Publish each (topic suffix, message) on its own topic; return what arrived and the type
    hash each publisher advertises in discovery, by suffix."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    node = Node('vehicle_sim_interfaces_test', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received = {}
    prefix = f'iface_{uuid.uuid4().hex[:8]}'
    try:
        pubs = []
        for key, msg in samples:
            node.create_subscription(type(msg), f'{prefix}/{key}',
                                     lambda m, key=key: received.setdefault(key, m), qos)
            pubs.append((node.create_publisher(type(msg), f'{prefix}/{key}', qos), msg))
        deadline = time.monotonic() + 10.0
        while len(received) < len(samples) and time.monotonic() < deadline:
            for pub, msg in pubs:
                pub.publish(msg)
            executor.spin_once(timeout_sec=0.05)
        hashes = {key: str(node.get_publishers_info_by_topic(f'{prefix}/{key}')[0].topic_type_hash)
                  for key, _ in samples}
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_node()
    return received, hashes


def test_messages_travel_over_rclpy(ros_context):
    """A TFMessage, an AckermannDriveStamped and an autoware Control, published over DDS on
    loopback, arrive equal to what was sent (the Fast DDS type support of the generated
    packages serialises every field)."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import TransformStamped

    TFMessage = _message_class('tf2_msgs', 'TFMessage')
    AckermannDriveStamped = _message_class('ackermann_msgs', 'AckermannDriveStamped')
    Control = _message_class('autoware_control_msgs', 'Control')

    tf = TransformStamped()
    tf.header.stamp = Time(sec=12, nanosec=34)
    tf.header.frame_id, tf.child_frame_id = 'odom', 'base_link'
    tf.transform.translation.x, tf.transform.rotation.z, tf.transform.rotation.w = 1.5, 0.6, 0.8
    ack = AckermannDriveStamped()
    ack.header.frame_id = 'base_link'
    ack.drive.steering_angle, ack.drive.speed, ack.drive.jerk = 0.25, 8.5, -1.0
    ctl = Control()
    ctl.stamp = Time(sec=3)
    ctl.lateral.steering_tire_angle = -0.125
    ctl.longitudinal.velocity, ctl.longitudinal.is_defined_acceleration = 4.0, True
    samples = [('tf', TFMessage(transforms=[tf, tf])), ('ackermann', ack), ('control', ctl)]

    received, hashes = _roundtrip(ros_context, samples)
    assert set(received) == {k for k, _ in samples}, 'not every type arrived within 10 s'
    for key, msg in samples:
        assert received[key] == msg, key

    # The type hash DDS discovery advertises (Jazzy matches endpoints by it) is the RIHS01
    # hash of the definition: for TFMessage, rosbags' own copy of the Jazzy definitions (an
    # independent source and hash implementation) gives the same, so these types match the
    # apt packages'; for the others rosbags hashes the vendored text the same way.
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    store = get_typestore(Stores.ROS2_JAZZY)
    assert hashes['tf'] == store.hash_rihs01('tf2_msgs/msg/TFMessage')
    for pkg, path in VENDORED:
        if pkg != 'tf2_msgs':
            store.register(get_types_from_msg(path.read_text(), f'{pkg}/msg/{path.stem}'))
    assert hashes['ackermann'] == store.hash_rihs01('ackermann_msgs/msg/AckermannDriveStamped')
    assert hashes['control'] == store.hash_rihs01('autoware_control_msgs/msg/Control')


def _share_directory(pkg):
    """share/<pkg> from the ament index (a sourced ROS install), else the venv's prefix."""
    import os
    import sys
    if os.environ.get('AMENT_PREFIX_PATH'):
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(pkg))
    return Path(sys.prefix) / 'share' / pkg


def test_installed_msg_files_are_the_vendored_ones():
    """Where the packages were built from interfaces/ (a wheel venv), the installed .msg
    files are the vendored ones: the cached build is not stale."""
    for pkg, path in VENDORED:
        share = _share_directory(pkg)
        if 'vendored .msg files' not in (share / 'package.xml').read_text():
            continue                  # from apt (a Jazzy install): not ours to compare
        assert (share / 'msg' / path.name).read_text() == path.read_text(), f'{pkg}/{path.name}'
