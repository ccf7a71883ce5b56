"""``vehicle-sim validate``: run every check, write report.md, results.json and figures.

Sections (docs/VALIDATION.md):
1. static loads: lever rule vs absolute-coordinate DAE vs the plant,
2. absolute-coordinate reference vs the plant on the section-4 bump and a step steer
   (paper Figs 5-6),
3. paper Tables 1-2 (bump-large, step-steer) for euler/ab2/ab3/rk4/am-pece at 1-6 ms,
   figures in the spirit of Figs 7-10, integrator convergence orders,
4. independent references: bicycle model (steady gain, ISO 7401 metrics, ISO 4138
   understeer gradient), quarter car vs free bounce decay.
``quick=True`` runs a reduced set (short runs, fewer step sizes) for CI (< 2 min).
"""

from __future__ import annotations

import copy
import json
import math
import time
from pathlib import Path

import numpy as np

from ..model import VehicleModel, load_vehicle_config
from ..model.vehicle import GRAVITY
from ..model.road import CircularBumpRoad
from ..model.scenarios import KMH, Scenario, cruise_driver, iso7401_metrics, run_scenario
from . import checks, paper
from . import references as refs
from .absolute import AbsoluteVehicle, Driver

#: further vehicles checked against the absolute-coordinate reference in the full report
OTHER_VEHICLES = ('sedan_trailing_arm', 'sedan_double_wishbone', 'bmw320i_commonroad')
#: pass/fail tolerances (also used by test/test_validation*.py)
TOL = {'static_loads_rel': 0.005, 'absolute_vs_plant_peak': 0.02, 'bicycle_gain_rel': 0.10,
       'ride_frequency_rel': 0.05, 'ride_damping_rel': 0.15,
       # ISO 7401 overshoot (peak - steady)/steady, absolute: the bicycle lacks the tire lag and
       # the column; ISO 4138 gradient: the bicycle's roll-steer/camber terms are first order
       'iso7401_overshoot_abs': 0.05, 'understeer_gradient_rel': 0.10,
       # ISO 7401 times vs the absolute DAE (all dynamics, samples 2 ms apart): 2 samples + its
       # 0.02 % yaw-rate agreement; vs the bicycle: it lacks the column (damper against a held
       # steering wheel, c/k = 13 ms for the sedan) and the roll mode the roll steer follows
       'iso7401_vs_absolute_s': 0.004, 'iso7401_overshoot_vs_absolute_abs': 0.005,
       'iso7401_vs_bicycle_s': 0.050,
       # a 3 % overshoot peak is flat: 0.1 % of the yaw rate moves its time by ~0.1 s
       'iso7401_peak_time_s': 0.300}


#: the two tires of the Tables: the default transient tire and the paper's steady-slip Gim
TIRE_MODELS = ('transient', 'steady')
TABLE_SUFFIX = {'transient': '', 'steady': '_steady'}


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items() if not str(k).startswith('_')}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, (np.floating, float)):
        return None if not math.isfinite(float(o)) else float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    return o


# ---------------------------------------------------------------------- 1. static loads
def check_static(cfg, ref: AbsoluteVehicle) -> dict:
    plant = VehicleModel(cfg, integrator='rk4', step=0.002, initial_speed=0.0)
    se = plant.outputs.tire_normal_load.copy()
    ab = ref.static_loads.copy()
    lever = refs.static_loads_lever(cfg)
    return {'lever_rule': lever, 'absolute': ab, 'plant': se,
            'plant_vs_lever_max_rel': float(np.max(np.abs(se - lever) / lever)),
            'plant_vs_absolute_max_rel': float(np.max(np.abs(se - ab) / ab)),
            'absolute_residual': ref.static_residual, 'total_weight': float(ab.sum()),
            'pass': bool(np.max(np.abs(se - lever) / lever) < TOL['static_loads_rel'])}


# ---------------------------------------------------------------------- 2. absolute vs plant
_REFERENCE_RUNS: dict = {}
#: per-corner signals: '<quantity>_<corner>' (fx_rl = rear-left tire Fx), plant output name
CORNERS = ('fl', 'fr', 'rl', 'rr')
CORNER_SIGNALS = {'fx': 'tire_fx', 'fz': 'tire_normal_load', 'travel': 'suspension_travel'}


def _corner_recorder():
    """on_step hook storing the per-corner outputs (after each step, as run_scenario samples;
    the t = 0 row repeats the first step's: comparisons start at the first step)."""
    rows = {q: [] for q in CORNER_SIGNALS}

    def hook(model, _cmd):
        for q, name in CORNER_SIGNALS.items():
            value = getattr(model.outputs, name).copy()
            if not rows[q]:
                rows[q].append(value)
            rows[q].append(value)
    return rows, hook


def compare_absolute(cfg, sc: Scenario, steer_angle=0.0, plant_method=('rk4', 0.001),
                     signals=('z', 'pitch', 'az'), sample=0.01, log=print, driver: Driver | None = None,
                     rtol=1e-8, atol=1e-10, **plant_options) -> dict:
    """Run the plant and the absolute-coordinate DAE on the same manoeuvre (same driver law,
    the plant's gear schedule replayed) and compare on a common grid. ``driver``: the
    reference's driver (default: PI cruise at the initial speed + the step-steer ramp);
    ``plant_options``: VehicleModel arguments, the reference gets the same tire_model."""
    t0 = time.perf_counter()
    rows, hook = _corner_recorder()
    res = paper.run(sc, cfg, *plant_method, record_gear=True, on_step=hook, **plant_options)
    if res.diverged:
        return {'scenario': sc.name, 'diverged': res.diverged, 'pass': False}
    for q in rows:
        res.signals.update({f'{q}_{c}': np.array(rows[q])[:, k] for k, c in enumerate(CORNERS)})
    t_plant = time.perf_counter() - t0
    ref = AbsoluteVehicle(cfg, road=copy.deepcopy(sc.road) if not isinstance(sc.road, (str, dict))
                          else sc.road, tire_model=plant_options.get('tire_model'))
    ref.gear_schedule = res.gear_schedule
    drv = driver or Driver(target_speed=sc.initial_speed, steer_angle=steer_angle or 0.0)
    stride = max(1, int(round(sample / plant_method[1])))
    te = res.time[::stride]
    t0 = time.perf_counter()
    # the reference does not depend on the plant: runs of the same manoeuvre (a mutated plant
    # and its control, both tires' tables) share it
    key = (json.dumps(_jsonable(cfg), sort_keys=True), repr(sc.road), sc.duration, sc.initial_speed, repr(drv),
           repr(ref.gear_schedule), plant_options.get('tire_model'), rtol, atol, te.tobytes())
    if key not in _REFERENCE_RUNS:
        _REFERENCE_RUNS[key] = (ref.simulate(sc.duration, drv, sc.initial_speed, te, rtol=rtol, atol=atol),
                                ref.n_evaluations)
    out, ref.n_evaluations = _REFERENCE_RUNS[key]
    out = dict(out)
    for q in CORNER_SIGNALS:
        if q in out:
            out.update({f'{q}_{c}': np.asarray(out[q])[:, k] for k, c in enumerate(CORNERS)})
    t_ref = time.perf_counter() - t0
    cmp_ = {}
    for s in signals:
        a = res.signals[s][::stride].copy()
        b = np.asarray(out[s], float).copy()
        if s == 'z':                      # displacement from the start (odom vs world origin)
            a -= a[0]
            b -= b[0]
        peak = float(np.max(np.abs(a - a[0]))) if s != 'az' else float(np.max(np.abs(a)))
        # from the first step on: the plant's t = 0 outputs come from reset(), before its first
        # powertrain update picks the gear (the reference starts in the gear of step 1)
        diff = float(np.max(np.abs(a[1:] - b[1:])))
        cmp_[s] = {'peak_plant': peak, 'peak_absolute': float(np.max(np.abs(b - b[0]))) if s != 'az'
                   else float(np.max(np.abs(b))), 'max_difference': diff,
                   'difference_pct_of_peak': 100.0 * diff / max(peak, 1e-12)}
    log(f'  {sc.name}: plant {plant_method[0]}@{plant_method[1] * 1e3:g} ms {t_plant:.1f} s, '
        f'absolute DAE {t_ref:.1f} s ({ref.n_evaluations} evaluations); '
        + ', '.join(f'{s} {v["difference_pct_of_peak"]:.2f} %' for s, v in cmp_.items()))
    worst = max(v['difference_pct_of_peak'] for v in cmp_.values())
    return {'scenario': sc.name + (f' ({plant_options["tire_model"]} tire)' if plant_options.get('tire_model') else ''),
            'steer_angle': steer_angle, 'plant_method': list(plant_method),
            'signals': cmp_, 'worst_pct_of_peak': worst, 'max_constraint_violation': float(np.max(out['phi_max'])),
            'absolute_evaluations': ref.n_evaluations, 'wall_plant': t_plant, 'wall_absolute': t_ref,
            'pass': bool(worst < 100 * TOL['absolute_vs_plant_peak']),
            '_t': te, '_plant': {s: res.signals[s][::stride] for s in signals + ('steering_wheel_angle',)},
            '_absolute': {s: np.asarray(out[s]) for s in signals + ('steering_wheel_angle',)}}


