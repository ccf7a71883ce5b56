"""Loop-closure kinematics of the suspension super-elements (vehicle_sim.model.suspension)."""
import numpy as np
import pytest

from vehicle_sim.model.config import list_vehicles, load_vehicle_config
from vehicle_sim.model.suspension import SUSPENSION_TYPES, make_suspension
from vehicle_sim.model.suspension.base import MIRROR, KinematicsError

SEDANS = ('sedan_macpherson', 'sedan_double_wishbone', 'sedan_trailing_arm', 'bmw320i_commonroad')


def _axles(name):
    cfg = load_vehicle_config(name)
    return cfg, {a: make_suspension(cfg['axles'][a]) for a in ('front', 'rear')}


@pytest.fixture(scope='module')
def vehicles():
    return {name: _axles(name) for name in list_vehicles()}


def _all_axles(vehicles):
    for name, (cfg, axles) in vehicles.items():
        for axle, kin in axles.items():
            yield name, axle, kin


def _grid(kin, corner, n=5):
    (lo0, hi0), r1 = kin.variable_ranges(corner)
    xs1 = np.linspace(r1[0], r1[1], n) if r1 else [0.0]
    return [(a, b) for a in np.linspace(lo0, hi0, n) for b in xs1]


def yaw_camber(rot, corner):
    """Heading angle (rad, + left) and camber (rad, - = top inward) of a carrier rotation."""
    heading, spin = rot @ [1.0, 0.0, 0.0], rot @ [0.0, 1.0, 0.0]
    camber = -np.arcsin(spin[2]) if corner == 0 else np.arcsin(spin[2])
    return np.arctan2(heading[1], heading[0]), camber


def test_registry_has_all_types():
    assert set(SUSPENSION_TYPES) == {'macpherson', 'double_wishbone', 'solid_axle', 'trailing_arm'}


def test_design_point_reproduces_hardpoints(vehicles):
    for name, axle, kin in _all_axles(vehicles):
        hp = kin.hardpoints
        for corner in (0, 1):
            m = np.eye(3) if corner == 0 else MIRROR
            pose = kin.pose(corner, 0.0, 0.0)
            for key in ('wheel_center', 'spring_lower', 'damper_lower'):
                np.testing.assert_allclose(pose[key], m @ hp[key], atol=1e-12, err_msg=f'{name} {axle} {key}')
            if 'tie_rod_outer' in hp:
                np.testing.assert_allclose(pose['tie_rod_outer'], m @ hp['tie_rod_outer'], atol=1e-12)
            static = kin.static_rotation if corner == 0 else MIRROR @ kin.static_rotation @ MIRROR
            np.testing.assert_allclose(pose['rotation'], static, atol=1e-12)


def test_static_alignment_signs():
    """Toe-in + and negative camber mean the same symmetric alignment on both sides."""
    cfg = load_vehicle_config('sedan_macpherson')
    kin = make_suspension(cfg['axles']['front'])
    toe, camber = kin.static_toe, kin.static_camber
    assert toe > 0 and camber < 0
    yl, cl = yaw_camber(kin.pose(0, 0.0)['rotation'], 0)
    yr, cr = yaw_camber(kin.pose(1, 0.0)['rotation'], 1)
    assert yl == pytest.approx(-toe, abs=1e-12) and yr == pytest.approx(toe, abs=1e-12)   # fronts point inward
    assert cl == pytest.approx(camber, abs=1e-12) and cr == pytest.approx(camber, abs=1e-12)
    top_l = kin.pose(0, 0.0)['rotation'] @ [0, 0, 1.0]
    top_r = kin.pose(1, 0.0)['rotation'] @ [0, 0, 1.0]
    assert top_l[1] < 0 < top_r[1]      # tops of both wheels lean toward the centre line
    for corner in (0, 1):               # spin axis points left on both sides
        assert (kin.pose(corner, 0.0)['rotation'] @ [0, 1.0, 0])[1] > 0.99


