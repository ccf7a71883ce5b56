"""Block stepping (issue 16): VehicleModel.step_block (stepper.model_call MODE_BLOCK) and
Plant.step_block, as run_lockstep uses them for open-loop StepInputs, give bit for bit what
set_inputs + step one step at a time give: the whole VehicleData record, the Python mirrors,
the outputs after every step (the block's output rows), the divergence report, and every
(stream, stamp, bytes) handed to the sink, one message at a time or as OutputBatches to a
bag, resets and placements inside a block included."""
import copy
import math

import numpy as np
import pytest

from msg_adapters.encode import OutputEncoder
from msg_adapters.outputs import OutputMessages
from msg_adapters.tf import TransformMessages
from vehicle_sim.model import ModelDiverged, VehicleModel, load_vehicle_config
from vehicle_sim.model import ModelOutputs
from vehicle_sim.model.layout import BLOCK_CAPACITY
from vehicle_sim.model.outputs import OUTPUT_COLUMNS, OUTPUT_FIELDS, OUTPUT_SIZE
from vehicle_sim.model.stepper import clamp_inputs
from vehicle_sim.plant import APPLIED_LOG, PUBLISHED_APPLIED, Plant, live_streams, state_streams, stream
from vehicle_sim.replay.lockstep import ModelDivergedDuringReplay, StepInputs, run_lockstep

H_NS = 2_000_000


def _hostile_inputs(n, seed=1):
    """Inputs that change every step, hold for a while, leave the physical range (lock,
    0..1), are non-finite, and flip 0.0 / -0.0 (equal values, other bytes)."""
    rng = np.random.default_rng(seed)
    u = np.column_stack([rng.uniform(-0.6, 0.6, n), rng.uniform(-0.2, 0.7, n), rng.uniform(-0.2, 0.3, n)])
    u[40:90] = u[40]                              # held
    u[100:110, 0] = 1e3                           # beyond the steering lock
    u[110:115, 0] = -1e3
    u[120, 0], u[121, 1], u[122, 2], u[123] = np.nan, np.inf, -np.inf, np.nan
    u[130:134, 1] = (-0.0, 0.0, -0.0, 0.0)
    u[140:150, 1] = 7.0
    u[150:160, 2] = -1.0
    # -0.0 in force (after 0.3), then after the reset at 200 (lockstep tests) 0.0: equal
    # values, so the applied message keeps -0.0's bytes (OutputEncoder.applied_bytes)
    u[170], u[171:210] = (0.3, 0.0, 0.0), (-0.0, 0.0, 0.0)
    u[200:210, 0] = 0.0
    return u


def _record(model):
    """Every field of the model's VehicleData except the block's own scratch."""
    d = model._D
    return {f: d[f].tobytes() for f in d.dtype.names if not f.startswith('block_')}


def _mirrors(model):
    return (model._inputs_t, model._sw_rate, model.powertrain.gear_index, model.inputs)


def _per_step(model, rows):
    """The outputs after each step, one row per step (model.output_row)."""
    outputs = []
    for sw, th, br in rows.tolist():
        model.set_inputs(sw, th, br)
        model.step()
        outputs.append(model.output_row.copy())
    return np.array(outputs).reshape(-1, OUTPUT_SIZE)


def _applied(outputs):
    o = ModelOutputs.of_rows(outputs)
    return np.column_stack((o.applied_steering_wheel_angle, o.applied_throttle, o.applied_brake))


def _actuated_config():
    cfg = copy.deepcopy(load_vehicle_config('sedan_macpherson'))
    cfg['actuators']['steering'].update({'dead_time': 0.01, 'time_constant': 0.05})
    cfg['actuators']['throttle'].update({'rate_limit': 2.0})
    return cfg


@pytest.mark.parametrize('config', ['sedan_macpherson', 'actuated'])
def test_a_block_is_bit_identical_to_set_inputs_and_step_each_row(config):
    cfg = _actuated_config() if config == 'actuated' else config
    a, b = VehicleModel(cfg, initial_speed=12.0), VehicleModel(cfg, initial_speed=12.0)
    assert a.actuated == (config == 'actuated')
    for m in (a, b):                         # a steering wheel rate in force before the block
        m.set_inputs(0.05, 0.2, 0.0, steering_wheel_rate=0.7)
        m.step()
    rows = _hostile_inputs(2 * BLOCK_CAPACITY + 37)        # several compiled calls
    rows[0] = (0.05, 0.2, 0.0)                 # the same inputs: only the rate comes to 0
    ref = _per_step(a, rows)
    got = np.full((len(rows), OUTPUT_SIZE), np.nan)
    b.step_block(rows, got)
    assert got.tobytes() == ref.tobytes()                  # all outputs (the inputs in force), each step
    assert _record(b) == _record(a)
    assert _mirrors(b) == _mirrors(a)
    assert b._sw_rate == 0.0
    b.step_block(rows[:0])                                 # an empty block changes nothing
    assert _record(b) == _record(a)


