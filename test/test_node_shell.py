"""ROS shell of the node (parameters, services, validation, timeout, recording) against the
kinematic stand-in (test/fake_model.py): these tests are about the shell, not the physics."""
import math
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')

from fake_model import node_factory as fake_factory  # noqa: E402
from test_node_harness import Harness, assert_replays_byte_for_byte, wait_for  # noqa: E402


@pytest.fixture
def sim(request):
    params = getattr(request, 'param', {})
    h = Harness(params, model_factory=fake_factory)
    try:
        assert h.connected(), 'node and client did not connect'
        yield h
    finally:
        h.close()


def test_parameters_describe_themselves_and_validate(sim):
    from rcl_interfaces.srv import DescribeParameters, SetParameters
    from rclpy.parameter import Parameter
    resp = sim.call(DescribeParameters, '/vehicle/vehicle_sim/describe_parameters',
                    DescribeParameters.Request(names=['step_size', 'odom_rate', 'vehicle', 'command_timeout']))
    d = {x.name: x for x in resp.descriptors}
    assert d['step_size'].read_only and d['vehicle'].read_only and not d['odom_rate'].read_only
    assert d['step_size'].floating_point_range[0].to_value > 0.002 and 'step' in d['step_size'].description
    assert d['command_timeout'].description

    def set_param(name, value):
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return sim.call(SetParameters, '/vehicle/vehicle_sim/set_parameters', req).results[0]
    assert not set_param('step_size', 0.001).successful           # read-only
    bad = set_param('odom_rate', 30.0)                             # 500 Hz / 30 is not an integer
    assert not bad.successful and 'divide' in bad.reason
    assert not set_param('odom_rate', 5000.0).successful           # outside the declared range
    assert wait_for(lambda: len(sim.odom_stamps) >= 3)
    assert min(b - a for a, b in zip(sim.odom_stamps, list(sim.odom_stamps)[1:])) == 10_000_000
    assert set_param('odom_rate', 50.0).successful
    sim.odom_stamps.clear()
    assert wait_for(lambda: len(sim.odom_stamps) >= 4)
    stamps = list(sim.odom_stamps)[1:]
    assert min(b - a for a, b in zip(stamps, stamps[1:])) == 20_000_000   # sim-time stamps, 50 Hz


def test_stepping_thread_asks_for_a_short_scheduler_slice(sim):
    from pathlib import Path
    sched = Path(f'/proc/self/task/{sim.node._thread.native_id}/sched').read_text()
    fields = {line.split(':')[0].strip(): line.split(':')[-1].strip() for line in sched.splitlines()
              if ':' in line}
    if 'se.slice' not in fields:
        pytest.skip('no EEVDF slices on this kernel')
    assert int(fields['se.slice']) == round(sim.node.get_parameter('sched_slice').value * 1e9)
    # the executor never waits on the command subscriptions: the stepping thread takes them
    assert all(not sub.callback_group.can_execute(sub) for sub, _ in sim.node._subs)


