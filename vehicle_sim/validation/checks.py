"""Checks that can fail, each aimed at a class of physics error (issue 12).

Every check returns a dict ``{'name', 'pass', 'value', 'limit', 'unit', 'source', 'message',
...}``; ``message`` says what was measured against what and, on failure, which physics error
the symptom points to (the defects of issue 12, put back on purpose by
``VehicleModel(..., reinstate_defects=...)`` in test/test_validation_mutations.py).
``plant_options`` are passed to the plant (``tire_model``, ``reinstate_defects``).

* free rolling over the section-4 bump vs the absolute-coordinate reference: the rear
  (undriven) tires' Fx -- slip from the wheel's absolute spin and the contact-point velocity;
* drive-torque reaction: pitch and travel under full throttle vs the reference, which applies
  the drive-shaft reaction itself per ``powertrain.differential``;
* step independence: the right-hand side at the same state and inputs is identical for
  plants built with different steps, at a state where the brakes hold locked, sliding wheels;
* beyond the surrogate's fit range: the work-energy balance holds (or the run stops with a
  ModelDiverged naming the kinematic range);
* work-energy balances: free rolling over the bump, free bounce decay, a steady circle.
SI units.
"""

from __future__ import annotations

import copy

import numpy as np

from ..model import ModelDiverged, VehicleModel
from ..model.scenarios import KMH, Scenario, cruise_driver
from .absolute import Driver
from .energy import TERMS, WorkEnergyMeter
from .references import static_loads_lever

#: tolerances of these checks (docs/VALIDATION.md gives the reasons)
CHECK_TOL = {
    # plant vs absolute-coordinate DAE: displacement-type signals, % of their peak excursion
    'absolute_peak_pct': 2.0,
    # free-rolling tire Fx vs the reference, as a fraction of the static wheel load: the
    # reference resolves the same force law from its own kinematics; 5 % of F_z is ~10x the
    # rolling resistance and far below the kN of a wrong slip velocity
    'free_rolling_fx_of_load': 0.05,
    # right-hand side at one state, plants with 1 ms and 4 ms steps: exact up to round-off
    'rhs_step_independence_rel': 1e-9,
    # work-energy residual, fraction of the energy flow (sum of |work increments|): the
    # trapezoid rule and the integrator's own energy error (AB2 at 2 ms: ~3e-4 measured)
    'energy_residual_rel': 0.01,
}


def _result(name, passed, value, limit, unit, source, message, **extra):
    return dict(extra, name=name, **{'pass': bool(passed)}, value=float(value), limit=float(limit),
                unit=unit, source=source, message=message)


# ---------------------------------------------------------------------- defect 1
def free_rolling_bump(cfg, plant_method=('ab2', 0.001), rtol=1e-6, log=print, **plant_options) -> dict:
    """Section-4 bump (0.5 m x 0.05 m, 40 km/h, PI cruise) under the undriven axle only: for a
    front-drive car the bump lies between the axles at t = 0, so the rear wheels cross it in
    0.25 s while the front ones stay on flat road. CG heave and pitch within 2 % of peak and
    the free-rolling tires' Fx within 5 % of their static wheel load of the absolute-coordinate
    reference."""
    from .report import compare_absolute
    driven = cfg['powertrain']['drive']
    free = ('fl', 'fr') if driven == 'rwd' else ('rl', 'rr')
    # bump start 0.4 m ahead of the undriven wheels' centres (odom origin: the sprung CG)
    axle = 'rear' if free[0][0] == 'r' else 'front'
    start = (float(cfg['axles'][axle]['suspension']['hardpoints']['wheel_center'][0])
             - float(cfg['chassis']['cg'][0]) + 0.4)
    sc = Scenario('bump', 'section-4 bump under the undriven axle', {'type': 'bump', 'start': start, 'width': 0.5,
                                                                     'height': 0.05},
                  40.0 * KMH, 0.25, cruise_driver(40.0 * KMH))
    fx_signals = tuple(f'fx_{c}' for c in free)
    c = compare_absolute(cfg, sc, 0.0, plant_method, ('z', 'pitch') + fx_signals, rtol=rtol, atol=1e-8,
                         log=log, **plant_options)
    if c.get('diverged'):
        return _result('free_rolling_bump', False, float('nan'), 0.0, '', 'absolute-coordinate DAE',
                       f'free rolling over the section-4 bump: the plant diverged ({c["diverged"]})')
    load = static_loads_lever(cfg)[2 if free[0][0] == 'r' else 0]
    fx_lim = CHECK_TOL['free_rolling_fx_of_load'] * load
    fx_err = max((c['signals'][s]['max_difference'] for s in fx_signals), default=0.0)
    kin_err = max(c['signals'][s]['difference_pct_of_peak'] for s in ('z', 'pitch'))
    ok_fx = fx_err <= fx_lim
    ok_kin = kin_err <= CHECK_TOL['absolute_peak_pct']
    msg = (f'free rolling over the section-4 bump: undriven tires\' Fx differ from the absolute-coordinate '
           f'reference by {fx_err:.0f} N (limit {fx_lim:.0f} N = 5 % of the static load), heave/pitch by '
           f'{kin_err:.2f} % of peak (limit 2 %)')
    if not ok_fx:
        msg += (' -- FAIL: spurious Fx on free-rolling wheels: the longitudinal slip does not use the wheel\'s '
                'absolute spin (carrier rotation + relative spin) and the contact-point velocity '
                '(issue 12 defect 1, relative spin)')
    elif not ok_kin:
        msg += ' -- FAIL: heave/pitch differ: suspension kinematics or the initial state (issue 12 defect 5)'
    log('  ' + msg)
    return _result('free_rolling_bump', ok_fx and ok_kin, fx_err, fx_lim, 'N', 'absolute-coordinate DAE', msg,
                   kinematics_pct_of_peak=kin_err, comparison=c)