# ---------------------------------------------------------------------- 4. references
def check_bicycle(cfg, ref, angle=0.05, duration=4.0, integrator='ab2', step=0.002, log=print) -> dict:
    p = refs.bicycle_parameters(cfg, ref)
    V = 80 * KMH
    sc = paper.scenario('step-steer', angle, duration)
    res = paper.run(sc, cfg, integrator, step)
    if res.diverged:
        return {'diverged': res.diverged}
    s = res.signals
    last = res.time >= res.time[-1] - 1.0
    roll_gradient = float(np.mean(s['roll'][last]) / np.mean(s['ay'][last]))
    coeffs = refs.roll_coefficients(ref)
    kg = _camber_stiffness(cfg)
    rigid = refs.bicycle_response(p, V, compliant=False)
    compl = refs.bicycle_response(p, V, compliant=True)
    roll = refs.bicycle_with_roll(p, coeffs, roll_gradient, kg, V)
    sim_gain = res.metrics['yaw_rate_gain']
    sim_ay_gain = res.metrics['lateral_acceleration_gain']
    # transient: the bicycle (compliant steering, roll-corrected steady gain) driven by the
    # applied steering-wheel angle, with the tires' lateral relaxation lag sigma_y / u unless
    # the tire is the steady one; ISO 7401 metrics of both
    from scipy.signal import lsim
    scale = roll['yaw_rate_gain'] / compl['yaw_rate_gain']
    u_in = s['steering_wheel_angle'] / p['steering_ratio']
    steady = cfg.get('tire_model', 'transient') == 'steady'
    if steady:
        num, den = compl['num'], compl['den']
        r_bic = lsim(([scale * num[0], scale * num[1]], den), u_in, res.time)[1]
    else:
        sig = [float(cfg['axles'][a]['tire']['relaxation_length_lateral']) for a in ('front', 'rear')]
        A_, B_, C_, D_ = refs.bicycle_state_space(p, V, *sig)
        r_bic = lsim((A_, scale * B_, C_, D_), u_in, res.time)[1]
    ay_bic = r_bic * V                                          # steady-state approximation
    iso_sim = iso7401_metrics(res.time, s['steering_wheel_angle'], s['yaw_rate'], s['ay'])
    iso_bic = iso7401_metrics(res.time, s['steering_wheel_angle'], r_bic, ay_bic)
    fit = refs.fit_second_order(res.time, s['steering_wheel_angle'], s['yaw_rate'], t0=0.9)
    err = abs(sim_gain - roll['yaw_rate_gain']) / abs(roll['yaw_rate_gain'])
    log(f'  bicycle: yaw gain plant {sim_gain:.4f} 1/s per rad, bicycle rigid {rigid["yaw_rate_gain"]:.4f}, '
        f'+column compliance {compl["yaw_rate_gain"]:.4f}, +roll steer/camber {roll["yaw_rate_gain"]:.4f} '
        f'({100 * err:.1f} %)')
    return {'steering_wheel_angle': angle, 'parameters': {k: v for k, v in p.items() if k != 'geometry'},
            'geometry': p['geometry'], 'roll_coefficients': coeffs, 'roll_gradient_measured': roll_gradient,
            'plant': {'yaw_rate_gain': sim_gain, 'lateral_acceleration_gain': sim_ay_gain, 'iso7401': iso_sim,
                      'second_order_fit': fit},
            'bicycle_rigid_steering': rigid, 'bicycle_compliant_steering': compl, 'bicycle_with_roll': roll,
            'bicycle_iso7401': iso_bic, 'gain_error_rel': err, 'pass': bool(err < TOL['bicycle_gain_rel']),
            '_t': res.time, '_r_plant': s['yaw_rate'], '_r_bicycle': r_bic}


def ride_config(cfg):
    """Copy of the vehicle with the sprung pitch inertia set to m_s a_s b_s (dynamic index
    1): front and rear ride decouple, so each axle's body motion is its quarter car."""
    c = copy.deepcopy(cfg)
    ms = float(c['chassis']['mass'])
    x = float(c['chassis']['cg'][0])
    xf = float(c['axles']['front']['suspension']['hardpoints']['wheel_center'][0])
    xr = float(c['axles']['rear']['suspension']['hardpoints']['wheel_center'][0])
    c['chassis']['inertia']['iyy'] = ms * (xf - x) * (x - xr)
    return c, xf - x, x - xr


def check_ride(cfg, ref, speed=1.0, rear=True, log=print) -> dict:
    """Free bounce decay after a small bump (1 cm x 0.3 m) crept over at 1 m/s by the
    dynamic-index-1 car: the front axle's body motion is analysed after the front wheels
    leave the bump and before the rear ones reach it, the rear's after the rear wheels
    leave it; frequency from zero crossings, damping from the log decrement."""
    qc = refs.quarter_car(cfg, ref)
    c, a_s, b_s = ride_config(cfg)
    start, width = 1.2, 0.3
    road = CircularBumpRoad(start, width, 0.01)
    mp = refs.mass_properties(cfg)
    L = mp['wheelbase']
    x_front0 = a_s                                   # front wheel centre at t = 0 (CG at x = 0)
    R0 = float(cfg['axles']['front']['tire']['unloaded_radius'])
    t_front_clear = (start + width + R0 - x_front0) / speed
    t_rear_reach = (start - R0 - (x_front0 - L)) / speed
    t_rear_clear = t_front_clear + L / speed
    duration = t_rear_clear + 2.2 if rear else t_rear_reach
    sc = Scenario('ride-decay', 'free decay after a 1 cm bump at 1 m/s', road, speed, duration,
                  cruise_driver(speed))
    res = run_scenario(sc, c, 'ab2', 0.002)
    if res.diverged:
        return {'diverged': res.diverged, 'quarter_car': qc}
    s = res.signals
    t = res.time
    zf = s['z'] - a_s * np.sin(s['pitch'])
    zr = s['z'] + b_s * np.sin(s['pitch'])
    out = {'quarter_car': qc, 'dynamic_index_pitch_inertia': c['chassis']['inertia']['iyy'], 'speed': speed}
    windows = {'front': (t_front_clear + 0.05, t_rear_reach - 0.05), 'rear': (t_rear_clear + 0.05, duration)}
    for axle, y in (('front', zf), ('rear', zr))[:2 if rear else 1]:
        a, b = windows[axle]
        sel = (t >= a) & (t <= b)
        d = refs.free_decay(t[sel], y[sel])
        q = qc[axle]
        other = 'rear' if axle == 'front' else 'front'
        d['two_mode_fit'] = refs.two_mode_decay(t[sel], y[sel], (qc[axle]['two_dof_body_frequency_hz'],
                                                                 qc[other]['two_dof_body_frequency_hz']))
        d['window'] = [a, b]
        d['quarter_car_ride_hz'] = q['ride_frequency_hz']
        d['quarter_car_2dof_hz'] = q['two_dof_body_frequency_hz']
        d['quarter_car_damping'] = q['damping_ratio']
        d['quarter_car_2dof_damping'] = q['two_dof_body_damping']
        d['frequency_error_rel'] = abs(d['fn_hz'] - q['two_dof_body_frequency_hz']) / q['two_dof_body_frequency_hz']
        d['frequency_error_vs_formula_rel'] = abs(d['fn_hz'] - q['ride_frequency_hz']) / q['ride_frequency_hz']
        sec = cfg['axles'][axle]
        mr2 = q['motion_ratio_damper'] ** 2
        qd = refs.quarter_car_decay(q, refs._table_slope(sec, 'bump') * mr2, refs._table_slope(sec, 'rebound') * mr2)
        d['quarter_car_bilinear_decay'] = qd
        m0 = d['two_mode_fit']['modes'][0]
        d['damping_error_rel'] = abs(m0['zeta'] - q['two_dof_body_damping']) / q['two_dof_body_damping']
        d['pass'] = bool(d['frequency_error_rel'] < TOL['ride_frequency_rel']
                         and d['damping_error_rel'] < TOL['ride_damping_rel'])
        out[axle] = d
        log(f'  ride {axle}: two-mode fit {m0["fn_hz"]:.3f} Hz zeta {m0["zeta"]:.3f} (other mode amplitude '
            f'{d["two_mode_fit"]["modes"][1]["amplitude"] / max(m0["amplitude"], 1e-12):.2f} of it)')
        log(f'  ride {axle}: decay fn {d["fn_hz"]:.3f} Hz zeta {d["zeta"]:.3f}; quarter car '
            f'{q["ride_frequency_hz"]:.3f} Hz (2-DOF {q["two_dof_body_frequency_hz"]:.3f} Hz) zeta '
            f'{q["damping_ratio"]:.3f} (2-DOF linear {q["two_dof_body_damping"]:.3f}, 2-DOF bilinear decay '
            f'{qd["zeta"]:.3f} at {qd["fn_hz"]:.3f} Hz)')
    out['_t'] = t
    out['_zf'], out['_zr'] = zf, zr
    return out


