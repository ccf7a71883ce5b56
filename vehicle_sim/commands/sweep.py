"""`vehicle-sim sweep BAG... --vary PATH=SPEC ... | --variants FILE`: every bag against every
vehicle variant (vehicle_sim.replay.sweep), on the replay backends.

Writes ``OUT/<variant>/`` (response bags, report.json, report.md: a replay report per
variant), ``OUT/sweep.json`` and ``OUT/sweep.md`` (one table: variant x bag, verdict,
failed / compared signals, worst signal NRMS) and ``OUT/sweep.png`` (the spread: per bag,
the worst NRMS of each variant). Exit codes: 0 every replay ran (pass or fail is the table's
content: a variant is expected to differ from the recording), 2 a bag, an option or a
variant could not be used, 130 interrupted.
"""
import json
import sys
from pathlib import Path

from vehicle_sim.cli import add_storage_preset_argument


def add_arguments(parser):
    parser.add_argument('bags', nargs='+', metavar='BAG', help='as for replay (paths, @FILE, globs)')
    parser.add_argument('--vary', action='append', default=[], metavar='PATH=SPEC',
                        help='vehicle config path and values: chassis.mass=+-10%%, '
                             'axles.*.tire.friction_static=0.8,1.0 (repeatable: product)')
    parser.add_argument('--variants', metavar='FILE', default=None,
                        help='YAML {variant: {config path: value}} instead of --vary')
    parser.add_argument('--vehicle', default='sedan_macpherson',
                        help='the vehicle the variants start from (default: %(default)s)')
    parser.add_argument('--out', default='sweep_out', metavar='DIR', help='default: %(default)s')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='replay only the first S s of each bag')
    parser.add_argument('--tolerances', metavar='FILE', default=None)
    add_storage_preset_argument(parser)
    parser.add_argument('--backend', choices=('local', 'ray'), default='local')
    parser.add_argument('--address', default=None, metavar='auto|ray://HOST:PORT')
    parser.add_argument('--jobs', type=int, default=None, metavar='N',
                        help='processes (local, default 1) or actors (ray, default: its CPUs)')


def _error(message):
    print(f'vehicle-sim sweep: error: {message}', file=sys.stderr)


