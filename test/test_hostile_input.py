"""Careless and hostile input to the offline commands (issue 17, defects 3 and 5): every bad
input gets one line on stderr and exit 2 (exit 1 stays 'diverged' / 'comparison failed'),
Ctrl-C gives exit 130 without a traceback, and memory follows the work, not the time span."""
import math
import re
import resource
import signal
import struct
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import yaml

from vehicle_sim import cli
from vehicle_sim.model.config import VehicleConfigError, load_vehicle_config
from vehicle_sim.replay import samples
from vehicle_sim.replay.lockstep import applied_input_blocks, command_input_blocks, step_blocks

REPO = Path(__file__).resolve().parent.parent
FAKE = str(REPO / 'test' / 'replay_fake_model.py') + ':make_model'
BASE = REPO / 'config' / 'vehicles' / 'sedan_macpherson.yaml'
GAP_NS = 10 ** 15                        # 1e6 s between two messages


def _stderr_line(capsys):
    """The one line the command wrote to stderr (asserts there is exactly one)."""
    err = capsys.readouterr().err
    assert err.endswith('\n') and err.count('\n') == 1, err
    return err[:-1]


def _vehicle(tmp_path, edit=None, text=None, data=None, name='bad.yaml'):
    """A vehicle file: the shipped one with ``edit(dict)`` applied, or raw text/bytes."""
    path = tmp_path / name
    if data is not None:
        path.write_bytes(data)
    elif text is not None:
        path.write_text(text, encoding='utf-8')
    else:
        cfg = yaml.safe_load(BASE.read_text(encoding='utf-8'))
        edit(cfg)
        path.write_text(yaml.safe_dump(cfg), encoding='utf-8')
    return path


def _set(dotted, value):
    def edit(cfg):
        *parents, leaf = dotted.split('.')
        node = cfg
        for key in parents:
            node = node[key]
        if value is KeyError:
            del node[leaf]
        else:
            node[leaf] = value
    return edit


# -- bad vehicle files: one line, exit 2 ---------------------------------------------------
@pytest.mark.parametrize('make, message', [
    (lambda p: _vehicle(p, _set('chassis.mass', KeyError)),
     'chassis.mass: missing required key (sprung mass, kg)'),
    (lambda p: _vehicle(p, _set('chassis.mass', float('nan'))), 'chassis.mass: must be finite, got nan'),
    (lambda p: _vehicle(p, _set('chassis.mass', 'heavy')),
     "chassis.mass: must be a number, got str 'heavy'"),
    (lambda p: _vehicle(p, _set('chassis.mass', 1e-9)),
     'chassis.mass: 1e-09 kg is not physical for a road vehicle: must be in [100, 60000] kg'),
    (lambda p: _vehicle(p, _set('axles.front.suspension.spring.rate', -30700.0)),
     'axles.front.suspension.spring.rate: must be > 0, got -30700.0'),
    (lambda p: _vehicle(p, _set('axles.front.tire.unloaded_radius', 0.0)),
     'axles.front.tire.unloaded_radius: must be > 0, got 0.0'),
    (lambda p: _vehicle(p, _set('axles.front.tire.unloaded_radius', 0.001)),
     'axles.front.tire.unloaded_radius: 0.001 m is not physical for a road vehicle: '
     'must be in [0.15, 1.5] m'),
    (lambda p: _vehicle(p, text='name: broken\nchassis:\n  mass: 1200.0\n  cg: [0.0, 0.0, 0.5\n'),
     "{path}:5: YAML syntax error: expected ',' or ']', but got '<stream end>'"),
    (lambda p: _vehicle(p, data=b'\x89PNG\r\n\x1a\n' + bytes(64)),
     "{path}: not a text (UTF-8 YAML) file: byte 0 is b'\\x89'"),
    (lambda p: _vehicle(p, data=b'#' * (1 << 21)),
     '{path}: larger than 1024 KiB: not a vehicle file (the shipped ones are ~10 KiB)'),
], ids=['missing-key', 'nan', 'string', 'tiny-mass', 'negative-stiffness', 'zero-radius',
        'tiny-radius', 'yaml-syntax', 'binary', 'huge-file'])
def test_run_with_a_bad_vehicle_file_is_one_line_and_exit_2(tmp_path, capsys, make, message):
    path = make(tmp_path)
    rc = cli.main(['run', 'bump', '--vehicle', str(path), '--out', str(tmp_path / 'bag')])
    assert rc == 2
    assert _stderr_line(capsys) == f'vehicle-sim run: error: bad vehicle file: {message.format(path=path)}'
    assert not (tmp_path / 'bag').exists()            # refused before any bag is started