@pytest.mark.parametrize('stop', ['node_shutdown', 'context_shutdown', 'context_shutdown_mid_tick'])
def test_drift_counts_catch_up_dropped_steps_and_the_tick_cut_short_exactly(stop):
    """The node's stepping thread on a scripted clock (test/fake_clock.py), exact values:
    tick 50 is 2.3 steps late (caught up), tick 80 stalls 260.5 steps (250 caught up, 11
    dropped), tick 120 is 1.5 steps late (due 2), and the stop comes
    - node.shutdown() in the wait for tick 120: the loop ends there, the summary is taken
      after it ended (tick 119 on time): drift -11 h;
    - the context goes away in that wait: tick 120 runs no step and ends the loop: -13.5 h;
    - the context goes away during tick 120's first step (every step publishes): its publish
      fails, that step counts, the second never runs: -12.5 h.
    (The old wall-clock version expected -lateness - dropped h, wrong whenever the last tick
    caught up, which a loaded machine makes likely: the flaky failure of issue 10.)"""
    import threading
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from fake_clock import FakeClock
    from vehicle_sim.node import VehicleSimNode
    h = 0.002
    reached, proceed = threading.Event(), threading.Event()
    ctx = Context()
    rclpy.init(context=ctx)
    actions = {}
    if stop == 'node_shutdown':
        def at_stop():
            reached.set()
            proceed.wait(10.0)
        actions[120] = at_stop
    elif stop == 'context_shutdown':
        actions[120] = lambda: rclpy.shutdown(context=ctx)
    clock = FakeClock(late={50: 2.3 * h, 80: 260.5 * h, 120: 1.5 * h}, actions=actions)
    node = VehicleSimNode(context=ctx, model_factory=fake_factory, autostart=False, clock=clock,
                          parameter_overrides=[Parameter('applied_inputs_rate', value=500.0)])
    if stop == 'context_shutdown_mid_tick':
        model, model_step = node.model, node.model.step

        def step():
            model_step()
            if clock.sleeps == 121:                  # in tick 120
                rclpy.shutdown(context=ctx)
        model.step = step
    try:
        node.start()
        if stop == 'node_shutdown':
            assert reached.wait(10.0)
            closer = threading.Thread(target=node.shutdown)
            closer.start()
            assert wait_for(node.stepper.stop_event.is_set, timeout=5.0)
            proceed.set()
            closer.join(10.0)
        else:
            assert wait_for(lambda: not node._thread.is_alive(), timeout=10.0)
            node.shutdown()
        summary = node.timing_summary()
        assert node.dropped_steps == 11
        if stop == 'node_shutdown':
            assert node.tick_stats.n == 120
            assert summary['steps'] == node.total_steps == 118 + 3 + 250
            assert summary['drift'] == pytest.approx(-11 * h, abs=1e-9)
        else:
            ran_last = {'context_shutdown': 0, 'context_shutdown_mid_tick': 1}[stop]
            assert node.tick_stats.n == 121
            assert summary['steps'] == node.total_steps == 118 + 3 + 250 + ran_last
            assert summary['drift'] == pytest.approx(-0.5 * h - 11 * h - (2 - ran_last) * h, abs=1e-9)
    finally:
        proceed.set()
        node.shutdown()
        node.destroy_node()
        if ctx.ok():
            rclpy.shutdown(context=ctx)


def test_commands_are_applied_and_recorded_per_step(sim):
    sim.drive(0.4, steering=1.6, throttle=0.5)
    ai = sim.last['applied_inputs']
    assert list(ai.data) == [1.6, 0.5, 0.0]
    assert sim.last['odom'].twist.twist.linear.x > 0.5
    assert sim.last['odom'].twist.twist.angular.z > 0.0                 # + steering = left


def test_bad_messages_are_rejected_counted_and_harmless(sim):
    from std_msgs.msg import Float64
    sim.drive(0.2, throttle=0.3)
    pub = sim.pub['throttle']
    for bad in (math.nan, math.inf, -math.inf):
        pub.publish(Float64(data=bad))
    sim.pub['steering'].publish(Float64(data=1e12))                     # clamped to the lock
    raw_pub = sim.client.create_publisher(Float64, 'cmd/brake', 10)
    wait_for(lambda: raw_pub.get_subscription_count() > 0)
    raw_pub.publish(b'\x00\x01\x00\x00\xff')                            # truncated CDR
    node = sim.node
    counts = node.inputs.counts
    assert wait_for(lambda: counts['throttle']['nan'] >= 1 and counts['throttle']['inf'] >= 2
                    and counts['steering']['clamped'] >= 1 and counts['brake']['deserialize'] >= 1)
    t0 = time.monotonic()
    for k in range(3000):                                               # a burst
        pub.publish(Float64(data=0.3))
    burst_s = time.monotonic() - t0
    steps = node.total_steps
    time.sleep(0.3)
    assert node.total_steps > steps + 50 and node.diverged is None      # still stepping
    assert node.inputs.throttle == 0.3 and node.inputs.steering == 8.0
    assert all(math.isfinite(v) for v in node.model.outputs.position)
    print(f'burst of 3000 in {burst_s:.2f} s; rate rejections {counts["throttle"]["rate"]}')
    sim.drive(1.2, throttle=0.3)
    diag = sim.diag_values('vehicle_sim: commands')
    assert int(diag['count_throttle.nan']) >= 1 and int(diag['rejected_total']) >= 4


