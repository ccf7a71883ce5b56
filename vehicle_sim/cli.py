"""`vehicle-sim` command line: dispatches to ``vehicle_sim.commands.<name>``.

Each command module exposes ``add_arguments(parser)`` and ``main(args) -> int``. Only the
module of the command being run is imported (so a slow or broken import in one command
cannot affect another), and a command whose module is not there is simply not offered.

Exit codes, the same for every command (``exit_code_of`` is the one place that maps an
exception a command lets through to a code and a one-line message; no traceback):
  0 done / passed, 1 the run diverged or a comparison failed (the command's verdict),
  2 bad input or cannot run (an option value, a vehicle file, a bag, a file that cannot be
  read or written, e.g. a full disk), 130 interrupted (Ctrl-C; a second Ctrl-C while the
  command closes its bag is ignored, so the bag is finished).
"""
import argparse
import importlib
import importlib.util
import math
import os
import signal
import sys

import vehicle_sim

# name -> one-line help, in the order shown by `vehicle-sim --help`.
COMMANDS = {
    'run': 'run a scenario offline (no ROS) and record the result',
    'bench': 'measure step time per integrator / vehicle',
    'replay': 'drive the model open loop from a recorded bag and compare',
    'sweep': 'replay bags against vehicle variants: one table of verdicts and metrics',
    'play': 'publish a recorded bag to a live vehicle_sim node',
    'repair': 'complete a bag left by a killed recorder or a full disk',
    'validate': 'reproduce the paper figures and independent reference checks',
    'urdf': 'write the URDF robot model of a vehicle file (robot_description)',
}
COMMANDS_PACKAGE = 'vehicle_sim.commands'


EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class UsageError(ValueError):
    """A bad option value or combination: one line on stderr, exit 2."""


def check_step(step, option='--step', max_step=0.05):
    """A fixed step in s as the commands accept it: finite, in (0, max_step], whole ns."""
    if not (math.isfinite(step) and 0.0 < step <= max_step):
        raise UsageError(f'{option} must be in (0, {max_step:g}] s, got {step!r}')
    from vehicle_sim.replay.lockstep import step_ns
    try:
        step_ns(step)
    except ValueError:
        raise UsageError(f'{option} must be a whole number of nanoseconds (bag time stamps), '
                         f'got {step!r}') from None
    return float(step)


def add_storage_preset_argument(parser):
    """--storage-preset-profile of the commands that write bags (run, replay, sweep)."""
    from vehicle_sim.recording.presets import DEFAULT_STORAGE_PRESET, STORAGE_PRESETS
    parser.add_argument('--storage-preset-profile', dest='storage_preset',
                        default=DEFAULT_STORAGE_PRESET, choices=tuple(STORAGE_PRESETS),
                        help="how the bag's MCAP chunks are written, as rosbag2's presets: none "
                             "(rosbag2's default: uncompressed, fastest), zstd_fast (zstd -5, "
                             "~4x smaller), zstd_small (zstd 19, smallest, slow)")


def output_rates(items):
    """--rate TOPIC=HZ items (run, replay) -> {output key: Hz}; UsageError for an unknown
    topic or a rate that is not a number > 0."""
    from vehicle_sim.recording.topics import STATE_KEYS as keys
    rates = {}
    for item in items:
        key, sep, value = item.partition('=')
        key = key.strip()
        if not sep or key not in keys:
            raise UsageError(f'--rate {item!r}: expected TOPIC=HZ with TOPIC one of {", ".join(keys)}')
        try:
            hz = float(value)
        except ValueError:
            hz = float('nan')
        if not hz > 0 or hz == float('inf'):
            raise UsageError(f'--rate {item!r}: HZ must be a number > 0')
        rates[key] = hz
    return rates


def positive_int(value, option):
    """An option that counts something: an int >= 1."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise UsageError(f'{option} must be an integer >= 1, got {value!r}')
    return value


def exit_code_of(exc):
    """(exit code, one-line message or None) for an exception a command let through, or None
    for an exception that is a bug (it keeps its traceback)."""
    if isinstance(exc, KeyboardInterrupt):  # imports nothing: Ctrl-C may have cut one short
        return EXIT_INTERRUPTED, 'interrupted'
    if isinstance(exc, BrokenPipeError):
        return EXIT_FAILED, None            # stdout closed (`| head`): nothing to say
    from vehicle_sim.replay.errors import one_line
    if isinstance(exc, UsageError):
        return EXIT_BAD_INPUT, one_line(exc)
    config = sys.modules.get('vehicle_sim.model.config')   # not loaded: not a config error
    if config is not None and isinstance(exc, config.VehicleConfigError):
        return EXIT_BAD_INPUT, f'bad vehicle file: {one_line(exc)}'
    if isinstance(exc, OSError):          # also FileNotFoundError('unknown vehicle ...')
        if not exc.strerror:
            return EXIT_BAD_INPUT, one_line(exc)
        what = f'{exc.filename}: ' if exc.filename else ''
        return EXIT_BAD_INPUT, f'{what}{one_line(exc.strerror)}'
    if isinstance(exc, MemoryError):
        return EXIT_BAD_INPUT, f'out of memory{": " + one_line(exc) if str(exc) else ""}'
    return None


_interrupted = False


def _interrupt_once(signum, frame):
    """First Ctrl-C: KeyboardInterrupt; later ones are ignored while the command unwinds
    (closing its bag), so a second Ctrl-C cannot leave a half-written bag or a traceback.
    Remembered: a library that turns the KeyboardInterrupt into another error (numpy's
    import does) still ends the command as interrupted."""
    global _interrupted
    _interrupted = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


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
    global _interrupted
    _interrupted = False
    previous = None
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        try:
            previous = signal.signal(signal.SIGINT, _interrupt_once)
        except ValueError:            # not the main thread: leave signals alone
            pass
    prog = 'vehicle-sim'
    try:
        try:
            parser = build_parser(argv)
        except ImportError as exc:
            if _interrupted:
                raise KeyboardInterrupt from None
            # A command module that needs an optional dependency that is missing.
            print(f'vehicle-sim: cannot load command: {exc}', file=sys.stderr)
            return 1
        args = parser.parse_args(argv)
        command_main = getattr(args, '_command_main', None)
        if command_main is None:
            parser.print_help(sys.stderr)
            return 2
        prog = f'vehicle-sim {args.command}'
        rc = command_main(args)
        return 0 if rc is None else int(rc)
    except (Exception, KeyboardInterrupt) as exc:
        mapped = exit_code_of(KeyboardInterrupt() if _interrupted else exc)
        if mapped is None:
            raise
        code, message = mapped
        if message:
            _say_error(f'{prog}: error: {message}' if code == EXIT_BAD_INPUT else f'{prog}: {message}')
        if isinstance(exc, BrokenPipeError):
            silence_closed_pipe(sys.stdout)
        return code
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def _say_error(text):
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


def silence_closed_pipe(stream):
    """Point a closed pipe at /dev/null so the interpreter's exit flush stays quiet."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), stream.fileno())
    except (OSError, ValueError):
        pass


if __name__ == '__main__':
    # `python -m vehicle_sim.cli`: run the imported module's main, so the commands and this
    # dispatcher share one UsageError class (this file as __main__ would define a second one)
    from vehicle_sim.cli import main as _main
    sys.exit(_main())
