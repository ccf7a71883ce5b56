"""Gim tire: pure/combined slip properties, signs, limits, transient states."""

import copy

import numpy as np
import pytest

from vehicle_sim.model import load_vehicle_config
from vehicle_sim.model.tire.gim import GimTire, TireResult

FZ = 4000.0


@pytest.fixture(scope='module')
def tire():
    return GimTire.from_config(load_vehicle_config('sedan_macpherson'))


def test_from_config_reads_both_axles(tire):
    assert tire.n_states == 8
    assert tire.initial_states().shape == (4, 2)
    # the shipped front and rear tires are one YAML anchor: make the rear differ, so reading
    # the front for all four corners (or swapping the axles) fails
    cfg = copy.deepcopy(load_vehicle_config('sedan_macpherson'))
    front, rear = cfg['axles']['front']['tire'], dict(cfg['axles']['rear']['tire'])
    rear['longitudinal_stiffness'] = 1.5 * front['longitudinal_stiffness']
    rear['unloaded_radius'] = front['unloaded_radius'] + 0.02
    cfg['axles']['rear']['tire'] = rear
    mixed = GimTire.from_config(cfg)
    assert np.allclose(mixed.Ks0[:2], front['longitudinal_stiffness'])
    assert np.allclose(mixed.Ks0[2:], rear['longitudinal_stiffness'])
    assert np.allclose(mixed.unloaded_radius[:2], front['unloaded_radius'])
    assert np.allclose(mixed.unloaded_radius[2:], rear['unloaded_radius'])


def test_pure_slip_stiffness_at_zero_slip(tire):
    e = 1e-5
    fx_p, _, _ = tire.steady_state(FZ, e, 0.0)
    fx_m, _, _ = tire.steady_state(FZ, -e, 0.0)
    ks, ka = tire.slip_stiffnesses(np.full(4, FZ))
    assert (fx_p - fx_m)[0] / (2 * e) == pytest.approx(ks[0], rel=1e-3)
    _, fy_p, _ = tire.steady_state(FZ, 0.0, e)
    _, fy_m, _ = tire.steady_state(FZ, 0.0, -e)
    assert (fy_p - fy_m)[0] / (2 * e) == pytest.approx(ka[0], rel=1e-3)


def test_saturation_and_sliding_friction(tire):
    fx, _, _ = tire.steady_state(FZ, -1.0, 0.0)          # locked wheel
    assert fx[0] == pytest.approx(-tire.mu1[0] * FZ, rel=1e-9)
    _, fy, mz = tire.steady_state(FZ, 0.0, 0.6)
    assert 0 < fy[0] <= tire.mu0[0] * FZ
    assert abs(mz[0]) < 1e-9                               # fully sliding: no aligning moment
    # the peak lies near the critical slip 3 mu Fz / K and never exceeds mu0 Fz
    kap = np.linspace(-1, 1, 2001)
    fxs = np.array([tire.steady_state(FZ, k, 0.0)[0][0] for k in kap])
    assert np.max(np.abs(fxs)) <= tire.mu0[0] * FZ * (1 + 1e-12)


def test_continuity_through_critical_slip(tire):
    kcrit = 3 * tire.mu0[0] * FZ / tire.slip_stiffnesses(np.full(4, FZ))[0][0]
    kap = np.linspace(-kcrit - 0.05, -kcrit + 0.05, 401)
    fx = np.array([tire.steady_state(FZ, k, 0.0)[0][0] for k in kap])
    step = np.max(np.abs(np.diff(fx)))
    assert step < 0.002 * FZ                              # no jump at l_n = 0
    acrit = np.arctan(3 * tire.mu0[0] * FZ / tire.slip_stiffnesses(np.full(4, FZ))[1][0])
    al = np.linspace(acrit - 0.03, acrit + 0.03, 301)
    fy = np.array([tire.steady_state(FZ, 0.0, a)[1][0] for a in al])
    assert np.max(np.abs(np.diff(fy))) < 0.002 * FZ


