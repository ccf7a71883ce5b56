"""Reproduction of SAE 953763 section 5 (Tables 1-2, Figs 7-10) and the section-4 check
(Figs 5-6: super-element vs an independent formulation), plus integrator convergence.

Every run uses the plant as shipped (``VehicleModel`` through ``scenarios.run_scenario``);
errors are measured against a fine fixed-step reference of the same plant (RK4 at a
quarter of a millisecond by default) on the samples both share. SI units.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..model import VehicleModel
from ..model.scenarios import KMH, Scenario, make_scenario, run_scenario

METHODS = ('euler', 'ab2', 'ab3', 'rk4', 'am-pece')
PAPER_STEPS = (0.001, 0.002, 0.003, 0.004, 0.006)
#: signals compared per scenario (paper Figs 7-8 / 9-10)
SIGNALS = {'bump': ('pitch', 'az'), 'bump-large': ('pitch', 'az'), 'step-steer': ('yaw_rate', 'ay')}
#: the paper's tables: wall time (s) on an HP9000/750, 'X' = no solution
PAPER_TABLE = {
    'bump-large': {'euler': [3.77, 1.95, 1.21, 1.08, 0.71], 'ab2': [3.72, 1.99, 1.21, 1.02, 0.71],
                   'ab3': [3.94, 2.05, 1.25, 1.12, 0.69], 'am-pece': [6.62, None, None, 3.41, None]},
    'step-steer': {'euler': [7.35, 3.72, 'X', 'X', 'X'], 'ab2': [7.32, 3.65, 2.47, 1.93, 'X'],
                   'ab3': [7.38, 3.73, 2.58, 'X', 'X'], 'am-pece': [None, None, None, 4.25, None]},
}


def scenario(name: str, steer_angle: float | None = None, duration: float | None = None) -> Scenario:
    sc = make_scenario(name, steering_wheel_angle=steer_angle)
    if duration is not None:
        sc.duration = float(duration)
    return sc


def run(sc: Scenario, vehicle, integrator: str, step: float, record_gear=False, on_step=None,
        **plant_options):
    """run_scenario + the gear schedule (for replay in the absolute reference).
    ``plant_options``: further VehicleModel arguments (tire_model, reinstate_defects)."""
    gears = []

    def hook(m, c):
        if record_gear:
            gears.append((m.time, m.powertrain.gear_index))
        if on_step is not None:
            on_step(m, c)
    model = None
    if plant_options:
        model = VehicleModel(vehicle, integrator=integrator, step=step, road=sc.road,
                             initial_speed=sc.initial_speed, **plant_options)
    res = run_scenario(sc, vehicle, integrator, step, model=model,
                       on_step=hook if (record_gear or on_step) else None)
    if record_gear:
        sched = [(0.0, gears[0][1] if gears else 0)]
        for t, g in gears:
            if g != sched[-1][1]:
                sched.append((t - step, g))
        res.gear_schedule = sched
    return res


def error_against(res, ref, signals) -> dict:
    """Max and RMS error of each signal on the run's samples, in % of the reference's peak
    excursion (from its initial value); None for a diverged run."""
    if res.diverged:
        return {s: None for s in signals}
    out = {}
    for s in signals:
        y_ref = np.interp(res.time, ref.time, ref.signals[s])
        y = res.signals[s]
        peak = float(np.max(np.abs(ref.signals[s] - ref.signals[s][0])))
        e = y - y_ref
        out[s] = {'max_pct': 100.0 * float(np.max(np.abs(e))) / max(peak, 1e-12),
                  'rms_pct': 100.0 * float(np.sqrt(np.mean(e * e))) / max(peak, 1e-12)}
    return out


def integrator_table(sc: Scenario, vehicle='sedan_macpherson', methods=METHODS, steps=PAPER_STEPS,
                     reference=('rk4', 0.00025), keep_runs=(0.002, 0.003), log=print, **plant_options) -> dict:
    """Table 1/2 of the paper for one scenario: wall time, real-time factor, X for a
    diverged run, error vs the fine reference. Keeps the runs at ``keep_runs`` step sizes
    (and the reference) for the figures. ``plant_options``: e.g. tire_model='steady'."""
    signals = SIGNALS.get(sc.name, ('yaw_rate', 'ay'))
    t0 = time.perf_counter()
    ref = run(sc, vehicle, *reference, **plant_options)
    log(f'  reference {reference[0]} @ {reference[1] * 1e3:g} ms: {time.perf_counter() - t0:.1f} s'
        + (f' DIVERGED: {ref.diverged}' if ref.diverged else ''))
    rows, runs = [], {}
    for m in methods:
        for h in steps:
            res = run(sc, vehicle, m, h, **plant_options)
            row = {'method': m, 'step': h, 'wall_time': res.wall_time,
                   'simulated_time': float(res.time[-1]) if len(res.time) else 0.0,
                   'real_time_factor': (float(res.time[-1]) / res.wall_time) if res.wall_time > 0 else None,
                   'diverged': res.diverged, 'error': None if ref.diverged else error_against(res, ref, signals)}
            rows.append(row)
            if any(abs(h - k) < 1e-12 for k in keep_runs):
                runs[(m, h)] = res
            err = row['error'] and row['error'][signals[0]]
            log(f'  {m:8s} {h * 1e3:g} ms: wall {res.wall_time:6.2f} s'
                + (f' X ({res.diverged})' if res.diverged else
                   (f'  err {signals[0]} {err["max_pct"]:.3g} %' if err else '')))
    return {'scenario': sc.name, 'duration': sc.duration, 'signals': signals, 'plant_options': plant_options,
            'reference': {'method': reference[0], 'step': reference[1], 'diverged': ref.diverged,
                          'wall_time': ref.wall_time, 'metrics': ref.metrics},
            'rows': rows, '_runs': runs, '_ref': ref}


def find_steer_angle(vehicle='sedan_macpherson', target=4.0, guess_gain=None, tol=0.02, max_runs=5,
                     integrator='ab2', step=0.002, duration=3.5, log=print, **plant_options) -> dict:
    """Steering-wheel angle for ``target`` m/s^2 steady lateral acceleration at 80 km/h
    (secant on short ramp-and-hold runs; first guess from a linear gain, m/s^2 per rad)."""
    def lateral(angle):
        res = run(scenario('step-steer', angle, duration), vehicle, integrator, step, **plant_options)
        if res.diverged:
            raise RuntimeError(f'step steer at {angle:.3f} rad diverged: {res.diverged}')
        return res.metrics['steady_lateral_acceleration']
    a0 = target / guess_gain if guess_gain else 16.0 * 2.7 * target / (80 * KMH) ** 2
    y0 = lateral(a0)
    hist = [(a0, y0)]
    a1 = a0 * target / y0
    for _ in range(max_runs - 1 if max_runs > 1 else 0):
        y1 = lateral(a1)
        hist.append((a1, y1))
        if abs(y1 - target) <= tol * target:
            break
        a0, y0, a1 = a1, y1, a1 + (target - y1) * (a1 - a0) / (y1 - y0)
    a, y = min(hist, key=lambda p: abs(p[1] - target))
    log(f'  step-steer angle {a:.4f} rad ({math.degrees(a):.1f} deg) -> {y:.3f} m/s^2 after {len(hist)} runs')
    return {'angle': float(a), 'lateral_acceleration': float(y), 'iterations': hist}


# ---------------------------------------------------------------------- convergence
def constant_input_scenario(angle: float, throttle: float, duration: float) -> Scenario:
    """80 km/h, steering wheel stepped to ``angle`` at t = 0, constant throttle: inputs never
    change during the run, so the error is the integrator's alone (no zero-order-hold
    input error of order h)."""
    def make(model):
        return lambda t, out, h: (angle, throttle, 0.0)
    return Scenario('step-steer-const', 'steering step at t = 0, constant throttle', 'flat',
                    80 * KMH, duration, make)


def convergence(vehicle='sedan_macpherson', methods=('euler', 'ab2', 'ab3', 'rk4'),
                steps=(0.004, 0.002, 0.001), reference=('rk4', 0.00025), angle=0.3, throttle=0.1,
                duration=1.0, signals=('yaw_rate', 'ay'), log=print) -> dict:
    """Observed order of each method on a constant-input step steer. Errors vs a fine
    reference on the common samples (multiples of max(steps)), relative to each signal's
    peak: max norm and RMS norm (the larger over ``signals``). ``order`` = slope of a
    least-squares line through log(RMS error) vs log(h); ``orders_max`` = pairwise slopes of
    the max error. (A kink of the right-hand side -- a damper switching from bump to
    rebound, a friction limit -- costs high-order methods an O(h^2) local error at that
    step, which shows most in the max norm of RK4.)"""
    sc = constant_input_scenario(angle, throttle, duration)
    ref = run(sc, vehicle, *reference)
    H = max(steps)
    out = {}
    for m in methods:
        errs, rms = [], []
        for h in steps:
            res = run(sc, vehicle, m, h)
            if res.diverged:
                errs.append(None)
                rms.append(None)
                continue
            stride = int(round(H / h))
            t = res.time[::stride]
            e = r = 0.0
            for s in signals:
                y_ref = np.interp(t, ref.time, ref.signals[s])
                scale = float(np.max(np.abs(ref.signals[s])))
                d = (res.signals[s][::stride] - y_ref) / scale
                e = max(e, float(np.max(np.abs(d))))
                r = max(r, float(np.sqrt(np.mean(d * d))))
            errs.append(e)
            rms.append(r)
        pairs = []
        for (h1, e1), (h2, e2) in zip(zip(steps[:-1], errs[:-1]), zip(steps[1:], errs[1:])):
            pairs.append(math.log(e1 / e2) / math.log(h1 / h2) if e1 and e2 else None)
        ok = [(h, r) for h, r in zip(steps, rms) if r]
        order = float(np.polyfit(np.log([h for h, _ in ok]), np.log([r for _, r in ok]), 1)[0]) if len(ok) >= 2 else None
        out[m] = {'steps': list(steps), 'errors': errs, 'rms_errors': rms, 'orders_max': pairs, 'order': order}
        log(f'  {m:8s} max rel. errors {["%.2e" % e if e else "X" for e in errs]} RMS '
            f'{["%.2e" % e if e else "X" for e in rms]} order (RMS fit) {order if order is None else round(order, 2)}')
    return out


# ---------------------------------------------------------------------- linear stability
def in_stability_region(z, method: str) -> bool:
    """Whether every z = h lambda lies in the linear stability region of ``method`` (roots of
    the multistep characteristic polynomial within the unit circle; RK4 / Euler amplification
    factor at most 1). Euler: |1 + z| <= 1; AB2: zeta^2 - (1 + 3z/2) zeta + z/2; AB3:
    zeta^3 - (1 + 23z/12) zeta^2 + (4z/3) zeta - 5z/12; RK4: |1 + z + z^2/2 + z^3/6 + z^4/24| <= 1."""
    tol = 1e-9
    for zi in np.atleast_1d(np.asarray(z, complex)):
        if method == 'euler':
            ok = abs(1 + zi) <= 1 + tol
        elif method == 'rk4':
            ok = abs(1 + zi + zi ** 2 / 2 + zi ** 3 / 6 + zi ** 4 / 24) <= 1 + tol
        elif method == 'ab2':
            ok = np.all(np.abs(np.roots([1.0, -(1 + 1.5 * zi), 0.5 * zi])) <= 1 + tol)
        elif method == 'ab3':
            ok = np.all(np.abs(np.roots([1.0, -(1 + 23 * zi / 12), 4 * zi / 3, -5 * zi / 12])) <= 1 + tol)
        else:
            raise ValueError(f'no stability region for {method!r}')
        if not ok:
            return False
    return True


def jacobian_eigenvalues(model, eps=1e-6) -> np.ndarray:
    """Eigenvalues (1/s) of the plant's right-hand side, linearised by central differences at
    the model's current state and inputs."""
    x0 = model.state
    n = len(x0)
    J = np.zeros((n, n))
    fp, fm = np.zeros(n), np.zeros(n)
    for j in range(n):
        dx = eps * max(1.0, abs(x0[j]))
        xp, xm = x0.copy(), x0.copy()
        xp[j] += dx
        xm[j] -= dx
        model._derivative(xp, fp)
        model._derivative(xm, fm)
        J[:, j] = (fp - fm) / (2 * dx)
    return np.linalg.eigvals(J)


