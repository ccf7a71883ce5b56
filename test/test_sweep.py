"""`vehicle-sim sweep`: bags x vehicle variants (changes to the loaded config dict)."""
import json
from pathlib import Path

import pytest

from vehicle_sim.cli import main as cli_main
from vehicle_sim.model import load_vehicle_config
from vehicle_sim.replay.sweep import apply_variant, variants_from_options

BAGS = Path(__file__).resolve().parent.parent / 'bags'


def test_variants_change_a_copy_of_the_config_at_the_given_paths():
    base = load_vehicle_config('sedan_macpherson')
    mass = base['chassis']['mass']
    variants = variants_from_options(['chassis.mass=+-10%', 'axles.*.tire.friction_static=0.8,1.0'], base)
    assert [name for name, _ in variants][:2] == ['nominal', 'chassis.mass-10%,axles.*.tire.friction_static=0.8']
    assert len(variants) == 1 + 2 * 2
    cfg = dict(variants)['chassis.mass+10%,axles.*.tire.friction_static=0.8']
    assert cfg['chassis']['mass'] == pytest.approx(1.1 * mass)
    assert cfg['axles']['front']['tire']['friction_static'] == 0.8
    assert cfg['axles']['rear']['tire']['friction_static'] == 0.8
    assert base['chassis']['mass'] == mass and dict(variants)['nominal'] == base   # untouched


@pytest.mark.parametrize('bad', ['chassis.weight=+-10%', 'chassis.mass=heavy', 'chassis.mass'])
def test_a_bad_variant_is_exit_2_in_one_line(tmp_path, capsys, bad):
    rc = cli_main(['sweep', str(BAGS / 'step_steer'), '--vary', bad, '--out', str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and 'Traceback' not in err[0]


def test_a_sweep_over_two_variants_and_the_sample_bag_writes_its_summary(tmp_path):
    """The nominal vehicle reproduces the recording (PASS); 20 % more mass does not (FAIL);
    both rows and the spread plot are written. 1 s of the step-steer bag keeps it cheap."""
    variants = tmp_path / 'variants.yaml'
    variants.write_text('heavy: {chassis.mass: 1519.2}\n')
    rc = cli_main(['sweep', str(BAGS / 'step_steer'), '--variants', str(variants),
                   '--duration', '1', '--out', str(tmp_path / 'out')])
    assert rc == 0
    summary = json.loads((tmp_path / 'out' / 'sweep.json').read_text())
    rows = {v['variant']: v['bags'][0] for v in summary['variants']}
    assert list(rows) == ['nominal', 'heavy']
    assert rows['nominal']['status'] == 'pass' and rows['heavy']['status'] == 'fail'
    assert rows['heavy']['worst_nrms'] > rows['nominal']['worst_nrms']
    table = (tmp_path / 'out' / 'sweep.md').read_text()
    assert '| nominal | PASS' in table and '| heavy | FAIL' in table
    for v in summary['variants']:
        assert (tmp_path / 'out' / v['dir'] / 'report.json').is_file()
    pytest.importorskip('matplotlib')
    assert (tmp_path / 'out' / 'sweep.png').stat().st_size > 0
