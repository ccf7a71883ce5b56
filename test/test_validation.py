"""Validation checks against independent references (quick-sized runs; file < 2 min).

Tolerances (stated here and in vehicle_sim/validation/report.py TOL):
* static wheel loads: plant vs lever rule on the CG within 0.5 %, plant vs the
  absolute-coordinate DAE within 0.01 %;
* steady yaw-rate gain in the linear range (0.05 rad steering wheel at 80 km/h): within
  10 % of the linear bicycle model (column compliance + roll steer/camber);
* ride frequency of the free bounce decay within 5 % of the (2-DOF) quarter car, its
  damping ratio (two-mode fit) within 15 %;
* observed convergence orders (slope of log RMS error vs log h, 2-1-0.5 ms) on a
  constant-input step steer: euler 1 +- 0.4, ab2 2 +- 0.3, ab3 3 +- 0.4, rk4 4 +- 1.0
  (RK4 reads ~3.2-3.5: the right-hand side has kinks -- damper-table knees at 0.05/0.1 m/s,
  tire friction limits -- each costing an O(h^2) local error; see docs/VALIDATION.md).
"""
import numpy as np
import pytest

from vehicle_sim.model import load_vehicle_config
from vehicle_sim.validation import paper, references as refs
from vehicle_sim.validation.absolute import AbsoluteVehicle
from vehicle_sim.validation.report import TOL, check_bicycle, check_ride, check_static


@pytest.fixture(scope='module')
def cfg():
    return load_vehicle_config('sedan_macpherson')


@pytest.fixture(scope='module')
def ref(cfg):
    r = AbsoluteVehicle(cfg)
    r.static_equilibrium()
    return r


def test_absolute_constraints_consistent(ref):
    """Phi = 0 at design, G = dPhi/dY and gamma = -(dG/dt) Y by finite differences."""
    x = ref.initial_state(20.0)
    rng = np.random.default_rng(1)
    x[ref.i_w] += 0.3 * rng.standard_normal(3 * ref.nb)
    x[ref.i_thd] += rng.standard_normal(ref.ns)
    x[ref.i_v] += 0.5 * rng.standard_normal(3 * ref.nb)
    phi, G, gam = ref.constraints(x)
    assert np.max(np.abs(phi)) < 1e-10
    assert np.linalg.matrix_rank(G) == ref.nc
    assert ref.nv - ref.nc == 15                       # the paper's 15 DOF
    Y = np.concatenate([np.column_stack((x[ref.i_v].reshape(-1, 3), x[ref.i_w].reshape(-1, 3))).ravel(),
                        x[ref.i_thd]])
    eps = 1e-6
    dphi_num = (ref.constraints(ref.displace(x, eps * Y))[0] - ref.constraints(ref.displace(x, -eps * Y))[0]) / (2 * eps)
    np.testing.assert_allclose(dphi_num, G @ Y, atol=1e-7)
    # d/dt (G Y) at fixed Y along the motion = -gamma
    f = ref.derivative(0.0, x)
    h = 1e-6
    xp, xm = x + h * f, x - h * f
    for xx, y in ((xp, x), (xm, x)):
        xx[ref.i_v], xx[ref.i_w], xx[ref.i_thd] = y[ref.i_v], y[ref.i_w], y[ref.i_thd]
    Gd = (ref.constraints(xp)[1] - ref.constraints(xm)[1]) / (2 * h)
    np.testing.assert_allclose(Gd @ Y, -gam, atol=1e-5 * max(1.0, np.max(np.abs(gam))))


@pytest.mark.parametrize('name', ['sedan_macpherson', 'sedan_trailing_arm', 'sedan_double_wishbone',
                                  'bmw320i_commonroad'])
def test_static_loads(name):
    c = load_vehicle_config(name)
    r = AbsoluteVehicle(c)                             # own instance (0.2 s): others share `ref`
    r.static_equilibrium()
    assert r.nv - r.nc == 15
    s = check_static(c, r)
    assert s['plant_vs_lever_max_rel'] < TOL['static_loads_rel'] and s['pass'], s
    assert s['plant_vs_absolute_max_rel'] < 1e-4, s
    assert abs(s['total_weight'] - refs.mass_properties(c)['mass'] * 9.80665) < 1e-6 * s['total_weight']


def test_bicycle_linear_range(cfg, ref):
    b = check_bicycle(cfg, ref, angle=0.05, duration=3.0, log=lambda *a: None)
    assert not b.get('diverged')
    assert b['gain_error_rel'] < TOL['bicycle_gain_rel'], (b['plant']['yaw_rate_gain'],
                                                          b['bicycle_with_roll']['yaw_rate_gain'])
    # the rigid-steering bicycle is much less understeering: the corrections matter
    assert b['bicycle_rigid_steering']['yaw_rate_gain'] > b['plant']['yaw_rate_gain']


