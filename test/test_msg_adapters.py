"""msg_adapters: command validation/conventions and output message layouts (no DDS)."""
import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from msg_adapters.inputs import CommandInputs, JoyMapping
from msg_adapters import outputs as mo
from fake_model import ModelOutputs


def f(v):
    return NS(data=v)


def test_float_commands_applied_and_held():
    ci = CommandInputs()
    assert ci.on_steering(f(0.5), 0.0) and ci.on_throttle(f(0.3), 0.0) and ci.on_brake(f(0.1), 0.0)
    assert ci.applied(0.01, 0.5)[:3] == (0.5, 0.3, 0.1)
    assert ci.applied(0.4, 0.5)[3] is False                       # held within the timeout


@pytest.mark.parametrize('bad,reason', [(math.nan, 'nan'), (math.inf, 'inf'), (-math.inf, 'inf'),
                                        ('0.5', 'wrong_type'), (None, 'wrong_type'), (True, 'wrong_type'),
                                        ([1.0], 'wrong_type')])
def test_bad_values_rejected_and_last_value_held(bad, reason):
    ci = CommandInputs()
    ci.on_throttle(f(0.4), 0.0)
    assert not ci.on_throttle(f(bad), 0.1)
    assert ci.throttle == 0.4 and ci.counts['throttle'][reason] == 1
    assert ci.last_time['throttle'] == 0.0                       # a rejected message is no heartbeat
    assert ci.rejected_total() == 1


def test_message_without_data_is_wrong_type():
    ci = CommandInputs()
    assert not ci.on_brake(object(), 0.0)
    assert ci.counts['brake']['wrong_type'] == 1


def test_out_of_range_clamped_or_rejected():
    ci = CommandInputs(steering_lock=8.0)
    assert ci.on_throttle(f(1.5), 0.0) and ci.throttle == 1.0
    assert ci.on_brake(f(-0.2), 0.0) and ci.brake == 0.0
    assert ci.on_steering(f(1e9), 0.0) and ci.steering == 8.0
    assert ci.counts['throttle']['clamped'] == 1 and ci.rejected_total() == 0
    strict = CommandInputs(out_of_range='reject')
    strict.on_throttle(f(0.2), 0.0)
    assert not strict.on_throttle(f(1.5), 0.0) and strict.throttle == 0.2
    assert strict.counts['throttle']['out_of_range'] == 1


def test_normalized_steering_maps_to_lock():
    ci = CommandInputs(convention='float32_normalized', steering_lock=7.5)
    ci.on_steering(f(0.5), 0.0)
    assert ci.steering == pytest.approx(3.75)
    ci.on_steering(f(-2.0), 0.0)
    assert ci.steering == pytest.approx(-7.5)


def test_timeout_applies_safe_state_and_recovers():
    ci = CommandInputs(safe_brake=0.8)
    assert ci.applied(0.0, 0.5) == (0.0, 0.0, 0.8, True)          # nothing received yet
    ci.on_steering(f(0.2), 1.0)
    ci.on_throttle(f(0.6), 1.0)
    assert ci.applied(1.2, 0.5) == (0.2, 0.6, 0.0, False)
    assert ci.applied(1.6, 0.5) == (0.2, 0.0, 0.8, True)          # steering held, pedals safe
    assert ci.applied(1.6, 0.5, timeout_brake=0.3)[2] == 0.3
    ci.on_throttle(f(0.6), 1.7)
    assert ci.applied(1.8, 0.5)[3] is False
    assert ci.applied(100.0, 0.0)[3] is False                     # timeout 0 disables the watchdog


def test_burst_is_rate_limited_and_counted():
    ci = CommandInputs(max_rate=1000.0)
    accepted = sum(ci.on_steering(f(0.1), 5.0 + k * 1e-6) for k in range(5000))   # 5000 in 5 ms
    assert accepted < 200 and ci.counts['steering']['rate'] == 5000 - accepted
    assert ci.on_steering(f(0.2), 6.0) and ci.steering == 0.2                    # recovers


def test_joy_mapping_and_deadman():
    m = JoyMapping(steering_axis=0, throttle_axis=5, brake_axis=2, deadman_button=4)
    ci = CommandInputs(convention='joy', joy=m, steering_lock=8.0, safe_brake=1.0)
    axes = [0.5, 0, 1.0, 0, 0, 0.0, 0]          # steer half left, brake released, throttle half
    assert ci.on_joy(NS(axes=axes, buttons=[0, 0, 0, 0, 1]), 0.0)
    assert (ci.steering, ci.throttle, ci.brake) == (pytest.approx(4.0), pytest.approx(0.5), 0.0)
    assert ci.on_joy(NS(axes=axes, buttons=[0, 0, 0, 0, 0]), 0.1)    # deadman released
    assert (ci.throttle, ci.brake) == (0.0, 1.0) and ci.counts['joy']['deadman'] == 1
    assert not ci.on_joy(NS(axes=[0.1], buttons=[1] * 5), 0.2)        # too few axes
    assert not ci.on_joy(NS(axes=[math.nan] + axes[1:], buttons=[1] * 5), 0.3)
    assert ci.counts['joy']['wrong_type'] == 1 and ci.counts['joy']['nan'] == 1
    inverted = CommandInputs(convention='joy', joy=JoyMapping(steering_range=(0.0, -1.0)))
    inverted.on_joy(NS(axes=[0.5, 0, 1, 0, 0, 1], buttons=[]), 0.0)
    assert inverted.steering < 0.0


