"""Mutation test (issue 12): the validation catches each physics defect put back on purpose.

For defects 1, 2, 3 and 6 one validation check (vehicle_sim/validation/checks.py) passes on
the shipped plant and fails, naming the defect, when ``VehicleModel(...,
reinstate_defects=(name,))`` puts it back. Both halves are asserted: a check that cannot pass
proves nothing, one that cannot fail neither. The reference runs (absolute-coordinate DAE)
are shared by a check's two halves, so each defect costs one reference run (a few s).
Tolerances: checks.CHECK_TOL (docs/VALIDATION.md).
"""
import inspect

import pytest

from vehicle_sim.model import VehicleModel, load_vehicle_config
from vehicle_sim.validation import checks

pytestmark = pytest.mark.skipif('reinstate_defects' not in inspect.signature(VehicleModel).parameters,
                                reason='this plant has no reinstate_defects switch yet')

QUIET = {'log': lambda *a: None}

#: defect switch -> (the check that must catch it, words its failure message must contain)
CASES = {
    'relative_spin': (checks.free_rolling_bump, ('defect 1', 'absolute spin')),
    'frozen_surrogate': (checks.beyond_fit_range, ('defect 2', 'fit range')),
    'step_dependent': (checks.step_independence, ('defect 3', 'step size')),
    'drive_reaction_on_carrier': (checks.drive_reaction, ('defect 6', 'drive-shaft reaction')),
}


@pytest.fixture(scope='module')
def cfg():
    # the front-drive MacPherson car: inboard differential, free-rolling rear axle
    c = load_vehicle_config('sedan_macpherson')
    assert c['powertrain']['differential'] == 'inboard' and c['powertrain']['drive'] == 'fwd'
    return c


@pytest.mark.parametrize('defect', list(CASES))
def test_each_check_passes_on_the_shipped_plant_and_fails_naming_its_defect(cfg, defect):
    check, words = CASES[defect]
    ok = check(cfg, **QUIET)
    assert ok['pass'], f'{check.__name__} fails on the shipped plant: {ok["message"]}'
    bad = check(cfg, reinstate_defects=(defect,), **QUIET)
    assert not bad['pass'], f'{check.__name__} does not catch {defect}: {bad["message"]}'
    for w in words:
        assert w in bad['message'], (w, bad['message'])