# ---------------------------------------------------------------------- defect 6
def drive_reaction(cfg, duration=0.6, speed=36.0 * KMH, plant_method=('ab2', 0.001), rtol=1e-6, log=print,
                   **plant_options) -> dict:
    """Full throttle from 36 km/h for 0.6 s (anti-squat / anti-lift): chassis pitch and the
    driven axle's travel within 2 % of their peak excursion of the reference, which applies
    the drive-shaft reaction itself (inboard: on the chassis; outboard: on the carrier)."""
    from .report import compare_absolute

    def full_throttle(model):
        return lambda t, out, h: (0.0, 1.0, 0.0)
    sc = Scenario('full-throttle', 'full throttle from 36 km/h', 'flat', speed, duration, full_throttle)
    axle = ('rl', 'rr') if cfg['powertrain']['drive'] == 'rwd' else ('fl', 'fr')
    signals = ('pitch',) + tuple(f'travel_{c}' for c in axle)
    c = compare_absolute(cfg, sc, 0.0, plant_method, signals, rtol=rtol, atol=1e-8, log=log,
                         driver=Driver(target_speed=speed, constant_throttle=1.0), **plant_options)
    if c.get('diverged'):
        return _result('drive_reaction', False, float('nan'), 0.0, '%', 'absolute-coordinate DAE',
                       f'full throttle: the plant diverged ({c["diverged"]})')
    err = max(v['difference_pct_of_peak'] for v in c['signals'].values())
    lim = CHECK_TOL['absolute_peak_pct']
    diff = cfg['powertrain']['differential']
    msg = (f'full throttle from {speed / KMH:.0f} km/h ({diff} differential): pitch and driven-axle travel '
           f'differ from the absolute-coordinate reference by {err:.2f} % of peak (limit {lim:g} %)')
    if err > lim:
        msg += (' -- FAIL: anti-squat/lift under drive differs: the drive-shaft reaction acts on the wrong body '
                f'for differential={diff} (issue 12 defect 6)')
    log('  ' + msg)
    return _result('drive_reaction', err <= lim, err, lim, '% of peak', 'absolute-coordinate DAE', msg,
                   comparison=c)


# ---------------------------------------------------------------------- defect 3
def step_independence(cfg, steps=(0.001, 0.004), log=print, **plant_options) -> dict:
    """The right-hand side f(x, u) must not depend on the integrator step: drive a plant
    (first step size) into full braking from 20 m/s until the wheels lock and slide, then
    evaluate f at that state and input with plants built for each step size."""
    models = [VehicleModel(cfg, integrator='rk4', step=h, initial_speed=20.0, **plant_options) for h in steps]
    m0 = models[0]
    m0.set_inputs(0.0, 0.0, 1.0)
    locked = sliding = False
    radius = float(cfg['axles']['front']['tire']['unloaded_radius'])
    for _ in range(int(round(0.4 / m0.step_size))):
        m0.step()
        # locked: every wheel below 5 % of the free-rolling spin; sliding: still moving
        locked = bool(np.all(np.abs(m0.outputs.wheel_spin_rate) < 0.05 * m0.outputs.speed[()] / radius))
        sliding = bool(m0.outputs.speed[()] > 5.0)
        if locked and sliding:
            break
    x = m0.state
    f = []
    for m in models:
        m.set_inputs(0.0, 0.0, 1.0)
        m.powertrain.gear_index = m0.powertrain.gear_index
        out = np.zeros_like(x)
        m._derivative(np.ascontiguousarray(x), out)
        f.append(out)
    scale = np.maximum(np.abs(f[0]), 1e-6 * max(1.0, float(np.max(np.abs(f[0])))))
    worst = max(float(np.max(np.abs(fi - f[0]) / scale)) for fi in f[1:])
    lim = CHECK_TOL['rhs_step_independence_rel']
    msg = (f'right-hand side at one state with locked, sliding wheels under full brake (locked {locked}, '
           f'sliding {sliding}): plants built for steps {", ".join(f"{h * 1e3:g} ms" for h in steps)} differ by '
           f'{worst:.2e} (relative, limit {lim:g})')
    if worst > lim:
        msg += (' -- FAIL: the equations depend on the step size, so results at different steps cannot converge '
                'to one solution (issue 12 defect 3: sliding-limit rate 1/(3h), brake stick time 4h)')
    log('  ' + msg)
    return _result('step_independence', worst <= lim and locked and sliding, worst, lim, '-', 'invariance',
                   msg, locked=locked, sliding=sliding)


