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
