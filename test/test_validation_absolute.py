"""Absolute-coordinate (Cartesian DAE) reference vs the super-element plant.

Tolerance: every compared signal within 2 % of its peak excursion, on the section-4 bump
(CG displacement, pitch, vertical acceleration) and a step steer (yaw rate, lateral
acceleration, roll). Both models share only the force laws; a wrong B matrix or D term
in the plant shows up here. The default car (MacPherson) on the bump and in the step steer is
compared by `vehicle-sim validate --quick` and asserted in test_validation_cli.test_quick_run
(the same comparison, run once per suite); here the other suspension types.
"""
import pytest

from vehicle_sim.model import load_vehicle_config
from vehicle_sim.validation import paper
from vehicle_sim.validation.report import TOL, compare_absolute

pytestmark = pytest.mark.slow


@pytest.mark.parametrize('name, integrator', [
    ('sedan_trailing_arm', ('ab2', 0.001)),       # semi-trailing-arm variant
    ('sedan_double_wishbone', ('ab2', 0.001)),    # double-wishbone variant
])
def test_step_steer(name, integrator):
    c = compare_absolute(load_vehicle_config(name), paper.scenario('step-steer', 0.35, duration=2.0),
                         0.35, integrator, ('yaw_rate', 'ay', 'roll'), log=lambda *a: None)
    assert not c.get('diverged'), c
    for s, v in c['signals'].items():
        assert v['difference_pct_of_peak'] < 100 * TOL['absolute_vs_plant_peak'], (s, v)
