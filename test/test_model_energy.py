"""Energy balance with dissipation off: a bouncing, rolling, pitching vehicle keeps its
total mechanical energy (kinetic of all ten bodies + gravity + springs + tires + bars).
This checks the mass matrices, the quadratic-velocity terms and the generalised forces
of eq. 6-9 together, independently of the finite-difference kinematics test."""

import copy

import numpy as np
import pytest

from vehicle_sim.model import VehicleModel, load_vehicle_config
from vehicle_sim.model.integrators import make_integrator
from vehicle_sim.model.vehicle import GRAVITY


def conservative(name):
    cfg = copy.deepcopy(load_vehicle_config(name))
    for axle in cfg["axles"].values():
        d = axle["suspension"]["damper"]
        for side in ("bump", "rebound"):
            d[side]["forces"] = [0.0 for _ in d[side]["forces"]]
        axle["tire"]["vertical_damping"] = 0.0
        axle["tire"]["rolling_resistance"] = 0.0
        axle["tire"]["friction_static"] = 1e-9      # no horizontal tire force: no slip dissipation
        axle["tire"]["friction_sliding"] = 1e-9
    cfg["steering"]["column_damping"] = 0.0
    cfg["powertrain"]["engine"]["drag_torque"] = 0.0
    return cfg


def energy(m, x):
    mot = m.body_motion(x)          # also refreshes the model's per-body buffers at x
    L = m.L
    v, w = x[L.v], x[L.w]
    ke = 0.5 * m.m_chassis * v @ v + 0.5 * w @ m.J_chassis @ w
    vel_c = mot["velocity"]
    om = m._R[:, :, :L.nq] @ x[L.qd] + w       # body angular velocities, chassis axes
    ke += 0.5 * np.sum(m._m * np.einsum("bi,bi->b", vel_c, vel_c))
    ke += 0.5 * np.einsum("bi,bij,bj->", om, m._J, om)
    pe = GRAVITY * (m.m_chassis * x[2] + np.sum(m._m * mot["position"][:, 2]))
    pe += m.suspension_forces.spring_energy(m._spring_length)
    d = np.maximum(m._tire_deflection, 0.0)
    pe += 0.5 * np.sum(m.tire.kz * d * d)
    dz = m.last["travel"]
    pe += m.antiroll.energy(dz[0::2], dz[1::2])
    # bump and rebound stops: potential of rate*x + cubic*x^3 beyond the clearances
    X = np.where(L.var_used, np.append(x[L.q], 0.0)[L.var], 0.0)
    val, d1, d2 = np.zeros((4, 21)), np.zeros((4, 21, 2)), np.zeros((4, 21, 2, 2))
    m.surrogates.evaluate(X, val, d1, d2)
    l_d = np.linalg.norm(val[:, 15:18] - m.damper_upper, axis=1)
    sf = m.suspension_forces
    for x_stop, k1, k3 in ((m.damper_design_length - l_d - sf.bump_clearance, sf.bump_rate, sf.bump_cubic),
                           (l_d - m.damper_design_length - sf.rebound_clearance, sf.rebound_rate,
                            sf.rebound_cubic)):
        xs = np.maximum(x_stop, 0.0)
        pe += np.sum(0.5 * k1 * xs ** 2 + 0.25 * k3 * xs ** 4)
    # steering column torsion spring (steering wheel held at 0)
    pe += 0.5 * m.steering.column_stiffness * x[L.q][L.pinion] ** 2
    return ke + pe, ke


@pytest.mark.parametrize("vehicle", ["sedan_macpherson", "sedan_double_wishbone", "sedan_trailing_arm"])
def test_energy_is_conserved_without_dissipation(vehicle):
    m = VehicleModel(conservative(vehicle), integrator="rk4", step=0.002)
    L = m.L
    x = m.state
    x[L.v] = (3.0, 0.0, 0.25)           # rolling forward (free wheels) and heaving
    x[L.w] = (0.4, -0.3, 0.2)           # roll, pitch, yaw rates
    x[L.qd][L.spin0:L.spin0 + 4] = 3.0 / m._rolling_radius_static
    x[L.qd][L.pinion] = 2.0
    h = 2e-4
    integ = make_integrator("rk4", m._derivative, m._project, L.n, h)
    integ.start(x)
    e0, ke0 = energy(m, x)
    drift = 0.0
    for i in range(1500):               # 0.3 s
        integ.step(x)
        if i % 50 == 49:
            e, ke = energy(m, x)
            drift = max(drift, abs(e - e0))
    assert ke0 > 500.0
    assert drift < 1e-4 * ke0, (drift, ke0)
