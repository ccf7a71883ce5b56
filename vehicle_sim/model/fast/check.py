"""Equivalence check: FastDerivative against VehicleModel._derivative (numpy).

``sample_states(model, road_kind)`` runs a short numpy simulation (steering, throttle,
brake; flat road or a bump under the front wheels) and returns (state, inputs, gear)
triples, plus perturbed and stressed copies (airborne wheel, sliding tires, locked
wheels, travel beyond the fit range). ``compare(model, fast, samples)`` evaluates both
paths on each and returns a list of human-readable mismatches ("<output>[i]: numpy
... fast ... (rel err ...)"); empty = equal to ``rtol`` per component, with an absolute
floor of ``rtol`` times the largest magnitude of that output (+ 1e-12).

``compare_reuse`` does the same for calls that reuse the state-only part (same state,
new inputs / gear). ``python -m vehicle_sim.model.fast.check [N]`` prints the result for every shipped
vehicle (N states each, default 12); with VEHICLE_SIM_JIT=0 it checks the same kernels
running as plain Python.
"""

from __future__ import annotations

import math
import sys
import numpy as np

RTOL = 1e-9


def shipped_vehicles():
    from ..config import list_vehicles
    return list(list_vehicles())


def _captures(model):
    """Every value the derivative leaves behind on the model (name -> array copy)."""
    m = model
    cap = {f"last[{k}]": v for k, v in m.last.items()}
    cap.update({"last_acc": m.last_acc, "last_wheel_center_world": m.last_wheel_center_world,
                "_D_t": m._D_t, "_D_r": m._D_r, "_spring_length": m._spring_length,
                "_tire_deflection": m._tire_deflection, "_last_rolling_radius": m._last_rolling_radius,
                "_A": m._A, "_T": m._T, "_R": m._R, "_rho": m._rho, "_J": m._J, "_F": m._F, "_N": m._N,
                "_Q": m._Q, "_Mg": m._Mg, "_Fg": m._Fg, "_Pg": m._Pg, "_sur_val": m._sur_val,
                "_sur_d1": m._sur_d1, "_sur_d2": m._sur_d2, "_spring_force": m._spring_force,
                "_damper_force": m._damper_force, "_drive": m._drive, "_brake_cap": m._brake_cap,
                "out_of_range": m.surrogates.out_of_range.astype(float),
                "engine_speed": np.array([m.powertrain.engine_speed]),
                "torque_ratio": np.array([m.powertrain.torque_ratio])})
    if m.n_constraints:
        cap.update({"_G": m._G[:, :m.L.nq], "_gamma": m._gamma})
    tr = m.tire.result
    for k in tr.__slots__:
        cap[f"tire.{k}"] = getattr(tr, k)
    c = m._contact_buffers()
    if c is not None:
        for k in c.__slots__:
            cap[f"contact.{k}"] = getattr(c, k)
    return {k: np.array(v, dtype=float, copy=True) for k, v in cap.items()}


def state_labels(model):
    L = model.L
    lab = []
    for i in range(L.n):
        for name in ("r", "p", "q", "v", "w", "qd", "tire"):
            sl = getattr(L, name)
            if sl.start <= i < sl.stop:
                lab.append(f"xdot.{name}[{i - sl.start}]")
    return lab


def _mismatches(name, ref, got, rtol, labels=None):
    ref = np.ravel(ref)
    got = np.ravel(got)
    if ref.shape != got.shape:
        return [f"{name}: shape {ref.shape} vs {got.shape}"]
    finite = np.isfinite(ref)
    scale = float(np.max(np.abs(ref[finite]))) if finite.any() else 0.0
    tol = rtol * np.abs(ref) + rtol * scale + 1e-12
    bad = ~((np.abs(got - ref) <= tol) | ((ref == got) & ~finite) | (np.isnan(ref) & np.isnan(got)))
    out = []
    for i in np.flatnonzero(bad)[:5]:
        rel = abs(got[i] - ref[i]) / max(abs(ref[i]), 1e-300)
        label = labels[i] if labels is not None else f"{name}[{i}]"
        out.append(f"{label}: numpy {ref[i]!r} fast {got[i]!r} (rel err {rel:.2e})")
    return out