def test_shipped_vehicles_are_inside_the_physical_ranges():
    for name in ('sedan_macpherson', 'sedan_double_wishbone', 'sedan_trailing_arm', 'bmw320i_commonroad'):
        load_vehicle_config(name)


def test_physical_ranges_name_schema_keys():
    """Every PHYSICAL_RANGES entry is a numeric schema leaf (a typo would check nothing)."""
    from vehicle_sim.model.config import PHYSICAL_RANGES, schema_table
    kinds = {path: kind for path, kind, _, _ in schema_table()}
    for pattern, (lo, hi, _) in PHYSICAL_RANGES.items():
        for axle in ('front', 'rear'):
            assert kinds.get(pattern.replace('*', axle)) in ('float', 'floats'), pattern
        assert lo < hi


def test_unknown_vehicle_name_is_one_line(capsys):
    rc = cli.main(['run', 'bump', '--vehicle', 'no_such_car'])
    assert rc == 2
    line = _stderr_line(capsys)
    assert line.startswith("vehicle-sim run: error: unknown vehicle 'no_such_car'"), line


# -- option values ------------------------------------------------------------------------------
@pytest.mark.parametrize('value', ['0', '-5'])
def test_run_decimate_below_1_is_refused(tmp_path, capsys, value):
    rc = cli.main(['run', 'bump', '--decimate', value, '--out', str(tmp_path / 'bag')])
    assert rc == 2
    assert _stderr_line(capsys) == f'vehicle-sim run: error: --decimate must be an integer >= 1, got {value}'
    assert not (tmp_path / 'bag').exists()


def test_run_with_a_step_too_small_for_memory_is_refused_up_front(tmp_path, capsys):
    """2.5e9 steps would need ~480 GB of time histories: refused before any allocation or bag."""
    rc = cli.main(['run', 'bump', '--step', '1e-9', '--out', str(tmp_path / 'bag')])
    assert rc == 2
    assert _stderr_line(capsys) == (
        'vehicle-sim run: error: --step 1e-09 s needs 2500000000 steps for the 2.5 s of bump; a run '
        'keeps every step in memory, at most 5000000 steps (a step >= 5e-07 s)')
    assert not (tmp_path / 'bag').exists()


@pytest.mark.parametrize('value, message', [
    ('0', '--step must be in (0, 0.05] s, got 0.0'),
    ('nan', '--step must be in (0, 0.05] s, got nan'),
    ('1.5e-9', '--step must be a whole number of nanoseconds (bag time stamps), got 1.5e-09'),
])
def test_replay_bad_step_is_refused(tmp_path, capsys, value, message):
    bag = samples.write_bag(tmp_path / 'bag', samples.scalar_messages(
        '/vehicle/cmd/throttle', 'std_msgs/msg/Float64', [0, 10_000_000], [0.5, 0.0]))
    rc = cli.main(['replay', str(bag), '--step', value, '--out', str(tmp_path / 'out')])
    assert rc == 2
    assert _stderr_line(capsys) == f'vehicle-sim replay: error: {message}'


@pytest.mark.parametrize('option, make, message', [
    ('--tolerances', lambda p: _vehicle(p, data=b'\x89PNG\r\n' + bytes(16), name='tol.yaml'),
     "{path}: not a text (UTF-8 YAML) file: byte 0 is b'\\x89'"),
    ('--node-params', lambda p: _vehicle(p, data=b'#' * (1 << 21), name='params.yaml'),
     '{path}: larger than 1024 KiB: not a parameter file'),
    ('--initial-speed', lambda p: 'nan', '--initial-speed must be a finite number, got nan'),
    ('--initial-pose', lambda p: '0,inf,0', "--initial-pose '0,inf,0': expected X,Y,YAW (three finite numbers)"),
], ids=['binary-tolerances', 'huge-node-params', 'nan-speed', 'inf-pose'])
def test_replay_bad_files_and_values_are_one_line(tmp_path, capsys, option, make, message):
    bag = samples.write_bag(tmp_path / 'bag', samples.scalar_messages(
        '/vehicle/cmd/throttle', 'std_msgs/msg/Float64', [0, 10_000_000], [0.5, 0.0]))
    value = make(tmp_path)
    rc = cli.main(['replay', str(bag), option, str(value), '--out', str(tmp_path / 'out')])
    assert rc == 2
    assert _stderr_line(capsys) == f'vehicle-sim replay: error: {message.format(path=value)}'


