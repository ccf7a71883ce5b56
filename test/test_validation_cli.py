"""`vehicle-sim validate --quick` end to end: exit status, report.md, results.json."""
import argparse
import json

import pytest

from vehicle_sim.commands import validate


def test_arguments():
    p = argparse.ArgumentParser()
    validate.add_arguments(p)
    a = p.parse_args(['--quick', '--out', 'x', '--no-figures'])
    assert a.quick and a.out == 'x' and a.no_figures and a.vehicle == 'sedan_macpherson'


def test_bad_vehicle_is_usage_error(tmp_path, capsys):
    p = argparse.ArgumentParser()
    validate.add_arguments(p)
    rc = validate.main(p.parse_args(['--quick', '--out', str(tmp_path), '--vehicle', str(tmp_path / 'nope.yaml')]))
    assert rc == 2
    assert 'nope' in capsys.readouterr().err


@pytest.mark.slow
def test_quick_run(tmp_path):
    p = argparse.ArgumentParser()
    validate.add_arguments(p)
    rc = validate.main(p.parse_args(['--quick', '--out', str(tmp_path)]))
    assert rc == 0
    text = (tmp_path / 'report.md').read_text()
    assert 'Static wheel loads' in text and 'Table 2' in text
    res = json.loads((tmp_path / 'results.json').read_text())
    assert res['static']['pass'] and res['absolute_step_steer']['pass'] and res['bicycle']['pass']
    assert any(f.endswith('.png') for f in res['figures'])
