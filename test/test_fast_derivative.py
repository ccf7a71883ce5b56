"""The compiled derivative (vehicle_sim.model.fast) equals VehicleModel._derivative.

Per component to 1e-9 relative (absolute floor 1e-9 x the output's largest magnitude), on
states from short simulations with steering, throttle and brake plus stressed copies
(airborne, sliding, locked, beyond the fit range), for every shipped vehicle, on a flat
road and on a bump; with numba (if installed) and as plain Python (VEHICLE_SIM_JIT=0, in
a subprocess). A failure names the output that differs (e.g. ``xdot.qd[3]``,
``tire.fx[0]``, ``last[steer][1]``): update kernels.py to the changed numpy code.
The first run compiles the kernels (tens of seconds); later runs load numba's cache.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vehicle_sim.model import VehicleModel
from vehicle_sim.model.fast import FastDerivative, JIT_ENABLED, make_derivative
from vehicle_sim.model.fast import check

ROOT = Path(__file__).resolve().parents[1]
BUMP = "bump:start=0.6,width=0.5,height=0.05"
VEHICLES = check.shipped_vehicles()


def _report(problems):
    return f"{len(problems)} mismatches; first:\n  " + "\n  ".join(problems[:12])


@pytest.mark.parametrize("road", [None, BUMP], ids=["flat", "bump"])
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_fast_derivative_matches_numpy(vehicle, road):
    problems = check.check_vehicle(vehicle, n=12, road=road)
    assert not problems, _report(problems)


def test_bump_samples_use_the_sampled_contact():
    model = VehicleModel("sedan_macpherson", initial_speed=12.0, road=BUMP, jit=False)
    samples = check.sample_states(model, 12)
    fast = FastDerivative(model)
    out = np.zeros(model.L.n)
    tilted = 0
    for x, inputs, gear in samples:
        model._inputs[:] = inputs
        fast(x, out)
        tilted += int(np.abs(model._contact_buffers().normal[:, 0]).max() > 1e-3)
    assert tilted > 0, "no sample has a wheel on the bump: the non-flat contact path is untested"


def test_python_mode_matches_numpy():
    """Same kernels uncompiled (VEHICLE_SIM_JIT=0): same numbers, and make_derivative -> None."""
    code = (
        "import sys\n"
        "from vehicle_sim.model.fast import check, JIT_ENABLED, make_derivative\n"
        "from vehicle_sim.model import VehicleModel\n"
        "assert not JIT_ENABLED\n"
        "assert make_derivative(VehicleModel('sedan_trailing_arm', jit=False)) is None\n"
        "bad = []\n"
        "for v, road in (('sedan_macpherson', None), ('sedan_trailing_arm', %r)):\n"
        "    bad += check.check_vehicle(v, n=4, road=road)\n"
        "print('\\n'.join(bad[:12]))\n"
        "sys.exit(1 if bad else 0)\n" % BUMP)
    env = dict(os.environ, VEHICLE_SIM_JIT="0", PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]


def test_simulation_with_fast_derivative_tracks_numpy():
    ref = VehicleModel("sedan_double_wishbone", initial_speed=15.0, jit=False)
    fastm = VehicleModel("sedan_double_wishbone", initial_speed=15.0, jit=False)
    fastm._integ.f = FastDerivative(fastm)
    fastm.reset()
    for i in range(150):
        for m in (ref, fastm):
            m.set_inputs(1.5 if i > 20 else 0.0, 0.3, 0.0)
            m.step()
    assert np.allclose(fastm.state, ref.state, rtol=1e-8, atol=1e-9), np.abs(fastm.state - ref.state).max()
    assert np.allclose(fastm.outputs.tire_fy, ref.outputs.tire_fy, rtol=1e-7, atol=1e-6)


def test_mismatch_message_names_the_output():
    model = VehicleModel("sedan_macpherson", initial_speed=12.0, jit=False)
    samples = check.sample_states(model, 2, steps=10)
    fast = FastDerivative(model)
    fast.K[fast.I[check_k_index("K_SPRATE")]] *= 1.01       # wrong FL spring rate
    problems = check.compare(model, fast, samples)
    assert any("_spring_force[0]" in p for p in problems), problems[:5]
    assert any(p.split(": ")[1].startswith("xdot.") for p in problems), problems[:5]


def check_k_index(name):
    from vehicle_sim.model.fast import kernels
    return kernels.N_W + getattr(kernels, name)


@pytest.mark.skipif(not JIT_ENABLED, reason="numba not installed")
def test_make_derivative_returns_the_compiled_path():
    model = VehicleModel("sedan_macpherson", jit=False)
    f = make_derivative(model)
    assert isinstance(f, FastDerivative)
    x = model.state
    a, b = np.zeros(model.L.n), np.zeros(model.L.n)
    model._derivative(x, a)
    f(x, b)
    assert np.allclose(a, b, rtol=1e-9, atol=1e-9)


def _outputs(model):
    return {k: np.array(v, dtype=float) for k, v in model.outputs.as_dict().items()}


@pytest.mark.parametrize("vehicle", ["sedan_macpherson", "sedan_trailing_arm"])
def test_step_tail_matches_numpy_outputs_and_checks(vehicle):
    from vehicle_sim.model.fast import StepTail
    from vehicle_sim.model.vehicle import VehicleModel as VM
    model = VehicleModel(vehicle, initial_speed=10.0, jit=False)
    fast = FastDerivative(model)
    tail = StepTail(model, fast)
    model._integ.f = fast
    model._update_outputs = tail.update_outputs
    model._check_state = tail.check_state
    model.reset()
    problems = []
    for i in range(60):
        model.set_inputs(1.0, 0.4 if i < 30 else 0.0, 0.0 if i < 30 else 0.5)
        model.step()
        if i % 10 == 9:
            VM._update_outputs(model)                 # numpy reference into the same arrays
            ref, ref_A = _outputs(model), model._A.copy()
            tail.update_outputs()
            got = _outputs(model)
            for k in ref:
                problems += [f"step {i}: " + p for p in check._mismatches(f"outputs.{k}", ref[k], got[k], 1e-12)]
            problems += check._mismatches("_A", ref_A, model._A, 1e-12)
    assert not problems, _report(problems)
    L = model.L
    x0 = model.state
    cases = {"ok": x0.copy()}
    for name, sl, val in (("nan", L.v, np.nan), ("speed", L.v, 200.0), ("omega", L.w, 60.0),
                          ("qd", L.qd, 3000.0)):
        x = x0.copy()
        x[sl.start] = val
        cases[name] = x
    x = x0.copy()
    x[L.q.start + L.var[0, 0]] = model.surrogates.hi[0, 0] * 5.0 + 1.0
    cases["travel"] = x
    for name, x in cases.items():
        out = np.zeros(L.n)
        VM._derivative(model, x, out)                   # sets out_of_range for the travel case
        assert tail.check_state(x) == VM._check_state(model, x), name
    assert tail.check_state(cases["travel"]) != ""


@pytest.mark.skipif(not JIT_ENABLED, reason="numba not installed")
def test_wired_from_construction_matches_numpy_model():
    ref = VehicleModel("sedan_trailing_arm", initial_speed=8.0, jit=False)
    fast = VehicleModel("sedan_trailing_arm", initial_speed=8.0, jit=True)   # the production wiring
    assert fast.jit and isinstance(fast._integ.f, FastDerivative)
    # static equilibrium (Newton with finite differences) lands on the same state
    assert np.allclose(fast._x_static, ref._x_static, rtol=1e-7, atol=1e-9)
    for i in range(100):
        for m in (ref, fast):
            m.set_inputs(-1.0 if i > 10 else 0.0, 0.0, 0.3 if i > 50 else 0.0)
            m.step()
    assert np.allclose(fast.state, ref.state, rtol=1e-7, atol=1e-8), np.abs(fast.state - ref.state).max()
    body = fast.body_motion()
    assert np.all(np.isfinite(body["acceleration"]))


def test_road_swapped_on_a_live_model():
    from vehicle_sim.model import road_from_spec
    model = VehicleModel("sedan_macpherson", initial_speed=12.0, jit=False)
    fast = FastDerivative(model)
    model.road = road_from_spec("bump:start=-1.6,width=0.5,height=0.05")   # under the rear wheels
    samples = check.sample_states(model, 3, steps=6)
    problems = check.compare(model, fast, samples)
    assert not fast.road_flat and not problems, _report(problems)
