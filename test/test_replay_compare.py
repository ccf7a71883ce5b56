"""Unit tests of the replay building blocks: alignment, metrics, tolerances, signals, ZOH."""
import math

import numpy as np
import pytest

from vehicle_sim.replay.compare import compare_series, compare_topics, interpolate_onto
from vehicle_sim.replay.lockstep import hold_index, inputs_from_applied, step_ns
from vehicle_sim.replay.signals import Series, flatten, quaternion_to_rpy
from vehicle_sim.replay.tolerances import Tolerances, ToleranceError, load_tolerances

MS = 1_000_000


def series(name, t_ns, values):
    return Series(name, name.split(':')[0], name.split(':')[1], np.asarray(t_ns, dtype=np.int64),
                  np.asarray(values, dtype=np.float64))


def test_interpolation_is_exact_on_shared_stamps_and_linear_between():
    t_src = np.array([0, 10, 20], dtype=np.int64) * MS
    v_src = np.array([0.1, 0.7, 0.3])
    out = interpolate_onto(t_src, v_src, np.array([0, 5, 10, 15, 20], dtype=np.int64) * MS)
    assert out[0] == 0.1 and out[2] == 0.7 and out[4] == 0.3
    assert out[1] == pytest.approx(0.4) and out[3] == pytest.approx(0.5)


def test_metrics_of_a_known_error():
    t = np.arange(0, 1001) * MS                     # 1 s at 1 kHz
    ref = np.sin(2 * np.pi * t / 1e9)
    rep_t = np.arange(0, 501) * 2 * MS              # replay at 500 Hz: interpolated onto ref
    rep = np.sin(2 * np.pi * rep_t / 1e9) + 0.01
    rep[250] += 0.5                                 # one spike at 0.5 s
    tol = Tolerances({'default': {'rms': 0.05, 'max': 0.1}}).lookup('x')
    result, trace = compare_series(series('/a:x', t, ref), series('/a:x', rep_t, rep), tol)
    assert result['n_compared'] == 1001 and result['n_excluded'] == 0
    assert result['max_abs_error'] == pytest.approx(0.51, abs=1e-9)
    assert result['t_max_error_s'] == pytest.approx(0.5)
    assert result['mean_error'] == pytest.approx(0.01 + 0.5 * 2 / 1001, rel=1e-3)
    assert result['ref_range'] == pytest.approx(2.0, abs=1e-5)
    assert result['nrms'] == pytest.approx(result['rms'] / result['ref_range'])
    assert result['verdict'] == 'fail' and result['failed'] == ['max']
    assert len(trace['error']) == 1001


def test_reference_outside_replay_span_and_nan_are_excluded():
    tol = Tolerances({}).lookup('x')
    ref = series('/a:x', [0, 10 * MS, 20 * MS, 30 * MS], [1.0, math.nan, 1.0, 5.0])
    rep = series('/a:x', [0, 20 * MS], [1.0, 1.0])
    result, _ = compare_series(ref, rep, tol)
    assert result['n_compared'] == 2 and result['n_excluded'] == 2 and result['rms'] == 0.0
    assert result['verdict'] == 'pass'


def test_missing_and_non_finite_replay_fail():
    tol = Tolerances({}).lookup('x')
    ref = series('/a:x', [0, MS], [1.0, 2.0])
    assert compare_series(ref, None, tol)[0]['failed'] == ['missing_in_replay']
    bad = series('/a:x', [0, MS], [math.nan, math.nan])
    assert compare_series(ref, bad, tol)[0]['failed'] == ['replay_not_finite']
    no_overlap = series('/a:x', [5 * MS, 6 * MS], [1.0, 1.0])
    assert compare_series(ref, no_overlap, tol)[0]['failed'] == ['no_overlap']


def test_atol_noise_floor_and_nrms_without_range():
    tol = Tolerances({'default': {'nrms': 0.01, 'atol': 1e-9}}).lookup('x')
    ref = series('/a:x', [0, MS, 2 * MS], [3.0, 3.0, 3.0])
    rep = series('/a:x', [0, MS, 2 * MS], [3.0, 3.0 + 1e-12, 3.0])
    result, _ = compare_series(ref, rep, tol)
    assert result['nrms'] is None and result['verdict'] == 'pass'


