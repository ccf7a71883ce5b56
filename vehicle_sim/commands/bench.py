"""`vehicle-sim bench`: cost of one model step per integrator (offline), or the live node (--live).

A benchmark, not a test: it reports figures. The offline part times every step of
an 80 km/h run with a steering sine sent at 100 Hz (a controller's rate: a new
input makes the model re-evaluate f at the step start, so this costs what a live
closed loop costs) on the default vehicle and prints median / p99 step cost and
the real-time factor at the chosen step (step size / median cost).
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

from ..model.integrators import INTEGRATORS


def add_arguments(p):
    p.add_argument("--vehicle", default="sedan_macpherson", help="vehicle config name or path")
    p.add_argument("--integrator", action="append", choices=sorted(INTEGRATORS),
                   help="integrator(s) to time (default: all)")
    p.add_argument("--step", type=float, default=0.002, help="step size, s (default 0.002)")
    p.add_argument("--road", default="flat",
                   help="road spec (default flat; e.g. bump:start=0,width=400,height=0.05 keeps every "
                        "wheel on the sampled contact)")
    p.add_argument("--steps", type=int, default=3000, help="timed steps per integrator (default 3000)")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.add_argument("--live", action="store_true",
                   help="benchmark the live node instead (timer jitter, drift, CPU; see vehicle_sim.node.live_bench)")
    try:
        from ..node import live_bench
    except ImportError:
        return
    # the live benchmark shares --vehicle/--json; its own options are added as well
    p.conflict_handler = "resolve"
    live_bench.add_arguments(p.add_argument_group("live benchmark (--live)"))


def step_costs(model, steps, warm=200):
    """Wall time (s) of each of ``steps`` steps after ``warm`` untimed ones, a 0.5 Hz steering
    sine and throttle 0.2 set every 5th step (self-contained: tools/bench_model.py runs this
    source on other checkouts' models)."""
    cost = np.zeros(steps)
    clock = time.perf_counter_ns
    for i in range(steps + warm):
        if i % 5 == 0:
            model.set_inputs(0.3 * math.sin(2.0 * math.pi * 0.5 * model.time), 0.2, 0.0)
        t0 = clock()
        model.step()
        dt = clock() - t0
        if i >= warm:
            cost[i - warm] = dt * 1e-9
    return cost


def bench_model(vehicle, integrator, step, steps, road="flat"):
    from ..model import VehicleModel
    model = VehicleModel(vehicle, integrator=integrator, step=step, initial_speed=80.0 / 3.6, road=road)
    cost = step_costs(model, steps)
    med = float(np.median(cost))
    return {"integrator": integrator, "step": step, "steps": steps,
            "evaluations_per_step": INTEGRATORS[integrator].evaluations_per_step,
            "median_step_s": med, "p99_step_s": float(np.percentile(cost, 99)),
            "max_step_s": float(cost.max()), "real_time_factor": step / med}


MAX_STEPS = 10_000_000      # the per-step costs are kept (8 B each) for median and p99


def main(args) -> int:
    from ..cli import UsageError, check_step, positive_int
    if args.live:
        if not (0 < args.duration < math.inf and 0 <= args.warmup < math.inf):
            raise UsageError(f"--duration must be a number > 0 and --warmup >= 0, got {args.duration} "
                             f"and {args.warmup}")
        from ..node import live_bench
        return live_bench.run(args)
    check_step(args.step)
    if positive_int(args.steps, "--steps") > MAX_STEPS:
        raise UsageError(f"--steps must be at most {MAX_STEPS}, got {args.steps}")
    rows = [bench_model(args.vehicle, name, args.step, args.steps, args.road)
            for name in (args.integrator or list(INTEGRATORS))]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"vehicle {args.vehicle}, road {args.road}, step {args.step * 1e3:g} ms, {args.steps} timed steps each")
    print(f"{'integrator':<10} {'f/step':>6} {'median us':>10} {'p99 us':>9} {'max us':>9} {'RTF':>8}")
    for r in rows:
        print(f"{r['integrator']:<10} {r['evaluations_per_step']:>6} {r['median_step_s'] * 1e6:>10.1f} "
              f"{r['p99_step_s'] * 1e6:>9.1f} {r['max_step_s'] * 1e6:>9.1f} {r['real_time_factor']:>8.1f}")
    return 0