@pytest.mark.parametrize('alpha', [0.005, 0.03, 0.1, 0.3])
def test_lateral_antisymmetry_and_aligning_moment_sign(tire, alpha):
    _, fy_p, mz_p = tire.steady_state(FZ, 0.0, alpha)
    _, fy_m, mz_m = tire.steady_state(FZ, 0.0, -alpha)
    assert fy_p[0] > 0 and fy_p[0] == pytest.approx(-fy_m[0], rel=1e-12)
    assert mz_p[0] == pytest.approx(-mz_m[0], rel=1e-12, abs=1e-12)
    assert mz_p[0] <= 0.0                                  # aligning: turns the wheel back


def test_pneumatic_trail_at_small_slip(tire):
    _, fy, mz = tire.steady_state(FZ, 0.0, 1e-7)
    d = FZ / tire.kz[0]
    length = 2 * np.sqrt(d * (2 * tire.R0[0] - d))
    assert -mz[0] / fy[0] == pytest.approx(length / 6, rel=1e-3)


@pytest.mark.parametrize('kappa', [0.01, 0.1, 0.5])
def test_longitudinal_sign(tire, kappa):
    assert tire.steady_state(FZ, kappa, 0.0)[0][0] > 0     # driving pushes forward
    assert tire.steady_state(FZ, -kappa, 0.0)[0][0] < 0    # braking pulls back


def test_friction_circle_never_exceeded(tire):
    rng = np.random.default_rng(1)
    for _ in range(300):
        kap = rng.uniform(-1.0, 2.0)
        alpha = rng.uniform(-0.8, 0.8)
        gamma = rng.uniform(-0.2, 0.2)
        fz = rng.uniform(100.0, 9000.0)
        fx, fy, _ = tire.steady_state(fz, kap, alpha, camber=gamma)
        assert np.all(np.hypot(fx, fy) <= tire.mu0 * fz * (1 + 1e-9))


def test_combined_slip_reduces_lateral_force(tire):
    _, fy0, _ = tire.steady_state(FZ, 0.0, 0.05)
    _, fy1, _ = tire.steady_state(FZ, -0.1, 0.05)
    assert 0 < fy1[0] < fy0[0]


def test_camber_thrust_sign_and_magnitude(tire):
    g = 0.01
    _, fy, _ = tire.steady_state(FZ, 0.0, 0.0, camber=g)
    assert fy[0] > 0                                       # toward the lean (top to the left)
    # small camber: the thrust is K_g gamma less the brush model's first-order friction
    # loss (K_g gamma)^2 / (3 mu F_z) (0.7 % here); 1e-4 relative for the higher orders
    kg = tire.Kg[0] * g
    assert fy[0] == pytest.approx(kg - kg ** 2 / (3 * tire.mu0[0] * FZ), rel=1e-4)
    _, fy_m, _ = tire.steady_state(FZ, 0.0, 0.0, camber=-g)
    assert fy_m[0] == pytest.approx(-fy[0])


def test_camber_thrust_takes_its_share_of_the_friction_budget(tire):
    """Camber acts as an equivalent slip angle atan(K_g gamma / K_a) inside l_n: at a slip
    angle near the limit, camber cannot push |F| past mu F_z and the lateral force equals
    the force at the combined equivalent slip (defect 7)."""
    ka = tire.slip_stiffnesses(np.full(4, FZ))[1][0]
    gamma, alpha = 0.05, 0.08
    _, fy_c, _ = tire.gim_force(FZ, 0.0, alpha, camber=gamma)
    alpha_eq = np.arctan(np.tan(alpha) + tire.Kg[0] * gamma / ka)
    _, fy_eq, _ = tire.gim_force(FZ, 0.0, alpha_eq)
    assert fy_c[0] == pytest.approx(fy_eq[0], rel=1e-12)
    assert fy_c[0] <= tire.mu0[0] * FZ
    # the transient tire's steady state carries the law's force (at the friction of its
    # sliding speed: mu0 - (mu0 - mu1) tan(alpha) at zero longitudinal slip)
    _, fy_t, _ = tire.steady_state(FZ, 0.0, alpha, camber=gamma)
    mu = tire.mu0[0] - (tire.mu0[0] - tire.mu1[0]) * np.tan(alpha)
    _, fy_mu, _ = tire.gim_force(FZ, 0.0, alpha, camber=gamma, mu=mu)
    assert fy_t[0] == pytest.approx(fy_mu[0], rel=1e-6)