def compare(model, fast, samples, rtol=RTOL):
    """Mismatches between model._derivative and fast on every (x, inputs, gear) sample."""
    labels = state_labels(model)
    problems = []
    ref = np.zeros(model.L.n)
    got = np.zeros(model.L.n)
    saved = model._inputs.copy(), model.powertrain.gear_index
    try:
        for j, (x, inputs, gear) in enumerate(samples):
            model._inputs[:] = inputs
            model.powertrain.gear_index = gear
            with np.errstate(all="ignore"):          # the class's numpy method, even if the
                type(model)._derivative(model, x, ref)  # instance's _derivative is the fast one
            cap_ref = _captures(model)
            got[:] = np.nan
            if hasattr(fast, "invalidate"):
                fast.invalidate()                     # the numpy call wrote the shared buffers
            fast(x, got)
            cap_got = _captures(model)
            problems += _sample_mismatches(f"sample {j}", inputs, gear, ref, got, cap_ref, cap_got,
                                           rtol, labels)
    finally:
        model._inputs[:] = saved[0]
        model.powertrain.gear_index = saved[1]
    return problems


def _sample_mismatches(name, inputs, gear, ref, got, cap_ref, cap_got, rtol, labels):
    """Mismatch lines of one sample: the state derivative and every captured buffer."""
    tag = f"{name} (inputs {tuple(round(float(v), 3) for v in inputs)}, gear {gear + 1}): "
    problems = [tag + p for p in _mismatches("xdot", ref, got, rtol, labels)]
    for k in cap_ref:
        problems += [tag + p for p in _mismatches(k, cap_ref[k], cap_got[k], rtol)]
    return problems


def compare_reuse(model, fast, samples, rtol=RTOL):
    """Like compare, but each fast evaluation is a *reuse* call: fast first runs at the
    same state with other inputs / gear (as an integrator's refresh does), then with
    the sample's; compared against numpy with the sample's inputs."""
    from . import kernels
    labels = state_labels(model)
    problems = []
    ref = np.zeros(model.L.n)
    got = np.zeros(model.L.n)
    saved = model._inputs.copy(), model.powertrain.gear_index
    ng = model.powertrain.gear_ratios.size
    try:
        for j, (x, inputs, gear) in enumerate(samples):
            fast.invalidate()
            model._inputs[:] = (-inputs[0], 1.0 - inputs[1], 1.0 - inputs[2])
            model.powertrain.gear_index = (gear + 1) % ng
            fast(x, got)
            model._inputs[:] = inputs
            model.powertrain.gear_index = gear
            if not kernels.same_state(x, fast.W, fast.I):
                problems.append(f"sample {j}: the second call at the same state is not a reuse")
            got[:] = np.nan
            fast(x, got)
            cap_got = _captures(model)
            with np.errstate(all="ignore"):
                type(model)._derivative(model, x, ref)
            cap_ref = _captures(model)
            problems += _sample_mismatches(f"reuse sample {j}", inputs, gear, ref, got, cap_ref, cap_got,
                                           rtol, labels)
    finally:
        model._inputs[:] = saved[0]
        model.powertrain.gear_index = saved[1]
        fast.invalidate()
    return problems


def sample_states(model, n=12, seed=0, steps=120):
    """(x, inputs, gear) samples from a short numpy run of ``model`` plus stressed copies."""
    rng = np.random.default_rng(seed)
    L = model.L
    model.reset()
    samples = []
    every = max(1, steps // max(1, n // 2))
    for i in range(steps):
        t = model.time
        model.set_inputs(2.0 * math.sin(2.0 * math.pi * 1.5 * t), 0.6 if t < 0.12 else 0.0,
                         0.0 if t < 0.12 else 0.7)
        model.step()
        if i % every == every - 1:
            samples.append((model.state, model._inputs.copy(), model.powertrain.gear_index))
    base = [s[0] for s in samples] or [model.state]
    ng = model.powertrain.gear_ratios.size
    lo, hi = model.surrogates.lo, model.surrogates.hi
    while len(samples) < n:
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
    return samples[:n]


def check_vehicle(name, n=12, road=None):
    """Mismatch list for one vehicle on ``road`` (None = flat)."""
    from ..vehicle import VehicleModel
    from . import FastDerivative
    model = VehicleModel(name, initial_speed=12.0, road=road, jit=False)
    samples = sample_states(model, n)
    fast = FastDerivative(model)
    return compare(model, fast, samples) + compare_reuse(model, fast, samples[::2])


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    n = int(argv[0]) if argv else 12
    from . import JIT_ENABLED
    bad = 0
    for name in shipped_vehicles():
        for road in (None, "bump:start=0.6,width=0.5,height=0.05"):
            problems = check_vehicle(name, n, road)
            bad += len(problems)
            print(f"{name:<24} {road or 'flat':<38} jit={JIT_ENABLED} "
                  f"{'OK' if not problems else f'{len(problems)} MISMATCHES'}")
            for p in problems[:10]:
                print("   ", p)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
