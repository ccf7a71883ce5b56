"""Where vehicle_sim's data files (config/) live, however the package was installed.

Looked up in this order:
1. ``$VEHICLE_SIM_CONFIG_DIR`` if set (explicit override; must be a directory).
2. The source checkout's ``config/`` when this module runs from a checkout (pip editable
   install, PYTHONPATH, colcon ``--symlink-install``): recognised by a ``package.xml`` naming
   vehicle_sim next to the package. Checked before the ament index so that an editable
   install never picks up a stale copy that pip/colcon placed under ``share/``.
3. The ament index (``get_package_share_directory('vehicle_sim')/config``): colcon installs.
4. ``sys.prefix/share/vehicle_sim/config``: a plain (non-editable) pip install.
"""
import os
import sys
from pathlib import Path

PACKAGE_NAME = 'vehicle_sim'
CONFIG_DIR_ENV = 'VEHICLE_SIM_CONFIG_DIR'
_YAML_SUFFIXES = ('.yaml', '.yml')


def _source_tree_config():
    root = Path(__file__).resolve().parent.parent
    package_xml = root / 'package.xml'
    try:
        is_ours = f'<name>{PACKAGE_NAME}</name>' in package_xml.read_text(encoding='utf-8')
    except OSError:
        return None
    candidate = root / 'config'
    return candidate if is_ours and candidate.is_dir() else None


def _ament_config():
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:
        return None
    try:
        share = get_package_share_directory(PACKAGE_NAME)
    except Exception:  # PackageNotFoundError, or AMENT_PREFIX_PATH unset (EnvironmentError)
        return None
    candidate = Path(share) / 'config'
    return candidate if candidate.is_dir() else None


def _prefix_config():
    candidate = Path(sys.prefix) / 'share' / PACKAGE_NAME / 'config'
    return candidate if candidate.is_dir() else None


def config_dir():
    """Return the directory holding vehicle_sim's config files (``vehicles/*.yaml`` ...).

    Raises FileNotFoundError, naming every place searched, if none exists.
    """
    override = os.environ.get(CONFIG_DIR_ENV)
    if override:
        path = Path(override).expanduser()
        if not path.is_dir():
            raise FileNotFoundError(f'{CONFIG_DIR_ENV}={override!r} is not a directory')
        return path
    for finder in (_source_tree_config, _ament_config, _prefix_config):
        found = finder()
        if found is not None:
            return found
    raise FileNotFoundError(
        'vehicle_sim config directory not found: looked in the source checkout '
        f'({Path(__file__).resolve().parent.parent / "config"}), the ament index '
        f'(share/{PACKAGE_NAME}/config) and {Path(sys.prefix) / "share" / PACKAGE_NAME / "config"}; '
        f'set {CONFIG_DIR_ENV} to point at one')


def vehicle_names():
    """Names of the vehicles shipped in ``config_dir()/vehicles`` (file stems), sorted."""
    try:
        vehicles = config_dir() / 'vehicles'
    except FileNotFoundError:
        return []
    if not vehicles.is_dir():
        return []
    return sorted(p.stem for p in vehicles.iterdir() if p.suffix in _YAML_SUFFIXES and p.is_file())


def vehicle_config_path(name_or_path):
    """Resolve a vehicle given by name (``sedan_macpherson``) or by file path to a YAML path.

    Anything that looks like a path (has a directory separator or a .yaml/.yml suffix, or
    exists as a file) is taken as a path; anything else is looked up as
    ``config_dir()/vehicles/<name>.yaml``. Raises FileNotFoundError with the available names.
    """
    text = os.fspath(name_or_path)
    if not isinstance(text, str) or not text.strip():
        raise FileNotFoundError(f'empty vehicle name {name_or_path!r}')
    candidate = Path(text).expanduser()
    looks_like_path = (os.sep in text or (os.altsep and os.altsep in text)
                       or candidate.suffix in _YAML_SUFFIXES)
    if candidate.is_file():
        return candidate.resolve()
    if looks_like_path:
        raise FileNotFoundError(f'vehicle config file {text!r} does not exist')
    vehicles = config_dir() / 'vehicles'
    for suffix in _YAML_SUFFIXES:
        path = vehicles / f'{text}{suffix}'
        if path.is_file():
            return path
    available = ', '.join(vehicle_names()) or '(none)'
    raise FileNotFoundError(f'unknown vehicle {text!r}: no {vehicles}/{text}.yaml; available: {available}')