def test_ride_frequency(cfg, ref):
    r = check_ride(cfg, ref, log=lambda *a: None)
    assert not r.get('diverged')
    for axle in ('front', 'rear'):
        assert r[axle]['frequency_error_rel'] < TOL['ride_frequency_rel'], (axle, r[axle])
        assert r[axle]['damping_error_rel'] < TOL['ride_damping_rel'], (axle, r[axle]['two_mode_fit'])


def test_quarter_car_formula_vs_two_dof(cfg, ref):
    """Ride-rate formula and the exact 2-DOF quarter-car eigenvalue agree (unsprung light)."""
    q = refs.quarter_car(cfg, ref)
    for axle in ('front', 'rear'):
        f1, f2 = q[axle]['ride_frequency_hz'], q[axle]['two_dof_body_frequency_hz']
        assert abs(f1 - f2) < 0.03 * f2
        assert 0.8 < q[axle]['motion_ratio_spring'] <= 1.05


def test_free_decay_analysis():
    t = np.linspace(0, 5, 5001)
    wn, z = 2 * np.pi * 1.3, 0.25
    wd = wn * np.sqrt(1 - z * z)
    d = refs.free_decay(t, np.exp(-z * wn * t) * np.cos(wd * t))
    assert abs(d['fn_hz'] - 1.3) < 0.01 and abs(d['zeta'] - z) < 0.01


def test_convergence_orders(cfg):
    # 2-1-0.5 ms: every method inside its stability region (AB3's ends near 4 ms with the
    # load-dependent tire stiffness), so the errors are in their asymptotic range
    c = paper.convergence(cfg, duration=0.4, steps=(0.002, 0.001, 0.0005), reference=('rk4', 0.000125),
                          log=lambda *a: None)
    expect = {'euler': (1.0, 0.4), 'ab2': (2.0, 0.3), 'ab3': (3.0, 0.4), 'rk4': (4.0, 1.0)}
    for m, (p, tol) in expect.items():
        order = c[m]['order']
        assert order is not None and abs(order - p) < tol, (m, c[m])


def test_reference_starts_in_steady_straight_running(ref):
    """The reference's own initial state at 80 km/h: every body moves horizontally (world z
    velocity 0), each wheel free rolls on its own effective radius (longitudinal slip 0, so
    |Fx| is only the rolling-resistance share, < 1 % of the load) and the chassis has no
    heave acceleration beyond the drag of the unpowered car (< 0.05 m/s^2)."""
    x = ref.initial_state(80 / 3.6)
    v = x[ref.i_v].reshape(-1, 3)
    assert np.max(np.abs(v[:, 2])) == 0.0
    ev = ref.evaluate(0.0, x, None)
    tr = ev['tire']
    slip = tr.effective_rolling_radius * ev['spin_abs'] - np.einsum('ki,ki->k', v[ref.wheel_host], ev['contact_forward'])
    assert np.max(np.abs(slip)) < 1e-9
    assert np.max(np.abs(tr.fx) / tr.fz) < 0.01
    az = ev['acc'][6 * ref.chassis + 2]
    assert abs(az) < 0.05, az


def test_stability_regions_have_the_textbook_real_axis_limits():
    """h lambda on the negative real axis: Euler stable to -2, AB2 to -1, AB3 to -6/11,
    RK4 to -2.785 (THEORY.md); just inside passes, just outside fails."""
    for method, limit in (('euler', 2.0), ('ab2', 1.0), ('ab3', 6.0 / 11.0), ('rk4', 2.785)):
        assert paper.in_stability_region(-0.99 * limit, method), method
        assert not paper.in_stability_region(-1.01 * limit, method), method


def test_pattern_check_names_each_cell_that_differs_from_the_paper():
    """A table whose Euler survives 3 ms (the paper: X) fails the pattern check, naming that cell."""
    from vehicle_sim.validation.report import pattern_check
    rows = [{'method': m, 'step': h, 'diverged': 'x' if c == 'X' else None}
            for m, cells in paper.PAPER_TABLE['step-steer'].items() if m in ('euler', 'ab2', 'ab3')
            for h, c in zip(paper.PAPER_STEPS, cells)]
    tab = {'scenario': 'step-steer', 'rows': rows, 'reference': {'diverged': None}}
    assert pattern_check(tab, 'step-steer', 't')['pass']
    rows[2]['diverged'] = None                              # euler at 3 ms
    c = pattern_check(tab, 'step-steer', 't')
    assert not c['pass'] and 'euler 3 ms paper X, here ok' in c['message']