def test_slip_stiffnesses_follow_the_published_load_dependence(tire):
    """K_s(F_z), K_a(F_z) of the shipped tire are the Magic Formula 5.2 sample tire's
    (Pacejka 2006, App. 3: FNOMIN 4000, PKX1 21.687, PKX2 13.728, PKX3 -0.4098,
    PKY1 -21.92, PKY2 2.0012), written out here independently of the plant's law."""
    fz = np.array([2000.0, 3560.0, 4000.0, 6000.0])
    ks, ka = tire.slip_stiffnesses(fz)
    dfz = (fz - 4000.0) / 4000.0
    ks_ref = fz * (21.687 + 13.728 * dfz) * np.exp(-0.4098 * dfz)
    ka_ref = 21.92 * 4000.0 * np.sin(2.0 * np.arctan(fz / (2.0012 * 4000.0)))
    assert np.allclose(ks, ks_ref, rtol=1e-4)              # 1e-4: the YAML's rounded PKX2/PKX1
    assert np.allclose(ka, ka_ref, rtol=1e-4)
    assert np.all((ks / fz >= 15.0) & (ks / fz <= 25.0))  # typical passenger-car range


def test_braking_force_peaks_at_a_car_tires_slip(tire):
    """Pure braking at the static load: the force peak lies at 10-20 % slip (a passenger
    car tire on dry asphalt; it was ~34 % with the old K_s = 7.5 F_z)."""
    fz = 3560.0
    kap = -np.linspace(0.005, 0.6, 400)
    fx = np.array([tire.gim_force(fz, k, 0.0)[0][0] for k in kap])
    peak = -kap[np.argmin(fx)]
    assert 0.10 <= peak <= 0.20


def test_airborne_gives_zero_and_relaxes_states(tire):
    st = np.array([[0.01, -0.02]] * 4)
    r = tire.evaluate(np.array([-0.01, 0.0, -1.0, -1e-9]), np.full(4, -3.0), np.full(4, 20.0),
                      np.full(4, 1.0), np.full(4, 80.0), np.full(4, 0.05), st, out=TireResult())
    for name in ('fz', 'fx', 'fy', 'mz', 'my'):
        assert np.all(getattr(r, name) == 0.0), name
    # deflections decay toward zero in the air
    assert np.all(r.state_derivative[:, 0] * st[:, 0] < 0)
    assert np.all(r.state_derivative[:, 1] * st[:, 1] < 0)


def test_vertical_force_never_pulls(tire):
    r = tire.evaluate(np.full(4, 0.002), np.full(4, -5.0), np.zeros(4), np.zeros(4), np.zeros(4),
                      np.zeros(4), tire.initial_states(), out=TireResult())
    assert np.all(r.fz == 0.0)                             # k d + c d' < 0: unloaded, not pulling
    r = tire.evaluate(np.full(4, 0.02), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4),
                      np.zeros(4), tire.initial_states(), out=TireResult())
    assert np.allclose(r.fz, tire.kz * 0.02)


def test_at_rest_everything_zero_and_finite(tire):
    r = tire.evaluate(np.full(4, 0.02), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4),
                      np.zeros(4), tire.initial_states(), out=TireResult())
    for name in ('fx', 'fy', 'mz', 'my', 'slip_ratio', 'slip_angle'):
        assert np.all(getattr(r, name) == 0.0), name
    assert np.all(r.state_derivative == 0.0)