def test_all_nan_on_both_sides_is_not_compared():
    nan = [math.nan, math.nan]
    results, _ = compare_topics({'/a:effort[x]': series('/a:effort[x]', [0, MS], nan)},
                                {'/a:effort[x]': series('/a:effort[x]', [0, MS], nan)}, Tolerances({}))
    assert results == []


def test_tolerance_rules_first_match_literal_brackets_and_lists():
    tol = Tolerances({'default': {'nrms': 0.5},
                      'rules': [{'match': '*:position[*_wheel]', 'rms': 0.2},
                                {'match': ['/v/odom:a.x', '/v/odom:a.y'], 'max': 1.0},
                                {'match': '/v/imu:*', 'skip': True}]})
    assert tol.lookup('/v/w:position[front_left_wheel]').rms == 0.2
    assert tol.lookup('/v/w:position[f]').rule == 'default'        # '[' is literal, not a class
    assert tol.lookup('/v/odom:a.y').max == 1.0
    assert tol.lookup('/v/imu:anything').skip
    assert tol.lookup('/v/other:x').nrms == 0.5


@pytest.mark.parametrize('data, key', [
    ({'rules': [{'rms': 1.0}]}, 'match'),
    ({'rules': [{'match': '*', 'rms': 'big'}]}, 'rms'),
    ({'rules': [{'match': '*', 'tolerance': 1}]}, 'tolerance'),
    ({'version': 2}, 'version'),
    ({'default': {'rms': -1}}, 'rms'),
    ([1, 2], 'mapping'),
])
def test_bad_tolerance_data_names_the_key(data, key):
    with pytest.raises(ToleranceError, match=key):
        Tolerances(data, source='tol.yaml')


def test_shipped_default_tolerances_load_and_cover_the_node_signals():
    tol = load_tolerances()
    for name in ('/vehicle/odom:pose.pose.position.x', '/vehicle/odom:twist.twist.angular.z',
                 '/vehicle/imu:linear_acceleration.y', '/vehicle/wheel_states:velocity[rear_left_wheel]',
                 '/vehicle/wheel_states:position[front_left_steer]',
                 '/vehicle/tire_states:position[rear_right_fy]',
                 '/vehicle/tire_states:position[front_left_slip_ratio]'):
        rule = tol.lookup(name)
        assert rule.rule != 'default' and rule.rms is not None and rule.max is not None, name
    assert tol.lookup('/vehicle/wheel_states:effort[front_left_steer]').skip


def test_flatten_names_joint_arrays_and_converts_quaternions():
    from vehicle_sim.replay.samples import jazzy
    store = jazzy()
    T = store.types
    js = T['sensor_msgs/msg/JointState'](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=1, nanosec=0), frame_id='b'),
        name=['a_wheel', 'b_wheel'], position=np.array([1.0, 2.0]), velocity=np.array([3.0, 4.0]),
        effort=np.array([], dtype=np.float64))
    flat = flatten(js)
    assert flat == {'position[a_wheel]': 1.0, 'position[b_wheel]': 2.0,
                    'velocity[a_wheel]': 3.0, 'velocity[b_wheel]': 4.0}
    yaw = 0.3
    q = T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
    assert flatten(q)['yaw'] == pytest.approx(yaw)
    assert quaternion_to_rpy(0.0, 0.0, 0.0, 1.0) == (0.0, 0.0, 0.0)


def test_zero_order_hold_uses_newest_sample_at_or_before_step_start():
    samples_ns = np.array([0, 4, 5], dtype=np.int64) * MS
    starts = np.arange(5, dtype=np.int64) * 2 * MS     # 0 2 4 6 8 ms
    assert hold_index(samples_ns, starts).tolist() == [0, 0, 1, 2, 2]
    inputs = inputs_from_applied(np.array([[1, 0, 0], [2, 0, 0], [3, 0, 0]]), samples_ns + 1 * MS, starts)
    assert inputs.steering.tolist() == [0.0, 1.0, 1.0, 3.0, 3.0]   # before any sample: 0


