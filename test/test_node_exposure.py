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
