"""`vehicle-sim replay`: lockstep, comparison verdicts, determinism, inputs, bad bags.

Uses the stand-in model test/replay_fake_model.py (same API as VehicleModel) and bags of a
few simulated seconds built in the test, so the suite stays fast; test_replay_samples.py
runs the shipped sample bags with the real model.
"""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from vehicle_sim.cli import main as cli_main
from vehicle_sim.replay import samples
from vehicle_sim.replay.reader import open_bag

HERE = Path(__file__).resolve().parent
FAKE = f'{HERE / "replay_fake_model.py"}:make_model'
STEP = 0.002


def _fake_model():
    from vehicle_sim.node import load_factory     # how `replay --model-factory` loads it
    return load_factory(FAKE)()


def replay(*args, out, plots='none', report_dir=None):
    argv = ['replay', *map(str, args), '--out', str(out), '--model-factory', FAKE]
    if plots is not None:
        argv += ['--plots', plots]
    if report_dir is not None:
        argv += ['--report', str(report_dir)]
    rc = cli_main(argv)
    report = json.loads((Path(report_dir or out) / 'report.json').read_text())
    return rc, report


@pytest.fixture(scope='module')
def reference_bag(tmp_path_factory):
    """A 'recorded' closed-loop-like run: commands, applied inputs and outputs."""
    path = tmp_path_factory.mktemp('ref') / 'run'
    inputs = samples.step_inputs_from_functions(
        2.0, STEP, steering=lambda t: 1.5 if t >= 0.8 else 0.0, throttle=lambda t: 0.4 if t < 1.5 else 0.0,
        brake=lambda t: 0.3 if t >= 1.5 else 0.0)
    samples.record_run(path, _fake_model(), inputs, step=STEP)
    return path


def _read_topic(path, topic):
    with open_bag(path) as bag:
        return bag.read([topic])[topic]


def _rewrite(src, dst, edit, storage='mcap'):
    """Copy a bag message by message; edit(topic, msg, t) may change a message in place."""
    store = samples.jazzy()
    with open_bag(src) as bag:
        data = bag.read(list(bag.topics))
    messages = []
    for topic, d in data.items():
        for t, msg in zip(d.log_ns.tolist(), d.messages):
            edit(topic, msg, t)
            messages.append((topic, d.msgtype, t, msg))
    messages.sort(key=lambda m: m[2])
    return samples.write_bag(dst, messages, storage=storage, typestore=store)


# -- comparison against the reference ---------------------------------------------------------
@pytest.fixture(scope='module')
def exact_replay(reference_bag, tmp_path_factory):
    """The unmodified reference replayed once; shared by the tests that only read the result."""
    return replay(reference_bag, out=tmp_path_factory.mktemp('exact') / 'out')


def test_exact_reference_passes_with_zero_error(exact_replay):
    rc, report = exact_replay
    assert rc == 0
    bag = report['bags'][0]
    assert bag['status'] == 'pass' and bag['input_source'] == 'applied_inputs'
    assert bag['signals_compared'] > 50
    assert all(s['rms'] == 0.0 and s['max_abs_error'] == 0.0 for s in bag['signals'])
    assert bag['steps'] == 1000 and bag['sim_duration_s'] == pytest.approx(2.0)
    names = {s['name'] for s in bag['signals']}
    assert '/vehicle/odom:twist.twist.linear.x' in names
    assert '/vehicle/tire_states:position[front_left_fy]' in names
    assert '/vehicle/wheel_states:velocity[rear_right_wheel]' in names


def test_replayed_payloads_are_identical_to_recorded(exact_replay):
    """A bag recorded by the node/run code replays to byte-identical output messages."""
    rc, report = exact_replay
    assert rc == 0
    identical = report['bags'][0]['identical_payloads']
    assert set(identical) == {'/vehicle/odom', '/vehicle/imu', '/vehicle/wheel_states',
                              '/vehicle/tire_states'}
    for topic, (same, compared) in identical.items():
        assert compared > 0 and same == compared, topic


