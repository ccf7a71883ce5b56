"""Issue 17, node side: what the node exposes and how it holds up when its interface is
flooded, mistyped or reached from where it should not be (defects 2, 6, 7; docs/NODE.md,
Security and exposure). The node runs the kinematic stand-in (test/fake_model.py)."""
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')

from fake_model import node_factory as fake_factory  # noqa: E402
from test_node_harness import Harness, wait_for  # noqa: E402


@pytest.fixture
def sim():
    h = Harness({}, model_factory=fake_factory)
    try:
        assert h.connected(), 'node and client did not connect'
        yield h
    finally:
        h.close()


FLOOD = 300


@pytest.mark.parametrize('service', ['reset', 'pause'])
def test_a_flood_of_service_requests_is_answered_in_full_and_the_plant_keeps_stepping(sim, service):
    """300 requests sent at once (a client whose own queue holds them: rclpy's default depth
    of 10 drops them on the client side) all get an answer, success, within 10 s (measured
    0.1 s; before the fix 10 of 300 in 20 s), and the node steps on meanwhile. ~/reset
    answers them with coalesced resets run by the stepping thread."""
    from std_srvs.srv import SetBool, Trigger
    from vehicle_sim.node.services import service_qos
    srv_type, request = ((Trigger, Trigger.Request()) if service == 'reset'
                         else (SetBool, SetBool.Request(data=False)))
    cli = sim.client.create_client(srv_type, f'/vehicle/vehicle_sim/{service}',
                                   qos_profile=service_qos(FLOOD))
    assert cli.wait_for_service(timeout_sec=5.0)
    steps = sim.node.stepper.steps_run
    t0 = time.monotonic()
    futures = [cli.call_async(request) for _ in range(FLOOD)]
    assert wait_for(lambda: all(f.done() for f in futures), timeout=10.0), \
        f'{sum(f.done() for f in futures)} of {FLOOD} answered'
    answered_in = time.monotonic() - t0
    assert all(f.result().success for f in futures)
    assert wait_for(lambda: sim.node.stepper.steps_run > steps + 50, timeout=2.0)   # still stepping
    if service == 'reset':
        assert sim.node._resets.requests == FLOOD
        assert 'reset to the initial state' in futures[-1].result().message
    print(f'{FLOOD} {service} requests answered in {answered_in:.2f} s')


def test_a_failing_reset_is_answered_not_left_hanging(sim):
    from std_srvs.srv import Trigger

    def broken():
        raise RuntimeError('cannot reset')
    sim.node.model.reset = broken
    r = sim.call(Trigger, '/vehicle/vehicle_sim/reset', Trigger.Request())
    assert not r.success and r.message == 'reset failed: RuntimeError: cannot reset'


def _commands_status(sim, predicate, timeout=5.0):
    """The latest 'vehicle_sim: commands' status once predicate(status) holds, else the last."""
    wait_for(lambda: predicate(sim.diag_values('vehicle_sim: commands') or {}), timeout=timeout)
    return sim.diag_values('vehicle_sim: commands') or {}


def test_publishers_of_another_type_on_a_command_topic_are_reported(sim, capfd):
    """A std_msgs/String publisher on cmd/throttle and a Float32 one on cmd/steering never
    match the node's Float64 subscriptions; within ~1 s (the diagnostics period; 5 s allowed
    on a loaded machine) /diagnostics says so at WARN with one value per publisher, the log
    has one line each naming topic, found type, expected type and publisher node, and when
    they go away the report clears (the status stays WARN for the command timeout: the
    harness sends no command). The node's own Float64 publishers (the harness) are not
    reported."""
    from rclpy.context import Context
    from rclpy.node import Node
    from std_msgs.msg import Float32, String
    assert _commands_status(sim, lambda s: 'wrong_type_publishers' in s)['wrong_type_publishers'] == '0'
    ctx = Context()            # a participant of its own: one participant holds one type per topic
    rclpy.init(context=ctx)
    try:
        other = Node('careless_controller', namespace='/vehicle', context=ctx)
        wrong = [other.create_publisher(String, 'cmd/throttle', 10),
                 other.create_publisher(Float32, 'cmd/steering', 10)]
        _wrong_types_are_reported_until_they_go(sim, other, wrong)
    finally:
        rclpy.shutdown(context=ctx)
    log = capfd.readouterr().err
    lines = [line for line in log.splitlines() if 'it never matches' in line]
    assert len(lines) == 2, log                     # once each, not once a second
    assert any('/vehicle/cmd/steering: publisher /vehicle/careless_controller sends std_msgs/msg/Float32, '
               'this node expects std_msgs/msg/Float64 (input_convention float64)' in line
               and 'input_convention float32 or float32_normalized takes std_msgs/msg/Float32 there'
               in line for line in lines), lines
    assert any('/vehicle/cmd/throttle: publisher /vehicle/careless_controller sends std_msgs/msg/String'
               in line for line in lines), lines


