"""Motion command conventions (issue 15): twist, twist_stamped, ackermann, autoware through
msg_adapters.inputs / msg_adapters.motion. Messages are duck-typed (SimpleNamespace); the
closed-loop checks run the real VehicleModel offline."""
import math
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pytest

from msg_adapters.inputs import MOTION_CONVENTIONS, CommandInputs
from msg_adapters.motion import VehicleGeometry
from vehicle_sim.recording import topics as tp

STEP = 0.002
GEO = VehicleGeometry(wheelbase=2.7, steering_ratio=16.0, steering_wheel_lock=7.5)


def adapter(convention, **kw):
    return CommandInputs(convention, geometry=GEO, step=STEP, **kw)


def twist(speed, yaw_rate):
    return NS(linear=NS(x=speed, y=0.0, z=0.0), angular=NS(x=0.0, y=0.0, z=yaw_rate))


def message(convention, speed=0.0, yaw_rate=0.0, steer=0.0, steer_rate=0.0, accel=0.0):
    """A command of `convention` with these targets (yaw_rate for twist, steer otherwise)."""
    if convention == 'twist':
        return twist(speed, yaw_rate)
    if convention == 'twist_stamped':
        return NS(header=None, twist=twist(speed, yaw_rate))
    if convention == 'ackermann':
        return NS(header=None, drive=NS(speed=speed, steering_angle=steer,
                                        steering_angle_velocity=steer_rate, acceleration=accel,
                                        jerk=0.0))
    return NS(lateral=NS(steering_tire_angle=steer, steering_tire_rotation_rate=steer_rate,
                         is_defined_steering_tire_rotation_rate=True),
              longitudinal=NS(velocity=speed, acceleration=accel, jerk=0.0,
                              is_defined_acceleration=True, is_defined_jerk=False))


def measured(speed=0.0, yaw_rate=0.0):
    return NS(velocity=np.array([speed, 0.0, 0.0]), angular_velocity=np.array([0.0, 0.0, yaw_rate]))


def send(cmd, msg, now=0.0):
    return cmd.handler(tp.command_topics(cmd.convention)[0].key)(msg, now)


def test_each_motion_convention_has_one_command_topic_with_its_message_type():
    types = {c: tp.command_topics(c) for c in MOTION_CONVENTIONS}
    assert {c: (s[0].name, s[0].type_name) for c, s in types.items()} == {
        'twist': ('cmd_vel', 'geometry_msgs/msg/Twist'),
        'twist_stamped': ('cmd_vel', 'geometry_msgs/msg/TwistStamped'),
        'ackermann': ('cmd/ackermann', 'ackermann_msgs/msg/AckermannDriveStamped'),
        'autoware': ('control_cmd', 'autoware_control_msgs/msg/Control')}


def test_a_motion_convention_without_vehicle_geometry_or_step_is_refused():
    with pytest.raises(ValueError, match='geometry'):
        CommandInputs('twist')
    with pytest.raises(ValueError, match='step'):
        CommandInputs('ackermann', geometry=GEO, step=0.0)


@pytest.mark.parametrize('convention', ['twist', 'twist_stamped'])
def test_twist_positive_yaw_rate_steers_left_by_the_kinematic_inverse_through_the_ratio(convention):
    cmd = adapter(convention)
    assert send(cmd, message(convention, speed=10.0, yaw_rate=0.2))
    sw, *_ = cmd.applied(0.0, 0.0, measured=measured(10.0, 0.2))   # no yaw error: no trim
    assert sw == pytest.approx(math.atan(2.7 * 0.2 / 10.0) * 16.0, rel=1e-12)
    send(cmd, message(convention, speed=10.0, yaw_rate=-0.2))
    assert cmd.applied(0.0, 0.0, measured=measured(10.0, -0.2))[0] < 0.0     # right


def test_twist_below_the_low_speed_guard_uses_the_guard_speed_not_a_division_by_zero():
    cmd = adapter('twist')
    send(cmd, twist(2.0, 0.1))
    sw, *_ = cmd.applied(0.0, 0.0, measured=measured(0.0, 0.0))
    assert sw == pytest.approx(math.atan(2.7 * 0.1 / 1.0) * 16.0, rel=1e-12)   # low_speed 1 m/s