def test_perturbed_reference_fails_on_that_signal_only(reference_bag, tmp_path):
    def edit(topic, msg, t):
        if topic == '/vehicle/odom' and t >= 1_000_000_000:
            msg.twist.twist.linear.x += 0.3
    perturbed = _rewrite(reference_bag, tmp_path / 'perturbed', edit)
    rc, report = replay(perturbed, out=tmp_path / 'out', plots='failed')
    assert rc == 1
    bag = report['bags'][0]
    assert bag['status'] == 'fail'
    assert bag['failed_signals'] == ['/vehicle/odom:twist.twist.linear.x']
    sig = next(s for s in bag['signals'] if s['name'] == '/vehicle/odom:twist.twist.linear.x')
    assert sig['max_abs_error'] == pytest.approx(0.3, abs=1e-12)
    assert sig['t_max_error_s'] >= 1.0
    assert sig['rms'] == pytest.approx(0.3 * np.sqrt(0.5), rel=0.02)   # half of the run offset
    assert set(sig['failed']) >= {'rms', 'max'}
    # plots only for the failed signal, referenced from the report
    assert sig['plot'] and (tmp_path / 'out' / sig['plot']).is_file()
    assert sum(1 for s in bag['signals'] if s['plot']) == 1
    md = (tmp_path / 'out' / 'report.md').read_text()
    assert 'fail' in md and 'twist.twist.linear.x' in md


def test_custom_tolerance_file(reference_bag, tmp_path):
    def edit(topic, msg, t):
        if topic == '/vehicle/imu':
            msg.linear_acceleration.z += 0.01
    perturbed = _rewrite(reference_bag, tmp_path / 'p', edit)
    loose = tmp_path / 'loose.yaml'
    loose.write_text('version: 1\nrules:\n  - match: "/vehicle/imu:linear_acceleration.z"\n'
                     '    rms: 0.02\n    max: 0.02\n  - match: "*"\n    max: 0.0\n')
    rc, report = replay(perturbed, '--tolerances', loose, out=tmp_path / 'o1')
    assert rc == 0, report['bags'][0]['failed_signals']
    strict = tmp_path / 'strict.yaml'
    strict.write_text('version: 1\ndefault: {max: 0.001}\n')
    rc, report = replay(perturbed, '--tolerances', strict, out=tmp_path / 'o2')
    assert rc == 1
    assert report['bags'][0]['failed_signals'] == ['/vehicle/imu:linear_acceleration.z']


