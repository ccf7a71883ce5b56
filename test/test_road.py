"""Roads and the rigid-disc contact. Run with -s for microseconds per contact() call."""

import time

import numpy as np
import pytest

from vehicle_sim.model.road import CircularBumpRoad, FlatRoad, ProfileRoad, road_from_spec

R = 0.3008
RADII = np.full(4, R)


def _wheels(x=0.0, z=0.29, camber=0.0):
    c = np.array([[x, 0.75, z], [x, -0.75, z], [x - 2.6, 0.75, z], [x - 2.6, -0.75, z]], dtype=float)
    # spin axis to the wheel's left; camber + = top leans left => axis tilts down
    a = np.tile([0.0, np.cos(camber), -np.sin(camber)], (4, 1))
    return c, a


def test_flat_contact_exact_upright_and_cambered():
    road = FlatRoad()
    c, a = _wheels(z=0.28)
    r = road.contact(c, a, RADII)
    assert np.allclose(r.deflection, R - 0.28)
    assert np.allclose(r.contact_point[:, 2], 0.0) and np.allclose(r.contact_point[:, :2], c[:, :2])
    assert np.allclose(r.normal, [0, 0, 1]) and np.allclose(r.forward, [1, 0, 0]) and np.allclose(r.lateral, [0, 1, 0])
    g = 0.06
    c, a = _wheels(z=0.28, camber=g)
    r = road.contact(c, a, RADII)
    assert np.allclose(r.deflection, R - 0.28 / np.cos(g))
    assert np.allclose(r.inclination, g)                       # + = top leans to the wheel's left
    assert np.allclose(r.contact_point[:, 2], 0.0)
    assert np.allclose(r.contact_point[:, 1], c[:, 1] - 0.28 * np.tan(g))   # the low side is to the right
    c, _ = _wheels(z=0.4)
    assert np.all(road.contact(c, a, RADII).deflection < 0)    # airborne


def test_bump_height_profile():
    b = CircularBumpRoad(10.0, 0.5, 0.05)
    x = np.array([9.0, 10.0, 10.25, 10.5, 11.0])
    h = b.height(x, np.zeros(5))
    assert np.allclose(h, [0, 0, 0.05, 0, 0], atol=1e-12)
    xs = np.linspace(10.0, 10.5, 101)
    hs = b.height(xs, np.zeros(101))
    assert np.allclose(hs, hs[::-1])                           # symmetric
    assert np.all(hs >= 0) and np.max(hs) == pytest.approx(0.05)
    rc = (0.25 ** 2 + 0.05 ** 2) / 0.1                          # circular arc
    assert np.allclose((xs - 10.25) ** 2 + (hs - 0.05 + rc) ** 2, rc ** 2)
    assert np.allclose(b.height(np.full(3, 10.2), np.array([-5.0, 0.0, 5.0])), b.height(10.2, 0.0))
    gx, gy = b.gradient(np.array([10.1, 10.25, 10.4]), np.zeros(3))
    assert gx[0] > 0 and gx[1] == pytest.approx(0.0) and gx[2] < 0 and np.all(gy == 0)
    with pytest.raises(ValueError):
        CircularBumpRoad(0.0, 0.2, 0.2)


@pytest.mark.parametrize('spec', ['bump:start=10,width=0.5,height=0.05', 'bump:start=10,width=1,height=0.15'])
def test_deflection_continuous_over_bump(spec):
    road = road_from_spec(spec)
    z = 0.29
    prev = None
    peak = 0.0
    for x in np.arange(9.3, 11.6, 0.001):
        c, a = _wheels(x=x, z=z)
        r = road.contact(c, a, RADII)
        d, n = r.deflection[0], r.normal[0].copy()
        assert np.all(np.isfinite(r.deflection)) and np.allclose(np.linalg.norm(r.normal, axis=1), 1.0)
        if prev is not None:
            assert abs(d - prev[0]) < 1.2e-3                   # < ~ slope * 1 mm: no jump
            assert np.linalg.norm(n - prev[1]) < 0.03          # the normal turns smoothly
        prev = (d, n)
        peak = max(peak, d)
        if n[0] != 0.0:
            # the normal points from the contact toward the wheel centre's side
            assert np.sign(n[0]) == np.sign(c[0, 0] - r.contact_point[0, 0]) or abs(n[0]) < 1e-9
    assert peak == pytest.approx(R - z + road.bump_height, abs=2e-4)   # at the apex
    c, a = _wheels(x=9.0, z=z)
    assert np.allclose(road.contact(c, a, RADII).deflection, R - z)    # before the bump: flat