@pytest.mark.parametrize('sim', [{'command_timeout': 0.3, 'timeout_brake': 0.7}], indirect=True)
def test_timeout_applies_safe_state(sim):
    sim.drive(0.3, throttle=0.8)
    assert list(sim.last['applied_inputs'].data)[1] == 0.8
    assert wait_for(lambda: list(sim.last['applied_inputs'].data)[1:] == [0.0, 0.7], timeout=1.5)
    assert sim.node._timed_out
    sim.drive(0.1, throttle=0.2)
    assert wait_for(lambda: list(sim.last['applied_inputs'].data)[1:] == [0.2, 0.0], timeout=1.0)


@pytest.mark.parametrize('sim', [{'initial_speed': 10.0}], indirect=True)
def test_reset_and_pause(sim):
    from std_srvs.srv import SetBool, Trigger
    time.sleep(0.3)
    assert sim.last['odom'].pose.pose.position.x > 1.0
    r = sim.call(SetBool, '/vehicle/vehicle_sim/pause', SetBool.Request(data=True))
    assert r.success
    t_paused = sim.node.sim_time_ns
    time.sleep(0.3)
    assert sim.node.sim_time_ns == t_paused
    r = sim.call(SetBool, '/vehicle/vehicle_sim/pause', SetBool.Request(data=False))
    assert wait_for(lambda: sim.node.sim_time_ns > t_paused)
    t_before = sim.node.sim_time_ns
    r = sim.call(Trigger, '/vehicle/vehicle_sim/reset', Trigger.Request())
    assert r.success
    assert sim.node.model.step_count * sim.node.step_size < 0.1
    assert sim.node.sim_time_ns >= t_before                              # time never runs backwards
    assert wait_for(lambda: sim.last['odom'].pose.pose.position.x < 0.5, timeout=1.0)


def test_divergence_stops_stepping_reports_error_and_reset_recovers(sim):
    from std_srvs.srv import Trigger
    model = sim.node.model
    model.diverge_at_step = model.step_count + 10
    assert wait_for(lambda: sim.node.diverged is not None)
    steps = model.step_count
    time.sleep(0.2)
    assert model.step_count == steps
    assert wait_for(lambda: (sim.diag_values('vehicle_sim: model') or {}).get('_level') == b'\x02',
                    timeout=2.5)
    model.diverge_at_step = None
    assert sim.call(Trigger, '/vehicle/vehicle_sim/reset', Trigger.Request()).success
    assert wait_for(lambda: model.step_count > 20)


