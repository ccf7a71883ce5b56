"""Store the model's results as golden data (issue 11): test/golden/<vehicle>.npz.

Run from the repository root with the project's venv:

    .venv/bin/python tools/make_golden.py            # rewrite test/golden/*.npz
    .venv/bin/python tools/make_golden.py --check    # compare the current code, write nothing

The data was written from the code at main d3fc334 (before the one-implementation
rewrite) and test/test_golden.py asserts every later version against it to 1e-10
relative. Regenerate it only for a deliberate change of the physics (and say so in the
commit): the point of the files is that a refactoring cannot change a result unnoticed.

Per shipped vehicle and road (flat; a 5 cm circular bump under the front wheels):

* ``<road>/x``, ``inputs``, ``gear``: 12 fixed states, each with the driver inputs in
  force and the engaged gear (states of a short run with steering, throttle and brake,
  plus copies with airborne, sliding, locked and beyond-the-fit-range corners);
  ``<road>/xdot``: the state derivative at each; ``<road>/tire`` (12, 6, 4): normal
  load, fx, fy, mz, slip ratio, slip angle of that evaluation; ``<road>/acc`` (12, 6):
  chassis acceleration Y1.
* ``<road>/<integrator>/states`` (11, n): the state every 10 steps of a 100-step run
  from the settled start at 12 m/s with a steering sine, throttle then brake (inputs
  changed every 5th step), step 0 = the static equilibrium after reset();
  ``<road>/<integrator>/outputs`` (11, 86): ModelOutputs (``OUTPUT_FIELDS`` order,
  flattened) at the same steps.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "test" / "golden"
ROADS = {"flat": "flat", "bump": "bump:start=0.6,width=0.5,height=0.05"}
INITIAL_SPEED = 12.0      # m/s
N_STEPS, EVERY = 100, 10
N_STATES = 12


def driver(step_index: int, h: float):
    """Inputs of the trajectory runs at step k (set every 5th step): steering sine 2 Hz,
    throttle for 0.1 s, then the brake."""
    t = step_index * h
    return (1.5 * math.sin(2.0 * math.pi * 2.0 * t), 0.5 if t < 0.1 else 0.0, 0.0 if t < 0.1 else 0.6)


def sample_states(model, rng):
    """(x, inputs, gear) of 6 states of a short run plus 6 stressed copies."""
    L = model.L
    model.reset()
    samples = []
    for i in range(120):
        t = model.time
        model.set_inputs(2.0 * math.sin(2.0 * math.pi * 1.5 * t), 0.6 if t < 0.12 else 0.0,
                         0.0 if t < 0.12 else 0.7)
        model.step()
        if i % 20 == 19:
            samples.append((model.state, np.array(model.inputs), model.powertrain.gear_index))
    base = [s[0] for s in samples]
    ng = model.powertrain.gear_ratios.size
    lo, hi = model.surrogates.lo, model.surrogates.hi
    while len(samples) < N_STATES:
        x = base[len(samples) % len(base)].copy()
        kind = len(samples) % 5
        x[L.v] += rng.normal(0.0, 1.0, 3)
        x[L.w] += rng.normal(0.0, 0.3, 3)
        x[L.qd] += rng.normal(0.0, 0.5, L.nq)
        x[L.tire] += rng.normal(0.0, 2e-3, 8)
        if kind == 1:                      # one side light / airborne
            x[2] += 0.04
            x[L.w] += (0.5, 0.0, 0.0)
        elif kind == 2:                    # sliding tires: deflection beyond the friction limit
            x[L.tire] += rng.normal(0.0, 0.05, 8)
        elif kind == 3:                    # locked wheels
            x[L.qd.start + L.spin0:L.qd.start + L.spin0 + 4] = 0.0
        elif kind == 4:                    # travel at / beyond the fit range (clamped)
            for c in range(4):
                i0 = L.var[c, 0]
                x[L.q.start + i0] = hi[c, 0] + 0.002 if c % 2 else lo[c, 0] + 1e-4
        inputs = np.array([rng.uniform(-6.0, 6.0), rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0)])
        samples.append((x, inputs, int(rng.integers(0, ng))))
    return samples


def trajectory(model):
    """States and flattened outputs every EVERY steps of the N_STEPS-step driver run."""
    from golden_io import flat_outputs
    model.reset()
    states, outputs = [model.state], [flat_outputs(model.outputs)]
    for k in range(N_STEPS):
        if k % 5 == 0:
            model.set_inputs(*driver(k, model.step_size))
        model.step()
        if (k + 1) % EVERY == 0:
            states.append(model.state)
            outputs.append(flat_outputs(model.outputs))
    return np.array(states), np.array(outputs)


def generate(vehicle: str) -> dict:
    from vehicle_sim.model import INTEGRATORS, VehicleModel
    from golden_io import evaluate
    data = {}
    rng = np.random.default_rng(11)
    for road_name, spec in ROADS.items():
        model = VehicleModel(vehicle, road=spec, initial_speed=INITIAL_SPEED)
        samples = sample_states(model, rng)
        res = [evaluate(model, x, inputs, gear) for x, inputs, gear in samples]
        data[f"{road_name}/x"] = np.array([s[0] for s in samples])
        data[f"{road_name}/inputs"] = np.array([s[1] for s in samples])
        data[f"{road_name}/gear"] = np.array([s[2] for s in samples], dtype=np.int64)
        for key in res[0]:
            data[f"{road_name}/{key}"] = np.array([r[key] for r in res])
        for integrator in INTEGRATORS:
            m = VehicleModel(vehicle, integrator=integrator, road=spec, initial_speed=INITIAL_SPEED)
            states, outputs = trajectory(m)
            data[f"{road_name}/{integrator}/states"] = states
            data[f"{road_name}/{integrator}/outputs"] = outputs
    return data


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--check", action="store_true", help="compare with the stored files, write nothing")
    args = p.parse_args(argv)
    sys.path.insert(0, str(ROOT / "test"))
    from vehicle_sim.model import list_vehicles
    from golden_io import mismatches
    GOLDEN.mkdir(parents=True, exist_ok=True)
    bad = 0
    for vehicle in list_vehicles():
        data = generate(vehicle)
        path = GOLDEN / f"{vehicle}.npz"
        if args.check:
            with np.load(path) as ref:
                problems = [p for key in ref.files for p in mismatches(key, ref[key], data[key])]
            bad += len(problems)
            print(f"{vehicle:<24} {'OK' if not problems else f'{len(problems)} MISMATCHES'}")
            for line in problems[:10]:
                print("   ", line)
        else:
            np.savez_compressed(path, **data)
            print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size // 1024} KiB)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
