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
    res = json.loads((tmp_path / 'results.json').read_text())
    failed = [c['message'] for c in res['checks'] if not c['pass']]
    assert rc == 0 and not failed, failed
    # every check states its limit; both tires' Tables 1-2 are reported
    assert all(c['limit'] is not None and c['source'] for c in res['checks'])
    names = {c['name'] for c in res['checks']}
    assert {'table2_pattern_steady_tire', 'table1_pattern_steady_tire', 'free_rolling_bump', 'drive_reaction',
            'step_independence', 'energy_free_rolling_bump', 'energy_free_decay', 'energy_steady_circle',
            'iso4138_understeer_gradient', 'ride_frequency_front'} <= names
    assert res['table2']['plant_options']['tire_model'] == 'transient'
    assert res['table2_steady']['plant_options']['tire_model'] == 'steady'
    text = (tmp_path / 'report.md').read_text()
    assert 'Static wheel loads' in text and 'Table 2' in text and 'euler, steady' in text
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