def test_bad_tolerance_file_is_exit_2(reference_bag, tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('rules:\n  - match: "*"\n    rms: -1\n')
    rc = cli_main(['replay', str(reference_bag), '--out', str(tmp_path / 'o'), '--tolerances',
                   str(bad), '--model-factory', FAKE])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'bad.yaml' in err[0] and 'rms' in err[0]


# -- determinism ------------------------------------------------------------------------------
def _bag_files(out_dir):
    return {p.relative_to(out_dir).as_posix(): p.read_bytes()
            for p in sorted(Path(out_dir).rglob('*')) if p.suffix in ('.mcap', '.yaml')}


def test_deterministic_run_to_run_and_across_jobs(reference_bag, tmp_path):
    """Same bags in -> bit-identical .mcap and metadata.yaml out, run to run and for any --jobs."""
    second = tmp_path / 'second'
    samples.record_run(second, _fake_model(), samples.step_inputs_from_functions(
        1.0, STEP, steering=lambda t: -2.0 * t, throttle=0.2), step=STEP)
    outs = {}
    for name, jobs in (('a', 1), ('b', 1), ('c', 2)):
        rc, _ = replay(reference_bag, second, '--jobs', jobs, out=tmp_path / name)
        assert rc == 0
        outs[name] = _bag_files(tmp_path / name)
    assert sum(k.endswith('.mcap') for k in outs['a']) == 2
    assert outs['a'] == outs['b'], 'run to run'
    assert outs['a'] == outs['c'], '--jobs 1 vs --jobs 2'


# -- inputs: mapping, conventions, storages ---------------------------------------------------
def _ecu_bag(path, storage='sqlite3'):
    """Float32 commands on ECU topic names, normalized steering, 100 Hz, epoch log times."""
    t0 = 1_700_000_000_000_000_000
    times = [t0 + i * 10_000_000 for i in range(150)]
    steer = [0.0 if i < 50 else 0.5 for i in range(150)]
    msgs = (samples.scalar_messages('/ecu/steer_cmd', 'std_msgs/msg/Float32', times, steer)
            + samples.scalar_messages('/ecu/accel_pedal', 'std_msgs/msg/Float32',
                                      [t + 3_000_000 for t in times], [0.25] * 150)
            + samples.scalar_messages('/ecu/brake_pedal', 'std_msgs/msg/Float32', times[:1], [0.0]))
    msgs.sort(key=lambda m: m[2])
    return samples.write_bag(path, msgs, storage=storage)


def _applied(out_bag):
    d = _read_topic(out_bag, '/vehicle/applied_inputs')
    return d.log_ns - d.log_ns[0], np.array([list(m.data) for m in d.messages])


def test_map_and_normalized_steering_from_sqlite3(tmp_path):
    bag = _ecu_bag(tmp_path / 'ecu')
    rc, report = replay(bag, '--map', 'steering=/ecu/steer_cmd', '--map', 'throttle=/ecu/accel_pedal',
                        '--map', 'brake=/ecu/brake_pedal', '--convention', 'steering=normalized',
                        out=tmp_path / 'out')
    assert rc == 0
    entry = report['bags'][0]
    assert entry['status'] == 'no_reference' and entry['storage'] == 'sqlite3'
    assert entry['commands']['steering']['topic'] == '/ecu/steer_cmd'
    assert entry['commands']['steering']['convention'] == 'normalized'
    assert entry['commands']['throttle']['convention'] == 'pedal'
    t, values = _applied(entry['output'])
    assert len(t) == entry['steps']
    # normalized 0.5 -> half the steering lock (8 rad for the stand-in), from the sample at
    # 0.5 s on (zero-order hold: the step starting at t uses the newest sample at or before t)
    step_ns = int(STEP * 1e9)
    first_steer = np.flatnonzero(values[:, 0] != 0.0)[0]
    assert t[first_steer] == 500_000_000 and values[first_steer, 0] == 4.0
    # throttle logged 3 ms after the first sample: steps 0 and 1 (t = 0, 2 ms) have none yet
    assert values[0, 1] == 0.0 and values[1, 1] == 0.0 and values[2, 1] == 0.25
    assert t[1] == step_ns


def test_angle_convention_and_missing_channel_held_at_zero(tmp_path):
    bag = _ecu_bag(tmp_path / 'ecu', storage='mcap')
    rc, report = replay(bag, '--map', 'steering=/ecu/steer_cmd', '--map', 'throttle=/ecu/accel_pedal',
                        out=tmp_path / 'out')
    assert rc == 0
    entry = report['bags'][0]
    assert entry['storage'] == 'mcap' and entry['commands']['brake'] is None
    _, values = _applied(entry['output'])
    assert values[-1, 0] == 0.5 and np.all(values[:, 2] == 0.0)


def test_joy_convention(tmp_path):
    store = samples.jazzy()
    Joy, Header, Time = (store.types[n] for n in ('sensor_msgs/msg/Joy', 'std_msgs/msg/Header',
                                                  'builtin_interfaces/msg/Time'))
    msgs = []
    for i in range(50):
        t = i * 20_000_000
        axes = np.array([0.25, 0.0, 1.0, 0.0, 0.0, 0.0 if i >= 10 else 1.0], dtype=np.float32)
        msg = Joy(header=Header(stamp=Time(sec=0, nanosec=t), frame_id=''), axes=axes,
                  buttons=np.zeros(4, dtype=np.int32))
        msgs.append(('/pad/joy', 'sensor_msgs/msg/Joy', t, msg))
    bag = samples.write_bag(tmp_path / 'joy', msgs)
    rc, report = replay(bag, '--map', 'joy=/pad/joy', out=tmp_path / 'out')
    assert rc == 0
    _, values = _applied(report['bags'][0]['output'])
    assert values[-1, 0] == pytest.approx(0.25 * 8.0)     # left stick -> normalized * lock
    assert values[-1, 1] == pytest.approx(0.5)            # trigger half pressed
    assert values[0, 1] == 0.0


def test_ros1_bag_input(tmp_path):
    t0 = 1_600_000_000_000_000_000
    msgs = [('/vehicle/cmd/steering', 'std_msgs/msg/Float64', t0 + i * 10_000_000,
             {'data': 0.1 * (i >= 20)}) for i in range(60)]
    msgs += [('/vehicle/cmd/throttle', 'std_msgs/msg/Float64', t0 + 1, {'data': 0.3})]
    msgs.sort(key=lambda m: m[2])
    bag = samples.write_ros1_bag(tmp_path / 'cmds.bag', msgs)
    rc, report = replay(bag, out=tmp_path / 'out')
    assert rc == 0
    entry = report['bags'][0]
    assert entry['storage'] == 'ros1' and entry['status'] == 'no_reference'
    t, values = _applied(entry['output'])
    assert values[-1, 0] == pytest.approx(0.1) and values[-1, 1] == pytest.approx(0.3)
    assert t[np.flatnonzero(values[:, 0])[0]] == 200_000_000


# -- bad input --------------------------------------------------------------------------------
def _bad_bags(tmp_path, reference_bag):
    bad = {}
    # truncated MCAP: a copy of the reference cut in half
    trunc = tmp_path / 'truncated'
    shutil.copytree(reference_bag, trunc)
    mcap = next(trunc.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    bad['truncated'] = trunc
    # corrupt: garbage with a .mcap name
    corrupt = tmp_path / 'corrupt.mcap'
    corrupt.write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)) * 8)
    bad['corrupt'] = corrupt
    # missing command topics: only an unrelated topic
    store = samples.jazzy()
    bad['missing'] = samples.write_bag(tmp_path / 'nocmd', [
        ('/other', 'std_msgs/msg/Float64', 0, store.types['std_msgs/msg/Float64'](data=1.0))])
    # unknown type: a command topic whose type the bag does not define and Jazzy lacks
    bad['unknown'] = _unknown_type_bag(tmp_path / 'unknown')
    # time jump backwards on a command topic
    f64 = store.types['std_msgs/msg/Float64']
    bad['backwards'] = samples.write_bag(tmp_path / 'back', [
        ('/vehicle/cmd/steering', 'std_msgs/msg/Float64', t * 1_000_000, f64(data=0.0))
        for t in (0, 100, 200, 50, 300)])
    bad['nonexistent'] = tmp_path / 'does_not_exist'
    string = store.types['std_msgs/msg/String']
    bad['wrong_type'] = samples.write_bag(tmp_path / 'strings', [
        ('/vehicle/cmd/steering', 'std_msgs/msg/String', 0, string(data='left'))])
    return bad


