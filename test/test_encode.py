"""msg_adapters.encode: the in-place CDR templates give exactly the bytes of the message path
(rclpy message -> canonical CDR, msg_adapters.cdr) for every recorded output type."""
import math

import numpy as np
import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable')

from fake_model import ModelOutputs  # noqa: E402
from msg_adapters import outputs as mo  # noqa: E402
from msg_adapters.encode import CdrTemplate, OutputEncoder  # noqa: E402

FIELDS = ('position', 'orientation', 'velocity', 'angular_velocity', 'imu_specific_force',
          'imu_angular_velocity', 'wheel_spin_angle', 'wheel_spin_rate', 'wheel_drive_torque',
          'wheel_brake_torque', 'steer_angle', 'suspension_travel') + mo.TIRE_FIELDS
SCALARS = ('applied_steering_wheel_angle', 'applied_throttle', 'applied_brake')
SPECIAL = (0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, 1.7976931348623157e308)


def _sources(**frames):
    sources = [mo.OutputMessages(**frames)]
    try:
        from msg_adapters.tf import TransformMessages
    except ImportError:          # tf2_msgs not built: the other types are still checked
        return sources
    tf_frames = {k: v for k, v in frames.items() if k in ('odom_frame', 'base_frame')}
    return sources + [TransformMessages(**tf_frames)]


def _random_outputs(rng, out):
    for name in FIELDS + SCALARS:
        a = getattr(out, name)
        a[...] = rng.normal(0.0, 10.0 ** rng.integers(-6, 6), np.shape(a))
        if rng.random() < 0.2:       # now and then a value CDR must carry bit for bit
            a.flat[rng.integers(a.size)] = SPECIAL[rng.integers(len(SPECIAL))]
    return out


def _reference(sources, key, out, t_ns):
    for source in sources:
        if key in source.layouts:
            msg = source.fill_tf(out, t_ns) if key == 'tf' else source.fill(key, out, t_ns)
            return mo.serialize(msg)
    raise KeyError(key)


@pytest.mark.parametrize('frames', [{}, {'odom_frame': 'car_7/odom', 'base_frame': 'car_7/base',
                                         'imu_frame': 'i'}], ids=['default frames', 'other frames'])
def test_every_output_type_encodes_to_the_canonical_cdr_of_its_message_byte_for_byte(frames):
    """400 samples of random values (and NaN, +-inf, -0.0, subnormals), irregular stamps up to
    ~68 years, a reset midway: the bytes must be equal, no tolerance (bags are compared by byte)."""
    rng = np.random.default_rng(16)
    encoder = OutputEncoder(*_sources(**frames))
    reference = _sources(**frames)
    keys = encoder.keys()
    assert {'odom', 'imu', 'wheel_states', 'tire_states', 'applied_inputs', 'clock'} <= set(keys)
    out, t_ns = ModelOutputs(), 0
    for i in range(400):
        with np.errstate(over='ignore', invalid='ignore'):   # huge random values
            _random_outputs(rng, out)
        t_ns += int(rng.integers(1, 2_000_000_000)) * (1 if i != 200 else 1_000_000_000)
        if i == 300:
            encoder.reset()
            for source in reference:
                source.reset()
        for key in keys:
            with np.errstate(over='ignore', invalid='ignore'):
                mine = encoder.encode(key, out, t_ns)
                theirs = _reference(reference, key, out, t_ns)
            assert mine == theirs, (key, i)


def test_applied_inputs_from_three_values_equal_the_message_path():
    encoder, om = OutputEncoder(), mo.OutputMessages()
    for values in [(0.0, 0.0, 0.0), (-7.5, 1.0, 0.25), (math.nan, -0.0, 1e-300)]:
        assert encoder.encode_applied(*values) == mo.serialize(om.set_applied_inputs(*values))


def test_a_field_the_template_cannot_locate_is_refused_at_construction():
    """Two layout entries naming the same field leave one sentinel unfindable: ValueError, not
    a template that writes a wrong byte."""
    msg = mo.OutputMessages().odom
    with pytest.raises(ValueError, match='cannot locate'):
        CdrTemplate(msg, (('pose.pose.position', 'xyz'), ('pose.pose.position', 'xyz')),
                    mo.stamp_getter('odom'))