@pytest.mark.parametrize('convention', ['ackermann', 'autoware'])
def test_road_wheel_steer_angle_maps_through_the_ratio_plus_is_left(convention):
    cmd = adapter(convention)
    assert send(cmd, message(convention, speed=5.0, steer=0.1))
    assert cmd.applied(0.0, 0.0, measured=measured(5.0))[0] == pytest.approx(1.6, rel=1e-12)
    send(cmd, message(convention, speed=5.0, steer=-0.1))
    assert cmd.applied(0.0, 0.0, measured=measured(5.0))[0] == pytest.approx(-1.6, rel=1e-12)


@pytest.mark.parametrize('convention', ['ackermann', 'autoware'])
def test_a_steer_angle_beyond_the_lock_is_clamped_and_counted_or_rejected_by_policy(convention):
    cmd = adapter(convention)
    assert send(cmd, message(convention, speed=5.0, steer=1.0))        # lock: 7.5 / 16 rad
    assert cmd.applied(0.0, 0.0, measured=measured(5.0))[0] == pytest.approx(7.5, rel=1e-12)
    assert cmd.counts[cmd.command_channels()[0]]['clamped'] == 1
    strict = adapter(convention, out_of_range='reject')
    assert not send(strict, message(convention, speed=5.0, steer=1.0))
    assert strict.counts[strict.command_channels()[0]]['out_of_range'] == 1 and strict.target is None


def test_a_huge_twist_yaw_rate_is_clamped_to_the_steering_wheel_lock():
    cmd = adapter('twist')
    send(cmd, twist(3.0, 50.0))
    assert cmd.applied(0.0, 0.0, measured=measured(3.0))[0] == 7.5


@pytest.mark.parametrize('convention', MOTION_CONVENTIONS)
@pytest.mark.parametrize('bad,reason', [(math.nan, 'nan'), (math.inf, 'inf'), (-math.inf, 'inf'),
                                        ('fast', 'wrong_type')])
def test_bad_values_are_rejected_counted_and_the_last_valid_target_held(convention, bad, reason):
    cmd = adapter(convention)
    good = message(convention, speed=4.0, yaw_rate=0.1, steer=0.1)
    assert send(cmd, good)
    held = cmd.target
    assert not send(cmd, message(convention, speed=bad, yaw_rate=0.1, steer=0.1), 0.1)
    assert not send(cmd, message(convention, speed=4.0, yaw_rate=bad, steer=bad), 0.2)
    ch = cmd.command_channels()[0]
    assert cmd.counts[ch][reason] == 2 and cmd.target is held and cmd.rejected_total() == 2
    assert cmd.last_time[ch] == 0.0                        # rejections do not refresh the watchdog


@pytest.mark.parametrize('convention', MOTION_CONVENTIONS)
def test_pedals_stay_within_0_1_for_any_target_and_measured_speed(convention):
    cmd = adapter(convention)
    rng = np.random.default_rng(15)
    for speed, v, r in rng.uniform((-30.0, 0.0, -2.0), (60.0, 60.0, 2.0), (300, 3)):
        send(cmd, message(convention, speed=speed, yaw_rate=r, steer=0.2 * r, accel=abs(r)))
        sw, th, br, _ = cmd.applied(0.0, 0.0, measured=measured(v, 0.0))
        assert 0.0 <= th <= 1.0 and 0.0 <= br <= 1.0 and abs(sw) <= 7.5
        assert not (th > 0.0 and br > 0.0)


@pytest.mark.parametrize('convention', MOTION_CONVENTIONS)
def test_a_negative_target_speed_means_stop_brake_while_moving_hold_at_rest(convention):
    cmd = adapter(convention)
    send(cmd, message(convention, speed=-3.0))
    _, th, br, _ = cmd.applied(0.0, 0.0, measured=measured(8.0))
    assert th == 0.0 and br > 0.0                          # no reverse gear: it brakes
    _, th, br, _ = cmd.applied(0.0, 0.0, measured=measured(0.0))
    assert (th, br) == (0.0, cmd.motion.gains.hold_brake)


