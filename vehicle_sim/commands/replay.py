"""`vehicle-sim replay BAG...`: drive the model open loop from recorded bags and compare.

Exit code: 0 every bag passed (or had no reference to compare), 1 a comparison failed,
2 a bag (or the options) could not be used. See docs/REPLAY.md.
"""
import argparse
import math
import sys
from pathlib import Path

from msg_adapters.inputs import CHANNELS as CHANNEL_NAMES   # steering .. joy, twist, ackermann, control
from vehicle_sim.cli import add_storage_preset_argument


def add_arguments(parser):
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='rosbag2 directory, .mcap, .db3, or ROS 1 .bag; @FILE: the bags listed in FILE '
                             '(one a line); a glob pattern (quoted): the bags it matches')
    parser.add_argument('--out', default='replay_out', metavar='DIR',
                        help='directory for the response bags, one <bag>_replay/ each '
                             '(default: %(default)s)')
    parser.add_argument('--report', metavar='DIR', default=None,
                        help='directory for report.json, report.md and plots/ (default: --out)')
    parser.add_argument('--vehicle', metavar='V', default=None,
                        help='vehicle config name or YAML path (default: the one recorded in '
                             'the bag metadata, else sedan_macpherson)')
    parser.add_argument('--integrator', default=None,
                        help='override the integrator (default: as recorded, else ab2)')
    parser.add_argument('--step', type=float, default=None,
                        help='override the step, s (default: as recorded, else 0.002)')
    parser.add_argument('--tire-model', default=None, choices=('transient', 'steady'),
                        help='override the tire model (default: as recorded, else the vehicle '
                             "file's tire_model)")
    parser.add_argument('--node-params', metavar='FILE', default=None,
                        help='the parameter file the live node ran with (config/node_params.yaml '
                             'format): vehicle, integrator, step, road, initial state, publish '
                             'rates, input convention and Joy mapping; options given here win')
    parser.add_argument('--initial-speed', type=float, default=None, metavar='V',
                        help='initial forward speed, m/s (default: bag metadata, else the '
                             'reference odometry at t = 0, else 0)')
    parser.add_argument('--initial-pose', default=None, metavar='X,Y,YAW',
                        help='initial x, y (m) and yaw (rad) (default: as --initial-speed)')
    parser.add_argument('--road', default=None, metavar='SPEC',
                        help='road spec as for the node\'s road parameter, e.g. flat or a '
                             'JSON/YAML mapping (default: bag metadata, else flat)')
    parser.add_argument('--map', action='append', default=[], metavar='NAME=TOPIC',
                        help='read command NAME (steering, throttle, brake, joy; or a motion '
                             'command: twist, ackermann, control (Autoware)) from TOPIC; '
                             'repeatable, e.g. --map steering=/ecu/steer_cmd, --map ackermann=/drive')
    parser.add_argument('--convention', action='append', default=[], metavar='NAME=CONV',
                        help='input convention of a command: steering=angle|normalized '
                             '(normalized -1..1 maps to +-steering_wheel_lock), or joy')
    parser.add_argument('--inputs', choices=('auto', 'applied', 'commands'), default='auto',
                        help='auto (default): the recorded /vehicle/applied_inputs if present and '
                             'no --map/--convention is given, else the command topics')
    add_storage_preset_argument(parser)
    parser.add_argument('--rate', action='append', default=[], metavar='TOPIC=HZ',
                        help='publish rate of an output (odom, imu, wheel_states, tire_states) in '
                             'the response bag; default: the reference\'s own rate where the input '
                             'bag has the topic, else the node\'s default (100 Hz)')
    parser.add_argument('--sensor', action='append', default=[], metavar='NAME=VALUE',
                        help='sensor noise / delay setting (a node parameter name, e.g. '
                             'imu_gyro_noise_density=1e-4); given, these settings replace the '
                             "bag's (metadata vehicle_sim.sensors, which a replay uses by default)")
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='replay only the first S s of each bag (compared over that span)')
    parser.add_argument('--namespace', default='/vehicle', help='node namespace of the default topics')
    parser.add_argument('--tolerances', metavar='FILE', default=None,
                        help='tolerance YAML (default: config/replay_tolerances.yaml)')
    parser.add_argument('--plots', choices=('all', 'failed', 'none'), default='all',
                        help='PNG plots per compared signal (default: %(default)s)')
    parser.add_argument('--jobs', type=int, default=None, metavar='N',
                        help='replay bags in N processes (default 1; results in input order); with '
                             '--backend ray: N actors (default: the cluster\'s CPUs)')
    parser.add_argument('--backend', choices=('local', 'ray'), default='local',
                        help='local: this machine (--jobs processes); ray: a Ray cluster '
                             '(extra `cluster`; bag paths must be readable on the workers)')
    parser.add_argument('--address', default=None, metavar='auto|ray://HOST:PORT',
                        help='--backend ray: the cluster to join (default: start a local Ray)')
    # Tests swap in a stand-in model: MODULE:CALLABLE or FILE.py:CALLABLE.
    parser.add_argument('--model-factory', default=None, help=argparse.SUPPRESS)