def _unknown_type_bag(path):
    import sqlite3
    from rosbags.typesys import get_types_from_msg
    store = samples.jazzy()
    store.register(get_types_from_msg('float64 angle\n', 'ecu_msgs/msg/Steer'))
    msg = store.types['ecu_msgs/msg/Steer'](angle=0.1)
    samples.write_bag(path, [('/vehicle/cmd/steering', 'ecu_msgs/msg/Steer', 0, msg)],
                      storage='sqlite3', typestore=store)
    db = next(Path(path).glob('*.db3'))
    con = sqlite3.connect(db)
    con.execute('DELETE FROM message_definitions')   # as an old recorder without definitions
    con.commit()
    con.close()
    return path


EXPECTED_PROBLEM = {
    'truncated': 'truncated or corrupt', 'corrupt': 'truncated or corrupt', 'missing': 'no command topics',
    'unknown': "unknown message type 'ecu_msgs/msg/Steer'", 'backwards': 'time jumps backwards',
    'nonexistent': 'no such file',
    'wrong_type': 'has type std_msgs/msg/String, expected std_msgs/msg/Float64 or',
}


def test_bad_bags_exit_2_one_line_each_and_batch_continues(reference_bag, tmp_path, capsys):
    bad = _bad_bags(tmp_path, reference_bag)
    order = list(bad)
    bags = [bad[k] for k in order[:3]] + [reference_bag] + [bad[k] for k in order[3:]]
    rc, report = replay(*bags, out=tmp_path / 'out')
    captured = capsys.readouterr()
    assert rc == 2
    assert 'Traceback' not in captured.err and 'Traceback' not in captured.out
    err_lines = captured.err.strip().splitlines()
    assert len(err_lines) == len(bad), err_lines
    entries = report['bags']
    assert [e['input'] for e in entries] == [str(b) for b in bags]      # input order kept
    assert entries[3]['status'] == 'pass'                               # the good one still ran
    for name in order:
        entry = next(e for e in entries if e['input'] == str(bad[name]))
        assert entry['status'] == 'error' and entry['exit_code'] == 2, name
        assert EXPECTED_PROBLEM[name] in entry['error'], (name, entry['error'])
        line = next(l for l in err_lines if str(bad[name]) + ':' in l)
        assert EXPECTED_PROBLEM[name] in line and '\n' not in line
    assert report['summary'] == {'bags': 8, 'pass': 1, 'fail': 0, 'no_reference': 0, 'error': 7}