def test_without_the_measured_outputs_the_controller_does_not_advance():
    """Diagnostics read applied() without `measured`: the integrator must not move."""
    cmd = adapter('twist')
    send(cmd, twist(10.0, 0.0))
    first = cmd.applied(0.0, 0.0, measured=measured(0.0))
    state = cmd.motion.integral
    assert cmd.applied(0.0, 0.0) == first and cmd.motion.integral == state


def test_the_speed_integrator_advances_by_the_given_step_not_the_call_count():
    """Same simulated time, different steps: same integral (e h per call)."""
    fine = CommandInputs('twist', geometry=GEO, step=0.001)
    coarse = CommandInputs('twist', geometry=GEO, step=0.004)
    for cmd, n in ((fine, 400), (coarse, 100)):
        send(cmd, twist(2.0, 0.0))
        for _ in range(n):
            cmd.applied(0.0, 0.0, measured=measured(1.9))   # 0.1 m/s below: not saturated
    assert fine.motion.integral == pytest.approx(0.1 * 0.4, rel=1e-9)
    assert coarse.motion.integral == pytest.approx(fine.motion.integral, rel=1e-9)


def test_the_ackermann_steering_angle_velocity_limits_the_steer_rate():
    cmd = adapter('ackermann')
    send(cmd, message('ackermann', speed=5.0, steer=0.3, steer_rate=0.5))
    for _ in range(50):                                    # 0.1 s at 0.5 rad/s -> 0.05 rad
        sw, *_ = cmd.applied(0.0, 0.0, measured=measured(5.0))
    assert sw == pytest.approx(0.05 * 16.0, rel=1e-9)


def test_the_autoware_rotation_rate_limits_the_steer_rate_when_defined():
    cmd = adapter('autoware')
    send(cmd, message('autoware', speed=5.0, steer=0.3, steer_rate=-0.5))   # magnitude counts
    for _ in range(50):                                    # 0.1 s at 0.5 rad/s -> 0.05 rad
        sw, *_ = cmd.applied(0.0, 0.0, measured=measured(5.0))
    assert sw == pytest.approx(0.05 * 16.0, rel=1e-9)
    msg = message('autoware', speed=5.0, steer=0.2, steer_rate=0.001)
    msg.lateral.is_defined_steering_tire_rotation_rate = False        # not filled in: no limit
    fresh = adapter('autoware')
    send(fresh, msg)
    assert fresh.applied(0.0, 0.0, measured=measured(5.0))[0] == pytest.approx(0.2 * 16.0, rel=1e-12)


def test_the_autoware_acceleration_ramps_the_speed_reference_only_when_defined():
    cmd = adapter('autoware')
    send(cmd, message('autoware', speed=10.0, accel=-2.0))     # magnitude counts
    for _ in range(250):                                   # 0.5 s at 2 m/s^2 from 0 m/s
        _, th, _, _ = cmd.applied(0.0, 0.0, measured=measured(0.0))
    assert cmd.motion.v_ref == pytest.approx(1.0, rel=1e-9)
    msg = message('autoware', speed=10.0, accel=2.0)
    msg.longitudinal.is_defined_acceleration = False
    fresh = adapter('autoware')
    send(fresh, msg)
    fresh.applied(0.0, 0.0, measured=measured(0.0))
    assert fresh.motion.v_ref == 10.0                      # no limit: the target at once


def test_the_ackermann_acceleration_ramps_the_speed_reference():
    cmd = adapter('ackermann')
    send(cmd, message('ackermann', speed=10.0, accel=2.0))
    for _ in range(250):                                   # 0.5 s at 2 m/s^2 from 0 m/s
        cmd.applied(0.0, 0.0, measured=measured(0.0))
    assert cmd.motion.v_ref == pytest.approx(1.0, rel=1e-9)


def test_a_command_timeout_gives_the_safe_state_and_clears_the_integrators():
    cmd = adapter('twist')
    send(cmd, twist(10.0, 0.0), now=0.0)
    for _ in range(10):
        cmd.applied(0.1, 0.5, measured=measured(9.9))       # small error: integrating
    assert cmd.motion.integral > 0.0
    sw, th, br, timed_out = cmd.applied(1.0, 0.5, 0.0, 0.4, measured=measured(9.9))
    assert timed_out and (th, br) == (0.0, 0.4) and cmd.motion.integral == 0.0