def _pairs(items, option):
    result = {}
    for item in items:
        name, sep, value = item.partition('=')
        name = name.strip().lower()
        if not sep and option == '--convention' and name == 'joy':
            name, value = 'joy', 'joy'
        elif not sep or not value.strip():
            raise ValueError(f'{option} {item!r}: expected NAME=VALUE')
        if name not in CHANNEL_NAMES:
            raise ValueError(f'{option} {item!r}: NAME must be one of {", ".join(CHANNEL_NAMES)}')
        result[name] = value.strip()
    return result


def _first(*values):
    return next((v for v in values if v is not None), None)


def _pose(text):
    if text is None:
        return None
    try:
        pose = tuple(float(v) for v in text.split(','))
    except ValueError:
        pose = ()
    if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
        raise ValueError(f'--initial-pose {text!r}: expected X,Y,YAW (three finite numbers)')
    return pose


def _road(text):
    if text is None:
        return None
    import yaml
    from vehicle_sim.replay.errors import one_line
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f'--road {text!r}: not a road spec ({one_line(err)})') from None


def _labels(bags):
    """Unique, stable names for the bags of a batch (output dir and plot dir names)."""
    from vehicle_sim.replay.report import safe_name
    labels, seen = [], {}
    for bag in bags:
        p = Path(bag.rstrip('/'))
        stem = safe_name(p.stem if p.suffix in ('.mcap', '.db3', '.bag') else p.name)
        n = seen.get(stem, 0) + 1
        seen[stem] = n
        labels.append(stem if n == 1 else f'{stem}_{n}')
    return labels


def _error(message):
    _say(f'vehicle-sim replay: error: {message}', sys.stderr)


def _say(text, stream=None):
    """print that survives a closed pipe (`vehicle-sim replay ... | head`)."""
    stream = stream or sys.stdout
    try:
        print(text, file=stream, flush=True)
    except BrokenPipeError:
        from vehicle_sim.cli import silence_closed_pipe
        silence_closed_pipe(stream)


