"""Low-speed / stiffness behaviour of the Gim tire's transient states at h = 2 ms.

1. Eigenvalues of a free-rolling wheel on its corner mass (tire.gim.rolling_eigenvalues)
   lie inside the stability regions of Euler, AB2, AB3 and RK4 at h = 2 ms, 0..50 m/s.
2. A single-wheel rig (wheel spin + one longitudinal mass on flat road, constant load)
   integrated with explicit Euler, AB2, AB3 and RK4 at h = 2 ms: launch from rest,
   brake to a stop and stand still, free rolling at 1, 5 and 30 m/s.
Run with -s to see the eigenvalue table.
"""

import copy

import numpy as np
import pytest

from vehicle_sim.model import load_vehicle_config
from vehicle_sim.model.integrators import make_integrator
from vehicle_sim.model.tire.gim import GimTire, TireResult, rolling_eigenvalues
from vehicle_sim.validation.references import mass_properties

H = 0.002
METHODS = ('euler', 'ab2', 'ab3', 'rk4')


def _amplification_ok(method, z):
    """z = h*lambda inside the method's absolute-stability region (root condition)."""
    if method == 'euler':
        return abs(1 + z) <= 1 + 1e-12
    if method == 'rk4':
        return abs(1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24) <= 1 + 1e-12
    if method == 'ab2':
        poly = [1, -(1 + 1.5 * z), 0.5 * z]
    else:
        poly = [1, -(1 + 23 * z / 12), 16 * z / 12, -5 * z / 12]
    return np.max(np.abs(np.roots(poly))) <= 1 + 1e-9


@pytest.fixture(scope='module')
def cfg():
    return load_vehicle_config('sedan_macpherson')


@pytest.fixture(scope='module')
def tire(cfg):
    return GimTire.from_config(cfg)


@pytest.mark.parametrize('cslip,sigma,inertia', [(30000.0, 0.1, 0.6), (80000.0, 0.1, 1.1),
                                                 (150000.0, 0.05, 0.8), (60000.0, 0.3, 2.0)])
def test_eigenvalues_other_tires_and_wheels(cfg, cslip, sigma, inertia):
    """Stiffer slip stiffness, shorter relaxation length, lighter/heavier wheels."""
    c = copy.deepcopy(cfg)
    for a in ('front', 'rear'):
        c['axles'][a]['tire']['longitudinal_stiffness'] = cslip
        c['axles'][a]['tire']['relaxation_length_longitudinal'] = sigma
        c['axles'][a]['wheel']['spin_inertia'] = inertia
    tire = GimTire.from_config(c)
    _, mass, fz = _corner(c, 'front')
    for v in (0.0, 0.5, 2.0, 10.0, 30.0, 50.0):
        z = H * rolling_eigenvalues(tire, 0, v, inertia, mass, fz)
        for m in METHODS:
            assert all(_amplification_ok(m, zi) for zi in z), (m, v, z)


def _corner(cfg, axle):
    mass = mass_properties(cfg)['mass'] / 4.0          # a quarter of the whole car (rack included)
    return cfg['axles'][axle]['wheel']['spin_inertia'], mass, mass * 9.81


@pytest.mark.parametrize('axle', ['front', 'rear'])
def test_eigenvalues_inside_stability_regions(cfg, tire, axle):
    inertia, mass, fz = _corner(cfg, axle)
    corner = 0 if axle == 'front' else 2
    rows = []
    for v in (0.0, 0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 50.0):
        for load in (0.3 * fz, fz, 2.0 * fz):
            ev = rolling_eigenvalues(tire, corner, v, inertia, mass, load)
            z = H * ev
            assert np.all(z.real <= 1e-9), (v, load, z)
            for m in METHODS:
                assert all(_amplification_ok(m, zi) for zi in z), (m, v, load, z)
            if load == fz:
                rows.append((v, z))
    print(f'\n{axle}: h*lambda at h = {H} s (I = {inertia} kg m^2, m = {mass:.0f} kg, Fz = {fz:.0f} N)')
    for v, z in rows:
        nz = z[np.abs(z) > 1e-9]
        print(f'  v = {v:5.1f} m/s: ' + '  '.join(f'{zi.real:+.4f}{zi.imag:+.4f}j' for zi in sorted(nz, key=lambda q: q.real)))


