"""ROS shell of the node (parameters, services, validation, timeout, recording) against the
kinematic stand-in (test/fake_model.py): these tests are about the shell, not the physics."""
import math
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')

from fake_model import node_factory as fake_factory  # noqa: E402
from test_node_harness import Harness, wait_for  # noqa: E402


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


@pytest.mark.parametrize('stop', ['node_shutdown', 'context_shutdown'])
def test_drift_is_the_lateness_of_the_last_tick_and_the_dropped_steps(sim, stop):
    """drift = -(lateness of the last tick) - dropped steps * h, also when the context goes
    away under the stepping thread (its publish fails mid-tick: that tick's steps ran)."""
    import rclpy
    sim.drive(0.3, throttle=0.2)
    node = sim.node
    if stop == 'node_shutdown':
        node.shutdown()
    else:
        rclpy.shutdown(context=sim.context)
        assert wait_for(lambda: not node._thread.is_alive(), timeout=2.0)
    summary = node.timing_summary()
    stats = node.tick_stats
    last_late = stats.late[(stats.n - 1) % stats.capacity]
    assert summary['steps'] == node.total_steps > 100
    assert summary['drift'] == pytest.approx(-last_late - node.dropped_steps * node.step_size, abs=1e-9)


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
    import json
    from pathlib import Path
    from std_srvs.srv import SetBool, Trigger
    from rosbags.highlevel import AnyReader
    from vehicle_sim.cli import main as cli_main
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
    fake = Path(__file__).resolve().parent / 'fake_model.py'
    out = tmp_path / 'out'
    rc = cli_main(['replay', str(bag), '--out', str(out), '--model-factory', f'{fake}:node_factory',
                   '--plots', 'none'])
    entry = json.loads((out / 'report.json').read_text())['bags'][0]
    assert rc == 0 and entry['status'] == 'pass', entry.get('failed_signals') or entry.get('error')
    for topic, (same, compared) in entry['identical_payloads'].items():
        assert compared > 50 and same == compared, topic


@pytest.mark.parametrize('signame', ['SIGINT', 'SIGTERM'])
def test_signal_shutdown_closes_the_bag_with_nothing_lost(tmp_path, signame):
    """The node as a process (main()): a stop signal closes the bag completely."""
    import json
    import signal
    import subprocess
    import sys
    from pathlib import Path
    from rosbags.highlevel import AnyReader
    from vehicle_sim.live_bench import ros_environment
    from vehicle_sim.recording.writer import is_complete
    fake = Path(__file__).resolve().parent / 'fake_model.py'
    bag, report = tmp_path / 'bag', tmp_path / 'report.json'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'vehicle_sim.node', '--ros-args', '-p', f'model_factory:={fake}:node_factory',
         '-p', f'record:={bag}', '-p', f'timing_report:={report}', '-p', 'initial_speed:=5'],
        env=ros_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert wait_for(lambda: (bag / 'metadata.yaml').exists(), timeout=20.0)
        time.sleep(1.5)
        proc.send_signal(getattr(signal, signame))
        out, _ = proc.communicate(timeout=15.0)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert is_complete(bag / 'bag_0.mcap')
    summary = json.loads(report.read_text())
    assert summary['recording']['dropped'] == 0
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/vehicle/applied_inputs'] == summary['steps'] > 100       # every step is in the bag
    assert -0.1 < summary['drift'] <= 0.0      # the tick cut short by the signal counts its time too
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
    from vehicle_sim.live_bench import ros_environment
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
        declared = {n: node.get_parameter(n).value for n in node._param_names if n != 'model_factory'}
        node.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in declared.items()} == listed