def main(args):
    from vehicle_sim.cli import check_step, output_rates, positive_int
    from vehicle_sim.replay.errors import one_line
    from vehicle_sim.replay.tolerances import ToleranceError, default_tolerances_path, load_tolerances
    try:
        from vehicle_sim.replay.batch import expand_bag_args
        args.bags = expand_bag_args(args.bags)
        maps = _pairs(args.map, '--map')
        conventions = _pairs(args.convention, '--convention')
        from vehicle_sim.replay.pipeline import _parse_convention
        for ch, value in conventions.items():
            _parse_convention(ch, value)
        rates = output_rates(args.rate)
        from vehicle_sim.sensors import parse_options
        sensor_settings = parse_options(args.sensor)
        pose = _pose(args.initial_pose)
        road = _road(args.road)
        node = {}
        if args.node_params:
            from vehicle_sim.replay.node_params import job_settings, load_node_params
            node = job_settings(load_node_params(args.node_params))
        rates = dict(node.get('rates', {}), **rates)
        if args.initial_speed is not None and not math.isfinite(args.initial_speed):
            raise ValueError(f'--initial-speed must be a finite number, got {args.initial_speed}')
        if args.duration is not None and not (0 < args.duration < float('inf')):
            raise ValueError(f'--duration must be a number > 0, got {args.duration}')
        if args.step is not None:
            check_step(args.step)
        if args.jobs is not None:
            positive_int(args.jobs, '--jobs')
        if args.address and args.backend != 'ray':
            raise ValueError('--address needs --backend ray')
        if args.backend == 'ray':
            from vehicle_sim.replay.ray_backend import _ray
            _ray()
        tolerances = args.tolerances or str(default_tolerances_path())
        from vehicle_sim.replay.pipeline import per_file_version
        per_file_version(load_tolerances, tolerances, tolerances)   # fail early, once, on a bad
                                         # file; the bags replayed here take it from the cache
    except (ValueError, ToleranceError, FileNotFoundError) as err:
        _error(one_line(err))
        return 2

    from vehicle_sim.replay.batch import run_on_backend
    from vehicle_sim.replay.pipeline import ReplayJob
    from vehicle_sim.replay.report import build_report, matplotlib_status, write_report

    out_dir = Path(args.out)
    report_dir = Path(args.report) if args.report else out_dir
    plots_ok, plots_note = (False, None)
    if args.plots != 'none':
        plots_ok, plots_note = matplotlib_status()
    jobs = [ReplayJob(input=bag, output=str(out_dir / f'{label}_replay'), label=label,
                      report_dir=str(report_dir), vehicle=args.vehicle or node.get('vehicle'),
                      initial_speed=_first(args.initial_speed, node.get('initial_speed')),
                      initial_pose=_first(pose, node.get('initial_pose')),
                      road=_first(road, node.get('road')),
                      integrator=args.integrator or node.get('integrator'),
                      tire_model=args.tire_model or node.get('tire_model'),
                      step=_first(args.step, node.get('step')), inputs=args.inputs,
                      command_convention=node.get('command_convention'),
                      command_options=node.get('command_options', {}),
                      maps=maps, conventions=conventions, namespace=args.namespace,
                      tolerances=tolerances, plots=args.plots if plots_ok else 'none',
                      duration=args.duration, rates=rates,
                      sensors=_first(sensor_settings, node.get('sensors')),
                      model_factory=args.model_factory, storage_preset=args.storage_preset,
                      progress=(args.jobs or 1) == 1 and args.backend == 'local' and sys.stderr.isatty())
            for bag, label in zip(args.bags, _labels(args.bags))]

    from vehicle_sim.replay.progress import Progress
    bar = Progress(len(jobs), label='bags', min_total=2)     # a terminal only: plain lines else

    @bar.counting
    def on_done(index, entry):
        if entry['status'] == 'error':
            _error(f"{entry['input']}: {entry['error']}")
            return
        detail = ''
        if entry['status'] in ('pass', 'fail'):
            detail = f" ({entry['signals_failed']} of {entry['signals_compared']} signals failed)"
        rate = entry.get('sim_seconds_per_wall_second')
        speed = f', {rate:.1f} sim s/wall s' if rate else ''
        _say(f"{entry['status'].upper()} {entry['input']}{detail} -> {entry['output']}"
             f" [{entry['sim_duration_s']:.3f} s simulated{speed}]")

    try:                        # Ray unusable: cli.UsageError -> one line, exit 2
        results = run_on_backend(jobs, args.backend, args.address, args.jobs, on_done)
    finally:
        bar.close()
    report = build_report(results, tolerances, plots_enabled=plots_ok and args.plots != 'none',
                          plots_note=plots_note)
    try:
        json_path, md_path = write_report(report_dir, report)
    except OSError as err:
        _error(f'cannot write the report to {report_dir}: {err.strerror or err}')
        return 2
    s = report['summary']
    _say(f"{s['bags']} bag(s): {s['pass']} pass, {s['fail']} fail, {s['no_reference']} no "
         f"reference, {s['error']} error; report {json_path} and {md_path}")
    return report['exit_code']
