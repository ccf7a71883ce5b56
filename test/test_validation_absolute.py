"""Absolute-coordinate (Cartesian DAE) reference vs the super-element plant.

Tolerance: every compared signal within 2 % of its peak excursion, on the section-4 bump
(CG displacement, pitch, vertical acceleration) and a step steer (yaw rate, lateral
acceleration, roll). Both models share only the force laws; a wrong B matrix or D term
in the plant shows up here.
"""
import pytest

from vehicle_sim.model import load_vehicle_config
from vehicle_sim.validation import paper
from vehicle_sim.validation.report import TOL, compare_absolute

pytestmark = pytest.mark.slow


@pytest.fixture(scope='module')
def cfg():
    return load_vehicle_config('sedan_macpherson')


def test_bump_section4(cfg):
    c = compare_absolute(cfg, paper.scenario('bump', duration=1.4), 0.0, ('rk4', 0.002),
                         ('z', 'pitch', 'az'), log=lambda *a: None)
    assert not c.get('diverged'), c
    for s, v in c['signals'].items():
        assert v['difference_pct_of_peak'] < 100 * TOL['absolute_vs_plant_peak'], (s, v)
    assert c['max_constraint_violation'] < 1e-6


@pytest.mark.parametrize('name, integrator', [
    ('sedan_macpherson', ('rk4', 0.002)),
    ('sedan_trailing_arm', ('ab2', 0.001)),       # semi-trailing-arm variant
    ('sedan_double_wishbone', ('ab2', 0.001)),    # double-wishbone variant
])
def test_step_steer(name, integrator):
    c = compare_absolute(load_vehicle_config(name), paper.scenario('step-steer', 0.35, duration=2.0),
                         0.35, integrator, ('yaw_rate', 'ay', 'roll'), log=lambda *a: None)
    assert not c.get('diverged'), c
    for s, v in c['signals'].items():
        assert v['difference_pct_of_peak'] < 100 * TOL['absolute_vs_plant_peak'], (s, v)
