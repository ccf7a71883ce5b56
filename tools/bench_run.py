#!/usr/bin/env python3
"""CPU time per step of `vehicle-sim run SCENARIO` in a warm process (docs/PERFORMANCE.md,
"Bag I/O"): with --out (the outputs at the node's rates, or every step) and without a bag.

    PYTHONPATH=SOURCE_DIR python tools/bench_run.py [--scenario launch-and-stop] [--repeat 5]

Runs `vehicle-sim run` in this process once to warm up (compiled model loaded, files
parsed), then --repeat rounds of each variant (no bag, --out at the node's rates written as
--decimate 5, the same bag at 2 ms; --out --decimate 1) at
--step 0.002 and 0.0005, alternated; the least CPU time of each. The marginal cost per step
is the difference of the two over the steps they differ by: it leaves out what a run costs
once (the model build, the bag's set-up and close), as tools/bench_io.sh does across
processes; printed as simulated s per CPU s at the 2 ms step, beside the stepping-only rate
of `vehicle-sim bench` (ab2, median) taken in the same process. Runs the checkout on
PYTHONPATH: give another checkout's directory to measure it with the same script. A
benchmark, not a test: compare figures of one session.
"""
import argparse
import contextlib
import io
import shutil
import sys
import tempfile
import time
from pathlib import Path


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario', default='launch-and-stop')
    ap.add_argument('--repeat', type=int, default=5)
    args = ap.parse_args()
    from vehicle_sim.cli import main as cli
    from vehicle_sim.model.scenarios import make_scenario
    steps = int(round(make_scenario(args.scenario).duration / 0.002))
    tmp = Path(tempfile.mkdtemp())
    bag = str(tmp / 'bag')
    # --out writes the outputs at the node's rates: 100 Hz, every 5th step at 2 ms. At 0.5 ms
    # that is every 20th step, which would leave the outputs out of the marginal cost: the
    # variant runs both steps with --decimate 5, its 2 ms bag the default one byte for byte
    variants = {'no bag': [], '--out (node rates)': ['--out', bag, '--decimate', '5'],
                '--out --decimate 1': ['--out', bag, '--decimate', '1']}

    def run(extra):
        shutil.rmtree(bag, ignore_errors=True)
        with contextlib.redirect_stdout(io.StringIO()):
            t = time.process_time()
            cli(['run', args.scenario, *extra])
            return time.process_time() - t

    try:
        run(variants['--out --decimate 1'])                 # warm
        best = {}
        for _ in range(args.repeat):
            for name, extra in variants.items():
                for step in ('0.002', '0.0005'):
                    used = run([*extra, '--step', step])
                    best[name, step] = min(used, best.get((name, step), used))
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            cli(['bench', '--integrator', 'ab2', '--steps', '5000'])
        median = next(float(line.split()[2]) for line in out.getvalue().splitlines()
                      if line.split()[:1] == ['ab2'])
        print(f'{args.scenario}: {steps} steps of 2 ms, {4 * steps} of 0.5 ms; CPU s, least of {args.repeat}:')
        for name in variants:
            slow, fast = best[name, '0.002'], best[name, '0.0005']
            marginal = (fast - slow) / (3 * steps)
            print(f'  {name:20s} {slow:.3f} s at 2 ms, {fast:.3f} s at 0.5 ms: {marginal * 1e6:6.2f} us per '
                  f'step, {0.002 / marginal:6.1f} simulated s per CPU s at 2 ms')
        print(f'  bench ab2 median step {median:.2f} us: stepping-only {2000 / median:.1f} simulated s per s')
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == '__main__':
    sys.exit(main())