def test_diverging_model_is_exit_2_with_the_time(tmp_path, capsys):
    store = samples.jazzy()
    f64 = store.types['std_msgs/msg/Float64']
    bag = samples.write_bag(tmp_path / 'wild', [
        ('/vehicle/cmd/steering', 'std_msgs/msg/Float64', t * 100_000_000, f64(data=v))
        for t, v in ((0, 0.0), (1, 8.0), (5, 0.0))])
    rc, report = replay(bag, out=tmp_path / 'out')
    assert rc == 2
    entry = report['bags'][0]
    assert entry['error'].startswith('model failed at simulation time 0.1020 s')
    assert entry['output_messages']['/vehicle/applied_inputs'] == 50   # written up to the failure
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bag) in err[0] and 'Traceback' not in err[0]


def test_explicit_map_to_missing_topic_is_an_error(reference_bag, tmp_path, capsys):
    rc, report = replay(reference_bag, '--map', 'steering=/ecu/nope', out=tmp_path / 'out')
    assert rc == 2
    assert '/ecu/nope' in report['bags'][0]['error']
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_bad_option_values_are_exit_2(reference_bag, tmp_path, capsys):
    for extra in (['--map', 'wheel=/x'], ['--map', 'steering'], ['--convention', 'steering=degrees'],
                  ['--jobs', '0'], ['--initial-pose', '1,2'], ['--rate', 'odom=-1'],
                  ['--rate', 'clock=10'], ['--duration', '0'], ['--road', '{a: ['],
                  ['--address', 'auto']):
        rc = cli_main(['replay', str(reference_bag), '--out', str(tmp_path / 'o'), *extra])
        assert rc == 2, extra
        assert len(capsys.readouterr().err.strip().splitlines()) == 1


# -- report -----------------------------------------------------------------------------------
def test_report_schema_and_plots(reference_bag, tmp_path):
    only_odom = tmp_path / 'odom.yaml'   # fewer signals, fewer PNGs: keeps the test fast
    only_odom.write_text('rules:\n  - match: "/vehicle/odom:*"\n    max: 0.0\n'
                         '  - match: "*"\n    skip: true\n')
    rc, report = replay(reference_bag, '--tolerances', only_odom, out=tmp_path / 'out', plots='all',
                        report_dir=tmp_path / 'rep')
    assert rc == 0
    assert not (tmp_path / 'out' / 'report.json').exists()
    assert report['schema'] == 'vehicle_sim.replay_report' and report['schema_version'] == 1
    assert set(report) >= {'generated_by', 'tolerances', 'exit_code', 'summary', 'plots', 'bags'}
    bag = report['bags'][0]
    assert set(bag) >= {'input', 'output', 'status', 'exit_code', 'error', 'storage', 'vehicle',
                        'integrator', 'step_s', 'input_source', 'commands', 't0_ns', 'steps',
                        'sim_duration_s', 'wall_time_s', 'sim_seconds_per_wall_second',
                        'output_messages', 'signals_compared', 'signals_failed',
                        'failed_signals', 'signals'}
    sig = bag['signals'][0]
    assert set(sig) >= {'name', 'topic', 'path', 'n_reference', 'n_compared', 'n_excluded', 'rms',
                        'max_abs_error', 't_max_error_s', 'mean_error', 'nrms', 'ref_range',
                        'tolerance', 'verdict', 'failed', 'plot'}
    assert report['plots']['enabled'] is True
    assert len(bag['signals']) == 12                   # odom: 3 position, 3 angles, 6 twist
    assert all(s['plot'] and (tmp_path / 'rep' / s['plot']).is_file() for s in bag['signals'])
    assert (tmp_path / 'rep' / 'report.md').read_text().startswith('# Replay report')


