"""Chebyshev surrogate of the suspension loop closure vs the exact kinematics."""
import functools

import numpy as np
import pytest

from vehicle_sim.model.config import load_vehicle_config
from vehicle_sim.model.suspension import make_suspension
from vehicle_sim.model.suspension.surrogate import CHANNELS, N_CHANNELS, CornerSurrogates, pose_channels

VALUE_TOL = 2e-6      # m (points) / - (rotation entries)
D1_TOL = 1e-4         # per m or per rad, vs central differences of the exact pose (h = 1e-4); degree-8 solid axle ~3e-5
D2_TOL = 2e-3         # vs second central differences (h = 2e-3): FD truncation + 1e-12 loop noise
D2_RTOL = 1e-3        # relative part (solid-axle rotation curvature ~7 per m^2)


@functools.lru_cache(maxsize=None)
def _build(name):
    cfg = load_vehicle_config(name)
    front = make_suspension(cfg['axles']['front'])
    rear = make_suspension(cfg['axles']['rear'])
    return front, rear, CornerSurrogates(front, rear)


@pytest.fixture(scope='module', params=['sedan_macpherson', 'sedan_double_wishbone', 'sedan_trailing_arm',
                                                'bmw320i_commonroad'])
def built(request):
    return _build(request.param)


def _exact(sur, c, x0, x1):
    kin, side = sur.axles[c // 2], c % 2
    return pose_channels(kin.pose(side, x0, x1 if sur.has_x1[c] else 0.0))


def _buffers():
    return np.zeros((4, N_CHANNELS)), np.zeros((4, N_CHANNELS, 2)), np.zeros((4, N_CHANNELS, 2, 2))


def _sample_points(sur, c, n=4, seed=0):
    rng = np.random.default_rng(seed + c)
    lo, hi = sur.lo[c], sur.hi[c]
    span = 0.9 * (hi - lo)        # keep FD stencils inside the fit range
    pts = lo + 0.05 * (hi - lo) + rng.random((n, 2)) * span
    if not sur.has_x1[c]:
        pts[:, 1] = 0.0
    return pts


def test_values_match_exact_pose(built):
    front, rear, sur = built
    val, d1, d2 = _buffers()
    for c in range(4):
        for x0, x1 in _sample_points(sur, c):
            x = 0.5 * (sur.lo + sur.hi)
            x[c] = (x0, x1)
            sur.evaluate(x, val, d1, d2)
            np.testing.assert_allclose(val[c], _exact(sur, c, x0, x1), atol=VALUE_TOL)
            assert not sur.out_of_range.any()


def test_design_point_and_orthonormality(built):
    front, rear, sur = built
    val, d1, d2 = _buffers()
    sur.evaluate(np.zeros((4, 2)), val, d1, d2)
    for c in range(4):
        np.testing.assert_allclose(val[c], _exact(sur, c, 0.0, 0.0), atol=VALUE_TOL)
    report = sur.fit_report(check_points=(9, 9))
    for corner, errs in report.items():
        assert errs['orthonormality'] < 1e-6, corner
        for group in CHANNELS:
            assert errs[group] < VALUE_TOL, (corner, group, errs[group])


def test_first_and_second_derivatives_vs_finite_differences(built):
    front, rear, sur = built
    val, d1, d2 = _buffers()
    for c in range(4):
        nvar = 2 if sur.has_x1[c] else 1
        for x0, x1 in _sample_points(sur, c, n=2, seed=7):
            x = np.zeros((4, 2))
            x[c] = (x0, x1)
            sur.evaluate(x, val, d1, d2)
            p = np.array([x0, x1])
            for i in range(nvar):
                e = np.zeros(2)
                e[i] = 1e-4
                fd = (_exact(sur, c, *(p + e)) - _exact(sur, c, *(p - e))) / 2e-4
                np.testing.assert_allclose(d1[c, :, i], fd, atol=D1_TOL, err_msg=f'corner {c} d/dx{i}')
                for j in range(nvar):
                    hi, hj = np.zeros(2), np.zeros(2)
                    hi[i], hj[j] = 2e-3, 2e-3
                    f = lambda q: _exact(sur, c, *q)  # noqa: E731
                    fd2 = (f(p + hi + hj) - f(p + hi - hj) - f(p - hi + hj) + f(p - hi - hj)) / (4 * 4e-6)
                    np.testing.assert_allclose(d2[c, :, i, j], fd2, rtol=D2_RTOL, atol=D2_TOL, err_msg=f'corner {c} d2/dx{i}dx{j}')
            if nvar == 1:   # unused x1: zero derivatives
                assert not d1[c, :, 1].any() and not d2[c, :, 1, :].any() and not d2[c, :, :, 1].any()


def test_clamping_and_out_of_range_flag(built):
    front, rear, sur = built
    val, d1, d2 = _buffers()
    x = np.zeros((4, 2))
    x[1, 0] = sur.hi[1, 0] + 0.5          # far past full bump
    x[2, 1] = 123.0 if not sur.has_x1[2] else 0.0
    sur.evaluate(x, val, d1, d2)
    assert sur.out_of_range.tolist() == [False, True, False, False]
    edge = x.copy()
    edge[1, 0] = sur.hi[1, 0]
    val2, d12, d22 = _buffers()
    sur.evaluate(edge, val2, d12, d22)
    np.testing.assert_array_equal(val, val2)
    assert np.isfinite(val).all() and np.isfinite(d1).all() and np.isfinite(d2).all()


def test_evaluate_is_vectorised_over_corners(built):
    """All four corners at once give what each corner gives alone."""
    front, rear, sur = built
    x = np.array([[0.03, 0.2], [-0.02, -0.1], [0.01, 0.05], [-0.04, -0.03]])
    x[~sur.has_x1, 1] = 0.0
    val, d1, d2 = _buffers()
    sur.evaluate(x, val, d1, d2)
    for c in range(4):
        v, a, b = sur.evaluate_corner(c, *x[c])
        np.testing.assert_allclose(val[c], v, atol=1e-14)
        np.testing.assert_allclose(d1[c], a, atol=1e-12)


def test_layout_metadata():
    front, rear, sur = _build('sedan_macpherson')
    assert sur.coefficients.shape == (4, N_CHANNELS, 81)
    assert sur.variable_index.tolist() == [[0, 1], [2, 3], [4, 5], [4, 5]]
    assert sur.has_tie_rod.tolist() == [True, True, False, False]
    np.testing.assert_allclose(sur.chassis_points[1, 0], front.chassis_points(1)['spring_upper'])
    front, rear, sur = _build('sedan_trailing_arm')
    assert sur.variable_index.tolist() == [[0, 1], [2, 3], [4, -1], [5, -1]]