@pytest.mark.parametrize('args, message', [
    (['--step', '0'], '--step must be in (0, 0.05] s, got 0.0'),
    (['--steps', '0'], '--steps must be an integer >= 1, got 0'),
    (['--steps', '100000000000'], '--steps must be at most 10000000, got 100000000000'),
])
def test_bench_bad_values_are_one_line(capsys, args, message):
    assert cli.main(['bench', '--integrator', 'euler', *args]) == 2
    assert _stderr_line(capsys) == f'vehicle-sim bench: error: {message}'


# -- one place maps exceptions to exit codes ------------------------------------------------------
def test_exit_codes_of_exceptions():
    assert cli.exit_code_of(KeyboardInterrupt()) == (130, 'interrupted')
    assert cli.exit_code_of(cli.UsageError('--x must be > 0')) == (2, '--x must be > 0')
    assert cli.exit_code_of(VehicleConfigError('chassis.mass', 'must be > 0, got -1')) == (
        2, 'bad vehicle file: chassis.mass: must be > 0, got -1')
    assert cli.exit_code_of(OSError(28, 'No space left on device', '/x/bag_0.mcap')) == (
        2, '/x/bag_0.mcap: No space left on device')
    assert cli.exit_code_of(RuntimeError('a bug')) is None        # a bug keeps its traceback


INTERRUPTED = '''
def add_arguments(parser):
    pass

def main(args):
    raise KeyboardInterrupt
'''


def test_ctrl_c_in_a_command_is_exit_130_with_one_line(tmp_path, monkeypatch, capsys):
    import vehicle_sim.commands
    (tmp_path / 'zz_interrupted.py').write_text(INTERRUPTED)
    monkeypatch.setattr(vehicle_sim.commands, '__path__',
                        list(vehicle_sim.commands.__path__) + [str(tmp_path)])
    monkeypatch.setattr(cli, 'COMMANDS', dict(cli.COMMANDS, zz_interrupted='raises Ctrl-C'))
    try:
        assert cli.main(['zz_interrupted']) == 130
    finally:
        sys.modules.pop('vehicle_sim.commands.zz_interrupted', None)
    assert _stderr_line(capsys) == 'vehicle-sim zz_interrupted: interrupted'
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler   # restored


def test_ctrl_c_twice_during_a_run_is_exit_130_and_the_bag_is_closed(tmp_path):
    """SIGINT twice while `run` steps: no traceback, one line, and the bag is complete and says
    the run was cut short at the time of its last step (the second Ctrl-C does not break the
    close). At 0.1 ms steps (250 000: ~2 s of stepping) the signals land while it steps."""
    from vehicle_sim.recording.writer import STATUS_KEY, bag_status
    bag = tmp_path / 'bag'
    proc = subprocess.Popen([sys.executable, '-m', 'vehicle_sim.cli', 'run', 'launch-and-stop',
                             '--step', '0.0001', '--out', str(bag)], stderr=subprocess.PIPE, text=True)
    def stepping():          # the bag's MCAP file grows once the run steps (chunks of 1 MiB)
        mcap = bag / 'bag_0.mcap'
        return (bag / 'metadata.yaml').exists() and mcap.exists() and mcap.stat().st_size > 100_000

    try:
        deadline = time.monotonic() + 120.0
        while proc.poll() is None and not stepping() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert stepping(), 'the run did not start stepping'
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGINT)
        err = proc.stderr.read()
        rc = proc.wait(timeout=60)
    finally:
        proc.kill()
    assert rc == 130, err
    assert err == 'vehicle-sim run: interrupted\n'
    assert bag_status(bag) is None
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']['custom_data']
    cut = re.fullmatch(r'interrupted: KeyboardInterrupt at t = ([0-9.e+-]+) s of 25 s', custom[STATUS_KEY])
    assert cut and 0.0 < float(cut.group(1)) < 25.0
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    applied = next(t['message_count'] for t in info['topics_with_message_count']
                   if t['topic_metadata']['name'] == '/vehicle/applied_inputs')
    assert applied == round(float(cut.group(1)) / 0.0001)      # one a step: the steps it holds