def test_report_json_is_the_report_with_one_line_per_signal_record():
    """report.json's text: json.loads gives back the report (special floats refused as by
    json.dumps(allow_nan=False)), the structure indented, each signal record on one line."""
    from vehicle_sim.replay.report import report_json
    signal = {'name': '/vehicle/odom:twist.twist.linear.x', 'rms': 0.5, 'tolerance': {'rms': 1.0},
              'failed': [], 'plot': None, 'text': 'quote " and \\ and ü'}
    report = {'schema': 'vehicle_sim.replay_report', 'summary': {'bags': 2}, 'empty': {}, 'none': [],
              'bags': [{'input': 'a', 'commands': {}, 'signals': [signal, dict(signal, rms=1e-300)]},
                       {'input': 'b', 'setup': {'initial_pose': [0.0, 1.5, -3.0]}, 'signals': []}]}
    text = report_json(report)
    assert json.loads(text) == report and text.endswith('}\n')
    lines = text.splitlines()
    assert sum(line.strip().startswith('{"name": ') for line in lines) == 2
    assert '    {' in lines and '"initial_pose": [0.0, 1.5, -3.0]' in text
    with pytest.raises(ValueError):
        report_json(dict(report, summary={'nrms': float('nan')}))


def test_without_matplotlib_report_says_so(reference_bag, tmp_path, monkeypatch):
    import vehicle_sim.replay.report as report_mod
    monkeypatch.setattr(report_mod, 'matplotlib_status',
                        lambda: (False, 'matplotlib not available (test); plots skipped'))
    rc, report = replay(reference_bag, out=tmp_path / 'out', plots='all')
    assert rc == 0
    assert report['plots'] == {'enabled': False,
                               'note': 'matplotlib not available (test); plots skipped'}
    assert not (tmp_path / 'out' / 'plots').exists()
    assert 'plots skipped' in (tmp_path / 'out' / 'report.md').read_text()


def test_duration_and_rate_options(reference_bag, tmp_path):
    rc, report = replay(reference_bag, '--duration', '0.5', '--rate', 'odom=50', '--rate', 'imu=250',
                        out=tmp_path / 'out')
    assert rc == 0
    entry = report['bags'][0]
    assert entry['steps'] == 250
    counts = entry['output_messages']
    assert counts['/vehicle/odom'] == 26          # t = 0 (initial) .. 0.5 s at 50 Hz
    assert counts['/vehicle/imu'] == 126
    assert counts['/vehicle/applied_inputs'] == 250
    odom = next(s for s in entry['signals'] if s['name'] == '/vehicle/odom:twist.twist.linear.x')
    # compared over the replayed span only; 50 Hz replay interpolated onto the 100 Hz reference
    assert odom['n_compared'] == 51 and odom['n_excluded'] == 150
    assert 0.0 < odom['rms'] < 1e-3 and odom['verdict'] == 'pass'
    rc = cli_main(['replay', str(reference_bag), '--out', str(tmp_path / 'x'), '--rate', 'odom=300',
                   '--model-factory', FAKE, '--plots', 'none'])
    assert rc == 2                                  # 300 Hz does not divide 500 Hz