def linear_stability(vehicle, angle, methods=('euler', 'ab2', 'ab3', 'rk4'), steps=PAPER_STEPS,
                     **plant_options) -> dict:
    """Linearised stability of each fixed-step method on the step steer (Table 2): eigenvalues
    of the plant at 80 km/h straight running (just before the steer) and in the steady turn
    (end of the run); a method and step are predicted stable when h lambda of every mode lies
    in its region at both states. Explains the X cells (a transient can still diverge
    a run the linearisation calls stable, near a region's edge)."""
    sc = scenario('step-steer', angle)
    model = VehicleModel(vehicle, integrator='rk4', step=0.001, road=sc.road, initial_speed=sc.initial_speed,
                         **plant_options)
    drive = sc.make_driver(model)
    eig = {}
    for t_eval, label in ((0.9, 'straight'), (sc.duration, 'turn')):
        while model.time < t_eval - 1e-9:
            model.set_inputs(*drive(model.time, model.outputs, model.step_size))
            model.step()
        eig[label] = jacobian_eigenvalues(model)
    lam = np.concatenate(list(eig.values()))
    # the damped modes only: neutral ones (position, heading, spin angles, speed without the
    # driver) are not an integrator's instability
    lam = lam[lam.real < -0.01]
    pred = {f'{m}@{h * 1e3:g}ms': in_stability_region(h * lam, m) for m in methods for h in steps}
    fastest = sorted(lam, key=lambda v: -abs(v))[:4]
    return {'fastest_eigenvalues': [[float(v.real), float(v.imag)] for v in fastest], 'prediction': pred,
            'plant_options': plant_options}
