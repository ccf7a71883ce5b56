#!/usr/bin/env python3
"""Build the vendored ROS 2 interface packages (interfaces/) into a wheel-based venv.

    .venv/bin/python tools/build_interfaces.py [--prefix PREFIX] [--build-dir DIR] [PKG ...]

A ROS 2 Jazzy install gets tf2_msgs, ackermann_msgs and autoware_control_msgs from apt. The
PyPI wheels of rclpy and the common interfaces lack them, so for a venv this runs the real
rosidl pipeline (rosidl_default_generators: C, C++, Fast DDS and introspection type support,
Python bindings) on the vendored upstream .msg files with cmake, and installs the result into
the venv prefix, laid out like the wheels' own message packages: libraries in PREFIX/lib,
Python packages in site-packages, cmake configs and the ament index in PREFIX/share.

Per package it writes package.xml and CMakeLists.txt from interfaces/packages.yaml (the
dependencies are read from the .msg fields), configures, builds and installs, then imports
every message in a fresh interpreter. `make setup` runs it once and again only when a .msg
file, the table or this script changes (stamp file). Needs cmake, a C/C++ compiler and the
Python headers (`make sysdeps` installs them on Debian as root).
"""
import argparse
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path
from xml.sax.saxutils import escape

import yaml

REPO = Path(__file__).resolve().parent.parent
INTERFACES = REPO / 'interfaces'

# The wheels' exported cmake targets <pkg>::<pkg>__rosidl_generator_py carry the include
# directories of the manylinux build machine (/opt/python/...), which do not exist here; cmake
# refuses to generate with a missing INTERFACE_INCLUDE_DIRECTORIES entry. They only name the
# Python and numpy headers, so the missing entries are replaced by this interpreter's.
_FIX_IMPORTED_INCLUDES = '''
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs)
    set(_kept "")
    set(_dropped FALSE)
    foreach(_dir IN LISTS _dirs)
      if(EXISTS "${_dir}" OR _dir MATCHES "^\\\\$<")
        list(APPEND _kept "${_dir}")
      else()
        set(_dropped TRUE)
      endif()
    endforeach()
    if(_dropped)
      list(APPEND _kept ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endif()
endforeach()
'''


class BuildError(RuntimeError):
    pass


def message_files(pkg):
    files = sorted((INTERFACES / pkg / 'msg').glob('*.msg'))
    if not files:
        raise BuildError(f'interfaces/{pkg}/msg: no .msg files')
    return files


def dependencies(pkg):
    """Packages the .msg files of `pkg` refer to (fields of other packages' types)."""
    from rosidl_adapter.parser import parse_message_file
    deps = set()
    for path in message_files(pkg):
        for field in parse_message_file(pkg, str(path)).fields:
            if not field.type.is_primitive_type() and field.type.pkg_name != pkg:
                deps.add(field.type.pkg_name)
    return sorted(deps)


def package_xml(pkg, meta, deps):
    dep_lines = ''.join(f'  <depend>{d}</depend>\n' for d in deps)
    return f'''<?xml version="1.0"?>
<package format="3">
  <name>{pkg}</name>
  <version>{meta["version"]}</version>
  <description>{escape(meta["description"])} (vendored .msg files: {escape(meta["source"])})</description>
  <maintainer email="vehicle_sim@example.com">vehicle_sim maintainers (build only)</maintainer>
  <license>{meta["license"]}</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
{dep_lines}  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export><build_type>ament_cmake</build_type></export>
</package>
'''


def cmake_lists(pkg, deps):
    finds = ''.join(f'find_package({d} REQUIRED)\n' for d in deps)
    msgs = ' '.join(f'"msg/{p.name}"' for p in message_files(pkg))
    dep_arg = f' DEPENDENCIES {" ".join(deps)}' if deps else ''
    return (f'cmake_minimum_required(VERSION 3.21)\nproject({pkg})\n'
            'find_package(ament_cmake REQUIRED)\nfind_package(rosidl_default_generators REQUIRED)\n'
            f'{finds}rosidl_generate_interfaces(${{PROJECT_NAME}} {msgs}{dep_arg})\n'
            f'{_FIX_IMPORTED_INCLUDES}ament_package()\n')


def build_order(table):
    """Packages of the table, each after the vendored packages it depends on."""
    deps = {pkg: [d for d in dependencies(pkg) if d in table] for pkg in table}
    order, seen = [], set()

    def visit(pkg, path=()):
        if pkg in path:
            raise BuildError(f'dependency cycle: {" -> ".join(path + (pkg,))}')
        if pkg not in seen:
            for d in deps[pkg]:
                visit(d, path + (pkg,))
            seen.add(pkg)
            order.append(pkg)

    for pkg in table:
        visit(pkg)
    return order