def test_initial_state_options_override(reference_bag, tmp_path):
    rc, report = replay(reference_bag, '--initial-speed', '3.5', '--initial-pose', '1,2,0.5',
                        '--plots', 'none', out=tmp_path / 'out')
    entry = report['bags'][0]
    assert entry['setup']['initial_speed'] == 3.5 and entry['setup']['initial_pose'] == [1.0, 2.0, 0.5]
    assert entry['setup']['source']['initial_speed'] == 'option'
    assert rc == 1            # not the recorded run any more: the comparison says so
    assert '/vehicle/odom:pose.pose.position.x' in entry['failed_signals']


def test_progress_bar_only_on_a_terminal():
    import io
    from vehicle_sim.replay.progress import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True
    tty, pipe = Tty(), io.StringIO()
    for stream in (tty, pipe):
        bar = Progress(100, label='bag', stream=stream, period=0.0)
        for i in range(0, 101, 10):
            bar.update(i)
        bar.close()
    assert '100.0%' in tty.getvalue() and tty.getvalue().endswith('\n')
    assert pipe.getvalue() == ''


def test_progress_bar_steps_aside_for_a_line_of_text():
    import io
    from vehicle_sim.replay.progress import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True
    tty = Tty()
    bar = Progress(4, label='bags', stream=tty, period=0.0)
    bar.update(1)
    bar.clear()
    tty.write('PASS a\n')
    bar.update(2)
    bar.close()
    first, second = tty.getvalue().split('PASS a\n')
    assert first.endswith('\r') and set(first.split('\r')[-2]) == {' '}     # wiped, then the line
    assert ' 50.0%' in second and 'eta' in second


def test_node_params_file(tmp_path):
    """The node's parameter file sets the plant setup, rates and the command convention."""
    params = tmp_path / 'node.yaml'
    params.write_text('/**:\n  ros__parameters:\n    initial_speed: 5.0\n    initial_yaw: 0.25\n'
                      '    odom_rate: 50.0\n    tire_states_rate: 0.0\n'
                      '    input_convention: float32_normalized\n    joy_steering_axis: 1\n')
    bag = _ecu_bag(tmp_path / 'ecu')
    rc, report = replay(bag, '--node-params', params, '--map', 'steering=/ecu/steer_cmd',
                        out=tmp_path / 'out')
    assert rc == 0
    entry = report['bags'][0]
    assert entry['setup']['initial_speed'] == 5.0 and entry['setup']['initial_pose'] == [0.0, 0.0, 0.25]
    assert entry['commands']['steering']['convention'] == 'normalized'
    counts = entry['output_messages']
    assert counts['/vehicle/odom'] == entry['steps'] // 10 + 1   # 50 Hz = every 10th step, and t0
    assert '/vehicle/tire_states' not in counts                  # tire_states_rate: 0.0 = off
    bad = tmp_path / 'bad.yaml'
    bad.write_text('node:\n  params: {}\n')
    rc = cli_main(['replay', str(bag), '--node-params', str(bad), '--out', str(tmp_path / 'x')])
    assert rc == 2


def test_recorded_resets_map_to_steps_and_clear_held_commands():
    from types import SimpleNamespace
    from msg_adapters.inputs import CommandInputs
    from vehicle_sim.replay.lockstep import inputs_from_commands, reset_steps, step_start_times
    starts = step_start_times(0, 2_000_000, 5)
    assert reset_steps([4_000_000, 3_000_000, 99_000_000], 0, 2_000_000, 5) == {2}
    assert reset_steps([-5, 0], 0, 2_000_000, 5) == {0}
    events = [(0, 'cmd_throttle', SimpleNamespace(data=0.5)),
              (8_000_000, 'cmd_throttle', SimpleNamespace(data=0.25))]
    held = inputs_from_commands(CommandInputs('float64'), events, starts, 0,
                                resets=reset_steps([4_000_000], 0, 2_000_000, 5))
    assert list(held.throttle) == [0.5, 0.5, 0.0, 0.0, 0.25]


