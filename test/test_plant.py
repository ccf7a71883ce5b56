"""vehicle_sim.plant: the one output schedule of node, run and replay (stamps, periods,
phases, the initial state, resets), against the kinematic stand-in."""
import numpy as np
import pytest

from fake_model import FakeModel
from msg_adapters.encode import OutputEncoder
from vehicle_sim.plant import (APPLIED_LOG, PUBLISHED_APPLIED, Plant, live_streams, state_streams,
                               stream)

H = 2_000_000          # ns


def _plant(streams, t0_ns=0, encoder=None):
    return Plant(FakeModel(step=0.002), encoder or OutputEncoder(), streams, H, t0_ns)


def _run(plant, n, throttle=0.3):
    return [plant.step(0.1, throttle, 0.0) for _ in range(n)]


def test_streams_are_due_every_period_from_their_phase_stamped_after_the_step():
    plant = _plant([stream('odom', 5), stream('imu', 4, phase=2)], t0_ns=1_000)
    due = _run(plant, 12)
    odom = [(k + 1, t) for k, d in enumerate(due) for name, t, _ in d if name == 'odom']
    imu = [k + 1 for k, d in enumerate(due) for name, _, _ in d if name == 'imu']
    assert odom == [(5, 1_000 + 5 * H), (10, 1_000 + 10 * H)]
    assert imu == [2, 6, 10]


def test_the_applied_inputs_log_is_stamped_with_the_step_start_and_holds_what_the_step_used():
    plant = _plant(state_streams(('odom',), period=2))
    due = _run(plant, 3)
    assert [[(n, t) for n, t, _ in d] for d in due] == [
        [(APPLIED_LOG, 0)], [(APPLIED_LOG, H), ('odom', 2 * H)], [(APPLIED_LOG, 2 * H)]]
    assert due[0][0][2] == OutputEncoder().encode_applied(0.1, 0.3, 0.0)


def test_the_bytes_are_the_encoders_and_the_initial_state_is_stamped_t0():
    plant = _plant(state_streams(('odom', 'wheel_states')), t0_ns=7 * H)
    ref_model, ref = FakeModel(step=0.002), OutputEncoder()
    first = plant.initial()
    assert [(n, t) for n, t, _ in first] == [('odom', 7 * H), ('wheel_states', 7 * H)]
    assert first[0][2] == ref.encode('odom', ref_model.outputs, 7 * H)
    ref.encode('wheel_states', ref_model.outputs, 7 * H)
    for k in range(1, 4):
        got = dict((n, p) for n, _, p in plant.step(0.1, 0.3, 0.0))
        ref_model.set_inputs(0.1, 0.3, 0.0)
        ref_model.step()
        t = (7 + k) * H
        assert got['odom'] == ref.encode('odom', ref_model.outputs, t)
        assert got['wheel_states'] == ref.encode('wheel_states', ref_model.outputs, t)


def test_a_reset_keeps_time_going_and_restarts_the_model_and_the_output_history():
    plant = _plant(state_streams(('wheel_states',)))
    _run(plant, 10)
    plant.reset()
    assert plant.model.step_count == 0 and plant.steps == 10 and plant.time_ns == 10 * H
    (_, _, _), (name, t, payload) = plant.step(0.1, 0.3, 0.0)
    fresh = _plant(state_streams(('wheel_states',)))
    fresh_model_first = fresh.step(0.1, 0.3, 0.0)[1][2]
    assert (name, t) == ('wheel_states', 11 * H)
    # the same state as a fresh plant's first step; only the stamp differs
    assert len(payload) == len(fresh_model_first) and payload != fresh_model_first
    decode = fresh.encoder.template('wheel_states').decode
    assert np.array_equal(decode([payload])[0], decode([fresh_model_first])[0], equal_nan=True)
    plant.reset(pose=(5.0, 1.0, 0.5), speed=2.0)
    assert plant.steps == 11 and plant.model.x == 5.0 and plant.model.v == 2.0


def test_the_live_schedule_couples_tf_to_odom_and_switches_clock_and_the_log():
    div = dict(odom=5, imu=5, wheel_states=5, tire_states=5, applied_inputs=5, clock=1)
    from msg_adapters.outputs import OutputMessages
    from msg_adapters.tf import TransformMessages
    plant = _plant(live_streams(div, publish_tf=True, publish_clock=True, log_applied=True),
                   encoder=OutputEncoder(OutputMessages(), TransformMessages()))
    names = [[n for n, _, _ in d] for d in _run(plant, 5)]
    assert names[0] == [APPLIED_LOG, 'clock']
    assert names[4] == [APPLIED_LOG, 'odom', 'tf', 'imu', 'wheel_states', 'tire_states',
                        PUBLISHED_APPLIED, 'clock']
    plant.set_streams(live_streams(dict(div, odom=0), publish_tf=True, publish_clock=False,
                                   log_applied=False))
    assert [n for n, _, _ in _run(plant, 5)[4]] == ['imu', 'wheel_states', 'tire_states',
                                                    PUBLISHED_APPLIED]
    plant.set_period('odom', 1)
    assert [n for n, _, _ in plant.step(0.0, 0.0, 0.0)] == ['odom']
    with pytest.raises(ValueError, match='unique'):
        plant.set_streams([stream('odom', 1), stream('odom', 2)])
