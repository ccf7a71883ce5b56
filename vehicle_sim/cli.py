"""`vehicle-sim` command line: dispatches to ``vehicle_sim.commands.<name>``.

Each command module exposes ``add_arguments(parser)`` and ``main(args) -> int``. Only the
module of the command being run is imported (so a slow or broken import in one command
cannot affect another), and a command whose module is not there is simply not offered.
"""
import argparse
import importlib
import importlib.util
import sys

import vehicle_sim

# name -> one-line help, in the order shown by `vehicle-sim --help`.
COMMANDS = {
    'run': 'run a scenario offline (no ROS) and record the result',
    'bench': 'measure step time per integrator / vehicle',
    'replay': 'drive the model open loop from a recorded bag and compare',
    'play': 'publish a recorded bag to a live vehicle_sim node',
    'validate': 'reproduce the paper figures and independent reference checks',
    'urdf': 'write the URDF robot model of a vehicle file (robot_description)',
}
COMMANDS_PACKAGE = 'vehicle_sim.commands'


def _version():
    version = getattr(vehicle_sim, '__version__', None)
    if version:
        return version
    try:
        from importlib.metadata import version as dist_version
        return dist_version('vehicle_sim')
    except Exception:
        return 'unknown'


def available_commands():
    """Names in COMMANDS whose module exists (found without importing it)."""
    names = []
    for name in COMMANDS:
        try:
            spec = importlib.util.find_spec(f'{COMMANDS_PACKAGE}.{name}')
        except (ImportError, ValueError):
            spec = None
        if spec is not None:
            names.append(name)
    return names


def _selected_command(argv, names):
    # The first positional token is the command (top-level options are only -h/--version).
    for token in argv:
        if token == '--':
            return None
        if not token.startswith('-'):
            return token if token in names else None
    return None


def build_parser(argv=()):
    """Parser with every available command; only the one named in argv gets its arguments."""
    names = available_commands()
    parser = argparse.ArgumentParser(
        prog='vehicle-sim',
        description='vehicle_sim offline tools: 15-DOF vehicle plant after SAE 953763.')
    parser.add_argument('--version', action='version', version=f'%(prog)s {_version()}')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND',
                                title='commands' if names else 'commands (none installed yet)')
    selected = _selected_command(argv, names)
    for name in names:
        p = sub.add_parser(name, help=COMMANDS[name], description=COMMANDS[name])
        if name == selected:
            module = importlib.import_module(f'{COMMANDS_PACKAGE}.{name}')
            module.add_arguments(p)
            p.set_defaults(_command_main=module.main)
    return parser


def main(argv=None):
    """Entry point; returns the command's exit code (console script passes it to sys.exit)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser(argv)
    except ImportError as exc:
        # A command module that needs an optional dependency that is missing.
        print(f'vehicle-sim: cannot load command: {exc}', file=sys.stderr)
        return 1
    args = parser.parse_args(argv)
    command_main = getattr(args, '_command_main', None)
    if command_main is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        rc = command_main(args)
    except KeyboardInterrupt:
        return 130
    return 0 if rc is None else int(rc)


if __name__ == '__main__':
    sys.exit(main())