def test_float64_command_bytes_equal_the_jazzy_serialisation():
    from msg_adapters.cdr import float64_message, typestore
    store = typestore()
    f64 = store.types['std_msgs/msg/Float64']
    for v in (0.0, -0.0, -1.5, 1e300, math.nan, math.inf):
        assert float64_message(v) == bytes(store.serialize_cdr(f64(data=v), 'std_msgs/msg/Float64'))


def test_decode_reads_back_the_values_and_stamps_of_encoded_payloads():
    rng = np.random.default_rng(7)
    encoder = OutputEncoder()
    out, payloads, expected, stamps = ModelOutputs(), [], [], []
    for i in range(50):
        _random_outputs(rng, out)
        t_ns = 1_700_000_000_000_000_000 + i * 2_000_000
        payloads.append(encoder.encode('odom', out, t_ns))
        expected.append(mo.OutputMessages().values('odom', out, t_ns).copy())
        stamps.append(t_ns)
    values, got_stamps = encoder.template('odom').decode(payloads)
    np.testing.assert_array_equal(values.view(np.uint64), np.array(expected).view(np.uint64))
    np.testing.assert_array_equal(got_stamps, stamps)


def test_decode_refuses_payloads_with_another_layout_so_the_reader_deserializes_them():
    """Another frame id (same length or not) or a different label is not the template: None."""
    template = OutputEncoder().template('odom')
    other = OutputEncoder(mo.OutputMessages(odom_frame='odon')).encode('odom', ModelOutputs(), 0)
    longer = OutputEncoder(mo.OutputMessages(odom_frame='map_1')).encode('odom', ModelOutputs(), 0)
    mine = OutputEncoder().encode('odom', ModelOutputs(), 0)
    assert template.decode([mine]) is not None
    assert template.decode([mine, other]) is None and template.decode([longer]) is None


def test_decode_refuses_any_byte_changed_outside_the_values_and_the_stamp():
    """The fixed bytes are compared as runs of slices: every byte of every run counts (a
    flipped byte anywhere but in a value or the stamp gives None), the values and the stamp
    do not (any bytes there decode)."""
    encoder = OutputEncoder(*_sources())
    for key in encoder.keys():
        template = encoder.template(key)
        good = bytes(template._buf)
        variable = set((template.value_offsets[:, None] + np.arange(8)).ravel().tolist())
        if template.stamp_offset is not None:
            variable |= set(range(template.stamp_offset, template.stamp_offset + 8))
        for at in range(len(good)):
            bad = bytearray(good)
            bad[at] ^= 0x5A
            refused = template.decode([good, bytes(bad)]) is None
            assert refused == (at not in variable), (key, at)


def test_applied_bytes_of_the_outputs_follow_their_values_and_are_reused_while_unchanged():
    encoder, out = OutputEncoder(), ModelOutputs()
    out.applied_throttle[()] = 0.25
    first = encoder.applied_of(out)
    assert first == mo.serialize(mo.OutputMessages().fill('applied_inputs', out, 0))
    assert encoder.applied_of(out) is first
    out.applied_brake[()] = 0.5
    assert encoder.applied_of(out) == encoder.encode_applied(0.0, 0.25, 0.5) != first


def test_a_restarted_encoder_keeps_nothing_from_before_as_one_just_built():
    """A replay worker reuses one encoder for bag after bag (restart() between): a bag
    starting at 0.0 after one that ended at -0.0 gets 0.0's bytes, as in a fresh process
    (without the restart the kept -0.0 bytes would be reused: values compare equal)."""
    reused, fresh = OutputEncoder(), OutputEncoder()
    negative = reused.applied_bytes((-0.0, 0.0, 0.0))
    assert reused.applied_bytes((0.0, 0.0, 0.0)) is negative            # kept, as documented
    reused.restart()
    assert reused.applied_bytes((0.0, 0.0, 0.0)) == fresh.applied_bytes((0.0, 0.0, 0.0)) != negative
    reused.applied_bytes((-0.0, 0.0, 0.0))
    reused.restart()
    table, run = reused.applied_rows(np.zeros((3, 3)))
    assert [table[k].tobytes() for k in run] == [fresh.applied_bytes((0.0, 0.0, 0.0))] * 3


