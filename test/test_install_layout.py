"""Install layout: what colcon (ament_python) and pip put where, checked without colcon.

Two installs of a copy of the sources into temporary prefixes:
- `pip install --prefix` (non-editable wheel install): console scripts in bin/;
- colcon's own ament_python step, `setup.py ... install --single-version-externally-managed`
  (what colcon-ros runs): console scripts in lib/vehicle_sim/ where `ros2 run` looks.
Both must produce the ament share/ layout (package.xml, ament index marker, every config
file), and with AMENT_PREFIX_PATH=PREFIX the installed package must find its config through
the ament index, exactly as in a sourced colcon workspace.
"""
import configparser
import os
import shutil
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGE = 'vehicle_sim'
REQUIRED_EXEC_DEPENDS = {
    'rclpy', 'std_msgs', 'geometry_msgs', 'nav_msgs', 'sensor_msgs', 'std_srvs',
    'rosgraph_msgs', 'diagnostic_msgs', 'python3-numpy', 'python3-yaml',
    'tf2_msgs', 'ackermann_msgs', 'autoware_control_msgs', 'launch', 'launch_ros', 'robot_state_publisher',
}
# PyPI-only dependencies with no rosdep key: listing them would break `rosdep install`.
NO_ROSDEP_KEY = {'mcap', 'python3-mcap', 'mcap-ros2-support', 'rosbags', 'python3-rosbags'}
SOURCES = ['setup.py', 'setup.cfg', 'pyproject.toml', 'package.xml', 'README.md',
           'resource', 'config', 'launch', 'vehicle_sim', 'msg_adapters']
SCRIPTS = ['vehicle_sim_node', 'vehicle-sim']
SCRIPT_DIR = {'pip': 'bin', 'colcon': f'lib/{PACKAGE}'}


def _package_xml():
    return ET.parse(REPO / 'package.xml').getroot()


def _repo_config_files():
    """Every shipped file under config/, relative to config/ (hidden files are not shipped)."""
    files = set()
    for path in (REPO / 'config').rglob('*'):
        rel = path.relative_to(REPO / 'config')
        if path.is_file() and not any(part.startswith('.') or part == '__pycache__'
                                      for part in rel.parts):
            files.add(rel.as_posix())
    return files


def _site_packages(prefix):
    return Path(sysconfig.get_path('purelib', vars={'base': str(prefix),
                                                    'platbase': str(prefix)}))


def _copy_sources(dest):
    dest.mkdir()
    for name in SOURCES:
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, dest / name,
                            ignore=shutil.ignore_patterns('__pycache__', '*.pyc', '*.egg-info'))
        elif path.is_file():
            shutil.copy2(path, dest / name)
    return dest


def _env_install_state():
    """This interpreter's own installed vehicle_sim: dist-info dirs and console scripts present."""
    purelib = Path(sysconfig.get_paths()['purelib'])
    scripts = Path(sysconfig.get_paths()['scripts'])
    return (sorted(p.name for p in purelib.glob(f'{PACKAGE}-*.dist-info')),
            sorted(s for s in SCRIPTS if (scripts / s).exists()))


def _run(cmd, **kwargs):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, **kwargs)


@pytest.fixture(scope='module', params=['pip', 'colcon'])
def installed(request, tmp_path_factory):
    """(style, prefix): a copy of the sources installed into a temporary prefix."""
    root = tmp_path_factory.mktemp(f'install_{request.param}')
    src = _copy_sources(root / 'src')
    prefix = root / 'prefix'
    env_before = _env_install_state()
    if request.param == 'pip':
        result = _run([sys.executable, '-m', 'pip', 'install', '--quiet', '--no-deps',
                       '--no-build-isolation', '--no-index', '--no-warn-script-location',
                       '--ignore-installed',  # never uninstall the venv's (editable) copy
                       '--prefix', str(prefix), str(src)])
    else:
        build = root / 'build'
        build.mkdir()
        result = _run([sys.executable, 'setup.py', '--quiet',
                       'egg_info', '--egg-base', str(build),
                       'build', '--build-base', str(build / 'build'),
                       'install', '--prefix', str(prefix), '--record', str(build / 'record.txt'),
                       '--single-version-externally-managed'], cwd=src)
        if result.returncode != 0 and 'invalid command' in result.stderr:
            pytest.skip(f'this setuptools has no `setup.py install`: {result.stderr.strip()}')
    assert result.returncode == 0, f'{request.param} install failed:\n{result.stdout}\n{result.stderr}'
    # Installing elsewhere must not uninstall or replace the running environment's copy.
    assert _env_install_state() == env_before
    return request.param, prefix


