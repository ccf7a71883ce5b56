"""The shipped sample bags (bags/) replay with the real model and pass their references.

If the model's behaviour changes on purpose, regenerate them (docs/REPLAY.md):
    .venv/bin/python tools/make_sample_bags.py
"""
import json
import subprocess
import sys
from pathlib import Path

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
    """Same code, same bag: every error exactly 0 (regenerate the samples after a model change)."""
    _assert_pass(entry)
    worst = max(entry['signals'], key=lambda s: s['max_abs_error'])
    assert worst['max_abs_error'] == 0.0, worst['name']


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
    _assert_exact(entry)
    identical = entry['identical_payloads']
    assert identical, 'no output topic compared byte for byte'
    for topic, (same, compared) in identical.items():
        assert compared > 0 and same == compared, (topic, same, compared)


@pytest.mark.slow
def test_regenerating_the_ecu_sample_gives_the_same_bytes(tmp_path):
    bag = _require('ecu_commands')
    subprocess.run([sys.executable, str(REPO / 'tools' / 'make_sample_bags.py'), '--out', str(tmp_path),
                    '--only', 'ecu_commands'], check=True, cwd=REPO, capture_output=True)
    for name in ('ecu_commands.db3', 'metadata.yaml'):
        assert (tmp_path / 'ecu_commands' / name).read_bytes() == (bag / name).read_bytes(), name