def test_step_must_be_whole_nanoseconds():
    assert step_ns(0.002) == 2_000_000
    with pytest.raises(ValueError):
        step_ns(1e-10)
    with pytest.raises(ValueError):
        step_ns(-0.001)


def test_node_params_mapping_and_shipped_rates():
    from msg_adapters.inputs import CommandInputs, JoyMapping
    from vehicle_sim.replay.node_params import job_settings, shipped_rates
    s = job_settings({'vehicle': 'v', 'step_size': 0.001, 'road': '', 'initial_x': 1.0,
                      'odom_rate': 50.0, 'input_convention': 'joy', 'joy_steering_axis': 3,
                      'joy_brake_range': [0.0, 1.0], 'out_of_range': 'reject'})
    assert s['vehicle'] == 'v' and s['step'] == 0.001 and s['road'] == 'flat'
    assert s['initial_pose'] == (1.0, 0.0, 0.0) and s['rates'] == {'odom': 50.0}
    joy = JoyMapping(**s['command_options']['joy'])
    assert joy.steering_axis == 3 and joy.brake_range == (0.0, 1.0)
    CommandInputs('joy', joy=joy, out_of_range=s['command_options']['out_of_range'])
    assert shipped_rates() == {'odom': 100.0, 'imu': 100.0, 'wheel_states': 100.0, 'tire_states': 100.0}


