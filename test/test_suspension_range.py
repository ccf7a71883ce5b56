"""The suspension surrogates cover the physical travel, and beyond their fit range the
kinematics are extended consistently (issue 12, defect 2): never a frozen value with a
live derivative; far beyond, the run stops with a clear ModelDiverged."""

import numpy as np
import pytest

from vehicle_sim.model import ModelDiverged, VehicleModel
from vehicle_sim.model.stages import GRAVITY

VEHICLES = ("sedan_macpherson", "sedan_trailing_arm", "sedan_double_wishbone", "bmw320i_commonroad")
STOP_LOAD_FACTOR = 3.0       # "until the stop carries several times the static load"


@pytest.fixture(scope="module", params=VEHICLES)
def model(request):
    return VehicleModel(request.param)


def _channels(model, corner, x0):
    """Compiled surrogate channels (val, d1) of `corner` with its travel variable at x0."""
    x = model.state
    i = model.L.var[corner, 0]
    x[model.L.q.start + i] = x0
    model._derivative(x, np.zeros_like(x))
    return model._dv.sur_val[corner].copy(), model._dv.sur_d1[corner].copy()


@pytest.mark.parametrize("corner", [0, 2])
def test_fit_range_reaches_past_bump_stop_engagement_to_several_static_loads(model, corner):
    """At the bump end of the travel fit range the bump stop is engaged and carries at
    least 3 x the static wheel load (referred to the wheel by the damper's motion ratio);
    at the rebound end the rebound stop is engaged."""
    sf = model.suspension_forces
    lo, hi = model.surrogates.lo[corner, 0], model.surrogates.hi[corner, 0]
    static = model.m_total * GRAVITY / 4.0 * 0.5      # lower bound of a corner's share: 1/8 of the weight
    static = max(static, float(model.outputs.tire_normal_load[corner]))
    val, d1 = _channels(model, corner, hi)
    e = val[15:18] - model.damper_upper[corner]
    length = np.linalg.norm(e)
    compression = model.damper_design_length[corner] - length
    over = compression - sf.bump_clearance[corner]
    assert over > 0.0, "bump stop not engaged at the end of the fit range"
    stop = sf.bump_rate[corner] * over + sf.bump_cubic[corner] * over ** 3
    ratio = abs(e @ d1[15:18, 0]) / length            # damper length per wheel travel
    assert stop * ratio >= STOP_LOAD_FACTOR * static, (stop * ratio, static)
    val, _ = _channels(model, corner, lo)
    extension = np.linalg.norm(val[15:18] - model.damper_upper[corner]) - model.damper_design_length[corner]
    assert extension > sf.rebound_clearance[corner], "rebound stop not engaged at the droop end"


@pytest.mark.parametrize("corner", [0, 2])
def test_beyond_the_fit_range_value_and_derivative_belong_to_one_function(model, corner):
    """Past the fit range the channel values change with the travel at the rate the
    first derivative reports (central difference, 1e-6 of the channel's scale: the
    extension is linear, so the difference is exact up to rounding)."""
    hi = model.surrogates.hi[corner, 0]
    for x0 in (hi + 0.01, hi + 0.03):
        e = 1e-5
        vp, _ = _channels(model, corner, x0 + e)
        vm, _ = _channels(model, corner, x0 - e)
        _, d1 = _channels(model, corner, x0)
        fd = (vp - vm) / (2 * e)
        assert np.allclose(fd, d1[:, 0], rtol=0, atol=1e-6), np.max(np.abs(fd - d1[:, 0]))
        assert np.max(np.abs(d1[:12, 0])) > 0.1          # the wheel centre still moves


def test_the_frozen_surrogate_defect_fails_that_check():
    """The check above can fail: with defect 2 reinstated the value is frozen at the
    boundary while the derivative stays live."""
    m = VehicleModel("sedan_macpherson", reinstate_defects=("frozen_surrogate",))
    hi = m.surrogates.hi[0, 0]
    vp, _ = _channels(m, 0, hi + 0.02 + 1e-5)
    vm, _ = _channels(m, 0, hi + 0.02 - 1e-5)
    _, d1 = _channels(m, 0, hi + 0.02)
    assert np.allclose(vp, vm)                            # frozen
    assert np.max(np.abs(d1[:3, 0])) > 0.5                # ... with a live derivative


def test_far_beyond_the_fit_range_the_run_stops_with_a_clear_message():
    m = VehicleModel("sedan_macpherson")
    i = m.L.var[0, 0]
    x = m._x
    x[m.L.q.start + i] = m.surrogates.hi[0, 0] + 0.6 * (m.surrogates.hi[0, 0] - m.surrogates.lo[0, 0])
    m._dv.x_eval_valid = False
    with pytest.raises(ModelDiverged, match=r"suspension FL travel .* far outside its kinematic fit range"):
        m.step()


def test_a_solid_axles_roll_range_covers_one_wheel_on_each_stop(model):
    """Axle roll (x1 of a solid axle) is fitted at least as far as one wheel at the bump end
    of the travel range with the other at the rebound end: (hi - lo) / track, the roll a
    hard cornering or a full-lock flick at speed reaches (the fuzz test found 0.18 rad
    with the old +-0.12 rad range)."""
    for corner, susp in ((0, model.front), (2, model.rear)):
        if not hasattr(susp, "roll_range"):             # solid axles only
            continue
        track = abs(model.wheel_center_design[corner, 1] - model.wheel_center_design[corner + 1, 1])
        lo, hi = model.surrogates.lo[corner], model.surrogates.hi[corner]
        need = (hi[0] - lo[0]) / track
        assert hi[1] >= need and -lo[1] >= need, (hi[1], lo[1], need)
