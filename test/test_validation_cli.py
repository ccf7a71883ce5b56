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


PAPER_PATTERN = ('table2_pattern_steady_tire', 'table1_pattern_steady_tire')


@pytest.fixture(scope='module')
def quick_run(tmp_path_factory):
    """One `vehicle-sim validate --quick` for the tests below: (exit status, results, report)."""
    out = tmp_path_factory.mktemp('validate_quick')
    p = argparse.ArgumentParser()
    validate.add_arguments(p)
    rc = validate.main(p.parse_args(['--quick', '--out', str(out)]))
    return rc, json.loads((out / 'results.json').read_text()), (out / 'report.md').read_text()


@pytest.mark.slow
def test_quick_run_writes_every_check_with_its_limit_and_both_tires_tables(quick_run):
    rc, res, text = quick_run
    assert all(c['limit'] is not None and c['source'] and c['message'] for c in res['checks'])
    names = {c['name'] for c in res['checks']}
    assert set(PAPER_PATTERN) | {'free_rolling_bump', 'drive_reaction', 'step_independence', 'energy_beyond_fit_range',
                                 'energy_free_rolling_bump', 'energy_free_decay', 'energy_steady_circle',
                                 'iso7401_yaw_rate_response_time_vs_absolute', 'iso4138_understeer_gradient',
                                 'ride_frequency_front', 'ride_damping_front'} <= names
    assert res['table2']['plant_options']['tire_model'] == 'transient'
    assert res['table2_steady']['plant_options']['tire_model'] == 'steady'
    assert 'Static wheel loads' in text and 'Table 2' in text and 'euler, steady' in text
    assert any(f.endswith('.png') for f in res['figures'])


@pytest.mark.slow
def test_quick_run_exits_nonzero_exactly_when_a_check_fails(quick_run):
    rc, res, _ = quick_run
    assert rc == (1 if any(not c['pass'] for c in res['checks']) else 0)


@pytest.mark.slow
def test_every_reference_check_passes_on_the_shipped_plant(quick_run):
    """All checks but the paper's divergence pattern: DAE, bicycle, ISO 7401/4138, quarter car,
    energy balances, the checks aimed at issue 12's defects."""
    _, res, _ = quick_run
    failed = [c['message'] for c in res['checks'] if not c['pass'] and c['name'] not in PAPER_PATTERN]
    assert not failed, failed
    # absolute-coordinate DAE vs plant, default car: the section-4 bump (z, pitch, az) and the
    # step steer (yaw rate, ay, roll) each within 2 % of the peak; constraints held to 1e-6 m
    for key in ('absolute_bump', 'absolute_step_steer'):
        cmp_ = res[key]
        assert not cmp_.get('diverged'), cmp_
        for signal, v in cmp_['signals'].items():
            assert v['difference_pct_of_peak'] < 100 * TOL['absolute_vs_plant_peak'], (key, signal, v)
        assert cmp_['max_constraint_violation'] < 1e-6, key


@pytest.mark.slow
def test_the_steady_tire_reproduces_the_papers_divergence_pattern(quick_run):
    """Paper Table 2 (step steer): Euler X from 3 ms, AB3 from 4 ms, AB2 holds at 4 ms and fails
    at 6 ms; Table 1 (bump): no X up to 6 ms -- with the paper's steady-slip tire (issue 12)."""
    _, res, _ = quick_run
    failed = [c['message'] for c in res['checks'] if not c['pass'] and c['name'] in PAPER_PATTERN]
    assert not failed, failed
