#!/usr/bin/env python3
"""Model step cost and start-up of this checkout against another, interleaved in one run.

    tools/bench_model.py --baseline DIR [--rounds 3] [--steps 3000] [--integrator ab2 ...]
                         [--road flat --road bump:start=0,width=400,height=0.05] [--start]

DIR is a checkout of another commit (e.g. ``git worktree add --detach /tmp/base 1d88045``),
run with this checkout's venv. Every (road, integrator) is timed in a fresh process per
source and round, alternating baseline and this checkout, with the method of
``vehicle-sim bench`` (commands/bench.py ``bench_model``: 80 km/h, 0.5 Hz steering sine set
at 100 Hz, 200 warm-up steps; the road is given to VehicleModel, which a baseline's own
bench may not take). Prints the median over the rounds of each process's median and p99
step cost. ``--start``: import + model build + first step in a fresh process with an empty
numba cache (cold: compiles) and then with that cache (warm), wall and CPU time, per round.
A benchmark, not a test: on a shared machine compare only figures of the same run.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

sys.path.insert(0, str(HERE))
from vehicle_sim.commands.bench import step_costs  # noqa: E402  (this checkout's method)

# the child: another checkout's model, timed by this checkout's step_costs (its source)
STEP_COST = "import json, math, sys, time\nimport numpy as np\n" + inspect.getsource(step_costs) + r"""
from vehicle_sim.model import VehicleModel
road, integrator, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
model = VehicleModel("sedan_macpherson", integrator=integrator, step=0.002,
                     initial_speed=80.0 / 3.6, road=road)
cost = step_costs(model, steps) * 1e6
print(json.dumps([float(np.median(cost)), float(np.percentile(cost, 99))]))
"""

START = r"""
from vehicle_sim.model import VehicleModel
VehicleModel("sedan_macpherson", integrator="ab2", initial_speed=10.0).step()
"""


def run(src: Path, code: str, *args, env=None):
    """(stdout, wall s, CPU s) of ``python -c code args`` with src first on the path."""
    env = dict(os.environ if env is None else env, PYTHONPATH=str(src),
               VEHICLE_SIM_CONFIG_DIR=str(src / "config"))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code, *args], env=env, cwd=src, check=True,
                         capture_output=True, text=True).stdout
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return out, wall, cpu


def median_pair(rows):
    return statistics.median(r[0] for r in rows), statistics.median(r[1] for r in rows)


def step_costs(sources, args):
    print(f"step cost, us (median over {args.rounds} rounds of each process's median / p99)")
    print(f"{'road':<40} {'integrator':<8}" + "".join(f" {name:>22}" for name in sources) + "  ratio")
    for road in args.road or ["flat"]:
        for integrator in args.integrator or ["euler", "ab2", "ab3", "rk4", "am-pece"]:
            rows = {name: [] for name in sources}
            for _ in range(args.rounds):
                for name, src in sources.items():
                    out, _, _ = run(src, STEP_COST, road, integrator, str(args.steps))
                    rows[name].append(json.loads(out))
            med = {name: median_pair(r) for name, r in rows.items()}
            base, new = (med[n][0] for n in sources)
            print(f"{road:<40} {integrator:<8}" + "".join(
                f" {m[0]:>10.2f} / {m[1]:>9.1f}" for m in med.values()) + f"  {base / new:.2f}x", flush=True)


def start_times(sources, args):
    print("start-up: import + build + first step, s (wall / CPU), per round")
    times = {(kind, name): [] for kind in ("cold", "warm") for name in sources}
    for _ in range(args.rounds):
        for name, src in sources.items():
            with tempfile.TemporaryDirectory() as cache:      # empty: compiles, then warm
                env = dict(os.environ, NUMBA_CACHE_DIR=cache)
                for kind in ("cold", "warm"):
                    _, wall, cpu = run(src, START, env=env)
                    times[kind, name].append(f"{wall:.2f} / {cpu:.2f}")
    for (kind, name), values in times.items():
        print(f"{kind:<5} {name:<10} " + ", ".join(values), flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", required=True, type=Path, help="checkout of the commit to compare with")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--integrator", action="append")
    ap.add_argument("--road", action="append", help="road spec (repeatable; default flat)")
    ap.add_argument("--start", action="store_true", help="time cold and warm start-up instead")
    args = ap.parse_args()
    sources = {"baseline": args.baseline.resolve(), "this": HERE}
    print(f"baseline {sources['baseline']}, this {HERE}; load average {os.getloadavg()[0]:.1f}")
    (start_times if args.start else step_costs)(sources, args)
    print(f"load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
