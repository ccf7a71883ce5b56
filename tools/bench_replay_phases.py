#!/usr/bin/env python3
"""Where a warm replay worker's time goes, per bag (docs/PERFORMANCE.md, "Bag I/O").

    PYTHONPATH=SOURCE_DIR python tools/bench_replay_phases.py [--bags 5] [--repeat 3] [--bag DIR]
                                                              [-- REPLAY OPTIONS]

Replays copies of bags/node_closed_loop (or --bag) in one process (one bag first to warm up, then
--bags bags in one `vehicle-sim replay` call, --repeat times), CPU time per bag, the least
of the repeats: the whole replay, reading the bag, the lockstep (model, schedule, encoding,
writing), the comparison; then, on the inputs of that bag, the lockstep with a sink that
drops the messages (formed and encoded: one at a time, or as OutputBatches where the source
makes them), and the model alone: set_inputs + step per step, and step_block if the source
has it. Runs the checkout on PYTHONPATH: give another checkout's directory to
measure it with the same script. A benchmark, not a test: compare figures of one session.
"""
import argparse
import collections
import contextlib
import io
import shutil
import sys
import tempfile
import time
from pathlib import Path

BAG = Path(__file__).resolve().parent.parent / 'bags' / 'node_closed_loop'


def least(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return min(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--bags', type=int, default=5)
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--bag', type=Path, default=BAG, help='the bag to copy (default %(default)s)')
    ap.add_argument('options', nargs='*', help='after --: more `vehicle-sim replay` options, '
                                               'e.g. --storage-preset-profile zstd_fast')
    args = ap.parse_args()
    import numpy as np
    from vehicle_sim.cli import main as cli
    from vehicle_sim.replay import lockstep, pipeline

    spent = collections.Counter()
    captured = {}
    run_lockstep = pipeline.run_lockstep

    def timed(name, fn):
        def wrapper(*a, **k):
            t = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[name] += time.process_time() - t
        return wrapper

    def capture(plant, inputs, sink, **options):
        blocks = [inputs] if isinstance(inputs, lockstep.StepInputs) else list(inputs)
        captured.update(plant=plant, blocks=blocks, options=dict(options, progress=None))
        return run_lockstep(plant, blocks, sink, **options)

    pipeline.run_lockstep = timed('lockstep', capture)
    pipeline._read_bag = timed('read', pipeline._read_bag)
    pipeline._compare = timed('compare', pipeline._compare)

    tmp = Path(tempfile.mkdtemp())
    try:
        bags = []
        for i in range(args.bags + 1):
            shutil.copytree(args.bag, tmp / f'b{i}')
            bags.append(str(tmp / f'b{i}'))

        def replay(paths):
            shutil.rmtree(tmp / 'out', ignore_errors=True)
            t = time.process_time()
            cli(['replay', *paths, '--plots', 'none', '--out', str(tmp / 'out'), *args.options])
            return time.process_time() - t

        replay(bags[:1])                       # warm: compiled model loaded, files parsed
        best = None
        for _ in range(args.repeat):
            spent.clear()
            figures = dict(spent, total=replay(bags[1:]))
            best = figures if best is None else {k: min(v, best[k]) for k, v in figures.items()}
        n = args.bags
        plant, blocks, options = captured['plant'], captured['blocks'], captured['options']
        model = plant.model
        rows = np.vstack([np.column_stack((b.steering, b.throttle, b.brake)) for b in blocks])

        class Drop:              # takes messages and OutputBatches (formed, encoded) alike
            def __call__(self, name, t_ns, payload):
                pass

            def batch(self, batch):
                pass

        def null_sink():
            plant.reset()
            run_lockstep(plant, blocks, Drop(), **options)

        def per_step():
            model.reset()
            for sw, th, br in rows.tolist():
                model.set_inputs(sw, th, br)
                model.step()

        def in_blocks():
            model.reset()
            model.step_block(rows)

        steps = len(rows)
        sim_s = steps * model.step_size
        whole = best['total'] / n
        read, lock, compare = best['read'] / n, best['lockstep'] / n, best['compare'] / n
        print(f'per bag ({steps} steps, {sim_s:.2f} s simulated), CPU s, least of {args.repeat}:')
        print(f'  replay {whole:.4f} ({sim_s / whole:.1f} simulated s per CPU s): read {read:.4f}, '
              f'lockstep {lock:.4f}, compare {compare:.4f}, rest {whole - read - lock - compare:.4f}')
        print(f'  lockstep without writing {least(null_sink, args.repeat):.4f}')
        t = least(per_step, args.repeat)
        print(f'  model, set_inputs + step per step {t:.4f} ({t / steps * 1e6:.2f} us per step)')
        if hasattr(model, 'step_block'):
            t = least(in_blocks, args.repeat)
            print(f'  model, step_block {t:.4f} ({t / steps * 1e6:.2f} us per step)')
        out = io.StringIO()                    # the stepping-only rate, in the same minutes
        with contextlib.redirect_stdout(out):
            cli(['bench', '--integrator', 'ab2', '--steps', '5000'])
        median = next(float(line.split()[2]) for line in out.getvalue().splitlines()
                      if line.split()[:1] == ['ab2'])
        only = model.step_size / (median * 1e-6)
        print(f'  vehicle-sim bench ab2 median {median:.2f} us: stepping-only {only:.1f} simulated s '
              f'per s; the replay at {sim_s / whole / only * 100:.0f} % of it')
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == '__main__':
    sys.exit(main())