# -- memory follows the work -------------------------------------------------------------------
def _gap_bag(path, inputs):
    """Two messages 1e6 s apart: command topic, or recorded applied inputs."""
    store = samples.jazzy()
    if inputs == 'commands':
        return samples.write_bag(path, samples.scalar_messages(
            '/vehicle/cmd/throttle', 'std_msgs/msg/Float64', [0, GAP_NS], [0.5, 0.0], store))
    arr = store.types['std_msgs/msg/Float64MultiArray']
    layout = store.types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0)
    return samples.write_bag(path, [
        ('/vehicle/applied_inputs', 'std_msgs/msg/Float64MultiArray', t,
         arr(layout=layout, data=np.array([0.0, th, 0.0]))) for t, th in ((0, 0.5), (GAP_NS, 0.0))],
        typestore=store)


MEMORY_LIMIT = 1 << 30      # address-space data limit of the replay process: a per-step array
                            # over the 5e8 steps of the gap (4 GB) fails at once, not after minutes
PEAK_RSS_LIMIT_MB = 300     # measured 190 MB (imports, fake model, 2 s replay)
# `vehicle-sim replay ...` that writes its own peak resident memory (VmHWM, kB) as the last line
# of stderr: the rusage of a child (ru_maxrss) keeps the peak of the process it was forked
# from across exec, i.e. the pytest worker's, which grows with the tests run before
_PEAK_OF_MAIN = ('import sys\n'
                 'from vehicle_sim.cli import main\n'
                 'rc = main(sys.argv[1:])\n'
                 'hwm = next(l for l in open("/proc/self/status") if l.startswith("VmHWM:"))\n'
                 'print(hwm.split()[1], file=sys.stderr)\n'
                 'sys.exit(rc)\n')


@pytest.mark.parametrize('inputs', ['commands', 'applied'])
def test_replay_of_a_huge_gap_with_duration_stays_small(tmp_path, inputs):
    bag = _gap_bag(tmp_path / 'gap', inputs)
    proc = subprocess.Popen(
        [sys.executable, '-c', _PEAK_OF_MAIN, 'replay', str(bag), '--duration', '2', '--out',
         str(tmp_path / 'out'), '--plots', 'none', '--model-factory', FAKE],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_DATA, (MEMORY_LIMIT, MEMORY_LIMIT)))
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert out.splitlines()[0].startswith(f'NO_REFERENCE {bag} -> {tmp_path / "out" / "gap_replay"} '
                                          '[2.000 s simulated'), out
    assert int(err.splitlines()[-1]) / 1024 < PEAK_RSS_LIMIT_MB


def test_per_step_inputs_are_made_block_by_block():
    """Without --duration the whole 1e6 s span is replayed: its inputs are made as the model
    steps, a block at a time (tracemalloc peak for the first block, not for 5e8 steps)."""
    from msg_adapters.inputs import CommandInputs
    from types import SimpleNamespace
    n_steps = GAP_NS // 2_000_000 + 1
    tracemalloc.start()
    try:
        applied = applied_input_blocks(np.array([[0.0, 0.5, 0.0], [0.0, 0.0, 0.0]]),
                                       np.array([0, GAP_NS]), step_blocks(0, 2_000_000, n_steps))
        first = next(applied)
        events = [(0, 'cmd_throttle', SimpleNamespace(data=0.5)),
                  (GAP_NS, 'cmd_throttle', SimpleNamespace(data=0.0))]
        commands = next(command_input_blocks(CommandInputs('float64'), events,
                                             step_blocks(0, 2_000_000, n_steps), 0))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 << 20                      # a block is 32768 steps: well under 8 MB
    assert len(first) == len(commands) == 1 << 15
    assert set(first.throttle) == set(commands.throttle) == {0.5}


def test_blocks_give_the_same_inputs_as_one_array():
    starts = np.arange(100_000, dtype=np.int64) * 2_000_000
    samples_ns = np.array([0, 3_000_000, 150_000_000_000])
    values = np.array([[0.1, 0.2, 0.0], [0.3, 0.4, 0.0], [0.0, 0.0, 1.0]])
    blocks = list(applied_input_blocks(values, samples_ns, step_blocks(0, 2_000_000, 100_000)))
    whole = next(applied_input_blocks(values, samples_ns, [(0, starts)]))
    assert np.array_equal(np.concatenate([b.steering for b in blocks]), whole.steering)
    assert np.array_equal(np.concatenate([b.brake for b in blocks]), whole.brake)