def _random_rows(rng, n):
    """n random samples as rows of model outputs (OUTPUT_COLUMNS), with the special values."""
    from vehicle_sim.model.outputs import OUTPUT_SIZE
    rows = rng.normal(0.0, 1.0, (n, OUTPUT_SIZE)) * 10.0 ** rng.integers(-6, 6, (n, OUTPUT_SIZE))
    special = rng.random((n, OUTPUT_SIZE)) < 0.02
    rows[special] = rng.choice(SPECIAL, int(special.sum()))
    return rows


class _SampleValues:
    """The message values of one sample at a time as LAYOUTS defines them, written out here
    as the specification (the adapters form them for one sample and for rows with one
    function): the fields in layout order; wheel_states' steer and suspension velocities the
    backward difference over the previous sample, 0 after a reset or while time stands still."""

    def __init__(self):
        self.previous = None

    def __call__(self, key, rows, i, t_ns):
        from vehicle_sim.model.outputs import OUTPUT_COLUMNS
        o = {name: np.atleast_1d(rows[i, column]) for name, column in OUTPUT_COLUMNS.items()}
        if key in ('odom', 'tf'):
            fields = ('position', 'orientation', 'velocity', 'angular_velocity')[:2 if key == 'tf' else 4]
            return np.concatenate([o[f] for f in fields])
        if key == 'imu':
            return np.concatenate([o['orientation'], o['imu_angular_velocity'], o['imu_specific_force']])
        if key == 'tire_states':
            return np.column_stack([o[f] for f in mo.TIRE_FIELDS]).ravel()
        if key == 'applied_inputs':
            return np.concatenate([o['applied_steering_wheel_angle'], o['applied_throttle'], o['applied_brake']])
        if key == 'clock':
            return np.zeros(0)
        position = np.concatenate([o['wheel_spin_angle'], o['steer_angle'], o['suspension_travel']])
        velocity = np.concatenate([o['wheel_spin_rate'], np.zeros(8)])
        if self.previous is not None and t_ns > self.previous[0]:
            velocity[4:] = (position[4:] - self.previous[1]) * (1_000_000_000 / (t_ns - self.previous[0]))
        self.previous = (t_ns, position[4:].copy())
        effort = np.concatenate([o['wheel_drive_torque'] + o['wheel_brake_torque'], np.full(8, math.nan)])
        return np.concatenate([position, velocity, effort])


@pytest.mark.parametrize('frames', [{}, {'odom_frame': 'car_7/odom', 'base_frame': 'car_7/base'}],
                         ids=['default frames', 'other frames'])
def test_rows_of_samples_encode_to_the_bytes_of_one_sample_at_a_time(frames):
    """Plant.batch's path (the values of many samples at once from rows of model outputs,
    CdrTemplate.encode_rows) against encode() of the specified values one sample at a time,
    for every output type:
    600 random samples with NaN, +-inf, -0.0, subnormals, stamps that sometimes stand still
    (the wheel_states differences are then 0), negative and ~68-year stamps, in batches of
    odd sizes with a reset between two: the same bytes."""
    from vehicle_sim.model import ModelOutputs as Outputs
    rng = np.random.default_rng(1616)
    rows_encoder = OutputEncoder(*_sources(**frames))
    n = 600
    rows = _random_rows(rng, n)
    steps = rng.integers(0, 3_000_000_000, n) * (rng.random(n) > 0.05)     # 0: the time stands still
    t = -1_500_000_000_000_000_000 + np.cumsum(steps)
    t[-50:] = 2 ** 31 * 1_000_000_000 - 1 - np.arange(50)[::-1]             # the last stamps of Time
    t[-50:] = np.maximum.accumulate(t[-50:])
    cuts = [0, 1, 2, 97, 300, 301, 540, n]                                   # reset before 301
    for key in rows_encoder.keys():
        template, values = rows_encoder.template(key), rows_encoder.values_function(key)
        spec = _SampleValues()
        for a, b in zip(cuts, cuts[1:]):
            if a == 301:
                rows_encoder.reset()
                spec.previous = None
            with np.errstate(over='ignore', invalid='ignore'):
                got = template.encode_rows(values(key, Outputs.of_rows(rows[a:b]), t[a:b]), t[a:b])
                expected = [template.encode(spec(key, rows, i, int(t[i])), int(t[i])) for i in range(a, b)]
            assert got.dtype == np.uint8 and got.shape[0] == b - a
            assert [r.tobytes() for r in got] == expected, (key, a)