def test_reset_forgets_the_target_and_the_controller_state():
    cmd = adapter('ackermann')
    send(cmd, message('ackermann', speed=5.0, steer=0.2))
    cmd.applied(0.0, 0.0, measured=measured(1.0))
    cmd.reset()
    assert cmd.target is None and cmd.motion.delta == 0.0 and cmd.motion.integral == 0.0
    assert cmd.applied(0.0, 0.0, measured=measured(1.0))[:3] == (0.0, 0.0, 0.0)


def test_the_default_car_geometry_comes_from_its_kinematics():
    """Wheelbase from the wheel centres; ratio from pinion radius and the front kinematics:
    docs/CONFIG.md's 16:1 about the kingpin is 16.4:1 in road-wheel heading (sedan file)."""
    from vehicle_sim.vehicle_geometry import vehicle_geometry
    geo = vehicle_geometry('sedan_macpherson')
    assert geo.wheelbase == pytest.approx(2.70, abs=1e-9)
    assert geo.steering_ratio == pytest.approx(16.4, abs=0.05)
    assert geo.steering_wheel_lock == 7.5


# -- closed loop with the real model -------------------------------------------------------------
def _drive(model, cmd, msgs, seconds):
    """Run `seconds` of simulated time; msgs: {time s: message}. Returns (t, v, yaw rate)."""
    n = int(round(seconds / STEP))
    log = np.empty((n, 3))
    times = sorted(msgs)
    for k in range(n):
        t = k * STEP
        while times and times[0] <= t + 1e-12:
            send(cmd, msgs[times.pop(0)], t)
        sw, th, br, _ = cmd.applied(t, 0.0, measured=model.outputs)
        model.set_inputs(sw, th, br)
        model.step()
        log[k] = (model.time, model.outputs.velocity[0], model.outputs.angular_velocity[2])
    return log


@pytest.fixture(scope='module')
def car():
    from vehicle_sim.model import VehicleModel
    return VehicleModel('sedan_macpherson', step=STEP)


def test_the_speed_controller_reaches_and_holds_10_m_s_from_rest_and_twist_tracks_the_yaw_rate(car):
    """Issue 15 checks: within 0.2 m/s of 10 m/s by 4 s and held there (straight, then in a
    steady 0.2 rad/s turn, ay 2 m/s^2, where the kinematic inverse alone is ~16 % low), and
    the steady yaw rate within 10 % of the target (the trim makes it exact)."""
    from vehicle_sim.vehicle_geometry import motion_options
    car.reset()
    cmd = CommandInputs('twist', **motion_options('twist', 'sedan_macpherson', STEP))
    log = _drive(car, cmd, {0.0: twist(10.0, 0.0), 6.0: twist(10.0, 0.2)}, 12.0)
    t, v, r = log.T
    assert np.all(np.abs(v[t >= 4.0] - 10.0) < 0.2), np.abs(v[t >= 4.0] - 10.0).max()
    steady = r[t >= 10.0]
    assert np.all(np.abs(steady - 0.2) < 0.1 * 0.2), steady.min()


@pytest.mark.parametrize('convention', ['ackermann', 'autoware'])
def test_ackermann_and_autoware_commands_reach_their_speed_and_turn_left(car, convention):
    from vehicle_sim.vehicle_geometry import motion_options
    car.reset()
    cmd = CommandInputs(convention, **motion_options(convention, 'sedan_macpherson', STEP))
    log = _drive(car, cmd, {0.0: message(convention, speed=6.0, steer=0.03)}, 5.0)
    t, v, r = log.T
    assert np.all(np.abs(v[t >= 3.5] - 6.0) < 0.2)
    assert np.all(r[t >= 3.5] > 0.0)                      # + steer angle = left