def _camber_stiffness(cfg):
    """(front, rear) tire camber stiffness from the vehicle config, N/rad."""
    return tuple(float(cfg['axles'][a]['tire']['camber_stiffness']) for a in ('front', 'rear'))


def check_understeer(cfg, ref, bicycle: dict, sw_max=1.0, duration=20.0, log=print) -> dict:
    """ISO 4138 constant-speed method: 80 km/h, steering wheel ramped slowly (quasi-steady)."""
    V = 80 * KMH
    rate = sw_max / (duration - 1.0)
    sc = paper.scenario('step-steer', sw_max, duration)
    sc.make_driver = _slow_ramp_driver(V, sw_max, rate)
    res = run_scenario(sc, cfg, 'ab2', 0.002)
    s = res.signals
    p = bicycle['parameters']
    ug = refs.understeer_gradient_from_sweep(s['steering_wheel_angle'], s['ay'], V, p['wheelbase'],
                                             p['steering_ratio'])
    sel = (np.abs(s['ay']) > 0.3) & (np.abs(s['ay']) < 3.0)
    roll_grad = float(np.polyfit(s['ay'][sel], s['roll'][sel], 1)[0]) if np.count_nonzero(sel) > 5 else float('nan')
    kg = _camber_stiffness(cfg)
    bic = refs.bicycle_with_roll(p, bicycle['roll_coefficients'], roll_grad, kg, V)
    ug['bicycle_understeer_gradient_deg_per_g'] = bic['understeer_gradient_deg_per_g']
    ug['bicycle_no_roll_deg_per_g'] = math.degrees(refs.bicycle_response(p, V)['understeer_gradient'] * GRAVITY)
    ug['bicycle_rigid_deg_per_g'] = math.degrees(refs.bicycle_response(p, V, False)['understeer_gradient'] * GRAVITY)
    ug['roll_gradient_deg_per_g'] = math.degrees(roll_grad * GRAVITY)
    ug['max_lateral_acceleration'] = float(np.max(np.abs(s['ay'])))
    ug['diverged'] = res.diverged
    log(f'  ISO 4138: understeer gradient plant {ug.get("understeer_gradient_deg_per_g", float("nan")):.2f} deg/g, '
        f'bicycle+roll {bic["understeer_gradient_deg_per_g"]:.2f}, no roll {ug["bicycle_no_roll_deg_per_g"]:.2f}, '
        f'rigid steering {ug["bicycle_rigid_deg_per_g"]:.2f} deg/g')
    ug['_sw'], ug['_ay'] = s['steering_wheel_angle'], s['ay']
    return ug


def _slow_ramp_driver(speed, sw_max, rate):
    from ..model.scenarios import SpeedController

    def make(model):
        pi = SpeedController(speed)

        def drive(t, out, h):
            th, br = pi(float(out.velocity[0]), h)
            return min(sw_max, rate * max(0.0, t - 1.0)), th, br
        return drive
    return make


# ---------------------------------------------------------------------- figures
def _figures(out_dir: Path, results: dict, log=print) -> list:
    try:
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
    except Exception as exc:              # optional
        log(f'  (no figures: {exc})')
        return []
    files = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        files.append(name)

    for key, sigs, labels in (('absolute_bump', ('z', 'az'), ('CG vertical displacement [m]', 'CG vertical acceleration [m/s$^2$]')),
                              ('absolute_step_steer', ('yaw_rate', 'ay'), ('yaw rate [rad/s]', 'lateral acceleration [m/s$^2$]'))):
        c = results.get(key)
        if not c or '_t' not in c:
            continue
        fig, ax = plt.subplots(len(sigs), 1, figsize=(7, 5), sharex=True)
        for a, s, lab in zip(ax, sigs, labels):
            if s not in c['_plant']:
                continue
            yp, ya = c['_plant'][s], c['_absolute'][s]
            if s == 'z':
                yp, ya = yp - yp[0], ya - ya[0]
            a.plot(c['_t'], yp, label=f'super-element ({c["plant_method"][0]} {c["plant_method"][1] * 1e3:g} ms)')
            a.plot(c['_t'], ya, '--', label='absolute coordinates (DOP853)')
            a.set_ylabel(lab)
            a.grid(True)
        ax[0].legend()
        ax[-1].set_xlabel('time [s]')
        ax[0].set_title(f'{c["scenario"]}: super-element vs absolute-coordinate reference (paper Figs 5-6)')
        save(fig, f'fig_{key}.png')

    for key, sigs in (('table1', ('pitch', 'az')), ('table1b', ('pitch', 'az')), ('table2', ('yaw_rate', 'ay'))):
        tab = results.get(key)
        if not tab or '_runs' not in tab:
            continue
        steps = sorted({h for (_, h) in tab['_runs']})
        for h in steps:
            fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
            ref = tab['_ref']
            for a, s in zip(ax, sigs):
                a.plot(ref.time, ref.signals[s], 'k', lw=2, label=f'reference {tab["reference"]["method"]} '
                       f'{tab["reference"]["step"] * 1e3:g} ms')
                for (m, hh), r in sorted(tab['_runs'].items()):
                    if hh == h:
                        a.plot(r.time, r.signals[s], lw=1, label=m + (' (X)' if r.diverged else ''))
                a.set_ylabel(s)
                a.grid(True)
            ax[0].legend(fontsize=7)
            ax[-1].set_xlabel('time [s]')
            ax[0].set_title(f'{tab["scenario"]}, step {h * 1e3:g} ms (paper Figs {"9-10" if key == "table2" else "7-8"})')
            save(fig, f'fig_{tab["scenario"]}_{h * 1e3:g}ms.png')

    conv = results.get('convergence')
    if conv:
        fig, ax = plt.subplots(figsize=(5, 4))
        for m, c in conv.items():
            e = [(h, v) for h, v in zip(c['steps'], c['errors']) if v]
            if e:
                ax.loglog([1e3 * h for h, _ in e], [v for _, v in e], 'o-', label=m)
        ax.set_xlabel('step [ms]')
        ax.set_ylabel('max relative error (yaw rate, a_y)')
        ax.grid(True, which='both')
        ax.legend()
        ax.set_title('integrator convergence (constant-input step steer)')
        save(fig, 'fig_convergence.png')

    cr = results.get('commonroad')
    if cr and '_t' in cr:
        fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        for a, k, lab in zip(ax, ('yaw_rate', 'ay'), ('yaw rate [rad/s]', 'lateral acceleration [m/s$^2$]')):
            a.plot(cr['_t'], cr['_plant'][k], label='plant (bmw320i_commonroad.yaml)')
            a.plot(cr['_t'], cr['_peer'][k], '--', label='CommonRoad MB (parameter set 2)')
            a.set_ylabel(lab)
            a.grid(True)
        ax[0].legend()
        ax[-1].set_xlabel('time [s]')
        save(fig, 'fig_commonroad.png')
    b = results.get('bicycle')
    if b and '_t' in b:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(b['_t'], b['_r_plant'], label='plant')
        ax.plot(b['_t'], b['_r_bicycle'], '--', label='bicycle (compliant steering, roll-corrected gain)')
        ax.set_xlabel('time [s]')
        ax.set_ylabel('yaw rate [rad/s]')
        ax.grid(True)
        ax.legend()
        save(fig, 'fig_bicycle.png')
    u = results.get('understeer')
    if u and '_ay' in u:
        fig, ax = plt.subplots(figsize=(5, 4))
        ax.plot(u['_ay'], np.degrees(u['_sw']))
        ax.set_xlabel('lateral acceleration [m/s$^2$]')
        ax.set_ylabel('steering-wheel angle [deg]')
        ax.grid(True)
        ax.set_title('ISO 4138 constant speed 80 km/h')
        save(fig, 'fig_understeer.png')
    r = results.get('ride')
    if r and '_t' in r:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(r['_t'], r['_zf'] - r['_zf'][-1], label='body at front axle')
        ax.plot(r['_t'], r['_zr'] - r['_zr'][-1], label='body at rear axle')
        ax.set_xlabel('time [s]')
        ax.set_ylabel('vertical displacement [m]')
        ax.grid(True)
        ax.legend()
        save(fig, 'fig_ride_decay.png')
    return files


