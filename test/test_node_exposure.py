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
    from vehicle_sim.services import service_qos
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
