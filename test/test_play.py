"""`vehicle-sim play`: a bag's messages arrive live, in order, with their timing and /clock.

Starts DDS participants: run under tools/hermetic (make test) or the conftest LOCALHOST net.
"""
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from vehicle_sim.replay import samples

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parent.parent


def _bag(tmp_path, topic, n=20, period_ms=20, storage='mcap'):
    times = [1_000_000_000 + i * period_ms * 1_000_000 for i in range(n)]
    msgs = samples.scalar_messages(topic, 'std_msgs/msg/Float64', times, [float(i) for i in range(n)])
    return samples.write_bag(tmp_path / f'bag_{storage}', msgs, storage=storage)


def _play(bag, *extra, timeout=60):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, '-m', 'vehicle_sim.cli', 'play', str(bag), '--wait', '10',
                             *extra], cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _subscribe(context, topics):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64
    node = Node(f'play_test_{uuid.uuid4().hex[:6]}', context=context)
    received = {t: [] for t in topics}
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)

    def keeper(topic):
        # (message, MessageInfo): rclpy passes the info to a callback of two parameters
        def keep(message, info):
            received[topic].append((info['source_timestamp'] * 1e-9, message))
        return keep

    for topic in topics:
        cls = Clock if topic == '/clock' else Float64
        node.create_subscription(cls, topic, keeper(topic), qos)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    return node, executor, received


def _spin_until_exit(executor, proc, timeout=60):
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    for _ in range(50):            # drain what is still in flight
        executor.spin_once(timeout_sec=0.01)
    out, err = proc.communicate(timeout=10)
    return proc.returncode, out, err


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_play_publishes_in_order_with_timing_and_clock(ros_context, tmp_path, storage):
    topic = f'/play_{uuid.uuid4().hex[:6]}/cmd'
    bag = _bag(tmp_path, topic, storage=storage)
    node, executor, received = _subscribe(ros_context, [topic, '/clock'])
    try:
        proc = _play(bag, '--clock')
        rc, out, err = _spin_until_exit(executor, proc)
    finally:
        node.destroy_node()
    assert rc == 0, err
    values = [m.data for _, m in received[topic]]
    assert values == [float(i) for i in range(20)]
    # When the player published (the writer's source timestamp), not when this process's
    # executor got round to the callback: a reader that matches the writer late, or a busy
    # test process, receives the reliable samples in one burst.
    published = [t for t, _ in received[topic]]
    span = published[-1] - published[0]
    assert 0.25 < span < 1.5          # 19 gaps of 20 ms recorded: 0.38 s at rate 1
    clocks = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for _, m in received['/clock']]
    assert clocks and clocks == sorted(clocks)
    assert 1_000_000_000 <= clocks[0] and clocks[-1] <= 1_380_000_000
    assert 'published 20 message(s)' in err


def test_play_rate_and_topic_filter(ros_context, tmp_path):
    topic = f'/play_{uuid.uuid4().hex[:6]}/a'
    other = topic.replace('/a', '/b')
    msgs = (samples.scalar_messages(topic, 'std_msgs/msg/Float64',
                                    [i * 50_000_000 for i in range(10)], range(10))
            + samples.scalar_messages(other, 'std_msgs/msg/Float64', [0], [1.0]))
    msgs.sort(key=lambda m: m[2])
    bag = samples.write_bag(tmp_path / 'two', msgs)
    node, executor, received = _subscribe(ros_context, [topic, other])
    try:
        proc = _play(bag, '--rate', '5', '--topics', topic)
        rc, out, err = _spin_until_exit(executor, proc)
    finally:
        node.destroy_node()
    assert rc == 0, err
    assert len(received[topic]) == 10 and received[other] == []   # the pacing: test below