# ---------------------------------------------------------------------- report text
def _fmt_table(tabs) -> list:
    """Markdown table of one timing table, or of several side by side ({label: table}: one
    row per method and label)."""
    if 'rows' in tabs:
        tabs = {'': tabs}
    first = next(iter(tabs.values()))
    sig = first['signals'][0]
    steps = sorted({r['step'] for r in first['rows']})
    methods = []
    for r in first['rows']:
        if r['method'] not in methods:
            methods.append(r['method'])
    head = '| method | ' + ' | '.join(f'{h * 1e3:g} ms' for h in steps) + ' |'
    lines = [head, '|' + '---|' * (len(steps) + 1)]
    for m, (label, tab) in ((m, lt) for m in methods for lt in tabs.items()):
        cells = []
        for h in steps:
            r = _row(tab, m, h)
            if r is None:
                cells.append('')
            elif r['diverged']:
                cells.append(f'X (t={_div_time(r["diverged"])})')
            else:
                e = r['error'][sig]['max_pct'] if r['error'] else None
                cells.append(f'{r["wall_time"]:.2f} s, RTF {r["real_time_factor"]:.1f}'
                             + (f', err {e:.2g} %' if e is not None else ''))
        lines.append(f'| {m}{", " + label if label else ""} | ' + ' | '.join(cells) + ' |')
    return lines


def _div_time(msg):
    try:
        return msg.split('t = ')[1].split(' s')[0]
    except Exception:
        return '?'


def _paper_pattern(tab: dict, paper_cells: dict) -> list:
    lines = []
    steps = sorted({r['step'] for r in tab['rows']})
    for m, cells in paper_cells.items():
        ours = []
        for h in steps:
            i = paper.PAPER_STEPS.index(h) if h in paper.PAPER_STEPS else None
            r = _row(tab, m, h)
            if r is None or i is None:
                continue
            p = cells[i]
            ours.append(f'{h * 1e3:g} ms paper {"X" if p == "X" else ("-" if p is None else "ok")} / '
                        f'ours {"X" if r["diverged"] else "ok"}')
        if ours:
            lines.append(f'- {m}: ' + '; '.join(ours))
    return lines