def test_a_stamp_beyond_builtin_interfaces_time_is_refused_by_rows_as_by_one_sample():
    import struct
    template = OutputEncoder().template('odom')
    values = np.zeros((3, template.size))
    for bad in (2 ** 31 * 1_000_000_000, -2 ** 31 * 1_000_000_000 - 1):
        with pytest.raises(struct.error):
            template.encode(values[0], bad)
        with pytest.raises(struct.error):
            template.encode_rows(values, np.array([0, bad, 0]))


def test_applied_rows_are_the_bytes_applied_bytes_gives_row_by_row():
    """One encoding per run of equal rows, and the cache carried between calls as
    applied_bytes keeps it: after -0.0 an equal 0.0 keeps -0.0's bytes (and the other way)."""
    rng = np.random.default_rng(4)
    base = rng.choice([0.0, -0.0, 0.25, 1.0, -3.5, 5e-324], (700, 3))
    used = np.repeat(base, rng.integers(1, 6, len(base)), axis=0)[:1500]
    used[::37] = -used[::37]                                   # sign flips: 0.0 <-> -0.0 too
    rows_encoder, one_encoder = OutputEncoder(), OutputEncoder()
    cuts = [0, 1, 5, 6, 400, 401, 999, 1000, len(used)]
    for a in cuts[1:-1]:               # a call starts with values equal to the last, other bytes
        used[a - 1], used[a] = (0.0, 0.0, 0.0), (-0.0, -0.0, -0.0)
    for a, b in zip(cuts, cuts[1:]):
        table, run = rows_encoder.applied_rows(used[a:b])
        assert len(table) <= b - a + 1 and len(run) == b - a
        expected = [one_encoder.applied_bytes(tuple(r)) for r in used[a:b].tolist()]
        assert [r.tobytes() for r in table[run]] == expected
    assert any(math.copysign(1, x) < 0 for x in used[:, 0] if x == 0)   # -0.0 was in it
    table, run = rows_encoder.applied_rows(used[:0])
    assert len(run) == 0


def test_one_sample_gives_the_values_rows_give():
    """The node's path (values of one ModelOutputs) and the batch's (rows) are one function:
    the same numbers for the same sample, wheel_states' history included."""
    from vehicle_sim.model import ModelOutputs as Outputs
    rng = np.random.default_rng(8)
    rows, t = _random_rows(rng, 40), np.arange(40, dtype=np.int64) * 20_000_000
    spec = _SampleValues()
    one = mo.OutputMessages()
    for key in ('odom', 'imu', 'wheel_states', 'tire_states', 'applied_inputs', 'clock'):
        with np.errstate(over='ignore', invalid='ignore'):
            together = mo.OutputMessages().values(key, Outputs.of_rows(rows), t)
        for i in range(len(rows)):
            sample = Outputs.of_rows(rows[i:i + 1])
            single = type(sample).__new__(type(sample))
            for name in type(sample).__slots__:
                setattr(single, name, getattr(sample, name)[0])
            with np.errstate(over='ignore', invalid='ignore'):
                mine = one.values(key, single, int(t[i]))
                assert mine.shape == together[i].shape == spec(key, rows, i, int(t[i])).shape
            assert mine.tobytes() == together[i].tobytes(), (key, i)