def test_play_paces_messages_at_their_log_times_divided_by_the_rate():
    """The player's schedule on a scripted clock: messages 50 ms apart in the bag, --rate 5,
    are published 10 ms apart (exactly: the fake clock's sleeps end on time); the wall-clock
    test above only checks what arrives."""
    import types
    from vehicle_sim.replay.player import PlayOptions, PlayStats, _play_once
    t = [100.0]
    published = []

    class Pub:
        def __init__(self, name):
            self.name = name

        def publish(self, msg):
            published.append((self.name, round(t[0], 9)))

    bag = types.SimpleNamespace(start_ns=0, iter_raw=lambda topics: iter(
        [('/a', 'std_msgs/msg/Float64', k * 50_000_000, b'', False) for k in range(10)]))
    from rosgraph_msgs.msg import Clock
    options = PlayOptions(rate=5.0, clock_hz=0.0)
    stats = PlayStats()
    _play_once(bag, {'/a': Pub('/a')}, {}, None, Clock(), options, stats, None,
               now_fn=lambda: t[0], sleep=lambda s: t.__setitem__(0, t[0] + s))
    assert [when for name, when in published if name == '/a'] == [
        pytest.approx(100.0 + k * 0.01, abs=1e-9) for k in range(10)]
    assert stats.published == 10


def test_play_bad_bag_and_unknown_topic_exit_2(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    bad = tmp_path / 'x.mcap'
    bad.write_bytes(b'not a bag')
    good = _bag(tmp_path, '/t')
    for args in ([str(bad)], [str(good), '--topics', '/nope'], [str(tmp_path / 'missing')]):
        proc = subprocess.run([sys.executable, '-m', 'vehicle_sim.cli', 'play', *args, '--wait', '0'],
                              cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2, args
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and 'Traceback' not in proc.stderr, proc.stderr


def test_play_ros1_bag_converts_to_ros2_types(ros_context, tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Joy
    topic = f'/play_{uuid.uuid4().hex[:6]}/joy'
    msgs = [(topic, 'sensor_msgs/msg/Joy', 1_000_000_000 + i * 10_000_000,
             {'header': {'seq': i, 'stamp': {'sec': 1, 'nanosec': i * 10_000_000}, 'frame_id': 'pad'},
              'axes': [0.5, -float(i)], 'buttons': [1, 0]}) for i in range(5)]
    bag = samples.write_ros1_bag(tmp_path / 'joy.bag', [
        (t, ty, ts, _ros1_fields(f)) for t, ty, ts, f in msgs])
    node = Node(f'play_test_{uuid.uuid4().hex[:6]}', context=ros_context)
    received = []
    node.create_subscription(Joy, topic, received.append,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        rc, out, err = _spin_until_exit(executor, _play(bag))
    finally:
        node.destroy_node()
    assert rc == 0, err
    assert [list(m.axes) for m in received] == [[0.5, -float(i)] for i in range(5)]
    assert received[2].header.frame_id == 'pad' and received[2].header.stamp.nanosec == 20_000_000
    assert list(received[0].buttons) == [1, 0]


def _ros1_fields(fields):
    """Nested dicts -> ROS 1 Noetic rosbags messages (Header with seq)."""
    import numpy as np
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS1_NOETIC)
    T = store.types
    h = fields['header']
    return {'header': T['std_msgs/msg/Header'](seq=h['seq'], stamp=T['builtin_interfaces/msg/Time'](**h['stamp']),
                                               frame_id=h['frame_id']),
            'axes': np.array(fields['axes'], dtype=np.float32),
            'buttons': np.array(fields['buttons'], dtype=np.int32)}


def test_play_loop_until_interrupted(ros_context, tmp_path):
    import signal
    topic = f'/play_{uuid.uuid4().hex[:6]}/loop'
    bag = _bag(tmp_path, topic, n=5, period_ms=10)
    node, executor, received = _subscribe(ros_context, [topic])
    try:
        proc = _play(bag, '--loop', '--rate', '2')
        deadline = time.monotonic() + 60
        while len(received[topic]) < 12 and time.monotonic() < deadline and proc.poll() is None:
            executor.spin_once(timeout_sec=0.01)
        proc.send_signal(signal.SIGINT)
        rc, out, err = _spin_until_exit(executor, proc)
    finally:
        node.destroy_node()
    assert rc == 0, err
    values = [m.data for _, m in received[topic]]
    assert len(values) >= 12 and values[:10] == [0.0, 1.0, 2.0, 3.0, 4.0] * 2
    assert '(interrupted)' in err and 'loops' in err