def write_report(out_dir: Path, results: dict, figures: list, quick: bool):
    R = results
    L = ['# vehicle_sim validation report', '',
         f'Vehicle `{R["vehicle"]}`, mode {"quick (CI)" if quick else "full"}, generated {R["generated"]} '
         f'in {R["wall_time"]:.0f} s. Command: `vehicle-sim validate{" --quick" if quick else ""} --out DIR`.',
         'Tolerances: ' + ', '.join(f'{k} {v}' for k, v in TOL.items()) + '.', '']
    cs = R.get('checks') or []
    if cs:
        n_fail = sum(not c['pass'] for c in cs)
        L += ['## Checks (asserted: `vehicle-sim validate` exits 1 naming each failure)', '',
              f'{len(cs) - n_fail} of {len(cs)} pass; {len(blocking_failures(cs))} fail the validation '
              '(a KNOWN DIFFERENCE is reported, documented and does not). Tolerances and sources: '
              'docs/VALIDATION.md.', '',
              '| check | result | measured vs reference |', '|---|---|---|']
        L += [f'| {c["name"]} | {"PASS" if c["pass"] else "KNOWN DIFFERENCE" if c.get("known_difference") else "**FAIL**"}'
              f' | {c["message"]}{"; " + c["known_difference"] if not c["pass"] and c.get("known_difference") else ""} |'
              for c in cs]
        L.append('')
    s = R.get('static')
    if s:
        L += ['## 1. Static wheel loads', '',
              '| corner | lever rule [N] | absolute DAE [N] | plant [N] |', '|---|---|---|---|']
        for i, n in enumerate(('FL', 'FR', 'RL', 'RR')):
            L.append(f'| {n} | {s["lever_rule"][i]:.2f} | {s["absolute"][i]:.2f} | {s["plant"][i]:.2f} |')
        L += ['', f'Plant vs lever rule: {100 * s["plant_vs_lever_max_rel"]:.3f} % (limit 0.5 %); plant vs absolute '
              f'DAE: {100 * s["plant_vs_absolute_max_rel"]:.2e} %. The lever rule ignores the wheel-centre '
              'shift under load, hence its small offset. ' + ('PASS' if s['pass'] else 'FAIL'), '']
    L += ['## 2. Absolute-coordinate reference vs the super-element plant (paper Figs 5-6)', '',
          'Independent Cartesian formulation (`vehicle_sim/validation/absolute.py`): for the sedan 5 bodies x 6 '
          'coordinates + 5 spinners, 20 algebraic constraints from the hardpoints (15 DOF), Lagrange multipliers, Baumgarte, '
          'DOP853 rtol 1e-8. Shares only the force laws (tire, road, springs/dampers, powertrain, column).', '',
          '| manoeuvre | signal | peak (plant) | max difference | % of peak |', '|---|---|---|---|---|']
    for key in ('absolute_bump', 'absolute_step_steer', 'absolute_step_steer_steady'):
        c = R.get(key)
        if not c:
            continue
        if c.get('diverged'):
            L.append(f'| {c["scenario"]} | plant diverged: {c["diverged"]} | | | |')
            continue
        for sname, v in c['signals'].items():
            L.append(f'| {c["scenario"]} | {sname} | {v["peak_plant"]:.4g} | {v["max_difference"]:.3g} | '
                     f'{v["difference_pct_of_peak"]:.3f} |')
    L += ['', 'Limit 2 % of peak. ' + ' '.join(
        f'{R[k]["scenario"]}: {"PASS" if R[k].get("pass") else "FAIL"} (worst {R[k].get("worst_pct_of_peak", float("nan")):.2f} %, '
        f'max constraint violation {R[k].get("max_constraint_violation", float("nan")):.1e}).'
        for k in ('absolute_bump', 'absolute_step_steer') if R.get(k) and not R[k].get('diverged')), '']
    ov = R.get('other_vehicles')
    if ov:
        L += ['### Other vehicles (absolute DAE vs plant: static loads, 2 s step steer at 0.35 rad)', '',
              '| vehicle | front / rear | static loads max rel. diff | step steer worst % of peak | |', '|---|---|---|---|---|']
        for name, v in ov.items():
            if 'error' in v:
                L.append(f'| {name} | | {v["error"]} | | FAIL |')
                continue
            L.append(f'| {name} | {" / ".join(v["suspensions"])} | {v["static_plant_vs_absolute_max_rel"]:.1e} | '
                     f'{v["step_steer_worst_pct_of_peak"]:.3f} | {"PASS" if v["pass"] else "FAIL"} |')
        L.append('')
    for key, title, pk in (('table1', 'Table 1: bump-large (36 km/h, 1 m x 0.15 m bump)', 'bump-large'),
                           ('table1b', 'Table 1 extra: section-4 bump (40 km/h, 0.5 m x 0.05 m) with every integrator', 'bump-large'),
                           ('table2', 'Table 2: step steer (80 km/h, 200 deg/s to 4 m/s^2)', 'step-steer')):
        tab = R.get(key)
        if not tab:
            continue
        L += [f'## 3. Paper {title}', '',
              f'Wall time of the {tab["duration"]:g} s run (this machine, 2 cores shared with other jobs: indicative), '
              'real-time factor (simulated / wall time), '
              f'X = diverged (ModelDiverged), err = max error of `{tab["signals"][0]}` against '
              f'{tab["reference"]["method"]} @ {tab["reference"]["step"] * 1e3:g} ms in % of its peak '
              '(of the same tire). Rows: each method with the transient (default) tire and the paper\'s '
              'steady-slip tire.', '']
        both = [(t, R.get(key + TABLE_SUFFIX[t])) for t in TIRE_MODELS if R.get(key + TABLE_SUFFIX[t])]
        for t, tb in both:
            if tb['reference']['diverged']:
                L += [f'**The {t}-tire reference itself diverged**: {tb["reference"]["diverged"]}', '']
        L += _fmt_table(dict(both)) + ['']
        for t, tb in both:
            L += [f'Divergence pattern vs the paper, {t} tire:'] + _paper_pattern(tb, paper.PAPER_TABLE[pk]) + ['']
            st = R.get('stability' + TABLE_SUFFIX[t])
            if st and key == 'table2':
                unstable = [k for k, v in st['prediction'].items() if not v]
                L += [f'Linearised ({t} tire; fastest eigenvalues '
                      + ', '.join(f'{re:.0f}{im:+.0f}j' for re, im in st['fastest_eigenvalues'][:2])
                      + ' 1/s): h lambda leaves the stability region for ' + (', '.join(unstable) or 'no cell') + '.', '']
        m = tab['reference'].get('metrics') or {}
        if key == 'table2' and 'yaw_rate_response_time' in m:
            L += [f'ISO 7401 metrics of the reference run (steering wheel {m.get("steering_wheel_angle", 0):.3f} rad): '
                  f'steady a_y {m["steady_lateral_acceleration"]:.3f} m/s^2, steady yaw rate {m["steady_yaw_rate"]:.4f} rad/s, '
                  f'yaw-rate response time {m["yaw_rate_response_time"]:.3f} s, peak response time '
                  f'{m["yaw_rate_peak_response_time"]:.3f} s, overshoot {100 * (m["yaw_rate_overshoot"] or 0):.1f} %, '
                  f'yaw-rate gain {m["yaw_rate_gain"]:.4f} 1/s, lateral-acceleration gain '
                  f'{m["lateral_acceleration_gain"]:.3f} m/s^2 per steering-wheel rad, steady roll '
                  f'{m.get("steady_roll", float("nan")):.4f} rad.', '']
        if R.get(f'{key}_notes'):
            L += R[f'{key}_notes'] + ['']
    c = R.get('convergence')
    if c:
        L += ['## 3b. Integrator convergence (constant-input step steer, vs rk4 @ 0.25 ms)', '',
              'Max relative error per step size; observed order = least-squares slope of log(RMS error) vs log(h) '
              '(pairwise slopes of the max error in brackets).', '',
              '| method | ' + ' | '.join(f'{h * 1e3:g} ms' for h in next(iter(c.values()))['steps']) + ' | observed order |',
              '|---|' + '---|' * (len(next(iter(c.values()))['steps']) + 1)]
        for m, v in c.items():
            L.append(f'| {m} | ' + ' | '.join('X' if e is None else f'{e:.2e}' for e in v['errors'])
                     + f' | {v["order"]:.2f} (' + ', '.join('-' if o is None else f'{o:.2f}' for o in v['orders_max']) + ') |')
        L.append('')
    b = R.get('bicycle')
    if b and not b.get('diverged'):
        p = b['parameters']
        L += ['## 4. Linear bicycle model (80 km/h, small steer)', '',
              f'm {p["mass"]:.1f} kg, I_z {p["yaw_inertia"]:.0f} kg m^2, a {p["a"]:.3f} m, b {p["b"]:.3f} m, '
              f'C_f {p["C_f"]:.0f} N/rad (column-compliant {p["C_f_eff"]:.0f}), C_r {p["C_r"]:.0f} N/rad, steering ratio '
              f'{p["steering_ratio"]:.2f} (road-wheel angle, from the hardpoints), trail pneumatic '
              f'{p["pneumatic_trail"] * 1e3:.1f} + mechanical {p["mechanical_trail"] * 1e3:.1f} mm, roll gradient '
              f'{b["roll_gradient_measured"]:.4f} rad/(m/s^2) (measured), roll steer front '
              f'{b["roll_coefficients"]["front"]["roll_steer"]:.3f} / rear {b["roll_coefficients"]["rear"]["roll_steer"]:.3f}, '
              f'roll camber front {b["roll_coefficients"]["front"]["roll_camber"]:.3f} rad/rad.', '',
              '| quantity | plant | bicycle rigid | + column compliance | + roll steer/camber |', '|---|---|---|---|---|',
              f'| yaw-rate gain [1/s per sw rad] | {b["plant"]["yaw_rate_gain"]:.4f} | {b["bicycle_rigid_steering"]["yaw_rate_gain"]:.4f} | '
              f'{b["bicycle_compliant_steering"]["yaw_rate_gain"]:.4f} | {b["bicycle_with_roll"]["yaw_rate_gain"]:.4f} |',
              f'| lateral-acc. gain [m/s^2 per sw rad] | {b["plant"]["lateral_acceleration_gain"]:.3f} | '
              f'{b["bicycle_rigid_steering"]["lateral_acceleration_gain"]:.3f} | {b["bicycle_compliant_steering"]["lateral_acceleration_gain"]:.3f} | '
              f'{b["bicycle_with_roll"]["lateral_acceleration_gain"]:.3f} |',
              f'| yaw natural frequency [Hz] | {b["plant"]["second_order_fit"]["natural_frequency_hz"]:.2f} (fit*) | '
              f'{b["bicycle_rigid_steering"]["natural_frequency_hz"]:.2f} | {b["bicycle_compliant_steering"]["natural_frequency_hz"]:.2f} | |',
              f'| yaw damping ratio | {b["plant"]["second_order_fit"]["damping_ratio"]:.2f} (fit*) | '
              f'{b["bicycle_rigid_steering"]["damping_ratio"]:.2f} | {b["bicycle_compliant_steering"]["damping_ratio"]:.2f} | |',
              f'| ISO 7401 yaw response time [s] | {b["plant"]["iso7401"].get("yaw_rate_response_time", float("nan")):.3f} | | '
              f'{b["bicycle_iso7401"].get("yaw_rate_response_time", float("nan")):.3f} | |',
              f'| ISO 7401 peak response time [s] | {b["plant"]["iso7401"].get("yaw_rate_peak_response_time", float("nan")):.3f} | | '
              f'{b["bicycle_iso7401"].get("yaw_rate_peak_response_time", float("nan")):.3f} | |',
              f'| ISO 7401 yaw overshoot | {b["plant"]["iso7401"].get("yaw_rate_overshoot") or 0:.3f} | | '
              f'{b["bicycle_iso7401"].get("yaw_rate_overshoot") or 0:.3f} | |', '',
              f'Steady yaw gain vs the roll-corrected bicycle: {100 * b["gain_error_rel"]:.1f} % (limit 10 %) '
              + ('PASS' if b['pass'] else 'FAIL') + '. (*) Least-squares fit of K (1 + T s) wn^2/(s^2 + 2 zeta wn s + '
              f'wn^2) e^(-tau s) to the plant\'s yaw rate (tau = {b["plant"]["second_order_fit"]["delay"] * 1e3:.0f} ms): the '
              'plant adds tire relaxation (sigma/u = 14 ms) and the steering-column mode (~8 Hz), which the bicycle '
              'lacks, so this identification is indicative only; the ISO 7401 response time is the robust '
              'transient comparison (bicycle driven by the plant\'s own steering-wheel history, gain '
              'roll-corrected).', '']
    u = R.get('understeer')
    if u:
        L += ['### ISO 4138 understeer gradient (constant speed 80 km/h, slow steer ramp)', '',
              f'Steering-wheel angle gradient {u.get("steering_wheel_gradient_deg_per_g", float("nan")):.1f} deg/g; '
              f'understeer gradient plant {u.get("understeer_gradient_deg_per_g", float("nan")):.2f} deg/g, bicycle + roll '
              f'{u["bicycle_understeer_gradient_deg_per_g"]:.2f}, bicycle (compliant, no roll) {u["bicycle_no_roll_deg_per_g"]:.2f}, '
              f'bicycle (rigid steering) {u["bicycle_rigid_deg_per_g"]:.2f} deg/g; roll gradient '
              f'{u["roll_gradient_deg_per_g"]:.2f} deg/g, fitted over a_y '
              + ('-'.join(f'{v:.1f}' for v in u['ay_range']) if u.get('ay_range') else '?') + ' m/s^2.', '']
    r = R.get('ride')
    if r and not r.get('diverged'):
        L += ['## 5. Ride: quarter car vs free bounce decay', '',
              'Car copy with the sprung pitch inertia = m_s a_s b_s (dynamic index 1: front and rear ride decouple), '
              '1 m/s over a 1 cm x 0.3 m bump; body displacement at the front axle between the front wheels leaving '
              'the bump and the rear ones reaching it, at the rear axle after the rear wheels left it.', '',
              '| axle | decay f_n [Hz] | quarter car formula [Hz] | 2-DOF quarter car [Hz] | decay zeta | '
              'quarter car zeta formula (2-DOF linear) | 2-DOF bilinear-damper decay zeta | two-mode fit f_n, zeta | motion ratio |',
              '|---|---|---|---|---|---|---|---|---|']
        axles = [a for a in ('front', 'rear') if a in r]
        for axle in axles:
            d = r[axle]
            q = r['quarter_car'][axle]
            L.append(f'| {axle} | {d["fn_hz"]:.3f} | {q["ride_frequency_hz"]:.3f} | {q["two_dof_body_frequency_hz"]:.3f} | '
                     f'{d["zeta"]:.3f} | {q["damping_ratio"]:.3f} ({q["two_dof_body_damping"]:.3f}) | '
                     f'{d["quarter_car_bilinear_decay"]["zeta"]:.3f} | {d["two_mode_fit"]["modes"][0]["fn_hz"]:.3f} Hz, '
                     f'{d["two_mode_fit"]["modes"][0]["zeta"]:.3f} | {q["motion_ratio_spring"]:.3f} |')
        L += ['', 'Frequency limit 5 % of the 2-DOF quarter car: ' + ', '.join(
            f'{a} {100 * r[a]["frequency_error_rel"]:.1f} %' for a in axles) + '; damping limit 15 % of the 2-DOF '
            'linear quarter car, using the two-mode fit: ' + ', '.join(
            f'{a} {100 * r[a]["damping_error_rel"]:.1f} % ({"PASS" if r[a]["pass"] else "FAIL"})' for a in axles) + '.',
            'zeta formula = c/(2 sqrt(k m_s)) with c the mean of the bump and rebound slopes (the unsprung mass and '
            'tire in series lower it: 2-DOF). Zero crossings / log decrement of the raw signal read the damping low: '
            'the decay carries a slow, heavily damped drift (speed-controller pitch trim, ~0.6 Hz, zeta ~0.9) that '
            'the two-mode least-squares fit separates; the fitted ride mode then matches the 2-DOF quarter car.', '']
    cr = R.get('commonroad')
    if cr and 'plant' in cr:
        p_, c_ = cr['plant'], cr['commonroad_mb']
        cs = cr['cornering_stiffness_per_tire']
        L += ['## 6. Peer model: CommonRoad multi-body model (BMW 320i, parameter set 2)', '',
              f'Plant with `bmw320i_commonroad.yaml` (same masses, inertias, springs, dampers, tracks), step steer '
              f'80 km/h, steering wheel {cr["steering_wheel_angle"]:.3f} rad; the CommonRoad MB model is driven with the '
              f'plant\'s mean front road-wheel angle history (steady {cr["road_wheel_angle_steady"]:.4f} rad), speed held.', '',
              '| quantity | plant | CommonRoad MB |', '|---|---|---|',
              f'| steady yaw rate [rad/s] | {p_["steady_yaw_rate"]:.4f} | {c_["steady_yaw_rate"]:.4f} |',
              f'| yaw rate / road-wheel angle [1/s] | {p_["yaw_rate_per_road_wheel_angle"]:.2f} | {c_["yaw_rate_per_road_wheel_angle"]:.2f} |',
              f'| steady lateral acceleration [m/s^2] | {p_["steady_lateral_acceleration"]:.3f} | {c_["steady_lateral_acceleration"]:.3f} |',
              f'| steady roll [rad] | {p_["steady_roll"]:.4f} | {c_["steady_roll"]:.4f} |',
              f'| ISO 7401 yaw response time [s] | {p_["iso7401"].get("yaw_rate_response_time", float("nan")):.3f} | '
              f'{c_["iso7401"].get("yaw_rate_response_time", float("nan")):.3f} |',
              f'| ISO 7401 yaw overshoot | {p_["iso7401"].get("yaw_rate_overshoot") or 0:.3f} | {c_["iso7401"].get("yaw_rate_overshoot") or 0:.3f} |',
              '', f'Neutral-steer (kinematic) yaw rate u delta / L = {cr["kinematic_yaw_rate"]:.4f} rad/s. Cornering stiffness per '
              f'tire at static load: plant (Gim, YAML) {cs["plant_gim"][0]:.0f} / {cs["plant_gim"][1]:.0f} N/rad, CommonRoad '
              f'(Pacejka, parameter set 2; negative = its sign convention) {cs["commonroad_pacejka"][0]:.0f} / '
              f'{cs["commonroad_pacejka"][1]:.0f} N/rad. With its weaker rear tire CommonRoad\'s car is close to neutral '
              '(b/C_f ~ a/C_r), the plant\'s Gim set (equal front/rear stiffness, CG ahead of mid-wheelbase) plus its roll '
              'steer understeers; CommonRoad\'s roll '
              'stiffness comes from its own suspension parameters without the plant\'s anti-roll bar and link geometry. '
              'The roll angles have opposite signs by convention: CommonRoad\'s roll is positive with the left side '
              'down (its left spring deflection grows with +roll), ISO 8855 (the plant) the other way; compare '
              'magnitudes. '
              'The responses are therefore expected to differ in gain; the comparison shows consistent transient shapes '
              'and order of magnitude, not agreement.', '']
    elif cr:
        L += ['## 6. Peer model: CommonRoad', '', f'Not run: {cr.get("error") or cr.get("diverged")}', '']
    if R.get('notes'):
        L += ['## Findings and differences', ''] + R['notes'] + ['']
    if figures:
        L += ['## Figures', ''] + [f'![{f}]({f})' for f in figures] + ['']
    (out_dir / 'report.md').write_text('\n'.join(L) + '\n')


