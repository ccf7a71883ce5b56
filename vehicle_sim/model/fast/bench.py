"""Figures for docs/PERFORMANCE.md: numpy vs compiled derivative, step cost per integrator,
cold / warm start. A benchmark, not a test (no timing asserts).

    python -m vehicle_sim.model.fast.bench [--vehicle NAME] [--steps N] [--json]

* derivative: the same state, numpy and compiled calls in interleaved blocks (the
  machine is shared: interleaving exposes both to the same load); median per call.
* step: ``vehicle-sim bench``'s loop (80 km/h, 0.5 Hz steering sine, throttle 0.2, inputs
  set at 100 Hz = every 5th step, which then re-evaluates f(x_n)),
  four models stepped in turn: numpy derivative, compiled derivative (``_integ.f``
  replaced), compiled derivative + StepTail (compiled outputs / state check), and a "floor" model whose derivative is a precomputed constant (the cost
  of everything in ``VehicleModel.step`` except the derivative); median / p99 per step.
* start: fresh processes timing import + model + first compiled derivative, first with
  an empty numba cache directory (cold: compiles) then again (warm: cache hit).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

_START_CODE = r"""
import time, json
t0 = time.perf_counter()
import numpy as np
from vehicle_sim.model.fast import kernels  # imports numba
t1 = time.perf_counter()
from vehicle_sim.model import VehicleModel
from vehicle_sim.model.fast import FastDerivative
m = VehicleModel(%r)
t2 = time.perf_counter()
f = FastDerivative(m)
x = m.state
out = np.zeros_like(x)
f(x, out)
t3 = time.perf_counter()
print(json.dumps({"import_numba_s": t1 - t0, "model_s": t2 - t1, "first_call_s": t3 - t2,
                  "total_s": t3 - t0}))
"""


def start_times(vehicle="sedan_macpherson"):
    """Cold (empty cache) and warm (cache hit) start, each in a fresh process."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    res = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=root)
        for kind in ("cold", "warm"):
            t = time.perf_counter()
            p = subprocess.run([sys.executable, "-c", _START_CODE % vehicle], env=env, cwd=root,
                               capture_output=True, text=True, check=True)
            res[kind] = json.loads(p.stdout.strip().splitlines()[-1])
            res[kind]["process_s"] = time.perf_counter() - t
    return res


def derivative_cost(vehicle="sedan_macpherson", rounds=15):
    """Median per-call cost (us): numpy, compiled (full: alternating two states, so no call
    reuses the previous state's work) and compiled reuse (same state, new inputs)."""
    from ..vehicle import VehicleModel
    from . import FastDerivative
    m = VehicleModel(vehicle, initial_speed=80.0 / 3.6, jit=False)
    m.set_inputs(0.3, 0.2, 0.0)
    for _ in range(50):
        m.step()
    x1 = m.state
    m.step()
    x2 = m.state
    out = np.zeros_like(x1)
    fast = FastDerivative(m)
    fast(x1, out)
    clock = time.perf_counter
    t_np, t_jit, t_reuse = [], [], []
    for _ in range(rounds):
        t = clock()
        for _ in range(10):
            m._derivative(x1, out)
            m._derivative(x2, out)
        t_np.append((clock() - t) / 20)
        t = clock()
        for _ in range(250):
            fast(x1, out)
            fast(x2, out)
        t_jit.append((clock() - t) / 500)
        inputs = m._inputs
        t = clock()
        for i in range(500):
            inputs[1] = 0.2 + 1e-6 * (i & 1)
            fast(x1, out)
        t_reuse.append((clock() - t) / 500)
    return {"numpy_median_us": 1e6 * float(np.median(t_np)), "jit_median_us": 1e6 * float(np.median(t_jit)),
            "jit_reuse_median_us": 1e6 * float(np.median(t_reuse)),
            "numpy_min_us": 1e6 * float(np.min(t_np)), "jit_min_us": 1e6 * float(np.min(t_jit)),
            "speedup_median": float(np.median(t_np) / np.median(t_jit))}


