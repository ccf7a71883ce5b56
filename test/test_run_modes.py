"""Run modes of the node (issue 15): 'fast' (simulated time as fast as the CPU allows, or at
real_time_factor) and 'lockstep' (one control period per command set, strict alternation with
a controller on sim time), against the kinematic stand-in."""
import threading
import time

import pytest

from vehicle_sim.stepper import LockstepClock, ScaledClock

pytestmark = pytest.mark.ros         # the clocks need no ROS; the node tests do


def test_lockstep_clock_waits_for_each_granted_period_and_wakes_on_stop():
    clock = LockstepClock(0.01)
    clock.sleep_until(0.0)                           # t = 0 is always granted
    done = threading.Event()

    def wait():
        clock.sleep_until(0.004)
        done.set()
    th = threading.Thread(target=wait)
    th.start()
    assert not done.wait(0.2)                         # nothing granted: it waits
    clock.grant()
    assert done.wait(5.0) and clock.now() == pytest.approx(0.004)
    clock.sleep_until(0.010)                          # inside the granted period: no wait
    th2 = threading.Thread(target=clock.sleep_until, args=(0.012,))
    th2.start()
    clock.wake()                                      # the stepper's stop
    th2.join(5.0)
    assert not th2.is_alive() and clock.now() == pytest.approx(0.010)


def test_scaled_clock_runs_simulated_time_at_the_factor(monkeypatch):
    wall = [10.0]
    monkeypatch.setattr(time, 'perf_counter', lambda: wall[0])
    slept = []
    monkeypatch.setattr(time, 'sleep', lambda s: (slept.append(s), wall.__setitem__(0, wall[0] + s)))
    clock = ScaledClock(4.0)
    wall[0] += 1.0
    assert clock.now() == pytest.approx(4.0)          # 1 wall s = 4 simulated s
    clock.sleep_until(6.0)
    assert slept == [pytest.approx(0.5)] and clock.now() == pytest.approx(6.0)
    with pytest.raises(ValueError):
        ScaledClock(0.0)


def _node(ctx, **params):
    from rclpy.parameter import Parameter
    from fake_model import node_factory
    from vehicle_sim.node import VehicleSimNode
    return VehicleSimNode(context=ctx, model_factory=node_factory, autostart=False,
                          parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def test_fast_mode_runs_ahead_of_the_wall_clock():
    """run_mode fast, real_time_factor 0: simulated time runs ahead of the wall clock (by far
    more than the 1.5x asserted here, which holds on a loaded machine; the figure is measured
    by the benchmark, docs/NODE.md), with /clock on the step grid."""
    rclpy = pytest.importorskip('rclpy')
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    node = _node(ctx, run_mode='fast')
    try:
        t0 = time.perf_counter()
        node.start()
        time.sleep(1.0)
        sim, wall = node.sim_time_ns * 1e-9, time.perf_counter() - t0
        assert sim > 1.5 * wall, (sim, wall)
    finally:
        node.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _closed_loop_lockstep(bag, until_s=1.5):
    """The demo's driver (vehicle_sim.demo.Driver) as a controller on sim time against the
    node in lockstep (control period 10 ms = the odom period): it answers every odometry
    message with a command set, and stops answering at `until_s`; the plant then waits there.
    Returns the node's odom stamps seen by the controller."""
    import math
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64
    from test_node_harness import wait_for
    from vehicle_sim.demo import Driver
    from vehicle_sim.node.live_bench import spin_in_thread, stop_spinning
    ctx = Context()
    rclpy.init(context=ctx)
    node = _node(ctx, run_mode='lockstep', control_period=0.01, record=str(bag), initial_speed=12.0)
    client = Node('lockstep_driver', namespace='/vehicle', context=ctx)
    pubs = {n: client.create_publisher(Float64, f'cmd/{n}', 10) for n in ('steering', 'throttle', 'brake')}
    driver, stamps = Driver(), []
    end_ns = int(round(until_s * 1e9))

    def on_odom(msg):
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        stamps.append(t_ns)
        if t_ns >= end_ns:
            return
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        for name, value in zip(('steering', 'throttle', 'brake'),
                               driver.command(t_ns * 1e-9, p.x, p.y, yaw, msg.twist.twist.linear.x)):
            pubs[name].publish(Float64(data=value))
    client.create_subscription(Odometry, 'odom', on_odom, 10)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.add_node(client)
    spin = spin_in_thread(executor)
    try:
        assert wait_for(lambda: node._pubs['odom'].get_subscription_count() > 0
                        and all(p.get_subscription_count() > 0 for p in pubs.values()), timeout=10.0)
        node.start()
        assert wait_for(lambda: node.sim_time_ns >= end_ns, timeout=60.0), node.sim_time_ns
        time.sleep(0.2)                          # nothing may move once the commands stop
        assert node.sim_time_ns == end_ns
    finally:
        node.shutdown()
        stop_spinning(ctx, executor, spin, node)
        client.destroy_node()
    return stamps


def _messages(bag):
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages() if c.topic != '/diagnostics']


def test_lockstep_closed_loop_alternates_strictly_and_twice_gives_the_same_bag(tmp_path):
    """Each command set advances the plant exactly one control period (odom every 10 ms of
    sim time, from the initial state on), and two runs record the same messages, byte for byte,
    at the same log times (/diagnostics excluded: it reports wall-clock timing)."""
    pytest.importorskip('rclpy')
    first = _closed_loop_lockstep(tmp_path / 'a')
    second = _closed_loop_lockstep(tmp_path / 'b')
    assert first == second == [k * 10_000_000 for k in range(151)]
    a, b = _messages(tmp_path / 'a'), _messages(tmp_path / 'b')
    assert len(a) > 1000 and a == b
    assert sum(1 for topic, _, _ in a if topic == '/vehicle/cmd/throttle') == 150


def test_step_requests_advance_a_lockstep_plant_one_period_each():
    rclpy = pytest.importorskip('rclpy')
    from rclpy.context import Context
    from std_srvs.srv import Trigger
    from test_node_harness import wait_for
    ctx = Context()
    rclpy.init(context=ctx)
    node = _node(ctx, run_mode='lockstep', control_period=0.02)
    try:
        node.start()
        for k in (1, 2, 3):
            r = node._on_step(Trigger.Request(), Trigger.Response())
            assert r.success
            assert wait_for(lambda: node.sim_time_ns == k * 20_000_000, timeout=5.0)
        time.sleep(0.1)
        assert node.sim_time_ns == 60_000_000
    finally:
        node.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