# ---------------------------------------------------------------------- driver
def run_validation(out_dir, quick=False, vehicle='sedan_macpherson', figures=True, log=print) -> dict:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    cfg = load_vehicle_config(vehicle)
    R = {'vehicle': vehicle, 'quick': quick, 'generated': time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime()),
         'tolerances': TOL, 'notes': []}
    log('static equilibrium (absolute DAE, Newton) ...')
    ref = AbsoluteVehicle(cfg)
    ref.static_equilibrium()
    R['static'] = check_static(cfg, ref)
    log(f'  loads plant {np.round(R["static"]["plant"], 2)} lever {np.round(R["static"]["lever_rule"], 2)}')

    log('absolute-coordinate reference vs plant ...')
    bump = paper.scenario('bump', duration=0.6 if quick else None)
    if quick:     # the same bump 1.5 m ahead instead of 10 m: both axles cross it within 0.6 s
        bump.road = {'type': 'bump', 'start': 1.5, 'width': 0.5, 'height': 0.05}
    # quick: DAE tolerance 1e-6 (its error stays far below the 2 % limit; a third of the evaluations)
    dae_tol = {'rtol': 1e-6, 'atol': 1e-8} if quick else {}
    R['absolute_bump'] = compare_absolute(cfg, bump, 0.0, ('ab2', 0.001) if quick else ('rk4', 0.001),
                                          ('z', 'pitch', 'az'), log=log, **dae_tol)
    ss_angle_cmp = 0.35
    # long enough for ISO 7401's steady state (the last second after the ramp), sampled at 2 ms
    ss = paper.scenario('step-steer', ss_angle_cmp, duration=3.0 if quick else 5.0)
    R['absolute_step_steer'] = compare_absolute(cfg, ss, ss_angle_cmp, ('ab2', 0.001) if quick else ('rk4', 0.001),
                                                ('yaw_rate', 'ay', 'roll'), sample=0.002,
                                                log=log, **dae_tol)

    if not quick:
        # the paper's steady-slip tire in both models (the reference shares the force law)
        R['absolute_step_steer_steady'] = compare_absolute(cfg, ss, ss_angle_cmp, ('rk4', 0.001),
                                                           ('yaw_rate', 'ay', 'roll'), sample=0.002, log=log,
                                                           tire_model='steady')
        R['other_vehicles'] = {}
        for name in OTHER_VEHICLES:
            if name == vehicle:
                continue
            try:
                c2 = load_vehicle_config(name)
                r2 = AbsoluteVehicle(c2)
                r2.static_equilibrium()
                st = check_static(c2, r2)
                ss2 = compare_absolute(c2, paper.scenario('step-steer', ss_angle_cmp, duration=2.0), ss_angle_cmp,
                                       ('ab2', 0.001), ('yaw_rate', 'ay', 'roll'), log=log)
                R['other_vehicles'][name] = {
                    'suspensions': [c2['axles'][a]['suspension']['type'] for a in ('front', 'rear')],
                    'static_plant_vs_absolute_max_rel': st['plant_vs_absolute_max_rel'],
                    'step_steer_worst_pct_of_peak': ss2.get('worst_pct_of_peak'),
                    'pass': bool(st['plant_vs_absolute_max_rel'] < 1e-4 and ss2.get('pass'))}
            except Exception as exc:      # report, do not abort the whole validation
                R['other_vehicles'][name] = {'error': f'{type(exc).__name__}: {exc}', 'pass': False}
                log(f'  {name}: {exc}')

    log('bicycle model ...')
    R['bicycle'] = check_bicycle(cfg, ref, duration=3.0 if quick else 4.0, log=log)
    log('ride (quarter car vs free decay) ...')
    R['ride'] = check_ride(cfg, ref, rear=not quick, log=log)
    log('ISO 4138 understeer gradient ...')
    R['understeer'] = check_understeer(cfg, ref, R['bicycle'], log=log)

    log('checks aimed at physics errors (issue 12) ...')
    R['checks'] = [checks.free_rolling_bump(cfg, log=log), checks.drive_reaction(cfg, log=log),
                   checks.step_independence(cfg, log=log), checks.beyond_fit_range(cfg, log=log)]
    log('work-energy balances ...')
    R['checks'] += checks.energy_checks(cfg, quick=quick, log=log)

    # paper Tables 1-2 with both tires: the quick run keeps the methods of the paper's pattern
    # (euler, ab2, ab3) against RK4 at 1 ms; the full run every method against RK4 at 0.25 ms
    methods = ('euler', 'ab2', 'ab3') if quick else paper.METHODS
    reference = ('rk4', 0.001) if quick else ('rk4', 0.00025)
    gain = R['bicycle'].get('plant', {}).get('lateral_acceleration_gain')
    for tire in TIRE_MODELS:
        sfx = TABLE_SUFFIX[tire]
        log(f'paper Table 2 (step steer), {tire} tire ...')
        R['step_steer_angle' + sfx] = paper.find_steer_angle(cfg, guess_gain=gain, tol=0.01, log=log,
                                                             tire_model=tire)
        angle = R['step_steer_angle' + sfx]['angle']
        R['table2' + sfx] = paper.integrator_table(paper.scenario('step-steer', angle), cfg, methods=methods,
                                                   reference=reference, log=log, tire_model=tire)
        log(f'paper Table 1 (bump-large), {tire} tire ...')
        R['table1' + sfx] = paper.integrator_table(paper.scenario('bump-large'), cfg, methods=methods,
                                                   reference=reference, log=log, tire_model=tire)
        R['stability' + sfx] = paper.linear_stability(cfg, angle, tire_model=tire)
        log(f'  linearised step steer, {tire} tire: fastest eigenvalues '
            + ', '.join(f'{re:.0f}{im:+.0f}j' for re, im in R['stability' + sfx]['fastest_eigenvalues'][:2]) + ' 1/s')
    if not quick:
        log('section-4 bump with every integrator (Table 1 substitute) ...')
        R['table1b'] = paper.integrator_table(paper.scenario('bump'), cfg, log=log)
    if not quick:
        log('peer model: CommonRoad multi-body (BMW 320i) ...')
        from . import commonroad
        try:
            R['commonroad'] = commonroad.compare(log=log)
        except Exception as exc:          # optional peer: report, never abort the run
            R['commonroad'] = {'error': f'{type(exc).__name__}: {exc}'}
            log(f'  CommonRoad comparison failed: {exc}')
    if not quick:
        log('convergence orders ...')
        # steps inside every method's stability region (AB3's limit is near 4 ms)
        R['convergence'] = paper.convergence(cfg, duration=1.0, steps=(0.002, 0.001, 0.0005, 0.00025),
                                             reference=('rk4', 0.0000625), log=log)
    R['checks'] += table_checks(R) + reference_checks(R)
    _notes(R)
    R['wall_time'] = time.perf_counter() - t_start
    figs = _figures(out_dir, R, log=log) if figures else []
    R['figures'] = figs
    write_report(out_dir, R, figs, quick)
    (out_dir / 'results.json').write_text(json.dumps(_jsonable(R), indent=1))
    log(f'wrote {out_dir / "report.md"}, {out_dir / "results.json"} and {len(figs)} figures '
        f'in {R["wall_time"]:.0f} s')
    return R