def _run(cmd, env, log):
    with open(log, 'a', encoding='utf-8') as f:
        f.write('$ ' + ' '.join(map(str, cmd)) + '\n')
        f.flush()
        rc = subprocess.call([str(c) for c in cmd], env=env, stdout=f, stderr=subprocess.STDOUT)
    if rc != 0:
        tail = ''.join(open(log, encoding='utf-8', errors='replace').readlines()[-25:])
        raise BuildError(f'{cmd[0]} failed (exit {rc}); last lines of {log}:\n{tail}')


def check_tools():
    missing = [t for t in ('cmake', 'c++', 'cc') if shutil.which(t) is None]
    if not os.path.exists(os.path.join(sysconfig.get_paths()['include'], 'Python.h')):
        missing.append('Python.h (python3-dev)')
    if missing:
        raise BuildError('missing build tools: ' + ', '.join(missing)
                         + ' (on Debian as root: `make sysdeps`)')


def build_package(pkg, meta, prefix, build_dir, env):
    deps = dependencies(pkg)
    src = build_dir / 'src' / pkg
    if src.exists():
        shutil.rmtree(src)
    shutil.copytree(INTERFACES / pkg / 'msg', src / 'msg')
    (src / 'package.xml').write_text(package_xml(pkg, meta, deps), encoding='utf-8')
    (src / 'CMakeLists.txt').write_text(cmake_lists(pkg, deps), encoding='utf-8')
    obj = build_dir / 'build' / pkg
    if obj.exists():
        shutil.rmtree(obj)             # a clean tree: a stale cache would hide a changed .msg
    log = build_dir / f'{pkg}.log'
    log.write_text('', encoding='utf-8')
    generator = ['-G', 'Ninja'] if shutil.which('ninja') else []
    _run(['cmake', '-S', src, '-B', obj, *generator, '-DCMAKE_BUILD_TYPE=Release',
          '-DBUILD_TESTING=OFF', f'-DCMAKE_PREFIX_PATH={prefix}', f'-DCMAKE_INSTALL_PREFIX={prefix}',
          f'-DPython3_EXECUTABLE={sys.executable}'], env, log)
    _run(['cmake', '--build', obj, '--parallel', str(os.cpu_count() or 2)], env, log)
    _run(['cmake', '--install', obj], env, log)


def verify(table):
    """Import every built message class in a fresh interpreter (the venv's ROS bootstrap
    sets LD_LIBRARY_PATH there) and round-trip one instance through rclpy's CDR."""
    lines = ['from rclpy.serialization import serialize_message, deserialize_message']
    for pkg in table:
        for path in message_files(pkg):
            lines.append(f'from {pkg}.msg import {path.stem}')
            lines.append(f'assert deserialize_message(serialize_message({path.stem}()), '
                         f'{path.stem}) == {path.stem}()')
    rc = subprocess.call([sys.executable, '-c', '\n'.join(lines)])
    if rc != 0:
        raise BuildError('the built messages do not import (see the traceback above)')


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('packages', nargs='*', help='default: every package of interfaces/packages.yaml')
    p.add_argument('--prefix', default=sys.prefix, help='install prefix (default: this venv)')
    p.add_argument('--build-dir', default=str(REPO / 'build' / 'interfaces'))
    args = p.parse_args(argv)
    try:
        with open(INTERFACES / 'packages.yaml', encoding='utf-8') as f:
            table = yaml.safe_load(f)
        unknown = sorted(set(args.packages) - set(table))
        if unknown:
            raise BuildError(f'not in interfaces/packages.yaml: {", ".join(unknown)}')
        check_tools()
        prefix = Path(args.prefix).resolve()
        build_dir = Path(args.build_dir).resolve()
        build_dir.mkdir(parents=True, exist_ok=True)
        # the generated package.xml files must not turn a colcon workspace holding this
        # checkout into one that builds a second tf2_msgs beside the apt package
        (build_dir / 'COLCON_IGNORE').touch()
        env = dict(os.environ)
        env['AMENT_PREFIX_PATH'] = os.pathsep.join(
            [str(prefix)] + [d for d in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if d])
        env['PATH'] = os.pathsep.join([str(Path(sys.executable).parent), env.get('PATH', '')])
        chosen = [pkg for pkg in build_order(table) if not args.packages or pkg in args.packages]
        for pkg in chosen:
            print(f'building interface package {pkg} (log: {build_dir / (pkg + ".log")})', flush=True)
            build_package(pkg, table[pkg], prefix, build_dir, env)
        verify(chosen)
    except (BuildError, OSError, yaml.YAMLError) as e:
        print(f'build_interfaces: {e}', file=sys.stderr)
        return 1
    print(f'interface packages installed into {prefix}: {", ".join(chosen)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
