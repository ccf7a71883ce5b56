"""Peer model: CommonRoad's multi-body vehicle model (PyPI ``commonroad-vehicle-models``,
``vehiclemodels.vehicle_dynamics_mb``, parameter set 2 = BMW 320i) on the same step steer
as the plant running ``bmw320i_commonroad.yaml`` (the same car's masses, inertias,
springs, dampers, tracks from that parameter set; hardpoints and Gim tire parameters are
plausible values there, CommonRoad uses its own Pacejka tire).

The two models take different inputs: CommonRoad steers the front road wheels directly
(input = steering rate), the plant turns a steering wheel through a compliant column. So
the peer is driven with the plant's own mean front road-wheel angle history, and holds
its speed with a proportional acceleration command. SI units. Optional: everything here
returns None when the package is not installed.
"""

from __future__ import annotations


import numpy as np


def available() -> bool:
    try:
        import vehiclemodels  # noqa: F401
    except Exception:
        return False
    return True


def cornering_stiffness(fz: float) -> float:
    """dFy/dalpha (N/rad) of CommonRoad's parameter-set-2 Pacejka tire at load fz (N)."""
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
    import vehiclemodels.utils.tire_model as tm
    p = parameters_vehicle2()
    d = 1e-4
    fp = tm.formula_lateral(d, 0.0, fz, p.tire)[0]
    fm = tm.formula_lateral(-d, 0.0, fz, p.tire)[0]
    return float((fp - fm) / (2 * d))


def simulate(t, delta, speed, kp_speed=2.0):
    """Run the MB model on road-wheel angle history delta(t) at constant target speed.
    Returns dict of arrays: yaw_rate, ay, roll, vx, delta, plus the parameters used."""
    from scipy.integrate import solve_ivp
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb
    p = parameters_vehicle2()
    t = np.asarray(t, float)
    delta = np.asarray(delta, float)
    ddelta = np.gradient(delta, t)
    x0 = init_mb([0.0, 0.0, float(delta[0]), float(speed), 0.0, 0.0, 0.0], p)

    def u_of(ti, x):
        i = min(len(t) - 1, max(0, int(np.searchsorted(t, ti) - 1)))
        return [float(ddelta[i]), kp_speed * (speed - x[3])]

    def f(ti, x):
        return vehicle_dynamics_mb(list(x), u_of(ti, x), p)

    sol = solve_ivp(f, (t[0], t[-1]), x0, t_eval=t, method='LSODA', rtol=1e-7, atol=1e-9,
                    max_step=float(np.median(np.diff(t))))
    X = sol.y
    ay = np.zeros(len(sol.t))
    for i, ti in enumerate(sol.t):
        fx = vehicle_dynamics_mb(list(X[:, i]), u_of(ti, X[:, i]), p)
        ay[i] = fx[10] + X[3, i] * X[5, i]
    return {'t': sol.t, 'yaw_rate': X[5], 'ay': ay, 'roll': X[6], 'vx': X[3], 'delta': X[2],
            'success': bool(sol.success), 'mass': p.m, 'a': p.a, 'b': p.b, 'I_z': p.I_z}


def compare(steer_angle=None, duration=5.0, integrator='ab2', step=0.002, log=print) -> dict | None:
    """Step steer of the plant with bmw320i_commonroad.yaml vs the CommonRoad MB model fed
    with the plant's front road-wheel angle. Steady values from the last second."""
    if not available():
        log('  CommonRoad vehiclemodels not installed: peer comparison skipped')
        return None
    from ..model import load_vehicle_config
    from . import paper
    from . import references as refs
    cfg = load_vehicle_config('bmw320i_commonroad')
    V = 80.0 / 3.6
    if steer_angle is None:
        steer_angle = paper.find_steer_angle(cfg, max_runs=3, tol=0.03, log=log)['angle']
    sc = paper.scenario('step-steer', steer_angle, duration)
    steer_hist = []
    from ..model.scenarios import run_scenario
    res = run_scenario(sc, cfg, integrator, step,
                       on_step=lambda m, c: steer_hist.append(float(np.mean(m.outputs.steer_angle[:2]))))
    if res.diverged:
        return {'diverged': res.diverged}
    delta = np.concatenate(([0.0], steer_hist))[:len(res.time)]
    peer = simulate(res.time, delta, V)
    last = res.time >= res.time[-1] - 1.0
    d_ss = float(np.mean(delta[last]))
    out = {'steering_wheel_angle': steer_angle, 'road_wheel_angle_steady': d_ss}
    for name, sig in (('plant', res.signals), ('commonroad_mb', peer)):
        r = float(np.mean(np.asarray(sig['yaw_rate'])[last]))
        ay = float(np.mean(np.asarray(sig['ay'])[last]))
        roll = float(np.mean(np.asarray(sig['roll'])[last]))
        iso = refs_iso(res.time, delta, np.asarray(sig['yaw_rate']), np.asarray(sig['ay']))
        out[name] = {'steady_yaw_rate': r, 'steady_lateral_acceleration': ay, 'steady_roll': roll,
                     'yaw_rate_per_road_wheel_angle': r / d_ss if d_ss else None,
                     'peak_yaw_rate': float(np.max(np.abs(sig['yaw_rate']))), 'iso7401': iso}
    fz = refs.static_loads_lever(cfg)
    out['cornering_stiffness_per_tire'] = {
        'plant_gim': [float(cfg['axles']['front']['tire']['cornering_stiffness']),
                      float(cfg['axles']['rear']['tire']['cornering_stiffness'])],
        'commonroad_pacejka': [cornering_stiffness(fz[0]), cornering_stiffness(fz[2])]}
    mp = refs.mass_properties(cfg)
    L = mp['wheelbase']
    # neutral-steer kinematic yaw rate for reference
    out['kinematic_yaw_rate'] = V * d_ss / L
    out['_t'] = res.time
    out['_plant'] = {k: res.signals[k] for k in ('yaw_rate', 'ay', 'roll')}
    out['_peer'] = {k: peer[k] for k in ('yaw_rate', 'ay', 'roll')}
    log(f'  CommonRoad MB vs plant (bmw320i): steady yaw rate {out["commonroad_mb"]["steady_yaw_rate"]:.4f} vs '
        f'{out["plant"]["steady_yaw_rate"]:.4f} rad/s, a_y {out["commonroad_mb"]["steady_lateral_acceleration"]:.3f} vs '
        f'{out["plant"]["steady_lateral_acceleration"]:.3f} m/s^2, roll {out["commonroad_mb"]["steady_roll"]:.4f} vs '
        f'{out["plant"]["steady_roll"]:.4f} rad; C_alpha front Gim {out["cornering_stiffness_per_tire"]["plant_gim"][0]:.0f} '
        f'vs Pacejka {out["cornering_stiffness_per_tire"]["commonroad_pacejka"][0]:.0f} N/rad')
    return out


def refs_iso(t, delta, r, ay):
    from ..model.scenarios import iso7401_metrics
    return iso7401_metrics(t, delta, r, ay)
