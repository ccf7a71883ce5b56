"""Vehicle YAML loading and validation (vehicle_sim.model.config)."""
import copy

import pytest
import yaml

from vehicle_sim.model.config import (SCHEMA, VehicleConfigError, list_vehicles, load_vehicle_config,
                                      schema_table, validate_vehicle_config)
from vehicle_sim.paths import vehicle_config_path

REQUIRED_VEHICLES = {'sedan_macpherson', 'sedan_double_wishbone', 'sedan_trailing_arm'}


@pytest.fixture(scope='module')
def base():
    with open(vehicle_config_path('sedan_macpherson'), encoding='utf-8') as f:
        data = yaml.safe_load(f.read().replace('5.0e6', '5.0e+6'))
    data['axles']['rear']['tire'] = dict(data['axles']['rear']['tire'])   # un-share the YAML anchor
    return data


def _write(tmp_path, data, name='bad.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding='utf-8')
    return path


def _set(data, dotted, value):
    d = copy.deepcopy(data)
    node = d
    keys = dotted.split('.')
    for k in keys[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return d


_DELETE = object()


def test_shipped_vehicles_load():
    names = set(list_vehicles())
    assert REQUIRED_VEHICLES <= names
    for name in names:
        cfg = load_vehicle_config(name)
        assert cfg['name'] == name
        assert cfg['source_path'].endswith(f'{name}.yaml')


def test_defaults_filled_and_types(base, tmp_path):
    data = _set(base, 'imu', _DELETE)
    data = _set(data, 'axles.front.suspension.bump_stop', {'clearance': 0.07, 'rate': 5e4})
    data = _set(data, 'axles.rear.suspension.roll_range', _DELETE)          # the default fills in
    cfg = load_vehicle_config(_write(tmp_path, data, 'ok.yaml'))
    assert cfg['imu']['position'] == cfg['chassis']['cg']
    assert cfg['axles']['front']['suspension']['bump_stop']['cubic_rate'] == 0.0
    assert cfg['chassis']['inertia']['ixy'] == 0.0
    assert isinstance(cfg['axles']['front']['suspension']['spring']['rate'], float)
    assert cfg['axles']['rear']['suspension']['roll_range'] == [-0.2, 0.2]


def test_yaml12_exponent_floats_read_as_numbers():
    cfg = load_vehicle_config('sedan_macpherson')   # the file writes cubic_rate: 5.0e6
    assert cfg["axles"]["front"]["suspension"]["bump_stop"]["cubic_rate"] == 2.0e8


@pytest.mark.parametrize('dotted, value, path, reason', [
    ('axles.front.suspension.spring.rate', -3.0, 'axles.front.suspension.spring.rate', 'must be > 0, got -3.0'),
    ('chassis.mass', 'heavy', 'chassis.mass', 'must be a number'),
    ('chassis.mass', float('nan'), 'chassis.mass', 'must be finite'),
    ('axles.rear.tire.vertical_stiffness', float('inf'), 'axles.rear.tire.vertical_stiffness', 'must be finite'),
    ('chassis.cg', [0.0, 0.5], 'chassis.cg', 'must have 3 elements, got 2'),
    ('chassis.cg', [0.0, 'x', 0.5], 'chassis.cg[1]', 'must be a number'),
    ('axles.front.steered', 'yes', 'axles.front.steered', 'must be true or false'),
    ('powertrain.drive', 'fwdd', 'powertrain.drive', 'must be one of fwd, rwd, awd'),
    ('axles.front.suspension.travel_range', [0.1, -0.1], 'axles.front.suspension.travel_range', 'lo < 0 < hi'),
    ('axles.front.suspension.damper.bump.velocities', [0, 0.3, 0.1, 0.6, 0.8, 1.0],
     'axles.front.suspension.damper.bump.velocities', 'strictly increasing'),
    ('axles.front.suspension.damper.rebound.forces', [0, 152, 304],
     'axles.front.suspension.damper.rebound.forces', 'as many values as velocities'),
    ('powertrain.engine.speed', [800, 1500, 1400, 3500, 4500, 5500, 6200, 6600],
     'powertrain.engine.speed', 'strictly increasing'),
    ('powertrain.engine.torque', [100, 200], 'powertrain.engine.torque', 'as many values as speed'),
    ('powertrain.shift_down_speed', 6000, 'powertrain.shift_down_speed', 'must be < shift_up_speed'),
    ('axles.front.suspension.type', 'macferson', 'axles.front.suspension.type', 'must be one of'),
    ('axles.rear.steered', True, 'axles.rear.steered', 'solid_axle cannot be steered'),
    ('axles.front.suspension.spring', _DELETE, 'axles.front.suspension.spring', 'missing section'),
    ('axles.front.unsprung.mass', _DELETE, 'axles.front.unsprung.mass', 'missing required key'),
    ('axles.front.suspension.hardpoints.strut_top', _DELETE,
     'axles.front.suspension.hardpoints.strut_top', 'missing hardpoint'),
    ('axles.front.suspension.hardpoints.strut_top', [0.0, 0.56], 'axles.front.suspension.hardpoints.strut_top',
     'must have 3 elements'),
    ('axles.front.suspension.hardpoints.wheel_center', [0.0, -0.75, 0.277],
     'axles.front.suspension.hardpoints.wheel_center', 'LEFT side'),
    # 0.5 m of bump is beyond what the 0.34 m lower arm can reach: the linkage does not close
    ('axles.front.suspension.travel_range', [-0.1, 0.5], 'axles.front.suspension.hardpoints', 'does not close'),
])
def test_bad_values_name_key_path(base, tmp_path, dotted, value, path, reason):
    with pytest.raises(VehicleConfigError) as err:
        load_vehicle_config(_write(tmp_path, _set(base, dotted, value)))
    msg = str(err.value)
    assert msg.startswith(path + ':'), msg
    assert reason in msg, msg
    assert err.value.key_path == path


def test_unknown_keys_are_typos(base, tmp_path):
    for dotted, path in (('axles.front.suspension.sprng', 'axles.front.suspension.sprng'),
                         ('chassis.masss', 'chassis.masss'),
                         ('axles.front.suspension.hardpoints.strut_tp', 'axles.front.suspension.hardpoints.strut_tp'),
                         ('extra_top_level', 'extra_top_level')):
        with pytest.raises(VehicleConfigError) as err:
            load_vehicle_config(_write(tmp_path, _set(base, dotted, 1.0)))
        assert str(err.value).startswith(path + ':') and 'unknown' in str(err.value)


def test_error_pickles():
    import pickle
    err = pickle.loads(pickle.dumps(VehicleConfigError('a.b', 'must be > 0, got -1')))
    assert str(err) == 'a.b: must be > 0, got -1' and err.key_path == 'a.b'


def test_yaml_syntax_error_names_file_and_line(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('name: broken\nchassis:\n  mass: 1200.0\n  cg: [0.0, 0.0, 0.5\nimu: {}\n', encoding='utf-8')
    with pytest.raises(VehicleConfigError) as err:
        load_vehicle_config(path)
    msg = str(err.value)
    assert msg.startswith(f'{path}:') and 'YAML syntax error' in msg
    line = int(msg[len(str(path)) + 1:].split(':')[0])
    assert 4 <= line <= 5


def test_not_a_mapping_and_missing_file(tmp_path):
    path = tmp_path / 'list.yaml'
    path.write_text('- 1\n- 2\n', encoding='utf-8')
    with pytest.raises(VehicleConfigError):
        load_vehicle_config(path)
    with pytest.raises(FileNotFoundError):
        load_vehicle_config('no_such_vehicle_name')
    with pytest.raises(VehicleConfigError) as err:
        validate_vehicle_config({'name': 'x'})
    assert str(err.value).startswith('chassis:')


def test_every_schema_key_is_in_config_md():
    """docs/CONFIG.md stays in sync with the schema table (every key name and hardpoint appears)."""
    from pathlib import Path
    from vehicle_sim.model.suspension import SUSPENSION_TYPES
    doc = (Path(__file__).resolve().parents[1] / 'docs' / 'CONFIG.md').read_text(encoding='utf-8')
    names = {row[0].rsplit('.', 1)[-1] for row in schema_table()}
    names |= {hp for cls in SUSPENSION_TYPES.values() for hp in cls.required_hardpoints}
    names |= set(SUSPENSION_TYPES) | set(list_vehicles())
    missing = sorted(n for n in names if n not in doc)
    assert not missing, missing


def test_schema_table_is_documented():
    rows = schema_table()
    paths = {r[0] for r in rows}
    assert 'axles.front.suspension.spring.rate' in paths and 'steering.pinion_radius' in paths
    assert all(r[3] for r in rows), [r[0] for r in rows if not r[3]]
    assert set(SCHEMA) >= {'chassis', 'axles', 'steering', 'powertrain', 'brakes'}