class WheelRig:
    """One wheel (spin) on a longitudinal point mass, constant vertical load, flat road.

    x = [position, v, spin angle, omega, u, w]. Brake: Coulomb friction applied like the
    vehicle model (stick torque -I omega / (4 h) - drive - tire torque, clipped to the capacity)."""

    def __init__(self, tire, inertia, mass, fz, drive=0.0, brake=0.0):
        self.tire, self.I, self.m = tire, inertia, mass
        self.d = np.full(4, fz / tire.kz[0])
        self.drive, self.brake = drive, brake
        self.r = TireResult()
        self.z4 = np.zeros(4)

    def f(self, x, out):
        st = np.zeros((4, 2))
        st[:] = x[4:6]
        r = self.tire.evaluate(self.d, self.z4, np.full(4, x[1]), self.z4, np.full(4, x[3]), self.z4,
                               st, out=self.r)
        fx = r.fx[0]
        tire_torque = -r.loaded_radius[0] * fx + r.my[0]
        need = -self.I * x[3] / (4 * H) - self.drive - tire_torque
        brake = min(self.brake, max(-self.brake, need))
        out[0] = x[1]
        out[1] = fx / self.m
        out[2] = x[3]
        out[3] = (self.drive + brake + tire_torque) / self.I
        out[4:6] = r.state_derivative[0]
        return out


def integrate(rig, x, method, t_end):
    """The model's own integrator (start-up, history, FSAL) on the rig; raises on divergence."""
    n = int(round(t_end / H))
    x = np.array(x, dtype=float)
    traj = np.zeros((n + 1, 6))
    traj[0] = x
    stepper = make_integrator(method, rig.f, lambda state: None, 6, H)
    stepper.start(x)
    for i in range(n):
        stepper.step(x)                                   # in place
        traj[i + 1] = x
        if not np.all(np.isfinite(x)) or abs(x[1]) > 200:
            raise AssertionError(f'{method}: diverged at t = {(i + 1) * H:.3f} s: {x}')
    return traj


@pytest.fixture(scope='module')
def rig_params(cfg):
    return _corner(cfg, 'front')


@pytest.mark.parametrize('method', METHODS)
def test_launch_from_rest(tire, rig_params, method):
    inertia, mass, fz = rig_params
    for torque in (300.0, 3000.0):                        # grip-limited and wheel-spinning launch
        rig = WheelRig(tire, inertia, mass, fz, drive=torque)
        traj = integrate(rig, np.zeros(6), method, 2.0)
        v = traj[:, 1]
        assert v[-1] > 0.5                                  # it moves forward
        assert np.all(np.diff(v) > -1e-6)                   # accelerates monotonically
        accel = v[-1] / 2.0
        assert accel <= tire.mu0[0] * fz / mass * 1.01      # never more than friction allows
        if torque == 300.0:                                 # below the friction limit: small slip
            re = tire.R0[0] - rig.d[0] / 3
            assert 0 < (traj[-1, 3] * re - v[-1]) / v[-1] < 0.06
            assert accel == pytest.approx(torque / (tire.R0[0] - rig.d[0]) / (mass + inertia / re ** 2), rel=0.05)


@pytest.mark.parametrize('method', METHODS)
@pytest.mark.parametrize('brake', [500.0, 2000.0])        # no lock / lock-up
def test_brake_to_stop_and_stand_still(tire, rig_params, method, brake):
    inertia, mass, fz = rig_params
    rig = WheelRig(tire, inertia, mass, fz, brake=brake)
    v0 = 10.0
    re = tire.R0[0] - rig.d[0] / 3
    x0 = np.array([0.0, v0, 0.0, v0 / re, 0.0, 0.0])
    t_stop_bound = v0 / (tire.mu1[0] * 9.81 * 0.99 * min(1.0, brake / (1.05 * fz * re)))
    t_end = max(5.0, t_stop_bound + 3.0)
    traj = integrate(rig, x0, method, t_end)
    v = traj[:, 1]
    assert abs(v[-1]) < 1e-3
    # standing still: no creep or drift during the last second
    last = traj[-int(1.0 / H):]
    assert np.ptp(last[:, 0]) < 1e-3
    assert np.max(np.abs(last[:, 1])) < 1e-3
    assert np.max(np.abs(last[:, 3])) < 1e-2
    # the car does not spring back by more than a carcass deflection after stopping
    assert np.max(traj[:, 0]) - traj[-1, 0] < 0.03


@pytest.mark.parametrize('method', METHODS)
@pytest.mark.parametrize('v0', [1.0, 5.0, 30.0, -3.0])
def test_free_rolling_is_stable(tire, rig_params, method, v0):
    inertia, mass, fz = rig_params
    rig = WheelRig(tire, inertia, mass, fz)
    re = tire.R0[0] - rig.d[0] / 3
    x0 = np.array([0.0, v0, 0.0, v0 / re, 0.0, 0.0])
    traj = integrate(rig, x0, method, 2.0)
    v = np.abs(traj[:, 1])                                  # (also rolling backwards)
    # only rolling resistance acts: gentle, monotonic deceleration ~ C_rr g
    decel = (v[0] - v[-1]) / 2.0
    assert 0.0 <= decel < 3 * tire.crr[0] * 9.81 * fz / (mass * 9.81)
    assert np.all(np.diff(v) <= 1e-9)
    slip = traj[:, 4] / tire.sigma_x[0]
    assert np.max(np.abs(slip[len(slip) // 2:])) < 1e-2      # settled, no oscillation growth