def _wrong_types_are_reported_until_they_go(sim, other, wrong):
    status = _commands_status(sim, lambda s: s.get('wrong_type_publishers') == '2')
    assert status['wrong_type_publishers'] == '2', status
    assert status['_level'] == b'\x01' and 'publisher(s) of another type' in status['_message']
    assert sorted(v for k, v in status.items() if k.startswith('wrong_type_') and k[-1].isdigit()) == [
        '/vehicle/cmd/steering: std_msgs/msg/Float32 from /vehicle/careless_controller (expects std_msgs/msg/Float64)',
        '/vehicle/cmd/throttle: std_msgs/msg/String from /vehicle/careless_controller (expects std_msgs/msg/Float64)']
    for pub in wrong:
        other.destroy_publisher(pub)
    status = _commands_status(sim, lambda s: s.get('wrong_type_publishers') == '0')
    assert status['wrong_type_publishers'] == '0' and 'another type' not in status['_message'], status


# -- who can reach the plant (defect 2) ------------------------------------------------------
@pytest.mark.parametrize('env, range_after, says', [
    ({}, 'LOCALHOST', 'discovery: LOCALHOST (vehicle_sim default: this host only'),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}, 'SUBNET',
     'discovery: SUBNET (set by ROS_AUTOMATIC_DISCOVERY_RANGE)'),
    ({'ROS_STATIC_PEERS': '192.0.2.7'}, 'LOCALHOST', 'static peers 192.0.2.7'),
    ({'ROS_LOCALHOST_ONLY': '1'}, None, 'LOCALHOST (set by ROS_LOCALHOST_ONLY=1'),
    ({'ROS_DISCOVERY_SERVER': '127.0.0.1:11811'}, None, 'as configured by ROS_DISCOVERY_SERVER'),
])
def test_discovery_defaults_to_this_host_unless_the_user_chose(env, range_after, says):
    """Static peers alone keep LOCALHOST: the peers named are contacted, not the subnet."""
    from vehicle_sim.discovery import apply_discovery_default
    line = apply_discovery_default(env)
    assert env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == range_after
    assert says in line and 'SROS2 security off' in line, line