def test_package_xml_format_and_dependencies():
    root = _package_xml()
    assert root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.find('export/build_type').text == 'ament_python'
    exec_depends = {e.text for e in root.findall('exec_depend')}
    assert REQUIRED_EXEC_DEPENDS <= exec_depends, REQUIRED_EXEC_DEPENDS - exec_depends
    all_depends = {e.text for e in root if e.tag.endswith('depend')}
    assert not (all_depends & NO_ROSDEP_KEY)
    assert 'python3-pytest' in {e.text for e in root.findall('test_depend')}


def test_setup_cfg_puts_colcon_scripts_where_ros2_run_looks():
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read(REPO / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{PACKAGE}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{PACKAGE}'


def test_share_layout(installed):
    _, prefix = installed
    share = prefix / 'share'
    assert (share / PACKAGE / 'package.xml').read_bytes() == (REPO / 'package.xml').read_bytes()
    assert (share / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).is_file()


def test_every_config_file_installed(installed):
    _, prefix = installed
    repo_files = _repo_config_files()
    if not repo_files:
        pytest.skip('config/ holds no files yet: nothing to install')
    installed_config = prefix / 'share' / PACKAGE / 'config'
    assert installed_config.is_dir()
    for rel in sorted(repo_files):
        copy = installed_config / rel
        assert copy.is_file(), f'config/{rel} not installed'
        assert copy.read_bytes() == (REPO / 'config' / rel).read_bytes()


def test_launch_file_installed_where_ros2_launch_looks(installed):
    _, prefix = installed
    launch = prefix / 'share' / PACKAGE / 'launch' / 'vehicle_sim.launch.py'
    assert launch.read_bytes() == (REPO / 'launch' / 'vehicle_sim.launch.py').read_bytes()


def test_console_scripts(installed):
    style, prefix = installed
    for script in SCRIPTS:
        path = prefix / SCRIPT_DIR[style] / script
        assert path.is_file(), f'{script} not in {SCRIPT_DIR[style]}/'
        assert os.access(path, os.X_OK)


def test_the_node_package_is_installed(installed):
    """setup.py's package list takes vehicle_sim/node/ (the node's modules) into pip and colcon
    installs, so the console script and `python -m vehicle_sim.node` find them."""
    style, prefix = installed
    found = {p.name for p in prefix.rglob('vehicle_sim/node/*.py')}
    assert {'__init__.py', '__main__.py', 'shell.py', 'params.py', 'scheduling.py', 'factory.py',
            'services.py', 'graph_check.py', 'live_bench.py'} <= found, (style, sorted(found))


def test_installed_version_matches_package_xml(installed):
    _, prefix = installed
    version = _package_xml().findtext('version')
    metadata = [p for pattern in (f'{PACKAGE}-*.dist-info/METADATA', f'{PACKAGE}-*.egg-info/PKG-INFO')
                for p in _site_packages(prefix).glob(pattern)]
    assert len(metadata) == 1, metadata
    assert f'\nVersion: {version}\n' in metadata[0].read_text()
    import vehicle_sim
    if hasattr(vehicle_sim, '__version__'):
        assert vehicle_sim.__version__ == version


def test_installed_package_finds_config_via_ament_index(installed, tmp_path):
    """Like a sourced colcon workspace: import from the prefix, config from the ament index."""
    style, prefix = installed
    env = dict(os.environ)
    env['PYTHONPATH'] = str(_site_packages(prefix))
    env['AMENT_PREFIX_PATH'] = str(prefix)
    env.pop('VEHICLE_SIM_CONFIG_DIR', None)
    help_run = _run([str(prefix / SCRIPT_DIR[style] / 'vehicle-sim'), '--help'],
                    cwd=tmp_path, env=env)
    assert help_run.returncode == 0, help_run.stderr
    assert 'vehicle-sim' in help_run.stdout
    result = _run([sys.executable, '-c', 'import vehicle_sim; print(vehicle_sim.__file__)'],
                  cwd=tmp_path, env=env)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()).is_relative_to(prefix), 'imported the checkout instead'
    if not _repo_config_files():
        pytest.skip('config/ holds no files yet: config lookup not checked')
    result = _run([sys.executable, '-c', 'import vehicle_sim.paths as p; print(p.config_dir())'],
                  cwd=tmp_path, env=env)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()) == prefix / 'share' / PACKAGE / 'config'