# -- the array paths against the per-signal and per-message ones ----------------------------
def test_roll_pitch_yaw_of_many_quaternions_are_bit_for_bit_those_of_one():
    """Bit-equal, not close: the reader checks the first decoded row against the message's
    flatten() and falls back to message by message otherwise; on a platform whose numpy
    atan2/asin are not the C library's this test says so."""
    from vehicle_sim.replay.signals import quaternions_to_rpy
    rng = np.random.default_rng(7)
    q = rng.normal(size=(20000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    h = math.sqrt(0.5)
    edges = [[0, 0, 0, 1], [0, 0, 1, 0], [0.5, 0.5, 0.5, 0.5], [0, h, 0, h], [0, -h, 0, h],
             [0, 0.7072, 0, 0.7072], [0, -0.7072, 0, 0.7072], [-0.0, -0.0, -0.0, 1.0],
             [math.nan, 0, 0, 1], [0, 0, math.inf, 1], [1e-300, 0, 0, 1]]   # gimbal lock, clamp
    q = np.vstack([edges, q])
    many = quaternions_to_rpy(q)
    one = np.array([quaternion_to_rpy(*row) for row in q.tolist()])
    assert many.shape == (len(q), 3)
    number = ~np.isnan(one)                           # NaN is NaN (whichever sign bit)
    assert np.array_equal(np.isnan(many), ~number) and number.sum() > 3 * 20000
    assert np.array_equal(many[number].view(np.int64), one[number].view(np.int64))


def _mixed_signals():
    """Signals of two topics: one replayed on the reference's own times, one on times in
    between (interpolated), one not quite overlapping; some values NaN or inf."""
    rng = np.random.default_rng(11)
    t_ref = np.arange(0, 2000) * 2 * MS
    t_odd = np.arange(3, 1900) * 2 * MS + MS // 3
    ref, rep = {}, {}
    for topic, t_rep in (('/a', t_ref), ('/b', t_odd)):
        for k in range(6):
            name = f'{topic}:x{k}'
            v = np.cumsum(rng.normal(size=len(t_ref)))
            ref[name] = series(name, t_ref, v)
            rep[name] = series(name, t_rep, np.interp(t_rep, t_ref, v) + 1e-3 * k * rng.normal(size=len(t_rep)))
    ref['/a:x1'].values[5] = math.nan
    rep['/b:x2'].values[7] = math.inf
    ref['/b:x3'].values[:] = 0.0                      # no range: nrms None
    del rep['/a:x4']                                  # missing in the replay
    return ref, rep


def test_signals_compared_together_get_the_numbers_they_get_one_by_one():
    ref, rep = _mixed_signals()
    tolerances = Tolerances({'default': {'rms': 1e-3, 'max': 4e-3, 'atol': 1e-12}})
    results, traces = compare_topics(ref, rep, tolerances)
    assert [r['name'] for r in results] == sorted(ref)
    for r in results:
        alone, trace = compare_series(ref[r['name']], rep.get(r['name']), tolerances.lookup(r['name']))
        assert r == alone, r['name']
        assert (trace is None) == (r['name'] not in traces)
        if trace is not None:
            for key, values in trace.items():
                assert np.array_equal(values, traces[r['name']][key]), (r['name'], key)
    assert {r['verdict'] for r in results} == {'pass', 'fail'}


def test_the_first_matching_rule_gives_a_signal_its_tolerance():
    """lookup (one regex of all rules) names the rule the patterns, tried rule by rule, name."""
    tolerances = load_tolerances()
    names = ['/vehicle/odom:pose.pose.position.x', '/vehicle/odom:pose.pose.orientation.yaw',
             '/vehicle/imu:linear_acceleration.z', '/vehicle/wheel_states:velocity[wheel_fl]',
             '/vehicle/tire_states:data[3]', '/other:x', '', '*', '/vehicle/imu:a\nb']
    names += [f'/vehicle/{t}:{p}' for t in ('odom', 'imu', 'tire_states', 'wheel_states', 'tf')
              for p in ('x', 'twist.twist.angular.z', 'position[0]', 'effort[wheel_rr]')]
    for name in names:
        first = next((tol for patterns, tol in tolerances.rules
                      if any(p.match(name) for p in patterns)), tolerances.default)
        assert tolerances.lookup(name) is first, name
    assert Tolerances({'default': {'rms': 1.0}}).lookup('/a:b') is not None    # no rules


def _identical_one_by_one(ref, times, payloads):
    """The per-message count (the specification): the replay's payload at each reference log
    time (the later of two at one time), compared byte for byte."""
    by_time = dict(zip(times, payloads))
    compared = [(bytes(raw), by_time[t]) for t, raw in zip(ref.log_ns.tolist(), ref.raw)
                if t in by_time]
    return [sum(a == b for a, b in compared), len(compared)]


@pytest.mark.parametrize('widths', [(24, 24), (30, 30), (7, 7), (24, 23)])
def test_identical_payloads_are_counted_as_message_by_message(widths):
    from msg_adapters.cdr import PayloadColumn
    from vehicle_sim.replay.pipeline import _identical_payloads
    from vehicle_sim.replay.reader import TopicData
    rng = np.random.default_rng(sum(widths))
    n = 300
    log_ns = np.sort(rng.choice(10 * n, n, replace=False)).astype(np.int64) * MS
    log_ns[10:12] = log_ns[9]                      # reference messages at one time
    raw = [bytes(rng.integers(0, 256, widths[0], dtype=np.uint8)) for _ in range(n)]
    ref = TopicData('/t', 'x/msg/Y', log_ns, None, [None] * n, PayloadColumn.of(raw))
    times, payloads = [], []
    for i, (t, p) in enumerate(zip(log_ns.tolist(), raw)):
        if i % 7 == 3:
            continue                                # not replayed at that time
        mine = bytearray(p[:widths[1]] if i % 2 else p)
        if i % 5 == 0:
            mine[i % len(mine)] ^= 0x10             # one byte off
        if i % 11 == 0:
            times.append(t)                         # replayed twice at t: the later counts
            payloads.append(bytes(p))
        times.append(t)
        payloads.append(bytes(mine))
    times.append(int(log_ns[-1]) + MS)
    payloads.append(raw[0])
    column = PayloadColumn.of(payloads)              # as the capture gives them
    assert _identical_payloads(ref, times, column) == _identical_one_by_one(ref, times, payloads)
    assert _identical_payloads(ref, [], PayloadColumn.of([])) == [0, 0]
    assert _identical_payloads(ref, times[:0] + [int(log_ns[5])], PayloadColumn.of([raw[5]])) == [1, 1]
