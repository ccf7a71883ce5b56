"""vehicle-sim dispatcher (vehicle_sim.cli) and config lookup (vehicle_sim.paths)."""
import sys
from pathlib import Path

import pytest

import vehicle_sim.commands
from vehicle_sim import cli, paths

REPO = Path(__file__).resolve().parent.parent

GOOD_COMMAND = '''
def add_arguments(parser):
    parser.add_argument('--code', type=int, default=0)

def main(args):
    return args.code
'''


@pytest.fixture
def fake_commands(tmp_path, monkeypatch):
    """Commands 'zz_good' (returns --code) and 'zz_broken' (raises on import) in a temp dir."""
    (tmp_path / 'zz_good.py').write_text(GOOD_COMMAND)
    (tmp_path / 'zz_broken.py').write_text('raise RuntimeError("imported zz_broken")\n')
    monkeypatch.setattr(vehicle_sim.commands, '__path__',
                        list(vehicle_sim.commands.__path__) + [str(tmp_path)])
    monkeypatch.setattr(cli, 'COMMANDS', dict(cli.COMMANDS, zz_good='good', zz_broken='broken',
                                              zz_missing='not there'))
    yield
    for name in ('zz_good', 'zz_broken'):
        sys.modules.pop(f'vehicle_sim.commands.{name}', None)


def test_missing_command_modules_are_not_listed(fake_commands):
    names = cli.available_commands()
    assert 'zz_good' in names and 'zz_broken' in names
    assert 'zz_missing' not in names


def test_dispatch_returns_command_exit_code_and_imports_only_that_command(fake_commands):
    assert cli.main(['zz_good', '--code', '7']) == 7
    assert cli.main(['zz_good']) == 0
    assert 'vehicle_sim.commands.zz_broken' not in sys.modules


def test_help_lists_commands_without_importing_them(fake_commands, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(['--help'])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert 'zz_good' in out and 'zz_broken' in out and 'zz_missing' not in out
    assert 'vehicle_sim.commands.zz_broken' not in sys.modules


def test_no_command_prints_help_and_returns_2(capsys):
    assert cli.main([]) == 2
    assert 'usage: vehicle-sim' in capsys.readouterr().err


def test_unknown_command_is_a_usage_error():
    with pytest.raises(SystemExit) as exc:
        cli.main(['no-such-command'])
    assert exc.value.code == 2


def test_config_dir_override(tmp_path, monkeypatch):
    (tmp_path / 'vehicles').mkdir()
    (tmp_path / 'vehicles' / 'test_car.yaml').write_text('name: test_car\n')
    monkeypatch.setenv(paths.CONFIG_DIR_ENV, str(tmp_path))
    assert paths.config_dir() == tmp_path
    assert paths.vehicle_names() == ['test_car']
    assert paths.vehicle_config_path('test_car') == tmp_path / 'vehicles' / 'test_car.yaml'
    with pytest.raises(FileNotFoundError, match='available: test_car'):
        paths.vehicle_config_path('no_such_car')
    monkeypatch.setenv(paths.CONFIG_DIR_ENV, str(tmp_path / 'absent'))
    with pytest.raises(FileNotFoundError, match='not a directory'):
        paths.config_dir()


def test_vehicle_config_path_accepts_file_paths(tmp_path):
    car = tmp_path / 'my_car.yaml'
    car.write_text('name: my_car\n')
    assert paths.vehicle_config_path(str(car)) == car.resolve()
    assert paths.vehicle_config_path(car) == car.resolve()
    with pytest.raises(FileNotFoundError, match='does not exist'):
        paths.vehicle_config_path(tmp_path / 'missing.yaml')
    with pytest.raises(FileNotFoundError):
        paths.vehicle_config_path('')


def test_checkout_config_found_from_source_tree(monkeypatch):
    if not (REPO / 'config').is_dir():
        pytest.skip('no config/ in this checkout yet')
    monkeypatch.delenv(paths.CONFIG_DIR_ENV, raising=False)
    assert paths.config_dir() == REPO / 'config'