def test_rotations_orthonormal(vehicles):
    for name, axle, kin in _all_axles(vehicles):
        for corner in (0, 1):
            for x0, x1 in _grid(kin, corner):
                r = kin.pose(corner, x0, x1)['rotation']
                assert np.max(np.abs(r.T @ r - np.eye(3))) < 1e-12, (name, axle, x0, x1)
                assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)


def test_travel_is_wheel_centre_height(vehicles):
    for name, axle, kin in _all_axles(vehicles):
        if kin.type_name == 'solid_axle':
            continue
        z0 = kin.hardpoints['wheel_center'][2]
        for corner in (0, 1):
            for x0 in np.linspace(*kin.travel_range, 7):
                assert kin.pose(corner, x0, 0.0)['wheel_center'][2] - z0 == pytest.approx(x0, abs=1e-11)


def test_kingpin_loop_closure_residuals(vehicles):
    """Every link keeps its length: lower arm (both pivots), upper arm / strut axis, tie rod."""
    for name, axle, kin in _all_axles(vehicles):
        if kin.type_name not in ('macpherson', 'double_wishbone'):
            continue
        hp = kin.hardpoints
        rot0 = kin.static_rotation
        for x0, x1 in _grid(kin, 0):
            p = kin.pose(0, x0, 0.0)
            knuckle = p['rotation'] @ rot0.T                  # pure knuckle motion from design
            ball = p['wheel_center'] + knuckle @ (hp['lower_ball_joint'] - hp['wheel_center'])
            for pivot in ('lower_arm_front', 'lower_arm_rear'):
                assert np.linalg.norm(ball - hp[pivot]) == pytest.approx(
                    np.linalg.norm(hp['lower_ball_joint'] - hp[pivot]), abs=1e-12)
            if kin.type_name == 'macpherson':                  # strut top on the knuckle's strut axis
                axis = knuckle @ (hp['strut_top'] - hp['lower_ball_joint'])
                assert np.linalg.norm(np.cross(axis / np.linalg.norm(axis),
                                               hp['strut_top'] - ball)) < 1e-12
            else:
                upper = p['wheel_center'] + knuckle @ (hp['upper_ball_joint'] - hp['wheel_center'])
                for pivot in ('upper_arm_front', 'upper_arm_rear'):
                    assert np.linalg.norm(upper - hp[pivot]) == pytest.approx(
                        np.linalg.norm(hp['upper_ball_joint'] - hp[pivot]), abs=1e-12)
            assert np.linalg.norm(p['tie_rod_outer'] - hp['tie_rod_inner']) == pytest.approx(
                kin.tie_rod_length(), abs=1e-12)


def test_solid_axle_and_trailing_arm_residuals(vehicles):
    for name, axle, kin in _all_axles(vehicles):
        if kin.type_name == 'solid_axle':
            for x0, x1 in _grid(kin, 0):
                assert np.max(np.abs(kin.loop_residual(x0, x1))) < 1e-12
        elif kin.type_name == 'trailing_arm':
            hp = kin.hardpoints
            for x0, _ in _grid(kin, 0):
                p = kin.pose(0, x0)
                for pivot in ('pivot_inner', 'pivot_outer'):
                    for key in ('wheel_center', 'spring_lower'):
                        assert np.linalg.norm(p[key] - hp[pivot]) == pytest.approx(
                            np.linalg.norm(hp[key] - hp[pivot]), abs=1e-12)


def test_mirror_symmetry(vehicles):
    """Right corner = mirror of the left; steer (or axle roll) changes sign under the mirror."""
    for name, axle, kin in _all_axles(vehicles):
        for x0, x1 in _grid(kin, 0, n=3):
            left, right = kin.pose(0, x0, -x1), kin.pose(1, x0, x1)
            for key in ('wheel_center', 'spring_lower', 'damper_lower'):
                np.testing.assert_allclose(right[key], MIRROR @ left[key], atol=1e-11)
            np.testing.assert_allclose(right['rotation'], MIRROR @ left['rotation'] @ MIRROR, atol=1e-11)