def test_joy_mapping_validation():
    with pytest.raises(ValueError):
        CommandInputs(convention='joy', joy=JoyMapping(throttle_range=(1.0, 1.0)))
    with pytest.raises(ValueError):
        CommandInputs(convention='bogus')


def _outputs():
    out = ModelOutputs()
    out.position[:] = (1.0, 2.0, 0.5)
    out.orientation[:] = (0.0, 0.0, math.sin(0.25), math.cos(0.25))
    out.velocity[:] = (10.0, 0.1, 0.0)
    out.angular_velocity[:] = (0.0, 0.0, 0.2)
    out.imu_specific_force[:] = (0.5, 2.0, 9.81)
    out.imu_angular_velocity[:] = (0.0, 0.0, 0.2)
    out.wheel_spin_angle[:] = (1, 2, 3, 4)
    out.wheel_spin_rate[:] = (30, 31, 32, 33)
    out.wheel_drive_torque[:] = (100, 100, 0, 0)
    out.wheel_brake_torque[:] = (-40, -40, -20, -20)
    out.steer_angle[:] = (0.05, 0.04, 0, 0)
    out.suspension_travel[:] = (0.01, -0.01, 0.0, 0.0)
    out.tire_normal_load[:] = (4000, 3900, 3000, 2900)
    out.tire_fy[:] = (100, 200, 300, 400)
    out.applied_steering_wheel_angle[()] = 0.8
    out.applied_throttle[()] = 0.3
    return out


def test_output_messages_layout_and_stamps():
    om = mo.OutputMessages()
    out = _outputs()
    t_ns = 12_345 * 2_000_000
    odom = om.fill('odom', out, t_ns)
    assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == (24, 690_000_000)
    assert odom.header.frame_id == 'odom' and odom.child_frame_id == 'base_link'
    assert odom.pose.pose.position.y == 2.0 and odom.twist.twist.linear.x == 10.0
    assert odom.twist.twist.angular.z == 0.2
    cov = np.asarray(odom.pose.covariance).reshape(6, 6)
    assert np.all(np.diag(cov) > 0) and np.count_nonzero(cov - np.diag(np.diag(cov))) == 0
    imu = om.fill('imu', out, t_ns)
    assert imu.header.frame_id == 'imu_link' and imu.linear_acceleration.z == 9.81
    assert imu.orientation.z == pytest.approx(math.sin(0.25))
    ws = om.fill('wheel_states', out, t_ns)
    idx = {n: i for i, n in enumerate(ws.name)}
    assert ws.position[idx['rear_right_wheel']] == 4 and ws.velocity[idx['front_left_wheel']] == 30
    assert ws.effort[idx['front_left_wheel']] == 60.0                  # drive + signed brake
    assert ws.position[idx['front_left_steer']] == 0.05
    assert ws.position[idx['front_right_suspension']] == -0.01
    out.suspension_travel[0] = 0.02
    ws = om.fill('wheel_states', out, t_ns + 10_000_000)
    assert ws.velocity[idx['front_left_suspension']] == pytest.approx(1.0)   # 0.01 m in 10 ms
    ts = om.fill('tire_states', out, t_ns)
    vals = dict(zip(ts.name, ts.position))
    assert len(ts.name) == 24 and vals['rear_left_fy'] == 300 and vals['front_right_normal_load'] == 3900
    ai = om.fill('applied_inputs', out, t_ns)
    assert list(ai.data) == [0.8, 0.3, 0.0] and ai.layout.dim[0].label == mo.APPLIED_INPUTS_LABEL
    assert mo.applied_inputs_from_msg(ai) == (0.8, 0.3, 0.0)
    clk = om.fill('clock', out, t_ns)
    assert clk.clock.sec == 24


def test_serialize_round_trip_without_rclpy_init_and_rosbags_reads_it():
    from rosbags.typesys import Stores, get_typestore
    om = mo.OutputMessages()
    out = _outputs()
    raw = mo.serialize(om.fill('tire_states', out, 5))
    back = mo.deserialize(raw, mo.message_class('sensor_msgs/msg/JointState'))
    assert list(back.position) == list(om.tire_states.position)
    ts = get_typestore(Stores.ROS2_JAZZY)
    msg = ts.deserialize_cdr(mo.serialize(om.fill('odom', out, 5)), 'nav_msgs/msg/Odometry')
    assert msg.pose.pose.position.x == 1.0 and msg.header.stamp.nanosec == 5
    assert mo.type_name(om.odom) == 'nav_msgs/msg/Odometry'


def test_rosbags_messages_feed_the_input_adapter():
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    ci = CommandInputs()
    assert ci.handler('cmd_throttle')(ts.types['std_msgs/msg/Float64'](data=0.7), 0.0)
    joy = ts.types['sensor_msgs/msg/Joy']
    hdr = ts.types['std_msgs/msg/Header'](stamp=ts.types['builtin_interfaces/msg/Time'](sec=0, nanosec=0),
                                          frame_id='')
    cj = CommandInputs(convention='joy')
    assert cj.on_joy(joy(header=hdr, axes=np.array([0.5, 0, 1, 0, 0, 1], dtype=np.float32),
                         buttons=np.array([], dtype=np.int32)), 0.0)
    assert ci.throttle == 0.7 and cj.steering == pytest.approx(4.0)


def test_diagnostics_message():
    arr = mo.diagnostics_message(7, [('vehicle_sim: timing', mo.WARN, 'overruns', {'overruns': 3, 'rtf': 0.98765432})])
    st = arr.status[0]
    assert st.level == mo.WARN and {kv.key: kv.value for kv in st.values} == {'overruns': '3', 'rtf': '0.987654'}