def test_recording_opens_with_rosbags(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    bag = tmp_path / 'rec'
    h = Harness({'record': str(bag), 'publish_clock': True, 'clock_rate': 100.0},
                model_factory=fake_factory)
    try:
        assert h.connected()
        h.drive(1.3, steering=0.5, throttle=0.4)
    finally:
        h.close()
    steps = h.node.total_steps                                            # final (thread stopped)
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        first_odom = next(reader.deserialize(raw, c.msgtype) for c, t, raw in reader.messages()
                          if c.topic == '/vehicle/odom')
    assert set(counts) >= {'/vehicle/cmd/steering', '/vehicle/cmd/throttle', '/vehicle/cmd/brake',
                           '/vehicle/odom', '/vehicle/imu', '/vehicle/wheel_states',
                           '/vehicle/tire_states', '/vehicle/applied_inputs', '/clock', '/diagnostics'}
    assert counts['/vehicle/applied_inputs'] == steps                    # every step
    assert abs(counts['/vehicle/odom'] - steps / 5) <= 1                 # 100 Hz of 500
    # every command message received is recorded, as received
    assert counts['/vehicle/cmd/throttle'] == h.node.inputs.received['throttle'] > 5
    assert counts['/diagnostics'] >= 1
    assert first_odom.header.frame_id == 'odom' and first_odom.child_frame_id == 'base_link'
    # the ros2msg schemas are complete: mcap_ros2 (the Foxglove-style decoder) decodes everything
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(bag / 'rec_0.mcap', 'rb') as f:
        decoded = sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert decoded == sum(counts.values())


def test_a_recorded_reset_replays_step_for_step(tmp_path):
    """~/reset and ~/pause go into the bag as events; the replay resets where the node did and
    reproduces every output byte for byte (without the event it would go on from the
    pre-reset state)."""
    from std_srvs.srv import SetBool, Trigger
    from rosbags.highlevel import AnyReader
    bag = tmp_path / 'rec'
    h = Harness({'record': str(bag), 'initial_speed': 8.0}, model_factory=fake_factory)
    try:
        assert h.connected()
        h.drive(0.4, steering=0.4, throttle=0.5)
        assert h.call(Trigger, '/vehicle/vehicle_sim/reset', Trigger.Request()).success
        h.drive(0.3, steering=-0.3, throttle=0.3)
        assert h.call(SetBool, '/vehicle/vehicle_sim/pause', SetBool.Request(data=True)).success
        time.sleep(0.2)
        assert h.call(SetBool, '/vehicle/vehicle_sim/pause', SetBool.Request(data=False)).success
        h.drive(0.3, steering=0.1, throttle=0.6)
    finally:
        h.close()
    with AnyReader([bag]) as reader:
        events = [reader.deserialize(raw, c.msgtype).data for c, t, raw in reader.messages()
                  if c.topic == '/vehicle/vehicle_sim/events']
    assert events == ['reset', 'pause', 'resume']
    assert_replays_byte_for_byte(bag, tmp_path / 'out')


@pytest.fixture
def busy_core():
    """Another process keeps one of the machine's cores busy during the test (it ends itself
    after 60 s should the test die without cleaning up)."""
    import subprocess
    import sys
    hog = subprocess.Popen([sys.executable, '-c', 'import time\nend = time.monotonic() + 60\n'
                            'while time.monotonic() < end:\n    pass'])
    try:
        yield hog
    finally:
        hog.kill()
        hog.wait()


STOP_STATES = [('stepping', 'SIGINT'), ('stepping', 'SIGTERM'), ('paused', 'SIGTERM'),
               ('diverged', 'SIGINT'), ('command_burst', 'SIGTERM')]


@pytest.mark.parametrize('state, signame', STOP_STATES)
def test_a_stop_signal_ends_the_node_within_2_s_and_closes_the_bag_with_nothing_lost(
        tmp_path, busy_core, state, signame):
    """The node as a process (main()), recording, while another process keeps a core busy:
    SIGINT or SIGTERM in any state (stepping, paused, diverged, a command burst arriving) ends
    it within 2 s (the issue's bound; measured 0.4-1.1 s with both cores busy), exit 0, the bag
    complete, every step and every message accounted for."""
    import json
    import signal
    import subprocess
    import sys
    from pathlib import Path
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosbags.highlevel import AnyReader
    from std_msgs.msg import Float64
    from std_srvs.srv import SetBool
    from vehicle_sim.node.live_bench import ros_environment
    from vehicle_sim.recording.writer import is_complete
    factory = 'diverging_node_factory' if state == 'diverged' else 'node_factory'
    fake = Path(__file__).resolve().parent / 'fake_model.py'
    bag, report = tmp_path / 'bag', tmp_path / 'report.json'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'vehicle_sim.node', '--ros-args', '-p', f'model_factory:={fake}:{factory}',
         '-p', f'record:={bag}', '-p', f'timing_report:={report}', '-p', 'initial_speed:=5'],
        env=ros_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = Context()
    rclpy.init(context=ctx)
    client = Node('stop_test_client', namespace='/vehicle', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(client)
    odom = []
    client.create_subscription(Odometry, 'odom', odom.append, 10)
    try:
        deadline = time.monotonic() + 30.0                    # the node is up and stepping
        while not odom and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert odom, 'no odometry from the node'
        if state == 'paused':
            cli = client.create_client(SetBool, '/vehicle/vehicle_sim/pause')
            assert cli.wait_for_service(timeout_sec=10.0)
            future = cli.call_async(SetBool.Request(data=True))
            executor.spin_until_future_complete(future, timeout_sec=10.0)
            assert future.done() and future.result().success
        pub = client.create_publisher(Float64, 'cmd/throttle', 10)
        assert wait_for(lambda: pub.get_subscription_count() > 0, timeout=10.0)
        for _ in range(50):           # 1 s; best-effort commands: send the trigger repeatedly
            if state == 'diverged':
                pub.publish(Float64(data=1.0))        # the diverging fake model's trigger
            time.sleep(0.02)
        if state == 'command_burst':
            for _ in range(2000):
                pub.publish(Float64(data=0.3))
        t_signal = time.monotonic()
        proc.send_signal(getattr(signal, signame))
        try:
            out, _ = proc.communicate(timeout=30.0)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGUSR1)          # the node prints its threads' stacks
            time.sleep(1.0)
            proc.kill()
            out, _ = proc.communicate()
            pytest.fail(f'no exit within 30 s of {signame} ({state}):\n{out}')
        exit_after = time.monotonic() - t_signal
    finally:
        executor.shutdown(timeout_sec=1.0)
        client.destroy_node()
        rclpy.shutdown(context=ctx)
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    print(f'{signame} while {state}, a core busy: exit after {exit_after:.2f} s')   # pytest -s
    assert exit_after < 2.0, f'{exit_after:.2f} s from {signame} to exit ({state})\n{out}'
    assert is_complete(bag / 'bag_0.mcap')
    summary = json.loads(report.read_text())
    assert summary['recording']['dropped'] == 0 and not summary['recording']['error']
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/vehicle/applied_inputs'] == summary['steps'] > 0     # every step is in the bag
    if state == 'diverged':
        assert 'model step failed' in out and 'fake divergence' in out
    if state == 'stepping':
        assert summary['steps'] > 100
        assert -0.1 < summary['drift'] <= 0.0
    assert sum(counts.values()) == summary['recording']['written']


