#!/usr/bin/env python3
"""The compiled step on non-flat roads against the flat road, in CPU time (issue 11's
"bump road no more than 20 % dearer than flat").

    tools/bench_roads.py [SOURCE_DIR ...] [--rounds 15] [--steps 3000] [--integrator ab2]

For each source (default: this checkout; give checkouts of other commits to compare, run
with this venv) a fresh process builds sedan_macpherson at 80 km/h on the flat road, on
the paper's bump (0.5 x 0.05 m at x = 10 m: in reach for ~0.1 s of the run) and on a bump
always in reach (400 m chord from x = -10 m: every wheel's contact sampled on every step),
then, alternating the roads, times ``--steps`` compiled steps (stepper.model_call, inputs
refreshed every step as set_inputs does) from the initial state, ``--rounds`` times, in
thread CPU time. Prints the least time per step of each road and the ratios to flat. The
least of many alternated rounds in one process: on a shared machine the others' load only
ever adds to a round, and both roads see the same machine. ``vehicle-sim bench`` (wall
time per step, median and p99, in separate processes) scatters by more than the 20 % in
question when the machine is loaded; this does not replace it, it isolates the ratio.
A benchmark, not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROADS = {"flat": "flat",
         "paper bump": "bump:start=10,width=0.5,height=0.05",
         "bump in reach": "bump:start=-10,width=400,height=0.05"}

_CHILD = r"""
import json, sys, time
import numba
from vehicle_sim.model import VehicleModel
from vehicle_sim.model.stepper import model_call, MODE_STEP
roads, rounds, steps, integrator = json.loads(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]

@numba.njit
def run(P, D, table, n):
    for _ in range(n):
        D[0].inputs_dirty = True          # as set_inputs: the inputs' stages run every step
        model_call(P, D, table, MODE_STEP)

models = {name: VehicleModel("sedan_macpherson", integrator=integrator, initial_speed=80 / 3.6,
                             road=spec) for name, spec in roads.items()}
best = dict.fromkeys(roads, float("inf"))
for m in models.values():
    m.set_inputs(0.05, 0.1, 0.0)
    run(m._P, m._D, m._road_table, 10)    # compiled and warm
for _ in range(rounds):
    for name, m in models.items():
        m.reset()
        m.set_inputs(0.05, 0.1, 0.0)
        t = time.thread_time()
        run(m._P, m._D, m._road_table, steps)
        best[name] = min(best[name], (time.thread_time() - t) / steps * 1e6)
print(json.dumps(best))
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sources", nargs="*", type=Path, default=[Path(__file__).resolve().parent.parent])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--integrator", default="ab2")
    args = ap.parse_args()
    print(f"{args.integrator} step, us of thread CPU time (least of {args.rounds} alternated rounds "
          f"of {args.steps} steps); load average {os.getloadavg()[0]:.1f}")
    for src in args.sources:
        src = src.resolve()
        out = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(ROADS), str(args.rounds), str(args.steps),
                              args.integrator], cwd=src, env=dict(os.environ, PYTHONPATH=str(src)),
                             capture_output=True, text=True)
        if out.returncode:
            sys.exit(f"{src}: {out.stderr.strip().splitlines()[-1]}")
        best = json.loads(out.stdout.strip().splitlines()[-1])
        flat = best["flat"]
        cells = "  ".join(f"{name} {t:.3f}" + ("" if name == "flat" else f" ({t / flat - 1:+.1%})")
                          for name, t in best.items())
        print(f"{src}: {cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
