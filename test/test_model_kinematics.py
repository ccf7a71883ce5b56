"""Velocity transformation check (paper eq. 3-5): finite differences of the body poses
computed directly from the coordinates agree with the B1/B2 velocities and the
B1/B2/D accelerations of every body (carriers, spinning wheels, rack)."""

import numpy as np
import pytest

from vehicle_sim.model import VehicleModel
from vehicle_sim.model.integrators import make_integrator


def _vee(S):
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) * 0.5


VEHICLES = ["sedan_macpherson", "sedan_double_wishbone", "sedan_trailing_arm"]


@pytest.fixture(scope="module", params=VEHICLES)
def moving_model(request):
    """A model in a rich motion state: speed, yaw, roll, steering, suspension working."""
    m = VehicleModel(request.param, integrator="rk4", step=0.002, initial_speed=15.0,
                     road={"type": "bump", "start": 2.0, "width": 0.5, "height": 0.05})
    m.set_inputs(1.5, 0.3, 0.0)
    for _ in range(250):          # 0.5 s: steering ramp-in, front wheels on the bump
        m.step()
    return m


def test_body_velocities_and_accelerations_match_finite_differences(moving_model):
    m = moving_model
    h = 2e-5
    x = m.state
    xs = [x.copy()]
    integ = make_integrator("rk4", m._derivative, m._project, m.L.n, h)
    integ.start(x)
    for _ in range(2):
        integ.step(x)
        xs.append(x.copy())
    motion = [m.body_motion(xi) for xi in xs]
    mid = motion[1]
    fd_vel = (motion[2]["position"] - motion[0]["position"]) / (2 * h)
    fd_acc = (motion[2]["velocity"] - motion[0]["velocity"]) / (2 * h)
    fd_alpha = (motion[2]["angular_velocity"] - motion[0]["angular_velocity"]) / (2 * h)
    bodies = list(range(9))   # carriers, wheels, rack (the pinion has no mass offset)
    for b in bodies:
        v = mid["velocity"][b]
        assert np.allclose(fd_vel[b], v, atol=1e-6 + 1e-6 * np.abs(v).max()), (b, fd_vel[b], v)
        a = mid["acceleration"][b]
        assert np.allclose(fd_acc[b], a, atol=1e-3 + 1e-4 * np.abs(a).max()), (b, fd_acc[b], a)
    for b in range(8):
        Rdot = (motion[2]["rotation"][b] - motion[0]["rotation"][b]) / (2 * h)
        w_fd = _vee(Rdot @ mid["rotation"][b].T)
        w = mid["angular_velocity"][b]
        assert np.allclose(w_fd, w, atol=1e-5 + 1e-5 * np.abs(w).max()), (b, w_fd, w)
        al = mid["angular_acceleration"][b]
        assert np.allclose(fd_alpha[b], al, atol=1e-2 + 1e-4 * np.abs(al).max()), (b, fd_alpha[b], al)


def test_tie_rod_constraints_hold(moving_model):
    """The two tie-rod constraints (the 16th and 17th coordinates' closure) stay satisfied."""
    m = moving_model
    val = m._sur_val
    e = val[0:2, 18:21] - m.tie_rod_inner
    e[:, 1] -= m.rack_gain * m.state[m.L.q][m.L.pinion]
    assert np.allclose(np.linalg.norm(e, axis=1), m.tie_rod_length, atol=2e-5)


def test_fifteen_degrees_of_freedom():
    m = VehicleModel("sedan_macpherson")
    assert m.n_coordinates == 17
    assert m.n_constraints == 2
    assert m.dof == 15