def test_the_compiled_clamp_is_the_python_one():
    """set_inputs runs clamp_inputs in Python, the block its compiled copy: the commands in
    force after each row of edge values are the Python clamp's, bit for bit."""
    m = VehicleModel('sedan_macpherson')
    lock = m._lock
    edge = [-0.0, 0.0, 1.0, -1.0, 0.5, 1.0000000001, -1e-300, lock, -lock, math.nextafter(lock, 2 * lock),
            -math.nextafter(lock, 2 * lock), math.nan, math.inf, -math.inf, 1e308]
    rng = np.random.default_rng(3)
    rows = np.array([[rng.choice(edge), rng.choice(edge), rng.choice(edge)] for _ in range(400)])
    outputs = np.empty((len(rows), OUTPUT_SIZE))
    m.step_block(rows, outputs)
    old = (0.0, 0.0, 0.0)
    for row, got in zip(rows.tolist(), _applied(outputs).tolist()):
        new = clamp_inputs(lock, old, *row)
        if new != old:
            old = new
        assert np.array(got).tobytes() == np.array(old).tobytes()


def test_a_row_of_outputs_names_every_model_output_in_its_place():
    """OUTPUT_COLUMNS is the layout of model.output_row (a view of the out_* fields) and of
    the block's rows (stepper.record_outputs writes them one by one): each field of
    ModelOutputs.of_rows is that field of ModelOutputs after the step, bit for bit."""
    a, b = VehicleModel('sedan_macpherson', initial_speed=9.0), VehicleModel('sedan_macpherson', initial_speed=9.0)
    rows = _hostile_inputs(300, seed=5)
    outputs = np.empty((len(rows), OUTPUT_SIZE))
    b.step_block(rows, outputs)
    named = ModelOutputs.of_rows(outputs)
    assert sum(np.size(np.zeros(shape)) for _, shape, _ in OUTPUT_FIELDS) == OUTPUT_SIZE == len(a.output_row)
    for i, (sw, th, br) in enumerate(rows.tolist()):
        a.set_inputs(sw, th, br)
        a.step()
        for name in OUTPUT_COLUMNS:
            assert np.asarray(getattr(named, name)[i]).tobytes() == getattr(a.outputs, name).tobytes(), (i, name)
    assert np.shares_memory(a.output_row, a.outputs.tire_mz)     # a view: no copy to go stale


def _diverging(integrator='euler'):
    return VehicleModel('sedan_macpherson', integrator=integrator, step=0.02, initial_speed=25.0)


def test_a_divergence_inside_a_block_reports_the_step_and_state_of_the_per_step_path():
    rows = np.tile([3.0, 0.5, 0.0], (400, 1))
    rows[::3, 1] = 0.4
    a, b = _diverging(), _diverging()
    for i, (sw, th, br) in enumerate(rows.tolist()):
        a.set_inputs(sw, th, br)
        try:
            a.step()
        except ModelDiverged as err:
            expected = (i, str(err), err.time)
            break
    else:
        pytest.fail('the reference run did not diverge')
    assert expected[0] > 3                              # inside the block, not at its start
    outputs = np.zeros((len(rows), OUTPUT_SIZE))
    with pytest.raises(ModelDiverged) as info:
        b.step_block(rows, outputs)
    assert (info.value.steps, str(info.value), info.value.time) == expected
    assert _record(b) == _record(a) and _mirrors(b) == _mirrors(a)
    assert outputs[:expected[0]].tobytes() == _per_step(_diverging(), rows[:expected[0]]).tobytes()


class PerStepPlant(Plant):
    """The reference: run_lockstep's one-step-at-a-time path."""
    steps_in_blocks = False


