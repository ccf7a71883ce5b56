"""tools/build_interfaces.py: the package.xml and CMakeLists.txt it writes for the vendored
interface packages (the build itself runs in `make setup`; test_interfaces.py checks its result)."""
import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location('build_interfaces', REPO / 'tools' / 'build_interfaces.py')
bi = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bi)

pytest.importorskip('rosidl_adapter', reason='the rosidl wheels are not installed')

# The message part of each upstream package.xml: tf2_msgs' builtin_interfaces dependency is
# for its service and action only, which are not vendored.
UPSTREAM_MSG_DEPENDENCIES = {'tf2_msgs': ['geometry_msgs'], 'ackermann_msgs': ['std_msgs'],
                             'autoware_control_msgs': ['builtin_interfaces']}


@pytest.mark.parametrize('pkg', sorted(UPSTREAM_MSG_DEPENDENCIES))
def test_dependencies_read_from_the_msg_fields_are_the_upstream_ones(pkg):
    assert bi.dependencies(pkg) == UPSTREAM_MSG_DEPENDENCIES[pkg]


@pytest.mark.parametrize('pkg', sorted(UPSTREAM_MSG_DEPENDENCIES))
def test_generated_package_xml_is_an_interface_package_for_ament(pkg, tmp_path):
    """The package.xml parses with catkin_pkg (what ament_cmake reads it with) as an
    ament_cmake package in rosidl_interface_packages, with the version of packages.yaml."""
    import yaml
    from catkin_pkg.package import parse_package_string
    meta = yaml.safe_load((REPO / 'interfaces' / 'packages.yaml').read_text())[pkg]
    package = parse_package_string(bi.package_xml(pkg, meta, bi.dependencies(pkg)))
    assert (package.name, package.version) == (pkg, meta['version'])
    assert package.get_build_type() == 'ament_cmake'
    assert [g.name for g in package.member_of_groups] == ['rosidl_interface_packages']
    assert sorted(d.name for d in package.build_depends) == UPSTREAM_MSG_DEPENDENCIES[pkg]
    cmake = bi.cmake_lists(pkg, bi.dependencies(pkg))
    for path in sorted((REPO / 'interfaces' / pkg / 'msg').glob('*.msg')):
        assert f'"msg/{path.name}"' in cmake


def test_an_unknown_package_is_refused_in_one_line(capsys):
    assert bi.main(['no_such_msgs']) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'no_such_msgs' in err[0]
