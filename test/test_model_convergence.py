"""Measured convergence order of each integrator (close to 1, 2, 3, 4, 4 for euler, ab2,
ab3, rk4, am-pece) on a step steer at 80 km/h on the default vehicle, by
self-convergence: with solutions at h, h/2, h/4 the order is
log2(|x_h - x_h/2| / |x_h/2 - x_h/4|), so no reference solution's own error enters.
The steer is applied at t = 0 (on every grid) and held, so the inputs are the same
function of time for every step size (a ramp sampled per step would add an O(h)
input-sampling error common to all methods)."""

import numpy as np
import pytest

from vehicle_sim.model import VehicleModel
from vehicle_sim.model.integrators import ORDERS


def _final_state(integrator, h, T=0.8, vehicle="sedan_macpherson"):
    m = VehicleModel(vehicle, integrator=integrator, step=h, initial_speed=80 / 3.6)
    m.set_inputs(0.6, 0.3, 0.0)
    for _ in range(int(round(T / h))):
        m.step()
    o = m.outputs
    return np.array([o.angular_velocity[2], o.velocity[1], o.rpy[0], o.position[1], o.acceleration[1]])


@pytest.mark.slow
@pytest.mark.parametrize("integrator,h,tolerance", [
    ("euler", 0.002, 0.25), ("ab2", 0.002, 0.25), ("ab3", 0.002, 0.3),
    ("rk4", 0.002, 0.5),
    # with the car tire's slip stiffness (issue 12, defect 8: K_s 21.7 F_z instead of 7.5 F_z)
    # the wheel-spin/contact mode sits at h lambda = -0.35 +- 0.31j at 2 ms, near the edge of
    # AM-PECE's region, and its self-convergence differences reach a ~4e-8 floor at 0.5 ms:
    # the measured order is 5.6 (2/1/0.5 ms) or 4.8 (1/0.5/0.25 ms), not 4 +- 0.5. Known and
    # reported (issue 12 note); strict, so it shows when the cause is found and fixed.
    pytest.param("am-pece", 0.002, 0.5, marks=pytest.mark.xfail(
        strict=True, reason="AM-PECE self-convergence floor with the car tire (issue 12 note)"))])
def test_measured_order(integrator, h, tolerance):
    x1, x2, x4 = (_final_state(integrator, hh) for hh in (h, h / 2, h / 4))
    scale = np.abs(x4) + 1e-3
    d1 = np.abs(x1 - x2) / scale
    d2 = np.abs(x2 - x4) / scale
    k = int(np.argmax(d1))                     # the component with the largest error
    order = np.log2(d1[k] / d2[k])
    assert abs(order - ORDERS[integrator]) <= tolerance, (integrator, order, d1, d2)