def _lockstep(plant_class, streams, blocks, resets=frozenset(), placements=None, model=None):
    model = model or VehicleModel('sedan_macpherson', initial_speed=8.0)
    encoder = OutputEncoder(OutputMessages(), TransformMessages())
    h_ns = round(model.step_size * 1e9)
    plant = plant_class(model, encoder, streams, h_ns, t0_ns=5 * h_ns)
    sent = []
    error = None
    try:
        run_lockstep(plant, blocks, lambda name, t, payload: sent.append((name, t, bytes(payload))),
                     resets=resets, placements=placements)
    except ModelDivergedDuringReplay as err:
        error = str(err)
    return sent, error, _record(model), plant.steps


def _blocks(rows, sizes):
    out, i = [], 0
    for n in sizes:
        r = rows[i:i + n]
        out.append(StepInputs(r[:, 0].copy(), r[:, 1].copy(), r[:, 2].copy()))
        i += n
    return out


SCHEDULES = {
    # the replay's: the applied inputs every step, the state at 50 Hz with phases
    'replay': state_streams(('odom', 'imu', 'wheel_states', 'tire_states'), period=10, phase=3),
    # the node's: the applied inputs also published at its own rate (encoded only where due)
    'live': live_streams({'odom': 5, 'imu': 2, 'wheel_states': 0, 'tire_states': 7,
                          'applied_inputs': 3, 'clock': 0}, publish_tf=True, publish_clock=False),
    'applied only': state_streams((), log_applied=True),
    'every step': state_streams(('odom',), period=1),
    # a key in two streams (its values keep state): one step at a time
    'one key twice': state_streams(('odom', 'wheel_states'), period=5) + (
        stream('wheel_states', 3, name='wheel_states_fast'),),
}


@pytest.mark.parametrize('schedule', sorted(SCHEDULES))
def test_lockstep_in_blocks_hands_the_sink_the_same_messages(schedule):
    streams = SCHEDULES[schedule]
    rows = _hostile_inputs(900, seed=7)
    blocks = _blocks(rows, (5, 300, 1, 0, 594))
    resets = frozenset({2, 150, 200, 306, 600})             # inside blocks, at a block's start
    placements = {150: ((3.0, -1.0, 0.4), 2.0), 420: ((0.0, 5.0, -1.2), 6.5), 900: ((1.0, 1.0, 0.0), 0.0)}
    ref = _lockstep(PerStepPlant, streams, blocks, resets, placements)
    got = _lockstep(Plant, streams, blocks, resets, placements)
    assert ref[1] is None and got[1] is None
    assert any(name == APPLIED_LOG for name, _, _ in ref[0])
    if schedule == 'live':
        assert any(name == PUBLISHED_APPLIED for name, _, _ in ref[0])
    assert len(got[0]) == len(ref[0])
    assert got[0] == ref[0]
    assert got[2] == ref[2] and got[3] == ref[3] == 900


def test_a_divergence_inside_a_block_reports_the_same_time_after_the_same_messages():
    rows = np.tile([3.0, 0.5, 0.0], (400, 1))
    rows[::3, 1] = 0.4
    streams = state_streams(('odom', 'wheel_states'), period=4, phase=1)
    blocks = _blocks(rows, (2, 398))
    ref = _lockstep(PerStepPlant, streams, blocks, resets=frozenset({1}), model=_diverging())
    got = _lockstep(Plant, streams, blocks, resets=frozenset({1}), model=_diverging())
    assert ref[1] is not None and 'model failed at simulation time' in ref[1]
    assert got[1] == ref[1]
    assert got[0] == ref[0] and got[2] == ref[2]


def test_a_plant_with_a_sensor_model_or_a_model_without_blocks_steps_one_at_a_time():
    from fake_model import FakeModel
    assert not Plant(FakeModel(step=0.002), OutputEncoder(), state_streams(('odom',)), H_NS).steps_in_blocks
    model = VehicleModel('sedan_macpherson')
    assert Plant(model, OutputEncoder(), state_streams(('odom',)), H_NS).steps_in_blocks


