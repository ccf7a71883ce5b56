"""Helper module (no tests) for the node tests: the node + a test client in one private context,
spun by one executor in a background thread."""
import collections
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

from vehicle_sim.node.live_bench import spin_in_thread
from vehicle_sim.node import VehicleSimNode
from vehicle_sim.recording import topics as tp
from msg_adapters import outputs as mo


def wait_for(predicate, timeout=5.0, period=0.01):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return bool(predicate())


class Harness:
    """node: VehicleSimNode; client: Node with command publishers and output subscribers."""

    def __init__(self, params=None, model_factory=None):
        self.context = Context()
        rclpy.init(context=self.context)
        overrides = [Parameter(k, value=v) for k, v in (params or {}).items()]
        self.node = VehicleSimNode(context=self.context, parameter_overrides=overrides,
                                   model_factory=model_factory)
        self.client = Node('test_client', namespace='/vehicle', context=self.context)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = {name: self.client.create_publisher(Float64, f'cmd/{name}', qos)
                    for name in ('steering', 'throttle', 'brake')}
        self.last = {}
        self.count = {}
        self.odom_stamps = collections.deque(maxlen=20)
        for key in ('odom', 'imu', 'wheel_states', 'tire_states', 'applied_inputs', 'diagnostics'):
            spec = tp.output_topic(key)
            self.count[key] = 0
            self.client.create_subscription(mo.message_class(spec.type_name), spec.name,
                                            self._store(key), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.client)
        self._spin = spin_in_thread(self.executor)

    def _store(self, key):
        def cb(msg):
            self.last[key] = msg
            self.count[key] += 1
            if key == 'odom':
                st = msg.header.stamp
                self.odom_stamps.append(st.sec * 1_000_000_000 + st.nanosec)
        return cb

    def connected(self, timeout=5.0):
        """Wait until every command publisher matched the node and odom arrives."""
        floats = 'steering' in self.node.inputs.command_channels()
        return wait_for(lambda: (not floats or all(p.get_subscription_count() > 0
                                                   for p in self.pub.values()))
                        and 'odom' in self.last, timeout)

    def send(self, steering=None, throttle=None, brake=None):
        for name, value in (('steering', steering), ('throttle', throttle), ('brake', brake)):
            if value is not None:
                self.pub[name].publish(Float64(data=float(value)))

    def drive(self, seconds, steering=0.0, throttle=0.0, brake=0.0, period=0.02):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.send(steering, throttle, brake)
            time.sleep(period)

    def call(self, srv_type, name, request, timeout=5.0):
        cli = self.client.create_client(srv_type, name)
        assert cli.wait_for_service(timeout_sec=timeout), name
        future = cli.call_async(request)
        assert wait_for(future.done, timeout), f'{name} did not answer'
        return future.result()

    def diag_values(self, status_name):
        arr = self.last.get('diagnostics')
        if arr is None:
            return None
        for st in arr.status:
            if st.name == status_name:
                return {kv.key: kv.value for kv in st.values} | {'_level': st.level, '_message': st.message}
        return None

    def close(self):
        self.node.shutdown()
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.client.destroy_node()
        if self.context.ok():
            rclpy.shutdown(context=self.context)
        self._spin.join(2.0)


def assert_replays_byte_for_byte(bag, out, inputs='auto'):
    """`vehicle-sim replay` of a node bag recorded with the fake model: PASS, and every output
    payload identical to the recorded one (more than 50 compared per topic). inputs: the
    replay's --inputs (auto/applied: the recorded applied inputs; commands: the recorded
    command messages through the adapters)."""
    import json
    from pathlib import Path
    from vehicle_sim.cli import main as cli_main
    fake = Path(__file__).resolve().parent / 'fake_model.py'
    rc = cli_main(['replay', str(bag), '--out', str(out), '--model-factory', f'{fake}:node_factory',
                   '--plots', 'none', '--inputs', inputs])
    entry = json.loads((Path(out) / 'report.json').read_text())['bags'][0]
    assert rc == 0 and entry['status'] == 'pass', entry.get('failed_signals') or entry.get('error')
    assert entry['input_source'] == ('commands' if inputs == 'commands' else 'applied_inputs')
    for topic, (same, compared) in entry['identical_payloads'].items():
        assert compared > 50 and same == compared, topic