def test_replay_lockstep_feeds_the_controller_the_state_after_a_placement_as_the_node_does():
    """run_lockstep + command_input_blocks(measured=...) against the node's order per step:
    commands fed, /initialpose placement (model only; a reset also clears the commands),
    then applied(measured=outputs before the step). A placement at rest at step 300 with the
    car moving: the controller must see the placed car (the twist steering uses the speed),
    so the inputs of every step are the node's."""
    from fake_model import FakeModel
    from msg_adapters.encode import OutputEncoder
    from vehicle_sim.plant import Plant
    from vehicle_sim.replay.lockstep import command_input_blocks, run_lockstep, step_blocks

    class Logged(FakeModel):
        def set_inputs(self, *inputs):
            self.used.append(inputs)
            super().set_inputs(*inputs)

    h_ns, n, place = 2_000_000, 600, {300: ((5.0, 1.0, 0.5), 0.0)}
    events = [(0, 'cmd_twist', twist(5.0, 0.1)), (700_000_000, 'cmd_twist', twist(3.0, -0.2))]
    node = Logged(step=STEP)
    node.used, cmd = [], adapter('twist')
    for k in range(n):                    # the node: take commands, place, step with feedback
        for t, _, msg in events:
            if t == k * h_ns:
                cmd.on_twist(msg, t / 1e9)
        if k in place:
            node.reset(*place[k])
        node.set_inputs(*cmd.applied(k * STEP, 0.0, measured=node.outputs)[:3])
        node.step()
    replay = Logged(step=STEP)
    replay.used = []
    blocks = command_input_blocks(adapter('twist'), events, step_blocks(0, h_ns, n, block=128), 0,
                                  measured=lambda: replay.outputs)
    run_lockstep(Plant(replay, OutputEncoder(), (), h_ns), blocks, lambda *a: None, placements=place)
    assert abs(node.used[300][0]) > 1.5 * abs(node.used[299][0])   # at rest: steers more
    assert replay.used == node.used
    assert (replay.x, replay.y, replay.v) == (node.x, node.y, node.v)


def test_an_f1tenth_bag_replays_with_map_ackermann_through_the_speed_controller(tmp_path):
    """A foreign bag (no vehicle_sim metadata): AckermannDriveStamped on /drive, 20 Hz for 2 s.
    `--map ackermann=/drive` selects the convention; the bag is written with the definitions
    from interfaces/ (rosbags' Jazzy store lacks them) and read back; the replayed car
    speeds up towards 3 m/s and steers left."""
    import json
    from msg_adapters.cdr import typestore
    from vehicle_sim.cli import main as cli_main
    from vehicle_sim.recording import BagWriter
    from vehicle_sim.recording.topics import QOS_RECORDED
    from vehicle_sim.vehicle_geometry import vehicle_geometry
    store = typestore()
    T = store.types
    name = 'ackermann_msgs/msg/AckermannDriveStamped'
    writer = BagWriter(tmp_path / 'f1tenth')
    handle = writer.add_topic('/drive', name, QOS_RECORDED)
    for i in range(40):
        t = i * 50_000_000
        msg = T[name](header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=0, nanosec=t),
                                                       frame_id='base_link'),
                      drive=T['ackermann_msgs/msg/AckermannDrive'](
                          steering_angle=0.1, steering_angle_velocity=0.0, speed=3.0,
                          acceleration=0.0, jerk=0.0))
        writer.write(handle, t, bytes(store.serialize_cdr(msg, name)))
    writer.close()
    fake = f'{Path(__file__).resolve().parent / "replay_fake_model.py"}:make_model'
    rc = cli_main(['replay', str(tmp_path / 'f1tenth'), '--map', 'ackermann=/drive', '--out',
                   str(tmp_path / 'out'), '--model-factory', fake, '--plots', 'none'])
    entry = json.loads((tmp_path / 'out' / 'report.json').read_text())['bags'][0]
    assert rc == 0 and entry['status'] == 'no_reference', entry['error']
    assert entry['commands']['ackermann'] == {'topic': '/drive', 'type': name, 'convention': 'ackermann',
                                              'samples': 40, 'rejected': 0}
    from vehicle_sim.replay.reader import open_bag
    with open_bag(entry['output']) as bag:
        applied = bag.read(['/vehicle/applied_inputs'])['/vehicle/applied_inputs'].messages
    last = list(applied[-1].data)
    assert last[0] == pytest.approx(0.1 * vehicle_geometry('sedan_macpherson').steering_ratio)
    assert 0.0 < last[1] <= 1.0 and last[2] == 0.0                      # driving, no brake
