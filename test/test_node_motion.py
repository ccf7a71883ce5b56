"""The node driven by motion commands (issue 15): Twist / TwistStamped on cmd_vel, Ackermann on
cmd/ackermann, Autoware Control on control_cmd, with the generated message types; recorded as
received and replayed through the same controller. Against the kinematic stand-in."""
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')
pytest.importorskip('ackermann_msgs.msg', reason='ackermann_msgs not built (make setup builds interfaces/)')
pytest.importorskip('autoware_control_msgs.msg', reason='autoware_control_msgs not built')

from fake_model import node_factory as fake_factory  # noqa: E402
from test_node_harness import Harness, assert_replays_byte_for_byte, wait_for  # noqa: E402

from msg_adapters.outputs import message_class  # noqa: E402
from vehicle_sim.recording import topics as tp  # noqa: E402


def command(convention, speed, turn):
    """A message of `convention`: target speed m/s, `turn` = yaw rate (twist) or road-wheel
    angle (ackermann, autoware), rad(/s), + = left."""
    spec, = tp.command_topics(convention)
    msg = message_class(spec.type_name)()
    if convention == 'twist':
        msg.linear.x, msg.angular.z = speed, turn
    elif convention == 'twist_stamped':
        msg.twist.linear.x, msg.twist.angular.z = speed, turn
    elif convention == 'ackermann':
        msg.drive.speed, msg.drive.steering_angle = speed, turn
    else:
        msg.longitudinal.velocity, msg.lateral.steering_tire_angle = speed, turn
    return spec, msg


def _drive(h, convention, seconds, speed, turn):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    spec, msg = command(convention, speed, turn)
    pub = h.client.create_publisher(type(msg), spec.name, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    assert wait_for(lambda: pub.get_subscription_count() > 0)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pub.publish(msg)
        time.sleep(0.02)


@pytest.mark.parametrize('convention', tp.MOTION_COMMANDS)
def test_a_motion_command_on_its_topic_drives_the_car_forward_and_left(convention):
    h = Harness({'input_convention': convention}, model_factory=fake_factory)
    try:
        assert h.connected()
        _drive(h, convention, 1.0, 3.0, 0.2 if convention.startswith('twist') else 0.05)
        odom = h.last['odom']
        assert odom.twist.twist.linear.x > 1.0                 # the speed controller drove it
        assert odom.twist.twist.angular.z > 0.0                # + = left
        assert h.node.inputs.accepted[h.node.inputs.command_channels()[0]] > 10
        assert h.node.inputs.rejected_total() == 0
    finally:
        h.close()


def test_a_twist_run_replays_byte_for_byte_from_its_applied_inputs_and_from_its_commands(tmp_path):
    """The node records cmd_vel as received and the applied inputs every step; the replay
    reproduces every output from either, the controller fed with the model's speed and yaw
    rate before each step (command_timeout 0: the replay applies no timeout)."""
    bag = tmp_path / 'rec'
    h = Harness({'input_convention': 'twist', 'record': str(bag), 'command_timeout': 0.0},
                model_factory=fake_factory)
    try:
        assert h.connected()
        _drive(h, 'twist', 0.5, 4.0, 0.0)
        _drive(h, 'twist', 0.5, 2.0, 0.3)
    finally:
        h.close()
    assert_replays_byte_for_byte(bag, tmp_path / 'applied')
    assert_replays_byte_for_byte(bag, tmp_path / 'commands', inputs='commands')


@pytest.mark.parametrize('convention', ['ackermann', 'autoware'])
def test_ackermann_and_autoware_commands_are_recorded_and_replay_through_the_controller(tmp_path, convention):
    """Their types are not in rosbags' Jazzy store: the bag carries the definitions from
    interfaces/, and the replay decodes the recorded commands and reproduces every output."""
    bag = tmp_path / 'rec'
    h = Harness({'input_convention': convention, 'record': str(bag), 'command_timeout': 0.0},
                model_factory=fake_factory)
    try:
        assert h.connected()
        _drive(h, convention, 0.8, 4.0, 0.05)
    finally:
        h.close()
    assert_replays_byte_for_byte(bag, tmp_path / 'commands', inputs='commands')