def step_cost(vehicle, integrator, steps=2000, numpy_every=10, warm=200):
    """Median / p99 step cost (s) with numpy, compiled and constant ('floor') derivatives."""
    from ..vehicle import VehicleModel
    from . import FastDerivative, StepTail
    V = 80.0 / 3.6
    models = {k: VehicleModel(vehicle, integrator=integrator, initial_speed=V, jit=False)
              for k in ("numpy", "jit", "jit_tail", "floor")}
    for k in ("jit", "jit_tail"):
        m = models[k]
        m._integ.f = FastDerivative(m)
        if k == "jit_tail":
            tail = StepTail(m, m._integ.f)
            m._update_outputs = tail.update_outputs
            m._check_state = tail.check_state
        m.reset()
    fl = models["floor"]
    const = np.zeros(fl.L.n)
    fl._derivative(fl.state, const)
    const[fl.L.v] = const[fl.L.w] = const[fl.L.qd] = const[fl.L.tire] = 0.0

    def f_const(x, out):
        out[:] = const
    fl._integ.f = f_const
    fl.reset()
    cost = {k: [] for k in models}
    clock = time.perf_counter_ns
    for i in range(steps + warm):
        for k, m in models.items():
            if k == "numpy" and i % numpy_every:
                continue
            if i % 5 == 0:                 # 100 Hz inputs, as vehicle-sim bench
                m.set_inputs(0.3 * math.sin(2.0 * math.pi * 0.5 * m.time), 0.2, 0.0)
            t0 = clock()
            m.step()
            dt = clock() - t0
            if i >= warm:
                cost[k].append(dt * 1e-9)
    row = {"integrator": integrator, "evaluations_per_step": models["jit"]._integ.evaluations_per_step}
    for k, c in cost.items():
        c = np.asarray(c)
        row[f"{k}_median_us"] = 1e6 * float(np.median(c))
        row[f"{k}_p99_us"] = 1e6 * float(np.percentile(c, 99))
    d = np.abs(models["jit"].state - models["numpy"].state).max() if numpy_every == 1 else None
    row["state_diff"] = d
    return row


def main(argv=None) -> int:
    from ..integrators import INTEGRATORS
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vehicle", default="sedan_macpherson")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--integrator", action="append", choices=sorted(INTEGRATORS))
    p.add_argument("--no-start", action="store_true", help="skip the cold/warm start runs")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    load0 = os.getloadavg()[0]
    res = {"vehicle": a.vehicle, "cpus": os.cpu_count(), "loadavg_1min_at_start": load0}
    res["derivative"] = derivative_cost(a.vehicle)
    res["steps"] = [step_cost(a.vehicle, name, a.steps) for name in (a.integrator or list(INTEGRATORS))]
    if not a.no_start:
        res["start"] = start_times(a.vehicle)
    res["loadavg_1min_at_end"] = os.getloadavg()[0]
    if a.json:
        print(json.dumps(res, indent=2))
        return 0
    d = res["derivative"]
    print(f"vehicle {a.vehicle}; load average {load0:.1f} -> {res['loadavg_1min_at_end']:.1f} on {res['cpus']} cpus")
    print(f"derivative: numpy {d['numpy_median_us']:.1f} us, compiled {d['jit_median_us']:.1f} us "
          f"(min {d['numpy_min_us']:.1f} / {d['jit_min_us']:.1f}); x{d['speedup_median']:.0f}; "
          f"compiled reuse (same state, new inputs) {d['jit_reuse_median_us']:.1f} us")
    print(f"{'integrator':<9} {'f/step':>6} | {'numpy med':>9} {'p99':>7} | {'jit med':>8} {'p99':>7} | "
          f"{'+tail med':>9} {'p99':>7} | {'floor med':>9} {'p99':>7}   (us per step)")
    for r in res["steps"]:
        print(f"{r['integrator']:<9} {r['evaluations_per_step']:>6} | {r['numpy_median_us']:>9.1f} "
              f"{r['numpy_p99_us']:>7.1f} | {r['jit_median_us']:>8.1f} {r['jit_p99_us']:>7.1f} | "
              f"{r['jit_tail_median_us']:>9.1f} {r['jit_tail_p99_us']:>7.1f} | "
              f"{r['floor_median_us']:>9.1f} {r['floor_p99_us']:>7.1f}")
    if "start" in res:
        for kind, s in res["start"].items():
            print(f"{kind} start: process {s['process_s']:.2f} s (import numba {s['import_numba_s']:.2f}, "
                  f"model {s['model_s']:.2f}, first compiled call {s['first_call_s']:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