def test_extreme_inputs_stay_finite(tire):
    rng = np.random.default_rng(7)
    for _ in range(200):
        st = rng.normal(0, 0.5, (4, 2))
        r = tire.evaluate(rng.uniform(-0.05, 0.2, 4), rng.normal(0, 10, 4), rng.normal(0, 60, 4),
                          rng.normal(0, 20, 4), rng.normal(0, 300, 4), rng.normal(0, 0.3, 4), st,
                          out=TireResult())
        for name in TireResult.__slots__:
            assert np.all(np.isfinite(getattr(r, name))), name
        assert np.all(np.hypot(r.fx, r.fy) <= tire.mu0 * r.fz * (1 + 1e-9) + 1e-9)   # any state
        assert np.all(r.fz >= 0.0)


def test_transient_state_converges_to_steady_slip(tire):
    """Constant speed, fixed spin and side slip: kappa', tan(alpha') -> kinematic slips."""
    vx, vy = 15.0, -0.3                                   # alpha = atan(0.02) > 0
    d = np.full(4, FZ / tire.kz[0])
    re = tire.R0 - d / 3
    kappa = -0.03
    omega = vx * (1 + kappa) / re
    st = tire.initial_states()
    r = TireResult()
    h = 0.001
    for _ in range(500):                                  # 0.5 s >> sigma / v
        tire.evaluate(d, np.zeros(4), np.full(4, vx), np.full(4, vy), omega, np.zeros(4), st, out=r)
        st += h * r.state_derivative
    tire.evaluate(d, np.zeros(4), np.full(4, vx), np.full(4, vy), omega, np.zeros(4), st, out=r)
    assert np.allclose(r.slip_ratio, kappa, rtol=1e-6)
    assert np.allclose(np.tan(r.slip_angle), -vy / vx, rtol=1e-6)
    fx, fy, mz = tire.steady_state(FZ, kappa, np.arctan(-vy / vx), speed=vx)
    assert np.allclose(r.fx, fx, rtol=1e-3) and np.allclose(r.fy, fy, rtol=1e-3)


def test_rolling_resistance_opposes_spin(tire):
    d = np.full(4, 0.02)
    r = tire.evaluate(d, np.zeros(4), np.full(4, 10.0), np.zeros(4), np.array([33.0, -33.0, 33.0, 0.0]),
                      np.zeros(4), tire.initial_states(), out=TireResult())
    assert r.my[0] < 0 and r.my[1] > 0 and r.my[3] == 0.0
    assert r.my[0] == pytest.approx(-tire.crr[0] * r.fz[0] * r.loaded_radius[0])


def test_evaluate_reuses_buffers(tire):
    r1 = tire.evaluate(np.full(4, 0.02), np.zeros(4), np.full(4, 5.0), np.zeros(4), np.full(4, 17.0),
                       np.zeros(4), tire.initial_states())
    fx_id = id(r1.fx)
    r2 = tire.evaluate(np.full(4, 0.02), np.zeros(4), np.full(4, 5.0), np.zeros(4), np.full(4, 17.0),
                       np.zeros(4), tire.initial_states())
    assert r1 is r2 and id(r2.fx) == fx_id


@pytest.mark.parametrize('vx,vy', [(10.0, 1.0), (10.0, 3.0), (10.0, 10.0), (2.0, 0.5), (0.0, 0.5)])
def test_locked_wheel_sliding_force_opposes_sliding_velocity(tire, vx, vy):
    """Locked wheel sliding with side slip: the transient states settle on the friction
    limit with the force (nearly) opposite to the sliding velocity."""
    d = np.full(4, FZ / tire.kz[0])
    st = tire.initial_states()
    r = TireResult()
    h = 0.002
    for _ in range(1500):
        tire.evaluate(d, np.zeros(4), np.full(4, vx), np.full(4, vy), np.zeros(4), np.zeros(4), st, out=r)
        st += h * r.state_derivative
    assert np.hypot(r.fx[0], r.fy[0]) == pytest.approx(r.friction[0] * r.fz[0], rel=1e-3)
    angle_force = np.degrees(np.arctan2(-r.fy[0], -r.fx[0]))
    angle_slide = np.degrees(np.arctan2(vy, vx))
    assert abs(angle_force - angle_slide) < 4.0
