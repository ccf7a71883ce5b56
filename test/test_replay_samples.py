"""The shipped sample bags (bags/) replay with the real model and pass their references.

If the model's behaviour changes on purpose, regenerate them (docs/REPLAY.md):
    .venv/bin/python tools/make_sample_bags.py
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vehicle_sim.cli import main as cli_main

REPO = Path(__file__).resolve().parent.parent
BAGS = REPO / 'bags'
ECU_ARGS = ['--map', 'steering=/ecu/steer_cmd', '--map', 'throttle=/ecu/accel_pedal',
            '--map', 'brake=/ecu/brake_pedal', '--convention', 'steering=normalized']


def _require(name):
    path = BAGS / name
    if not path.is_dir():
        pytest.skip(f'sample bag {path} not generated (tools/make_sample_bags.py)')
    return path


def _replay(bag, out, *extra):
    rc = cli_main(['replay', str(bag), '--out', str(out), '--plots', 'none', *extra])
    return rc, json.loads((out / 'report.json').read_text())['bags'][0]


def _assert_pass(entry):
    assert entry['status'] == 'pass', entry['failed_signals'] or entry['error']
    assert entry['signals_compared'] > 50


def _assert_exact(entry):
    """Same code, same bag, same platform (the bag's vehicle_sim.platform, model.jit.
    float_platform: CPU, libm, numerics): every error exactly 0 (regenerate the samples after
    a model change). On another platform the results agree to rounding, grown over the run:
    the bag must still pass its tolerances, and every error stays below 1 % of its tolerance
    (a model change moves some signal by far more; that rounding-sized differences stay
    within it is the next-but-one test, on every platform)."""
    _assert_pass(entry)
    worst = max(entry['signals'], key=lambda s: s['max_abs_error'])
    if entry['setup']['platform']['same']:
        assert worst['max_abs_error'] == 0.0, worst['name']
        return True
    for s in entry['signals']:
        assert s['max_abs_error'] <= 0.01 * s['tolerance']['max'], s['name']
    return False


def test_samples_are_small():
    bags = [p for p in BAGS.iterdir() if p.is_dir()] if BAGS.is_dir() else []
    if not bags:
        pytest.skip('no sample bags')
    for bag in bags:
        size = sum(p.stat().st_size for p in bag.rglob('*') if p.is_file())
        assert size < 2 * 1024 * 1024, (bag.name, size)


def test_ecu_sample_with_map_and_normalized_steering(tmp_path):
    bag = _require('ecu_commands')
    rc, entry = _replay(bag, tmp_path, *ECU_ARGS)
    assert rc == 0
    assert entry['storage'] == 'sqlite3' and entry['input_source'] == 'commands'
    assert entry['commands']['steering']['type'] == 'std_msgs/msg/Float32'
    assert entry['setup']['initial_speed'] == 15.0
    assert entry['setup']['source']['initial_speed'] == 'metadata'
    _assert_pass(entry)


def test_ecu_sample_without_map_has_no_command_topics(tmp_path, capsys):
    bag = _require('ecu_commands')
    rc, entry = _replay(bag, tmp_path)
    assert rc == 2 and 'no command topics' in entry['error'] and '--map' in entry['error']


@pytest.mark.slow
def test_step_steer_sample_replays_exactly(tmp_path):
    bag = _require('step_steer')
    rc, entry = _replay(bag, tmp_path)
    assert rc == 0 and entry['input_source'] == 'applied_inputs'
    assert entry['setup']['initial_speed'] == pytest.approx(80 / 3.6)
    _assert_pass(entry)


def test_a_response_bag_holds_the_same_messages_in_every_storage_preset(tmp_path):
    """--storage-preset-profile changes how the chunks are written, nothing else: by default
    (rosbag2's) uncompressed, zstd_fast and zstd_small compressed; the messages, metadata.yaml
    and report the same."""
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    bag = _require('step_steer')
    seen = {}
    for preset in ('none', 'zstd_fast', 'zstd_small'):
        out = tmp_path / preset
        assert cli_main(['replay', str(bag), '--plots', 'none', '--out', str(out),
                         '--storage-preset-profile', preset]) == 0
        mcap = next((out / 'step_steer_replay').glob('*.mcap'))
        chunks = {r.compression for r in StreamReader(str(mcap), emit_chunks=True).records
                  if type(r).__name__ == 'Chunk'}
        assert chunks == ({''} if preset == 'none' else {'zstd'})
        with open(mcap, 'rb') as f:
            messages = [(c.topic, m.log_time, bytes(m.data))
                        for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
        report = json.loads((out / 'report.json').read_text())['bags'][0]
        seen[preset] = (messages, (out / 'step_steer_replay' / 'metadata.yaml').read_bytes(),
                        report['signals'], report['identical_payloads'])
    assert seen['none'] == seen['zstd_fast'] == seen['zstd_small']


def test_node_sample_first_seconds(tmp_path):
    bag = _require('node_closed_loop')
    rc, entry = _replay(bag, tmp_path, '--duration', '3')
    assert rc == 0 and entry['input_source'] == 'applied_inputs'
    _assert_exact(entry)


@pytest.mark.slow
def test_node_sample_whole_run(tmp_path):
    bag = _require('node_closed_loop')
    rc, entry = _replay(bag, tmp_path)
    assert rc == 0
    if not _assert_exact(entry):
        return                              # another platform: payloads equal to rounding only
    identical = entry['identical_payloads']
    assert identical, 'no output topic compared byte for byte'
    for topic, (same, compared) in identical.items():
        assert compared > 0 and same == compared, (topic, same, compared)


@pytest.mark.slow
def test_the_node_sample_replayed_from_a_state_off_by_rounding_stays_within_a_hundredth_of_its_tolerances(tmp_path):
    """The premise of _assert_exact on another platform: 1e-15 m/s of initial speed (the
    size of a rounding difference at rest) changes no replayed signal of the 25 s closed-loop
    sample by more than 1 % of its tolerance (the launch from rest once followed such noise;
    a bag recorded on another CPU then replayed with 27 signals out of tolerance)."""
    bag = _require('node_closed_loop')
    rc, entry = _replay(bag, tmp_path, '--initial-speed', '1e-15')
    assert rc == 0
    _assert_pass(entry)
    for s in entry['signals']:
        assert s['max_abs_error'] <= 0.01 * s['tolerance']['max'], s['name']


def _messages(path):
    """{topic: (log times, {field: values})} of a bag, every numeric field flattened."""
    from vehicle_sim.replay.reader import open_bag
    from vehicle_sim.replay.signals import topic_series
    with open_bag(path) as bag:
        data = bag.read(sorted(bag.topics))
    return {topic: (d.log_ns, {s.path: s.values for s in topic_series(d).values()})
            for topic, d in data.items()}


@pytest.mark.slow
def test_regenerating_the_ecu_sample_gives_the_same_bytes(tmp_path):
    """The sample is what today's code makes of its commands: the same bytes where it was
    made (same platform, model.jit.float_platform), elsewhere the same messages at the same
    times with every value equal to 1e-9 of its signal's largest magnitude (rounding, grown over a 5 s
    replay; a model change moves the response by far more)."""
    import yaml
    from vehicle_sim.model.jit import float_platform
    bag = _require('ecu_commands')
    subprocess.run([sys.executable, str(REPO / 'tools' / 'make_sample_bags.py'), '--out', str(tmp_path),
                    '--only', 'ecu_commands'], check=True, cwd=REPO, capture_output=True)
    made = tmp_path / 'ecu_commands'
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']['custom_data']
    if custom.get('vehicle_sim.platform') == float_platform():
        for name in ('ecu_commands.db3', 'metadata.yaml'):
            assert (made / name).read_bytes() == (bag / name).read_bytes(), name
        return
    stored, fresh = _messages(bag), _messages(made)
    assert sorted(stored) == sorted(fresh)
    for topic, (times, fields) in stored.items():
        assert np.array_equal(times, fresh[topic][0]), topic
        assert sorted(fields) == sorted(fresh[topic][1]), topic
        for path, values in fields.items():
            finite = np.abs(values[np.isfinite(values)])
            scale = max(float(finite.max()) if finite.size else 0.0, 1e-12)
            assert np.allclose(fresh[topic][1][path], values, rtol=0.0, atol=1e-9 * scale,
                               equal_nan=True), (topic, path)


def _signal_results(entry):
    return {s['name']: {k: v for k, v in s.items() if k != 'trace'} for s in entry['signals']}


def test_a_failing_replay_judges_the_signals_message_by_message_would(tmp_path, monkeypatch):
    """A replay that fails (another vehicle) compares its replayed messages as arrays,
    decoded by the reference's own template (the bytes are not the reference's, so the
    byte-for-byte shortcut does not apply): the same verdicts and numbers, to the last bit,
    as with every message deserialized and flattened one by one (CdrTemplate.decode
    refusing every payload puts reader and comparison on that path)."""
    bag = _require('node_closed_loop')
    extra = ('--vehicle', 'bmw320i_commonroad', '--duration', '4')
    rc, columns = _replay(bag, tmp_path / 'columns', *extra)
    assert rc == 1 and columns['signals_failed'] > 10
    from msg_adapters.encode import CdrTemplate
    monkeypatch.setattr(CdrTemplate, 'decode', lambda self, payloads: None)
    rc, one_by_one = _replay(bag, tmp_path / 'one_by_one', *extra)
    assert rc == 1
    assert _signal_results(columns) == _signal_results(one_by_one)