def main(args):
    from vehicle_sim.cli import positive_int
    from vehicle_sim.commands.replay import _labels
    from vehicle_sim.model import load_vehicle_config
    from vehicle_sim.replay.batch import expand_bag_args, run_on_backend
    from vehicle_sim.replay.errors import one_line
    from vehicle_sim.replay.pipeline import ReplayJob
    from vehicle_sim.replay.report import build_report, write_report, safe_name
    from vehicle_sim.replay.sweep import variants_from_file, variants_from_options
    from vehicle_sim.replay.tolerances import ToleranceError, default_tolerances_path, load_tolerances
    try:
        bags = expand_bag_args(args.bags)
        if args.jobs is not None:
            positive_int(args.jobs, '--jobs')
        if bool(args.vary) == bool(args.variants):
            raise ValueError('give --vary PATH=SPEC (one or more) or --variants FILE')
        if args.duration is not None and not (0 < args.duration < float('inf')):
            raise ValueError(f'--duration must be a number > 0, got {args.duration}')
        base = load_vehicle_config(args.vehicle)
        variants = (variants_from_file(args.variants, base) if args.variants
                    else variants_from_options(args.vary, base))
        tolerances = args.tolerances or str(default_tolerances_path())
        load_tolerances(tolerances)
        if args.backend == 'ray':
            from vehicle_sim.replay.ray_backend import _ray
            _ray()
    except (ValueError, ToleranceError, FileNotFoundError) as err:
        _error(one_line(err))
        return 2
    out = Path(args.out)
    labels = _labels(bags)
    names = [f'{i:02d}_{safe_name(name)}' for i, (name, _) in enumerate(variants)]   # unique
    jobs = [ReplayJob(input=bag, output=str(out / vname / f'{label}_replay'), label=label,
                      report_dir=str(out / vname), vehicle=args.vehicle, vehicle_config=cfg,
                      tolerances=tolerances, plots='none', duration=args.duration,
                      storage_preset=args.storage_preset)
            for vname, (_, cfg) in zip(names, variants) for bag, label in zip(bags, labels)]

    from vehicle_sim.replay.progress import Progress
    bar = Progress(len(jobs), label='replays', min_total=2)   # a terminal only

    @bar.counting
    def on_done(index, entry):
        variant = variants[index // len(bags)][0]
        if entry['status'] == 'error':
            _error(f"{variant}: {entry['input']}: {entry['error']}")
        else:
            print(f"{entry['status'].upper()} {variant}: {entry['input']} "
                  f"({entry['signals_failed']} of {entry['signals_compared']} signals failed)", flush=True)

    try:                        # Ray unusable: cli.UsageError -> one line, exit 2
        results = run_on_backend(jobs, args.backend, args.address, args.jobs, on_done)
    finally:
        bar.close()
    table = []
    try:
        for v, (vname, (variant, _)) in enumerate(zip(names, variants)):
            mine = results[v * len(bags):(v + 1) * len(bags)]
            write_report(out / vname, build_report(mine, tolerances, plots_enabled=False))
            table.append({'variant': variant, 'dir': vname,
                          'bags': [_row(label, entry) for label, entry in zip(labels, mine)]})
        (out / 'sweep.json').write_text(json.dumps({'vehicle': args.vehicle, 'variants': table},
                                                   indent=1))
        (out / 'sweep.md').write_text(_markdown(args.vehicle, labels, table))
        plot = _plot(out / 'sweep.png', labels, table)
    except OSError as err:
        _error(f'cannot write the sweep summary to {out}: {err.strerror or err}')
        return 2
    print(f'{len(variants)} variant(s) x {len(bags)} bag(s); summary {out / "sweep.md"}'
          + (f' and {plot}' if plot else ''))
    return 2 if any(r['status'] == 'error' for r in results) else 0


def _row(label, entry):
    compared = [s for s in entry.get('signals', []) if s.get('nrms') is not None]
    worst = max(compared, key=lambda s: s['nrms'], default=None)
    return {'bag': label, 'input': entry['input'], 'status': entry['status'],
            'signals_failed': entry.get('signals_failed', 0),
            'signals_compared': entry.get('signals_compared', 0),
            'worst_signal': worst['name'] if worst else None,
            'worst_nrms': worst['nrms'] if worst else None, 'error': entry.get('error')}


def _markdown(vehicle, labels, table):
    lines = [f'# Sweep of {vehicle}', '', 'Per cell: verdict, failed / compared signals, worst NRMS.',
             '', '| variant | ' + ' | '.join(labels) + ' |', '|---|' + '---|' * len(labels)]
    for variant in table:
        cells = []
        for row in variant['bags']:
            nrms = '-' if row['worst_nrms'] is None else f"{row['worst_nrms']:.3g}"
            cells.append(f"{row['status'].upper()} {row['signals_failed']}/{row['signals_compared']} {nrms}")
        lines.append(f"| {variant['variant']} | " + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def _plot(path, labels, table):
    """Worst NRMS per bag (x) and variant (markers): the spread of the variants; None without
    matplotlib."""
    from vehicle_sim.replay.report import matplotlib_status
    if not matplotlib_status()[0]:
        return None
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(labels) + 2), 3.5))
    for variant in table:
        ys = [row['worst_nrms'] if row['worst_nrms'] is not None else float('nan')
              for row in variant['bags']]
        ax.plot(range(len(labels)), ys, 'o-', label=variant['variant'])
    ax.set_xticks(range(len(labels)), labels, rotation=20)
    ax.set_ylabel('worst signal NRMS')
    ax.legend(fontsize='small')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