def _check(name, passed, value, limit, unit, source, message, known=None):
    """One asserted check. ``known``: a documented known difference (docs/VALIDATION.md) -- the
    check is still evaluated and reported (KNOWN DIFFERENCE when it fails) but does not set the
    exit status; its own test is a strict xfail, so it shows the day it passes."""
    c = {'name': name, 'pass': bool(passed), 'value': value, 'limit': limit, 'unit': unit, 'source': source,
         'message': message}
    if known:
        c['known_difference'] = known
    return c


def blocking_failures(checks) -> list:
    """The failed checks that fail the validation (all but documented known differences)."""
    return [c for c in checks if not c['pass'] and not c.get('known_difference')]


PATTERN_NOT_REPRODUCED = ("the steady tire's fastest modes are real (wheel spin, -320 to -364 1/s): Euler is "
                          "then the most robust method, the reverse of the paper's order, and saturated "
                          "instabilities end in large errors, not divergence (docs/VALIDATION.md)")


def pattern_check(tab: dict, paper_key: str, name: str, methods=('euler', 'ab2', 'ab3'), stability=None) -> dict:
    """The paper's divergence pattern (X cells of Tables 1-2) for ``methods``: every cell must
    diverge exactly where the paper's does. Differing cells are listed with the linearised
    prediction (h lambda of the fastest modes against each method's stability region)."""
    differ, cells = [], 0
    for m in methods:
        for h, p_cell in zip(paper.PAPER_STEPS, paper.PAPER_TABLE[paper_key][m]):
            r = _row(tab, m, h)
            if r is None:
                continue
            cells += 1
            if (p_cell == 'X') != bool(r['diverged']):
                why = ''
                if stability:
                    pr = stability['prediction'].get(f'{m}@{h * 1e3:g}ms')
                    why = f' (linearised: {"unstable" if pr is False else "stable"})' if pr is not None else ''
                differ.append(f'{m} {h * 1e3:g} ms paper {"X" if p_cell == "X" else "ok"}, '
                              f'here {"X" if r["diverged"] else "ok"}{why}')
    ref_div = tab['reference']['diverged']
    ok = not differ and not ref_div and cells > 0
    msg = (f'{tab["scenario"]} ({tab.get("plant_options", {}).get("tire_model", "config")} tire): {cells} cells of '
           f'{", ".join(methods)} at 1-6 ms vs the paper\'s X pattern: '
           + ('identical' if not differ else 'differ in ' + '; '.join(differ))
           + (f'; the reference diverged: {ref_div}' if ref_div else ''))
    return _check(name, ok, float(len(differ)), 0.0, 'cells', f'SAE 953763 {paper_key} table', msg,
                  known=PATTERN_NOT_REPRODUCED)


def table_checks(R) -> list:
    """Tables 1-2: the paper's pattern with the steady (paper's) tire; the shipped default
    (transient tire, AB2 at 2 ms) holds on both manoeuvres."""
    out = []
    for key, pk, title in (('table2', 'step-steer', 'Table 2'), ('table1', 'bump-large', 'Table 1')):
        tab = R.get(key + TABLE_SUFFIX['steady'])
        if tab:
            out.append(pattern_check(tab, pk, f'{key}_pattern_steady_tire', stability=R.get('stability_steady')))
        tab = R.get(key)
        if tab:
            r = _row(tab, 'ab2', 0.002)
            ok = r is not None and not r['diverged']
            out.append(_check(f'{key}_default_ab2_2ms', ok, 0.0 if ok else 1.0, 0.0, 'X', 'the shipped default',
                              f'{title} ({tab["scenario"]}), transient tire, AB2 at 2 ms: '
                              + ('runs' if ok else f'diverged: {r and r["diverged"]}')))
    return out


def iso7401_checks(iso, ref, label, source, time_tol, overshoot_tol) -> list:
    """ISO 7401 yaw-rate response time, peak response time and overshoot of the plant vs a
    reference's metrics of the same manoeuvre."""
    out = []
    for key, what in (('yaw_rate_response_time', 'response time (90 %)'),
                      ('yaw_rate_peak_response_time', 'peak response time')):
        d = abs(iso[key] - ref[key])
        tol = time_tol if key == 'yaw_rate_response_time' else max(time_tol, TOL['iso7401_peak_time_s'])
        out.append(_check(f'iso7401_{key}_vs_{label}', d <= tol, d, tol, 's', f'ISO 7401; {source}',
                          f'ISO 7401 yaw-rate {what} {iso[key]:.3f} s vs {label} {ref[key]:.3f} s: '
                          f'{1e3 * d:.0f} ms (limit {1e3 * tol:.0f} ms)'))
    d = abs((iso['yaw_rate_overshoot'] or 0.0) - (ref['yaw_rate_overshoot'] or 0.0))
    out.append(_check(f'iso7401_yaw_overshoot_vs_{label}', d <= overshoot_tol, d, overshoot_tol, '-',
                      f'ISO 7401; {source}',
                      f'ISO 7401 yaw-rate overshoot {100 * (iso["yaw_rate_overshoot"] or 0):.1f} % vs {label} '
                      f'{100 * (ref["yaw_rate_overshoot"] or 0):.1f} % (limit +-{100 * overshoot_tol:g} points)'))
    return out