def test_replay_keeps_only_the_samples_the_comparison_uses():
    """Of a replayed topic only the samples bracketing each reference time are kept (memory
    follows the reference), and interpolating from them gives exactly what all samples give."""
    from types import SimpleNamespace
    from vehicle_sim.replay.compare import interpolate_onto
    from vehicle_sim.replay.pipeline import _ReferenceCapture
    ref_t = np.array([5_000_000, 11_000_000, 20_000_000, 997_000_000], dtype=np.int64)
    reference = SimpleNamespace(stamp_ns=ref_t, log_ns=ref_t)
    capture = _ReferenceCapture('T', reference)
    rep_t = np.arange(0, 1_000_000_001, 2_000_000, dtype=np.int64)
    rep_v = np.sin(rep_t / 1e8)
    for t, v in zip(rep_t.tolist(), rep_v.tolist()):
        capture.add(t, struct.pack('<d', v))
    _, times, payloads = capture.result()
    values = np.frombuffer(payloads.buffer, '<f8')
    assert times == [4_000_000, 6_000_000, 10_000_000, 12_000_000, 20_000_000, 996_000_000,
                     998_000_000]
    kept = interpolate_onto(np.array(times), np.array(values), ref_t)
    assert np.array_equal(kept, interpolate_onto(rep_t, rep_v, ref_t))
    assert math.isclose(kept[2], rep_v[10], rel_tol=0, abs_tol=0)   # exact hit: taken as is


class _CaptureSpecification:
    """The samples a reference capture keeps, one sample at a time with bisect (the former
    _ReferenceCapture, kept as the specification): a sample is kept if a reference time lies
    in (previous sample, sample] or in [sample, next sample); the last one if a reference
    time is at or after it."""

    def __init__(self, ref):
        self.ref, self.times, self.payloads = sorted(set(ref)), [], []
        self._pending, self._right = None, 0

    def add(self, t_ns, payload):
        from bisect import bisect_left, bisect_right
        ref, pending, self._pending = self.ref, self._pending, None
        if pending is not None and bisect_left(ref, t_ns) > bisect_left(ref, pending[0]):
            self.times.append(pending[0])
            self.payloads.append(pending[1])
        right = bisect_right(ref, t_ns)
        if right > self._right:
            self.times.append(t_ns)
            self.payloads.append(payload)
        else:
            self._pending = (t_ns, payload)
        self._right = right

    def result(self):
        from bisect import bisect_left
        if self._pending is not None and bisect_left(self.ref, self._pending[0]) < len(self.ref):
            self.times.append(self._pending[0])
            self.payloads.append(self._pending[1])
        return self.times, self.payloads


@pytest.mark.parametrize('seed', range(6))
def test_the_capture_keeps_in_batches_what_one_sample_at_a_time_keeps(seed):
    """Replayed samples (sometimes at a reference time, sometimes many between two, some
    reference times before the first sample or after the last) fed as rows of random batch
    sizes and one at a time, mixed: the same kept times and payloads as the bisect
    specification."""
    from types import SimpleNamespace
    from vehicle_sim.replay.pipeline import _ReferenceCapture
    rng = np.random.default_rng(seed)
    rep_t = np.cumsum(rng.integers(1, 5, 3000)) * 1_000_000
    ref_t = np.sort(np.concatenate((rng.choice(rep_t, 40), rng.integers(-5_000_000, rep_t[-1] + 9_000_000, 60),
                                    rep_t[rng.integers(0, 3000, 5)] + 1)))
    stamps = np.sort(rng.choice(ref_t, 30))                     # header stamps and log times
    reference = SimpleNamespace(stamp_ns=stamps if seed % 2 else np.zeros(0, np.int64), log_ns=ref_t)
    payloads = rng.integers(0, 256, (len(rep_t), 9), dtype=np.uint8)
    spec = _CaptureSpecification(np.concatenate((stamps, ref_t)).tolist() if seed % 2 else ref_t.tolist())
    capture = _ReferenceCapture('T', reference)
    i = 0
    while i < len(rep_t):
        n = int(rng.choice([1, 2, 7, 300, 1500]))
        if rng.random() < 0.3:                                   # one at a time
            for t, p in zip(rep_t[i:i + n].tolist(), payloads[i:i + n]):
                capture.add(t, p.tobytes())
        else:
            capture.add_rows(rep_t[i:i + n], payloads[i:i + n])
        i += n
    for t, p in zip(rep_t.tolist(), payloads):
        spec.add(t, p.tobytes())
    type_name, times, kept = capture.result()
    assert type_name == 'T' and (times, list(kept)) == spec.result()
    assert 20 < len(times) < 400