def test_profile_csv_two_column_and_grid(tmp_path):
    p1 = tmp_path / 'p1.csv'
    p1.write_text('# a ramp\nx,h\n0,0\n10,0\n12,0.2\n20,0.2\n')
    r1 = ProfileRoad.from_file(p1)
    assert r1.height(11.0, 3.0) == pytest.approx(0.1)
    assert r1.height(-5.0, 0.0) == 0.0 and r1.height(50.0, 0.0) == pytest.approx(0.2)
    p2 = tmp_path / 'p2.csv'
    p2.write_text('x\\y,-2,2\n0,0,0.4\n10,1,1.4\n')
    r2 = ProfileRoad.from_file(p2)
    assert r2.height(5.0, 0.0) == pytest.approx(0.7)         # bilinear
    gx, gy = r2.gradient(np.array([5.0]), np.array([0.0]))
    assert gx[0] == pytest.approx(0.1) and gy[0] == pytest.approx(0.1)
    assert road_from_spec(f'profile:{p2}').height(0.0, -2.0) == pytest.approx(0.0)
    bad = tmp_path / 'bad.csv'
    bad.write_text('x,h\n0,0\n1,abc\n')
    with pytest.raises(ValueError, match='not a number'):
        ProfileRoad.from_file(bad)
    bad.write_text('0,0\n0,1\n')
    with pytest.raises(ValueError, match='increasing'):
        ProfileRoad.from_file(bad)
    with pytest.raises(ValueError, match='cannot read'):
        ProfileRoad.from_file(tmp_path / 'missing.csv')


def test_flat_profile_matches_flat_road_and_lateral_slope():
    flat = ProfileRoad([-100.0, 100.0], [0.0, 0.0])
    c, a = _wheels(z=0.28, camber=0.03)
    r = flat.contact(c, a, RADII)
    ref = FlatRoad().contact(c, a, RADII, out=FlatRoad().make_contact_buffers())
    assert np.allclose(r.deflection, ref.deflection, atol=1e-12)
    assert np.allclose(r.normal, ref.normal, atol=1e-12)
    assert np.allclose(r.contact_point, ref.contact_point, atol=1e-9)
    slope = ProfileRoad([-100.0, 100.0], [[-10.0, 10.0], [-10.0, 10.0]], y=[-100.0, 100.0])   # h = 0.1 y
    c, a = _wheels(z=0.29 + 0.075)
    r = slope.contact(c, a, RADII)
    n = np.array([0.0, -0.1, 1.0]) / np.sqrt(1.01)
    assert np.allclose(r.normal[0], n, atol=1e-9)
    assert r.inclination[0] == pytest.approx(np.arcsin(0.1 / np.sqrt(1.01)), abs=1e-9)


def test_road_from_spec_variants_and_errors():
    assert isinstance(road_from_spec('flat'), FlatRoad)
    assert isinstance(road_from_spec(None), FlatRoad)
    b = road_from_spec('bump:start=3,width=1,height=0.15')
    assert (b.start_x, b.width, b.bump_height) == (3.0, 1.0, 0.15)
    b2 = road_from_spec({'type': 'bump', 'start': 3, 'width': 1, 'height': 0.15})
    assert b2.spec() == b.spec()
    assert road_from_spec(b) is b
    assert road_from_spec(b.spec()).spec() == b.spec()
    for bad in ('bumpy', 'bump:start=x', 'bump:length=3', 'profile:', 'flat:x=1', 42):
        with pytest.raises(ValueError):
            road_from_spec(bad)


def test_contact_reuses_buffers_and_timing():
    for road, x in ((FlatRoad(), 0.0), (road_from_spec('bump:start=10,width=0.5,height=0.05'), 10.1),
                    (ProfileRoad([0.0, 20.0], [0.0, 0.0]), 5.0)):
        c, a = _wheels(x=x)
        out = road.make_contact_buffers()
        r = road.contact(c, a, RADII, out)
        assert r is out
        n = 300
        t0 = time.process_time()
        for _ in range(n):
            road.contact(c, a, RADII, out)
        print(f'\n{road.spec()}: {1e6 * (time.process_time() - t0) / n:.1f} us CPU per contact() call (4 wheels)')


def test_grazing_and_airborne_contact_normals_are_usable():
    """Regression (validation finding): a grazing contact on the bump's far edge and an
    airborne wheel over the bump must give a unit normal transverse to the spin axis, so
    the contact frame (spin axis x normal) exists."""
    import numpy as np
    from vehicle_sim.model.road import CircularBumpRoad
    road = CircularBumpRoad(10.0, 0.5, 0.05)
    a = np.array([[0.003, 0.9999, 0.0142]] * 4)
    a /= np.linalg.norm(a, axis=1)[:, None]
    for z in (0.3321, 0.5):
        c = np.array([[10.437, 0.0, z]] * 4)
        res = road.contact(c, a, np.full(4, 0.3008))
        assert np.allclose(np.linalg.norm(res.normal, axis=1), 1.0)
        assert np.all(np.abs(np.einsum("ij,ij->i", res.normal, a)) < 0.5)
        assert np.all(np.isfinite(res.forward)) and np.allclose(np.linalg.norm(res.forward, axis=1), 1.0)
