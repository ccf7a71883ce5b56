"""`vehicle-sim validate --quick` end to end: exit status, report.md, results.json."""
import argparse
import json

import pytest

from vehicle_sim.commands import validate
from vehicle_sim.validation.report import TOL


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
    # absolute-coordinate DAE vs plant, default car: the section-4 bump (z, pitch, az) and the
    # step steer (yaw rate, ay, roll) each within 2 % of the peak; constraints held to 1e-6 m
    for key in ('absolute_bump', 'absolute_step_steer'):
        cmp_ = res[key]
        assert not cmp_.get('diverged'), cmp_
        for signal, v in cmp_['signals'].items():
            assert v['difference_pct_of_peak'] < 100 * TOL['absolute_vs_plant_peak'], (key, signal, v)
        assert cmp_['max_constraint_violation'] < 1e-6, key
    assert any(f.endswith('.png') for f in res['figures'])