# ---------------------------------------------------------------------- energy
def energy_balance(cfg, sc: Scenario, name, integrator='ab2', step=0.002, log=print, **plant_options) -> dict:
    """Run ``sc`` with a WorkEnergyMeter: the change of kinetic + gravitational energy equals
    the work of the force elements within 1 % of the energy flow. A ModelDiverged counts
    as a failure unless its reason names the kinematic range (then the balance up to it
    is what is checked, and reported)."""
    model = VehicleModel(cfg, integrator=integrator, step=step, road=sc.road, initial_speed=sc.initial_speed,
                         **plant_options)
    meter = WorkEnergyMeter(model)
    drive = sc.make_driver(model)
    meter.sample()
    diverged = None
    travel = []
    try:
        for _ in range(int(round(sc.duration / step))):
            model.set_inputs(*drive(model.time, model.outputs, step))
            model.step()
            meter.sample()
            travel.append(model.outputs.suspension_travel.copy())
    except ModelDiverged as exc:
        diverged = str(exc)
    r = meter.result()
    lim = CHECK_TOL['energy_residual_rel']
    clear_stop = diverged is not None and 'range' in diverged
    ok = r['residual_rel'] <= lim and (diverged is None or clear_stop)
    work = ', '.join(f'{k} {r["work"][k]:.0f}' for k in TERMS if abs(r['work'][k]) >= 0.5)
    msg = (f'{name}: d(T + V_g) = {r["energy_change"]:.1f} J, work {work} J; residual {r["residual"]:.1f} J = '
           f'{100 * r["residual_rel"]:.3f} % of the energy flow {r["energy_flow"]:.0f} J (limit {100 * lim:g} %)'
           + (f'; stopped: {diverged}' if diverged else ''))
    log('  ' + msg)
    return _result(f'energy_{name}', ok, r['residual_rel'], lim, 'of energy flow', 'work-energy theorem', msg,
                   balance=r, diverged=diverged, max_travel=np.max(np.abs(travel), axis=0).tolist() if travel else None)


def narrowed_fit_range(cfg, half_range=0.06) -> dict:
    """Copy of the vehicle whose surrogate fit covers only +-half_range of travel (m) on both
    axles: a bump then drives the suspension beyond the fit range."""
    c = copy.deepcopy(cfg)
    for axle in ('front', 'rear'):
        c['axles'][axle]['suspension']['travel_range'] = [-half_range, half_range]
    return c


def beyond_fit_range(cfg, log=print, **plant_options) -> dict:
    """Paper's large bump (1 m x 0.15 m, 36 km/h) on a car whose surrogate fit covers only
    +-6 cm: beyond the fit the plant must extrapolate consistently (the work-energy balance
    holds) or stop with a ModelDiverged naming the kinematic range; never a wheel frozen at
    the boundary while its coordinate keeps moving."""
    sc = Scenario('bump-large', 'large bump beyond the fit range', {'type': 'bump', 'start': 1.5, 'width': 1.0,
                                                                   'height': 0.15},
                  36.0 * KMH, 0.5, cruise_driver(36.0 * KMH))
    c = energy_balance(narrowed_fit_range(cfg), sc, 'beyond_fit_range', 'rk4', 0.001, log=log, **plant_options)
    if not c['pass']:
        c['message'] += (' -- FAIL: beyond the surrogate\'s fit range the equations of motion no longer derive from '
                         'the forces: a carrier frozen at the boundary with live derivatives (issue 12 defect 2)')
    return c


def energy_checks(cfg, quick=True, log=print, **plant_options) -> list:
    """Work-energy balances where no reference solution exists (issue 12): coasting over the
    section-4 bump, a free bounce decay (1 cm bump crept over at 1 m/s, coasting), a steady
    circle (80 km/h, PI cruise, steering held: the drive work feeds the tire slip losses)."""
    coast = (lambda model: (lambda t, out, h: (0.0, 0.0, 0.0)))
    bump = Scenario('bump', 'coasting over the section-4 bump', {'type': 'bump', 'start': 3.0, 'width': 0.5,
                                                                'height': 0.05}, 40.0 * KMH, 1.2, coast)
    decay = Scenario('decay', 'free decay after a 1 cm bump at 1 m/s', {'type': 'bump', 'start': 1.2,
                                                                        'width': 0.3, 'height': 0.01},
                     1.0, 4.0 if quick else 6.0, coast)

    def hold(model, angle=0.5):
        from ..model.scenarios import SpeedController
        pi = SpeedController(80.0 * KMH)
        return lambda t, out, h: (min(angle, 3.5 * t), *pi(float(out.velocity[0]), h))
    circle = Scenario('circle', 'steady circle, 80 km/h', 'flat', 80.0 * KMH, 3.0 if quick else 6.0, hold)
    return [energy_balance(cfg, bump, 'free_rolling_bump', log=log, **plant_options),
            energy_balance(cfg, decay, 'free_decay', log=log, **plant_options),
            energy_balance(cfg, circle, 'steady_circle', log=log, **plant_options)]
