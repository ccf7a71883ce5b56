"""`vehicle-sim validate --quick` end to end: exit status, report.md, results.json."""
import argparse
import json

import pytest

from vehicle_sim.commands import validate
from vehicle_sim.model import load_vehicle_config
from vehicle_sim.validation import paper
from vehicle_sim.validation.report import TOL, pattern_check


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


PAPER_PATTERN = ('table2_pattern_steady_tire', 'table1_pattern_steady_tire')


@pytest.mark.slow
def test_quick_run(tmp_path):
    """`vehicle-sim validate --quick`: every check states its limit and source, both tires'
    Tables 1-2 are reported, every check but the paper's divergence pattern passes (that one:
    test_the_steady_tire_reproduces_the_papers_divergence_pattern), and the exit status is 1
    exactly when a check fails."""
    p = argparse.ArgumentParser()
    validate.add_arguments(p)
    rc = validate.main(p.parse_args(['--quick', '--out', str(tmp_path)]))
    res = json.loads((tmp_path / 'results.json').read_text())
    assert rc == (1 if any(not c['pass'] and not c.get('known_difference') for c in res['checks']) else 0)
    # only the paper's divergence pattern is a documented known difference
    assert {c['name'] for c in res['checks'] if c.get('known_difference')} <= set(PAPER_PATTERN)
    assert all(c['limit'] is not None and c['source'] and c['message'] for c in res['checks'])
    names = {c['name'] for c in res['checks']}
    assert set(PAPER_PATTERN) | {'free_rolling_bump', 'drive_reaction', 'step_independence', 'energy_beyond_fit_range',
                                 'energy_free_rolling_bump', 'energy_free_decay', 'energy_steady_circle',
                                 'iso7401_yaw_rate_response_time_vs_absolute', 'iso4138_understeer_gradient',
                                 'ride_frequency_front', 'ride_damping_front'} <= names
    failed = [c['message'] for c in res['checks'] if not c['pass'] and c['name'] not in PAPER_PATTERN]
    assert not failed, failed
    assert res['table2']['plant_options']['tire_model'] == 'transient'
    assert res['table2_steady']['plant_options']['tire_model'] == 'steady'
    text = (tmp_path / 'report.md').read_text()
    assert 'Static wheel loads' in text and 'Table 2' in text and 'euler, steady' in text
    # absolute-coordinate DAE vs plant, default car: the section-4 bump (z, pitch, az) and the
    # step steer (yaw rate, ay, roll) each within 2 % of the peak; constraints held to 1e-6 m
    for key in ('absolute_bump', 'absolute_step_steer'):
        cmp_ = res[key]
        assert not cmp_.get('diverged'), cmp_
        for signal, v in cmp_['signals'].items():
            assert v['difference_pct_of_peak'] < 100 * TOL['absolute_vs_plant_peak'], (key, signal, v)
        assert cmp_['max_constraint_violation'] < 1e-6, key
    assert any(f.endswith('.png') for f in res['figures'])


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known difference (issue 12, docs/VALIDATION.md): the steady tire's "
                   "fastest modes are real, so Euler is the most robust method here, the reverse of the paper")
def test_the_steady_tire_reproduces_the_papers_divergence_pattern():
    """Paper Table 2 (step steer to 4 m/s^2): Euler X from 3 ms, AB3 from 4 ms, AB2 holds at
    4 ms and fails at 6 ms; Table 1 (bump-large): no X up to 6 ms -- with the paper's
    steady-slip tire (issue 12), euler/ab2/ab3 at 1-6 ms, as `validate --quick` runs them
    (plant only, a few seconds)."""
    cfg = load_vehicle_config('sedan_macpherson')
    quiet = {'log': lambda *a: None, 'tire_model': 'steady'}
    angle = paper.find_steer_angle(cfg, tol=0.01, **quiet)['angle']
    checks = []
    for key, sc, pk in (('table2', paper.scenario('step-steer', angle), 'step-steer'),
                        ('table1', paper.scenario('bump-large'), 'bump-large')):
        tab = paper.integrator_table(sc, cfg, methods=('euler', 'ab2', 'ab3'), reference=('rk4', 0.001), **quiet)
        checks.append(pattern_check(tab, pk, f'{key}_pattern_steady_tire'))
    failed = [c['message'] for c in checks if not c['pass']]
    assert not failed, failed