def reference_checks(R) -> list:
    """Every figure with an analytic or published counterpart, asserted (docs/VALIDATION.md)."""
    out = []
    s = R.get('static')
    if s:
        out.append(_check('static_loads', s['pass'], s['plant_vs_lever_max_rel'], TOL['static_loads_rel'], '-',
                          'lever rule', f'static wheel loads vs the lever rule: {100 * s["plant_vs_lever_max_rel"]:.3f} % '
                          f'(limit {100 * TOL["static_loads_rel"]:g} %)'))
    for key in ('absolute_bump', 'absolute_step_steer', 'absolute_step_steer_steady'):
        c = R.get(key)
        if c:
            out.append(_check(key, c.get('pass'), c.get('worst_pct_of_peak', float('nan')),
                              100 * TOL['absolute_vs_plant_peak'], '% of peak', 'absolute-coordinate DAE',
                              f'{c.get("scenario")}: plant vs absolute-coordinate DAE '
                              + (f'diverged: {c["diverged"]}' if c.get('diverged') else
                                 f'worst {c["worst_pct_of_peak"]:.2f} % of peak (limit 2 %): '
                                 + ', '.join(f'{k} {v["difference_pct_of_peak"]:.2f} %' for k, v in c['signals'].items()))))
    for name, v in (R.get('other_vehicles') or {}).items():
        out.append(_check(f'absolute_{name}', v.get('pass'), v.get('step_steer_worst_pct_of_peak') or float('nan'),
                          100 * TOL['absolute_vs_plant_peak'], '% of peak', 'absolute-coordinate DAE',
                          f'{name}: ' + (v.get('error') or f'static loads {v["static_plant_vs_absolute_max_rel"]:.1e}, '
                                         f'step steer worst {v["step_steer_worst_pct_of_peak"]:.2f} % of peak')))
    b = R.get('bicycle')
    if b and not b.get('diverged'):
        out.append(_check('steady_yaw_gain', b['pass'], b['gain_error_rel'], TOL['bicycle_gain_rel'], '-',
                          'linear bicycle (+ column compliance, roll steer/camber)',
                          f'steady yaw-rate gain {b["plant"]["yaw_rate_gain"]:.4f} 1/s vs bicycle '
                          f'{b["bicycle_with_roll"]["yaw_rate_gain"]:.4f}: {100 * b["gain_error_rel"]:.1f} % '
                          f'(limit {100 * TOL["bicycle_gain_rel"]:g} %)'))
        out += iso7401_checks(b['plant']['iso7401'], b['bicycle_iso7401'], 'bicycle',
                              'linear bicycle with tire lag (no column or roll dynamics)',
                              TOL['iso7401_vs_bicycle_s'], TOL['iso7401_overshoot_abs'])
    c = R.get('absolute_step_steer')
    if c and not c.get('diverged'):
        t, sw = c['_t'], c['_plant']['steering_wheel_angle']
        iso_p = iso7401_metrics(t, sw, c['_plant']['yaw_rate'], c['_plant']['ay'])
        iso_a = iso7401_metrics(t, c['_absolute']['steering_wheel_angle'], c['_absolute']['yaw_rate'],
                                c['_absolute']['ay'])
        c['iso7401'] = {'plant': iso_p, 'absolute': iso_a}
        out += iso7401_checks(iso_p, iso_a, 'absolute', 'absolute-coordinate DAE (same manoeuvre)',
                              TOL['iso7401_vs_absolute_s'], TOL['iso7401_overshoot_vs_absolute_abs'])
    u = R.get('understeer')
    if u and 'understeer_gradient_deg_per_g' in u:
        k, kb = u['understeer_gradient_deg_per_g'], u['bicycle_understeer_gradient_deg_per_g']
        e = abs(k - kb) / abs(kb)
        out.append(_check('iso4138_understeer_gradient', e <= TOL['understeer_gradient_rel'] and not u['diverged'], e,
                          TOL['understeer_gradient_rel'], '-', 'ISO 4138; bicycle + roll steer/camber',
                          f'ISO 4138 understeer gradient {k:.2f} deg/g vs bicycle {kb:.2f} deg/g: {100 * e:.1f} % '
                          f'(limit {100 * TOL["understeer_gradient_rel"]:g} %)'))
    r = R.get('ride')
    for axle in ('front', 'rear'):
        if isinstance(r, dict) and axle in r:
            d = r[axle]
            out.append(_check(f'ride_frequency_{axle}', d['frequency_error_rel'] < TOL['ride_frequency_rel'],
                              d['frequency_error_rel'], TOL['ride_frequency_rel'], '-', '2-DOF quarter car',
                              f'{axle} ride frequency {d["fn_hz"]:.3f} Hz vs quarter car {d["quarter_car_2dof_hz"]:.3f} Hz: '
                              f'{100 * d["frequency_error_rel"]:.1f} % (limit {100 * TOL["ride_frequency_rel"]:g} %)'))
            z = d['two_mode_fit']['modes'][0]['zeta']
            out.append(_check(f'ride_damping_{axle}', d['damping_error_rel'] < TOL['ride_damping_rel'],
                              d['damping_error_rel'], TOL['ride_damping_rel'], '-', '2-DOF quarter car',
                              f'{axle} ride damping ratio (two-mode fit) {z:.3f} vs quarter car '
                              f'{d["quarter_car_2dof_damping"]:.3f}: {100 * d["damping_error_rel"]:.1f} % '
                              f'(limit {100 * TOL["ride_damping_rel"]:g} %)'))
    return out


def _row(tab, method, step):
    """The row of a timing table for (method, step s), or None."""
    return next((x for x in tab['rows'] if x['method'] == method and abs(x['step'] - step) < 1e-12), None)


def _err(tab, m, h):
    r = _row(tab, m, h)
    if r is None or r['diverged'] or not r['error']:
        return None
    return r['error'][tab['signals'][0]]['max_pct']


def _notes(R):
    """Plain statements where the results differ from the paper's pattern, and why
    (generated from the numbers of this run)."""
    n = R['notes']
    for key, pk in (('table1', 'bump-large'), ('table2', 'step-steer')):
        tab = R.get(key)
        if not tab:
            continue
        xs = [f'{r["method"]}@{r["step"] * 1e3:g}ms' for r in tab['rows'] if r['diverged']]
        paper_x = [f'{m}@{h * 1e3:g}ms' for m, cells in paper.PAPER_TABLE[pk].items()
                   for h, c in zip(paper.PAPER_STEPS, cells) if c == 'X'
                   and _row(tab, m, h) is not None]
        if tab['reference']['diverged']:
            n.append(f'- {pk}: the fine reference itself diverges ({tab["reference"]["diverged"]}); this is a '
                     'configuration limit (suspension travel beyond the surrogate fit range / bump stops too soft '
                     'for the obstacle), not an integrator effect, so the table cannot reproduce the paper.')
        if xs != paper_x:
            n.append(f'- {pk}: runs that diverge here: {", ".join(xs) or "none"}; in the paper: '
                     f'{", ".join(paper_x) or "none"}. The paper\'s limits come from its stiffest modes '
                     '(tire slip without transient states, wheel spin). This plant\'s tire has relaxation-length '
                     'states with a carcass damper and the plant treats the stiff brake/spin terms semi-implicitly, '
                     'which moves the explicit methods\' stability limits to other step sizes. Not tuned to match.')
    for key, pk in (('table1_steady', 'bump-large'), ('table2_steady', 'step-steer')):
        tab, st = R.get(key), R.get('stability_steady')
        if not tab or not st:
            continue
        for m in ('euler', 'ab2', 'ab3'):
            for h, cell in zip(paper.PAPER_STEPS, paper.PAPER_TABLE[pk][m]):
                r = _row(tab, m, h)
                if r is None or (cell == 'X') == bool(r['diverged']):
                    continue
                # the linearisation is of the step steer (Table 2)
                lin = st['prediction'].get(f'{m}@{h * 1e3:g}ms') if pk == 'step-steer' else None
                if r['diverged'] and lin is None:
                    why = f'diverged ({r["diverged"]})'
                elif r['diverged']:
                    why = (f'diverged ({r["diverged"]}) although the linearised step steer is stable: a large '
                           'transient of this manoeuvre leaves the region' if lin else
                           f'diverged ({r["diverged"]}), linearly unstable as predicted')
                else:
                    e = r['error'][tab['signals'][0]]['max_pct'] if r['error'] else float('nan')
                    why = (f'linearly unstable but bounded (error {e:.3g} % of peak): the unstable mode saturates '
                           'at the friction limit instead of growing to a ModelDiverged' if lin is False else
                           f'linearly stable here (error {e:.3g} % of peak): the stiffest damped mode of this '
                           'plant is slower than the paper\'s')
                n.append(f'- {pk}, steady tire, {m} at {h * 1e3:g} ms: paper {"X" if cell == "X" else "ok"}; {why}.')
    for key in ('table1', 'table1b'):
        tab = R.get(key)
        e = tab and _err(tab, 'euler', 0.002)
        e2 = tab and _err(tab, 'ab2', 0.002)
        if e and e2 and e > 5.0:
            n.append(f'- {tab["scenario"]}: Euler is far less accurate than in the paper (pitch error {e:.0f} % of '
                     f'peak at 2 ms vs {e2:.1f} % for AB2; the paper calls Euler and AB2 at 2 ms stable and '
                     'accurate on the bump). Euler is first order; most likely the weakly damped fast modes excited '
                     'by the bump (wheel hop ~11 Hz, steering column, tire carcass), where |1 + h lambda| is close to '
                     '1, let its amplitude error accumulate (not isolated further here). The paper gives plots, not '
                     'error numbers, so this comparison is qualitative.')
    t2 = R.get('table2')
    if t2:
        e_eu = [_err(t2, 'euler', h) for h in (0.001, 0.002, 0.004)]
        e_rk = [_err(t2, 'rk4', h) for h in (0.001, 0.002, 0.004)]
        e_ab = [_err(t2, 'ab2', h) for h in (0.001, 0.002, 0.004)]
        if all(e is not None for e in e_eu + e_rk + e_ab):
            n.append('- Table 2 errors: Euler and RK4 have almost the same error at every step '
                     f'({e_eu[-1]:.2g} % vs {e_rk[-1]:.2g} % at 4 ms), growing linearly with h, while AB2 has '
                     f'{e_ab[-1]:.2g} %. The steering ramp (200 deg/s) is applied as a zero-order hold per step, '
                     'i.e. delayed by h/2 on average: an O(h) input error common to every single-step method that '
                     'swamps RK4\'s own O(h^4). The Adams-Bashforth formulas combine f(x_n) (re-evaluated with the '
                     'new input) and f(x_n-1) (old input) and so effectively apply the input at mid-step, which '
                     'cancels most of that lag. The integrators\' own orders are measured with constant inputs '
                     '(section 3b). A first-order hold of the inputs inside a step would remove the effect.')