def test_a_model_reused_for_a_later_bag_replays_it_bit_for_bit_as_a_fresh_one(tmp_path, monkeypatch):
    """A worker keeps its models (pipeline.cached_model) and reset()s one for the next bag
    with the same setup: that bag's response bag must equal the one from a fresh model."""
    from vehicle_sim.replay import pipeline
    bags = Path(__file__).resolve().parent.parent / 'bags'
    monkeypatch.setattr(pipeline, '_MODELS', {})

    def replay_one(bag, where):
        job = pipeline.ReplayJob(input=str(bags / bag), output=str(tmp_path / where / 'out'),
                                 label='x', report_dir=str(tmp_path / where), plots='none',
                                 duration=1.0)
        entry = pipeline.replay_bag(job)
        assert entry['status'] == 'pass', entry['error']
        return (tmp_path / where / 'out' / 'out_0.mcap').read_bytes()

    fresh = replay_one('step_steer', 'fresh')
    model = next(iter(pipeline._MODELS.values()))[0]
    replay_one('node_closed_loop', 'other')           # another setup: a second model
    again = replay_one('step_steer', 'reused')
    assert next(m for m, _ in pipeline._MODELS.values() if m is model) is model   # reused
    assert again == fresh


def test_bags_from_a_list_file_and_a_glob_replay_in_the_order_they_expand_to(reference_bag, tmp_path):
    """@FILE (comments, blank lines, paths relative to the file) and a quoted glob give the
    same batch, in the same order, as the paths themselves."""
    for name in ('b_run', 'a_run'):
        shutil.copytree(reference_bag, tmp_path / 'bags' / name)
    listing = tmp_path / 'bags' / 'list.txt'
    listing.write_text('# release 1.2\nb_run\n\n  a_run   # second\n')
    _, by_list = replay(f'@{listing}', out=tmp_path / 'l')
    _, by_glob = replay(str(tmp_path / 'bags' / '*_run'), out=tmp_path / 'g')
    assert [Path(b['input']).name for b in by_list['bags']] == ['b_run', 'a_run']
    assert [Path(b['input']).name for b in by_glob['bags']] == ['a_run', 'b_run']
    assert all(b['status'] == 'pass' for b in by_list['bags'] + by_glob['bags'])


@pytest.mark.parametrize('arg', ['@{tmp}/missing.txt', '{tmp}/nothing_*', '@{tmp}/empty.txt'])
def test_a_bag_list_that_yields_no_bag_is_exit_2_in_one_line(tmp_path, capsys, arg):
    (tmp_path / 'empty.txt').write_text('# nothing here\n')
    rc = cli_main(['replay', arg.format(tmp=tmp_path), '--out', str(tmp_path / 'o')])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and 'Traceback' not in err[0]


def test_an_interrupted_replay_leaves_a_complete_response_bag_that_says_so(reference_bag, tmp_path,
                                                                            monkeypatch, capsys):
    """Ctrl-C while the lockstep writes (here: at the second batch of outputs) is exit 130 with
    one line; the response bag is closed, complete for every reader, and its metadata says it
    was cut short and after how many messages, which are those in the file."""
    from vehicle_sim.plant import Plant
    from vehicle_sim.recording.writer import STATUS_KEY, bag_status, read_metadata
    from vehicle_sim.replay import pipeline
    monkeypatch.setattr(Plant, 'BATCH', 100)
    batch, calls = pipeline._Sink.batch, []

    def interrupted(self, b):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        batch(self, b)
    monkeypatch.setattr(pipeline._Sink, 'batch', interrupted)
    assert cli_main(['replay', str(reference_bag), '--plots', 'none', '--out', str(tmp_path / 'out')]) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == 'vehicle-sim replay: interrupted'
    bag = next((tmp_path / 'out').glob('*_replay'))
    info = read_metadata(bag)
    assert bag_status(bag) is None
    assert info['custom_data'][STATUS_KEY] == f"interrupted: KeyboardInterrupt after {info['message_count']} messages"
    assert 0 < info['message_count'] == sum(len(v) for v in _read_all(bag).values())


def _read_all(bag):
    with open_bag(bag) as b:
        return {topic: b.read([topic])[topic].messages for topic in b.topics}