def test_solid_axle_roll_sign():
    cfg = load_vehicle_config('sedan_macpherson')
    kin = make_suspension(cfg['axles']['rear'])
    zl = kin.pose(0, 0.0, 0.05)['wheel_center'][2]
    zr = kin.pose(1, 0.0, 0.05)['wheel_center'][2]
    assert zl > kin.hardpoints['wheel_center'][2] > zr          # + roll = left wheel up
    b = kin.pose(0, 0.04, 0.0)['wheel_center'][2] - kin.hardpoints['wheel_center'][2]
    assert b == pytest.approx(0.04, abs=1e-12)                   # bounce moves the wheel centres


@pytest.mark.parametrize('name', SEDANS)
def test_bump_steer_and_camber_plausible(name):
    cfg, axles = _axles(name)
    for axle, kin in axles.items():
        if kin.type_name == 'solid_axle':
            continue
        y0, c0 = yaw_camber(kin.pose(0, 0.0)['rotation'], 0)
        for z in (-0.05, 0.05):
            y, c = yaw_camber(kin.pose(0, z)['rotation'], 0)
            assert abs(np.degrees(y - y0)) < 0.3, (axle, z, np.degrees(y - y0))   # tenths, not degrees
            assert 0.05 < abs(np.degrees(c - c0)) < 2.5, (axle, z, np.degrees(c - c0))
        # bump gives negative camber (top of the wheel inward)
        assert yaw_camber(kin.pose(0, 0.05)['rotation'], 0)[1] < c0


def test_kingpin_rotation_turns_heading(vehicles):
    for name, axle, kin in _all_axles(vehicles):
        if not kin.steered:
            continue
        for corner in (0, 1):
            y0 = yaw_camber(kin.pose(corner, 0.0, 0.0)['rotation'], corner)[0]
            for d in (-0.02, 0.02, 0.3):
                dy = yaw_camber(kin.pose(corner, 0.0, d)['rotation'], corner)[0] - y0
                # rotation about a near-vertical kingpin: heading change ~ delta * cos(inclination)
                assert dy == pytest.approx(d, rel=0.06), (name, corner, d, dy)


def test_steer_for_rack_keeps_tie_rod_length(vehicles):
    for name, axle, kin in _all_axles(vehicles):
        if not kin.steered:
            continue
        for corner in (0, 1):
            tri = kin.chassis_points(corner)['tie_rod_inner']
            for z in (-0.05, 0.0, 0.05):
                assert kin.steer_for_rack(corner, z, 0.0) == pytest.approx(0.0, abs=1e-12)
                for s in (-0.05, 0.02, 0.05):
                    d = kin.steer_for_rack(corner, z, s)
                    tro = kin.pose(corner, z, d)['tie_rod_outer']
                    assert np.linalg.norm(tro - tri - [0, s, 0]) == pytest.approx(kin.tie_rod_length(), abs=1e-11)


@pytest.mark.parametrize('name', SEDANS)
def test_steering_ratio_16(name):
    cfg, axles = _axles(name)
    kin, r_p = axles['front'], cfg['steering']['pinion_radius']
    h = 1e-4   # steering-wheel angle theta -> rack s = r_p theta (stiff column)
    gain = np.mean([(kin.steer_for_rack(c, 0.0, r_p * h) - kin.steer_for_rack(c, 0.0, -r_p * h)) / (2 * h)
                    for c in (0, 1)])
    assert abs(1.0 / gain) == pytest.approx(16.0, abs=1.0)
    # Ackermann: at a rack stroke the inner wheel turns more than the outer
    left, right = kin.steer_for_rack(0, 0.0, 0.04), kin.steer_for_rack(1, 0.0, 0.04)
    assert np.sign(left) == np.sign(right) and abs(right) > abs(left)


def test_unreachable_travel_raises():
    cfg = load_vehicle_config('sedan_macpherson')
    kin = make_suspension(cfg['axles']['front'])
    with pytest.raises(KinematicsError):
        kin.pose(0, 2.0, 0.0)
    with pytest.raises(ValueError):
        kin.pose(2, 0.0, 0.0)