def _bag(tmp_path, name, plant_class, streams, blocks, resets=frozenset(), placements=None, model=None):
    """run_lockstep into a bag through the replay's sink (pipeline._Sink: batches to
    BagWriter.write_columns where the plant makes them) with every stream captured for a
    reference at every 7th step; (bag bytes, metadata, captures, error)."""
    from types import SimpleNamespace
    from vehicle_sim.recording.writer import BagWriter
    from vehicle_sim.replay.pipeline import _ReferenceCapture, _Sink
    model = model or VehicleModel('sedan_macpherson', initial_speed=8.0)
    h_ns = round(model.step_size * 1e9)
    plant = plant_class(model, OutputEncoder(OutputMessages(), TransformMessages()), streams, h_ns,
                        t0_ns=5 * h_ns)
    ref_t = (np.arange(0, 1000, 7) * h_ns + 5 * h_ns + h_ns // 2).astype(np.int64)
    writer = BagWriter(tmp_path / name / 'bag', chunk_size=50_000)
    route = {s.name: (writer.add_topic('/' + s.name, 'std_msgs/msg/Float64MultiArray'),
                      _ReferenceCapture('T', SimpleNamespace(stamp_ns=ref_t, log_ns=ref_t)))
             for s in streams}
    error = None
    try:
        run_lockstep(plant, blocks, _Sink(writer, route), resets=resets, placements=placements)
    except ModelDivergedDuringReplay as err:
        error = str(err)
    finally:
        writer.close()
    bag = tmp_path / name / 'bag'
    return ((bag / 'bag_0.mcap').read_bytes(), (bag / 'metadata.yaml').read_bytes(),
            {n: _listed(capture.result()) for n, (_, capture) in route.items()}, error)


def _listed(result):
    type_name, times, payloads = result
    return type_name, times, list(payloads)


@pytest.mark.parametrize('schedule', ['replay', 'live'])
def test_batches_to_a_bag_write_the_bag_and_captures_of_the_per_step_path(tmp_path, schedule):
    """The replay's output side end to end: OutputBatches laid out as MCAP records by
    BagWriter.write_columns (chunks of 50 kB: many boundaries) and the reference captures fed
    rows give the bag and the kept samples that one message at a time gives."""
    streams = SCHEDULES[schedule]
    rows = _hostile_inputs(900, seed=11)
    blocks = _blocks(rows, (3, 500, 397))
    resets, placements = frozenset({100, 503}), {250: ((1.0, 2.0, 0.3), 4.0)}
    ref = _bag(tmp_path, 'ref', PerStepPlant, streams, blocks, resets, placements)
    got = _bag(tmp_path, 'got', Plant, streams, blocks, resets, placements)
    assert ref[3] is None and got[3] is None
    assert got[0] == ref[0] and got[1] == ref[1]
    assert got[2] == ref[2]
    assert all(len(ref[2][s.name][1]) > 50 for s in streams if s.period)   # something was kept


def test_a_divergence_inside_a_batch_leaves_a_complete_bag_with_every_output_of_the_steps_run(tmp_path):
    from vehicle_sim.recording.writer import bag_status
    rows = np.tile([3.0, 0.5, 0.0], (400, 1))
    streams = state_streams(('odom', 'wheel_states'), period=4, phase=1)
    ref = _bag(tmp_path, 'ref', PerStepPlant, streams, _blocks(rows, (400,)), model=_diverging())
    got = _bag(tmp_path, 'got', Plant, streams, _blocks(rows, (400,)), model=_diverging())
    assert ref[3] is not None and got[3] == ref[3]
    assert got[0] == ref[0] and got[1] == ref[1] and got[2] == ref[2]
    assert bag_status(tmp_path / 'got' / 'bag') is None
    assert b'/odom' in got[1] and b'message_count: 0' not in got[1].split(b'/odom')[1][:400]


def test_stamps_at_the_end_of_builtin_time_are_handed_one_step_at_a_time_up_to_the_refused_one():
    """A bag whose time runs past 2**31 s (int32 seconds of builtin_interfaces/Time): the
    messages before the first stamp CDR cannot carry are handed over, then encode's error,
    as step() gives them."""
    import struct
    streams = SCHEDULES['replay']
    rows = _hostile_inputs(900, seed=3)
    results = []
    for plant_class in (PerStepPlant, Plant):
        model = VehicleModel('sedan_macpherson', initial_speed=8.0)
        h_ns = round(model.step_size * 1e9)
        plant = plant_class(model, OutputEncoder(OutputMessages()), streams, h_ns,
                            t0_ns=(1 << 31) * 1_000_000_000 - 600 * h_ns)
        sent = []
        with pytest.raises(struct.error):
            run_lockstep(plant, _blocks(rows, (900,)), lambda name, t, p: sent.append((name, t, bytes(p))))
        results.append(sent)
    assert len(results[0]) > 600 and results[1] == results[0]