def _node_process(env, *params):
    import subprocess
    import sys
    from pathlib import Path
    fake = Path(__file__).resolve().parent / 'fake_model.py'
    return subprocess.Popen([sys.executable, '-m', 'vehicle_sim.node', '--ros-args', '-p',
                             f'model_factory:={fake}:node_factory', *params],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _clean_ros_environment():
    import os
    from vehicle_sim.node.live_bench import ros_environment
    env = ros_environment()
    for name in list(env):
        if name.startswith(('ROS_AUTOMATIC_DISCOVERY', 'ROS_STATIC', 'ROS_LOCALHOST', 'ROS_SECURITY',
                            'ROS_DISCOVERY_SERVER')):
            del env[name]
    env['ROS_DOMAIN_ID'] = os.environ['ROS_DOMAIN_ID']
    return env


def test_the_node_started_directly_says_it_listens_on_localhost_only():
    """vehicle_sim_node started with no discovery settings at all (as the README's colcon
    section does) sets LOCALHOST itself and says so in one start-up line. Only inside the
    private network namespace (tools/hermetic): were the default broken, the node would
    otherwise discover the LAN."""
    import signal
    from conftest import in_private_network_namespace
    if not in_private_network_namespace():
        pytest.skip('needs the private network namespace of tools/hermetic (make test)')
    proc = _node_process(_clean_ros_environment())
    lines = []
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if 'discovery:' in line:
                break
        proc.send_signal(signal.SIGINT)      # at once: also a stop during start-up, exit 0
        out, _ = proc.communicate(timeout=30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    said = [line for line in lines if 'discovery:' in line]
    assert said and ('discovery: LOCALHOST (vehicle_sim default: this host only; '
                     'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET opens it to the LAN), ROS_DOMAIN_ID '
                     in said[0]) and 'SROS2 security off' in said[0], ''.join(lines)
    assert proc.returncode == 0, ''.join(lines) + out


@pytest.mark.parametrize('enclave_exists', [True, False])
def test_security_requested_but_impossible_is_one_line_and_no_start(tmp_path, enclave_exists):
    """ROS_SECURITY_ENABLE=true, Enforce: with this middleware (the PyPI wheels' Fast DDS has
    no DDS security plugins) the participant cannot be secured, so the node refuses to start
    -- exit 1, one line saying why -- rather than run unsecured; likewise when the enclave is
    missing from the keystore (rcl refuses it)."""
    keystore = tmp_path / 'keystore'
    (keystore / 'enclaves' / ('vehicle' if enclave_exists else 'other')).mkdir(parents=True)
    env = _clean_ros_environment() | {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
                                      'ROS_SECURITY_KEYSTORE': str(keystore)}
    proc = _node_process(env, '--enclave', '/vehicle')
    out, _ = proc.communicate(timeout=60.0)
    ours = [line for line in out.splitlines() if line.startswith('vehicle_sim_node:')]
    assert proc.returncode == 1 and len(ours) == 1 and 'Traceback' not in out, out
    assert ours[0].startswith('vehicle_sim_node: SROS2 security requested (strategy Enforce, '
                              f'keystore {keystore}) but not possible: '), ours[0]
    if enclave_exists:
        assert "This Fast DDS version doesn't have the security libraries" in ours[0]
        assert 'built without the DDS security plugins' in ours[0]


def _policy_rules():
    """config/sros2/vehicle_sim_policy.xml -> {enclave: {(element, rule): {absolute names}}}."""
    import xml.etree.ElementTree as ET
    from pathlib import Path
    root = ET.parse(Path(__file__).resolve().parent.parent / 'config' / 'sros2'
                    / 'vehicle_sim_policy.xml').getroot()
    rules = {}
    for enclave in root.iter('enclave'):
        grants = rules.setdefault(enclave.get('path'), {})
        for profile in enclave.iter('profile'):
            ns, node = profile.get('ns').rstrip('/'), profile.get('node')
            for group in profile:
                for rule, verdict in group.attrib.items():
                    assert verdict == 'ALLOW'
                    for item in group:
                        name = item.text.strip()
                        name = (f'{ns}/{node}/{name[1:]}' if name.startswith('~') else
                                name if name.startswith('/') else f'{ns}/{name}')
                        grants.setdefault((group.tag, rule), set()).add(name)
    return rules


def test_the_sros2_policy_lets_only_the_controller_enclave_command_the_plant():
    """The shipped policy covers the node's whole interface (every convention's command
    topics and /initialpose, every output, ~/reset, ~/pause, ~/step) and grants publishing commands and calling the
    services to exactly one other enclave, /vehicle/controller."""
    from vehicle_sim.recording import topics as tp
    rules = _policy_rules()
    plant, controller = rules['/vehicle/vehicle_sim'], rules['/vehicle/controller']
    commands = {tp.resolve(s.name) for c in tp.INPUT_CONVENTIONS for s in tp.command_topics(c)}
    commands.add(tp.INITIAL_POSE_TOPIC.name)          # placing the car is a command too
    outputs = {tp.resolve(s.name) for s in tp.OUTPUT_TOPICS + tp.GRAPH_TOPICS}
    services = {'/vehicle/vehicle_sim/reset', '/vehicle/vehicle_sim/pause',
                '/vehicle/vehicle_sim/step', '/vehicle/vehicle_sim/set_parameters'}
    assert plant[('topics', 'subscribe')] == commands
    assert outputs <= plant[('topics', 'publish')] and not commands & plant[('topics', 'publish')]
    assert services <= plant[('services', 'reply')]
    assert commands <= controller[('topics', 'publish')] and services <= controller[('services', 'request')]
    assert controller[('services', 'request')] <= plant[('services', 'reply')]
    assert outputs <= controller[('topics', 'subscribe')]
    allowed = {name for name, grants in rules.items()
               if commands & grants.get(('topics', 'publish'), set())
               or services & grants.get(('services', 'request'), set())}
    assert allowed == {'/vehicle/controller'}