@pytest.mark.parametrize('sim', [{'input_convention': 'joy', 'joy_deadman_button': 0,
                                  'joy_throttle_axis': 1, 'joy_throttle_range': [0.0, 1.0]}],
                         indirect=True)
def test_joy_convention(sim):
    from sensor_msgs.msg import Joy
    pub = sim.client.create_publisher(Joy, 'cmd/joy', 10)
    assert wait_for(lambda: pub.get_subscription_count() > 0)

    def send(axes, buttons, seconds=0.3):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pub.publish(Joy(axes=axes, buttons=buttons))
            time.sleep(0.02)
    send([0.5, 0.4, 1.0], [1])
    assert wait_for(lambda: list(sim.last['applied_inputs'].data) == [4.0, pytest.approx(0.4), 0.0])
    send([0.5, 0.4, 1.0], [0])                                            # deadman released
    assert wait_for(lambda: list(sim.last['applied_inputs'].data)[1:] == [0.0, 0.5])
    assert sim.node.inputs.counts['joy']['deadman'] > 0


def test_bad_configuration_exits_with_a_clear_error():
    import subprocess
    import sys
    from vehicle_sim.node.live_bench import ros_environment
    res = subprocess.run([sys.executable, '-m', 'vehicle_sim.node', '--ros-args', '-p', 'vehicle:=no_such_car'],
                         env=ros_environment(), capture_output=True, text=True, timeout=30)
    assert res.returncode == 1 and 'no_such_car' in res.stderr
    res = subprocess.run([sys.executable, '-m', 'vehicle_sim.node', '--ros-args', '-p', 'step_size:=5.0'],
                         env=ros_environment(), capture_output=True, text=True, timeout=30)
    assert res.returncode == 1 and 'step_size' in res.stderr


def test_params_file_matches_declared_defaults():
    """config/node_params.yaml lists every parameter with the node's default."""
    from pathlib import Path
    import yaml
    from fake_model import node_factory
    from rclpy.context import Context
    from vehicle_sim.node import VehicleSimNode
    listed = yaml.safe_load((Path(__file__).resolve().parent.parent / 'config' / 'node_params.yaml')
                            .read_text())['/**']['ros__parameters']
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = VehicleSimNode(context=ctx, model_factory=node_factory, autostart=False)
        from vehicle_sim.node.params import SPECS
        declared = {spec.name: node.get_parameter(spec.name).value for spec in SPECS
                    if spec.name != 'model_factory'}
        node.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in declared.items()} == listed
