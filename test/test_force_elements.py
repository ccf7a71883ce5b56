"""Coil springs, dampers, stops, anti-roll bar, rotational spring-damper, steering column."""

import copy

import numpy as np
import pytest

from vehicle_sim.model import load_vehicle_config
from vehicle_sim.model.force_elements import (AntiRollBar, PiecewiseLinear, RotationalSpringDamper,
                                              SuspensionForces, per_corner)
from vehicle_sim.model.steering import SteeringSystem


@pytest.fixture(scope='module')
def cfg():
    return load_vehicle_config('sedan_macpherson')


@pytest.fixture(scope='module')
def sf(cfg):
    return SuspensionForces.from_config(cfg)


def test_per_corner_order(cfg):
    c = copy.deepcopy(cfg)
    c['axles']['front']['suspension']['spring']['rate'] = 1.0
    c['axles']['rear']['suspension']['spring']['rate'] = 2.0
    assert list(per_corner(c, 'suspension', 'spring', 'rate')) == [1.0, 1.0, 2.0, 2.0]
    with pytest.raises(KeyError, match='axles.front.suspension.nope'):
        per_corner(c, 'suspension', 'nope')


def test_spring_force_sign_and_rate(cfg, sf):
    free = sf.free_length
    out = np.zeros(4)
    assert sf.spring_force(free - 0.01, out) is out
    assert np.allclose(out, sf.spring_rate * 0.01)            # compressed pushes apart
    sf.spring_force(free + 0.01, out)
    assert np.all(out < 0)
    assert sf.spring_rate[0] == cfg['axles']['front']['suspension']['spring']['rate']


def test_damper_tables_and_extrapolation(cfg, sf):
    bump = cfg['axles']['front']['suspension']['damper']['bump']
    reb = cfg['axles']['front']['suspension']['damper']['rebound']
    design = np.full(4, 0.5)
    out = np.zeros(4)
    v = bump['velocities'][1]
    sf.damper_force(design, design, np.full(4, -v), out)       # compression at a table point
    assert out[0] == pytest.approx(bump['forces'][1])
    v = reb['velocities'][1]
    sf.damper_force(design, design, np.full(4, v), out)
    assert out[0] == pytest.approx(-reb['forces'][1])
    # beyond the table: last slope
    vl, fl = reb['velocities'][-1], reb['forces'][-1]
    slope = (fl - reb['forces'][-2]) / (vl - reb['velocities'][-2])
    sf.damper_force(design, design, np.full(4, vl + 1.0), out)
    assert out[0] == pytest.approx(-(fl + slope))


def test_damper_is_dissipative(sf):
    design = np.full(4, 0.5)
    out = np.zeros(4)
    for rate in np.linspace(-3, 3, 61):
        sf.damper_only(np.full(4, rate), out)
        assert np.all(out * rate <= 0.0)
        sf.damper_force(design, design, np.full(4, rate), out)  # no stop engaged at design
        assert np.all(out * rate <= 0.0)
    sf.damper_only(np.zeros(4), out)
    assert np.all(out == 0.0)


def test_bump_and_rebound_stops_progressive(cfg, sf):
    bs = cfg['axles']['front']['suspension']['bump_stop']
    rs = cfg['axles']['front']['suspension']['rebound_stop']
    design = np.full(4, 0.5)
    out = np.zeros(4)
    sf.stop_force(design - 0.5 * bs['clearance'], design, out)
    assert np.all(out == 0.0)                                 # inside the clearance
    forces = []
    for x in (0.005, 0.010, 0.015):                          # evenly spaced: linear is not enough
        sf.stop_force(design - bs['clearance'] - x, design, out)
        assert out[0] == pytest.approx(bs['rate'] * x + bs.get('cubic_rate', 0.0) * x ** 3)
        forces.append(out[0])
    assert forces[2] - forces[1] > forces[1] - forces[0] > 0.0    # progressive
    sf.stop_force(design + rs['clearance'] + 0.01, design, out)
    assert out[0] < 0 and out[0] == pytest.approx(-(rs['rate'] * 0.01 + rs.get('cubic_rate', 0.0) * 1e-6))


def test_piecewise_linear_completion_and_errors():
    p = PiecewiseLinear([0.1, 0.3], [100.0, 200.0])           # missing (0, 0) is added
    assert p(0.0) == 0.0 and p(0.05) == pytest.approx(50.0) and p(0.5) == pytest.approx(300.0)
    with pytest.raises(ValueError):
        PiecewiseLinear([0.0, 0.0], [1.0, 2.0])
    with pytest.raises(ValueError):
        PiecewiseLinear([0.0, 1.0], [1.0])


def test_antiroll_bar(cfg):
    # the shipped sedan has no rear bar: give it one, different from the front, so a rear
    # half that reads the front rate (or the front travels) fails
    cfg = copy.deepcopy(cfg)
    k = cfg['axles']['front']['suspension']['antiroll_bar']['rate']
    kr = 0.25 * k
    cfg['axles']['rear']['suspension']['antiroll_bar'] = {'rate': kr}
    bar = AntiRollBar.from_config(cfg)
    # front: left 20 mm in bump; rear: right 10 mm in bump, left 6 mm in rebound
    left, right = bar.forces(np.array([0.02, -0.006]), np.array([0.0, 0.01]))
    assert left[0] == pytest.approx(-k * 0.02) and right[0] == pytest.approx(k * 0.02)
    assert left[1] == pytest.approx(kr * 0.016) and right[1] == pytest.approx(-kr * 0.016)
    assert bar.energy([0.02, -0.006], [0.0, 0.01]) == pytest.approx(
        0.5 * k * 0.02 ** 2 + 0.5 * kr * 0.016 ** 2)
    # equal travel (pure heave): no force
    left, right = bar.forces(np.array([0.03, 0.01]), np.array([0.03, 0.01]))
    assert np.all(left == 0.0) and np.all(right == 0.0)


def test_rotational_spring_damper():
    e = RotationalSpringDamper(100.0, 2.0)
    assert e.torque(0.1, 0.0) == pytest.approx(-10.0)
    assert e.torque(0.0, -1.0) == pytest.approx(2.0)
    with pytest.raises(ValueError):
        RotationalSpringDamper(-1.0, 0.0)


def test_steering_column(cfg):
    s = SteeringSystem.from_config(cfg)
    st = cfg['steering']
    assert s.pinion_radius == st['pinion_radius']
    # pinion lagging a left steering-wheel input is pulled left (+)
    assert s.column_torque(0.5, 0.0, 0.4, 0.0) == pytest.approx(st['column_stiffness'] * 0.1)
    assert s.column_torque(0.0, 0.0, 0.0, 1.0) == pytest.approx(-st['column_damping'])
    # beyond the lock the steering-wheel angle is clamped
    lock = st['steering_wheel_lock']
    assert s.column_torque(lock + 5.0, 3.0, 0.0, 0.0) == pytest.approx(st['column_stiffness'] * lock)
    assert s.pinion_equivalent_inertia == pytest.approx(st['pinion_inertia'] + st['rack_mass'] * st['pinion_radius'] ** 2)
    ev = s.column_eigenvalues()
    assert np.all(ev.real < 0) and np.max(np.abs(ev)) * 0.002 < 0.5   # benign at 2 ms
