#!/usr/bin/env python3
"""CPU time per call of each compiled stage of the model derivative (model/stages.py).

    tools/profile_stages.py [--vehicle NAME] [--road SPEC] [--calls N]

Builds the model at 80 km/h, steps it 100 times with some steering, then times each stage
called N times in a compiled loop at that state (thread CPU time, best of 5: on a shared
machine the CPU time follows the others' load much less than the wall time), the whole
derivative, the compiled step and VehicleModel.step. The stages read and write the model's
own records, so a stage timed alone sees the data of the state, not of a consistent
evaluation: a profile, not a test.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numba  # noqa: E402

from vehicle_sim.model import VehicleModel  # noqa: E402
from vehicle_sim.model import stages as S  # noqa: E402
from vehicle_sim.model.road import road_contact  # noqa: E402
from vehicle_sim.model.stepper import model_call, MODE_STEP  # noqa: E402

STAGES = {
    "corner_kinematics (incl. surrogate)": "S.corner_kinematics(p, d, x)",
    "  surrogate_evaluate": "S.surrogate_evaluate(p, d)",
    "velocity_transformation": "S.velocity_transformation(p, d, x)",
    "road_contact": "road_contact(p, d, table)",
    "tire_forces": "S.tire_forces(p, d, x)",
    "suspension_forces": "S.suspension_forces(p, d)",
    "tie_rod_constraints": "S.tie_rod_constraints(p, d, x)",
    "assembly": "S.assembly(p, d, x)",
    "mass_factorisation": "S.mass_factorisation(p, d)",
    "driveline_and_brakes": "S.driveline_and_brakes(p, d, x)",
    "reduced_solve": "S.reduced_solve(p, d)",
    "state_derivative": "S.state_derivative(p, d, x, d.fp)",
    "derivative (all stages)": "d.x_eval_valid = False\n        S.evaluate_stages(P, D, table, x, d.fp)",
    "model_step (inputs changed)": "d.inputs_dirty = True\n        model_call(P, D, table, MODE_STEP)",
}


def compiled_loop(body):
    """A compiled function running ``body`` n times on (P, D, table, x)."""
    namespace = {"S": S, "road_contact": road_contact, "model_call": model_call, "MODE_STEP": MODE_STEP}
    exec(f"def loop(P, D, table, x, n):\n    p = P[0]\n    d = D[0]\n    for _ in range(n):\n"
         f"        {body}\n", namespace)
    return numba.njit(namespace["loop"])


def best_of(fn, calls, repeats=5):
    best = math.inf
    for _ in range(repeats):
        t0 = time.thread_time()
        fn(calls)
        best = min(best, (time.thread_time() - t0) / calls)
    return best * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicle", default="sedan_macpherson")
    ap.add_argument("--road", default="flat")
    ap.add_argument("--calls", type=int, default=20000)
    args = ap.parse_args()
    model = VehicleModel(args.vehicle, integrator="ab2", initial_speed=80.0 / 3.6, road=args.road)
    model.set_inputs(0.1, 0.2, 0.0)
    for _ in range(100):
        model.step()
    P, D, table, x = model._P, model._D, model._road_table, model.state
    print(f"{args.vehicle}, road {args.road}: CPU us per call (best of 5 x {args.calls})")
    for name, body in STAGES.items():
        loop = compiled_loop(body)
        loop(P, D, table, x, 10)
        print(f"{name:<38} {best_of(lambda n: loop(P, D, table, x, n), args.calls):8.3f}", flush=True)

    def python_steps(n):
        for _ in range(n):
            model.step()
    print(f"{'VehicleModel.step':<38} {best_of(python_steps, args.calls):8.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
