"""Whole-vehicle behaviour: static equilibrium, symmetry, straight running, launch and stop,
divergence handling, and the ROS-free boundary of the physics package."""

import ast
import pathlib

import numpy as np
import pytest

from vehicle_sim.model import ModelDiverged, VehicleModel
from vehicle_sim.model.scenarios import make_scenario, run_scenario
from vehicle_sim.model.vehicle import GRAVITY

VEHICLES = ["sedan_macpherson", "sedan_double_wishbone", "sedan_trailing_arm"]


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_static_equilibrium_loads(vehicle):
    """Settled from a drop: wheel loads sum to m g (0.1 %), front/rear split from the CG."""
    m = VehicleModel(vehicle)
    cfg = m.config
    fz = m.outputs.tire_normal_load
    total = m.m_total * GRAVITY
    assert abs(fz.sum() - total) / total < 1e-3
    # front share from moment balance of the sprung mass about the axles + unsprung at the wheels
    wc = m.wheel_center_design
    x_f, x_r = wc[0:2, 0].mean(), wc[2:4, 0].mean()
    x_cg = np.array(cfg["chassis"]["cg"])[0]
    sprung = m.m_chassis + m.rack_mass
    front = sprung * (x_cg - x_r) / (x_f - x_r) + m.m_unsprung[0:2].sum()
    assert abs(fz[0:2].sum() / GRAVITY - front) / front < 5e-3
    # left/right symmetric, at rest, level
    assert abs(fz[0] - fz[1]) / fz[0] < 1e-3 and abs(fz[2] - fz[3]) / fz[2] < 1e-3
    assert np.abs(m.outputs.velocity).max() < 1e-4
    assert abs(m.outputs.rpy[0]) < 1e-5
    # IMU reads +g on z at rest (REP-145)
    assert abs(m.outputs.imu_specific_force[2] - GRAVITY) < 1e-3 * GRAVITY


def test_stands_still_at_rest():
    m = VehicleModel("sedan_macpherson")
    x0 = m.outputs.position.copy()
    for _ in range(1000):
        m.step()
    assert np.abs(m.outputs.velocity).max() < 1e-3
    assert np.abs(m.outputs.position - x0).max() < 1e-3


def test_zero_input_at_speed_runs_straight():
    m = VehicleModel("sedan_macpherson", initial_speed=20.0)
    for _ in range(1500):
        m.step()
    o = m.outputs
    assert abs(o.position[1]) < 1e-6
    assert abs(o.rpy[2]) < 1e-7
    assert o.position[0] > 50.0


def _run_steer(angle, integrator="ab2"):
    m = VehicleModel("sedan_macpherson", integrator=integrator, initial_speed=20.0)
    hist = []
    for i in range(1000):
        m.set_inputs(angle if i > 50 else 0.0, 0.15, 0.0)
        m.step()
        o = m.outputs
        hist.append((o.position[1], o.rpy[0], o.rpy[2], o.angular_velocity[2], o.acceleration[1]))
    return np.array(hist)


def test_mirrored_steering_gives_mirrored_response():
    left, right = _run_steer(0.5), _run_steer(-0.5)
    assert left[-1, 3] > 0.05            # + steering wheel = left = + yaw rate (REP-103)
    assert left[-1, 4] > 0.5             # lateral acceleration to the left
    assert left[-1, 1] > 0.0             # body rolls outward: right side down = + roll (ISO 8855)
    scale = np.abs(left).max(axis=0)
    assert np.allclose(left, -right, atol=1e-6 * scale.max() + 1e-9), np.abs(left + right).max(axis=0)


def test_launch_and_stop_stands_still_without_creep():
    sc = make_scenario("launch-and-stop")
    res = run_scenario(sc, "sedan_macpherson")
    assert res.diverged is None
    m = res.metrics
    assert m["time_to_60_kmh"] is not None and 3.0 < m["time_to_60_kmh"] < 12.0
    assert m["final_speed"] < 1e-3
    t, vx, x = res.time, res.signals["vx"], res.signals["x"]
    last = t >= t[-1] - 3.0
    assert np.abs(vx[last]).max() < 1e-3
    assert abs(x[-1] - x[last][0]) < 1e-3      # no drift while standing


def test_a_launch_from_rest_does_not_follow_rounding_noise():
    """Full throttle after a brake hold from rest (the node sample's start): starting at
    +-1e-15 m/s instead of 0 (the size of rounding noise at rest, which differs between
    CPUs and math libraries) leaves the front wheel speed 2 s after the start (1.76 s after
    the launch) the same to 1e-9 rad/s, growth of rounding error. The carcass starts
    undeflected, where the sliding limit's rate of |F_d| has no limit; taken without a floor
    the launch followed the sign of the noise: 0.17 rad/s apart here."""
    def front_wheel_speed(initial_speed):
        m = VehicleModel("sedan_macpherson", initial_speed=0.0)
        m.reset(speed=initial_speed)
        for k in range(1000):                  # 0.24 s hold at half brake, then full throttle
            m.set_inputs(0.0, 0.0, 0.5) if k < 120 else m.set_inputs(0.0, 1.0, 0.0)
            m.step()
        return float(m.outputs.wheel_spin_rate[0])

    at_rest = front_wheel_speed(0.0)
    assert at_rest > 20.0                      # the wheels spin up (traction-limited launch)
    for noise in (1e-15, -1e-15):
        assert abs(front_wheel_speed(noise) - at_rest) < 1e-9

def test_divergence_is_reported_and_state_stays_finite():
    m = VehicleModel("sedan_macpherson", integrator="euler", step=0.02, initial_speed=25.0)
    with pytest.raises(ModelDiverged) as info:
        for _ in range(2000):
            m.set_inputs(3.0, 0.5, 0.0)
            m.step()
    assert "diverged" in str(info.value)
    assert np.all(np.isfinite(m.state))


def test_bad_inputs_are_clamped_not_propagated():
    m = VehicleModel("sedan_macpherson", initial_speed=5.0)
    m.set_inputs(float("nan"), 7.0, -1.0)
    m.step()
    sw, th, br = m.inputs
    assert sw == 0.0 and th == 1.0 and br == 0.0
    assert np.all(np.isfinite(m.state))


def test_physics_package_imports_no_ros():
    root = pathlib.Path(__file__).resolve().parents[1] / "vehicle_sim" / "model"
    ros = {"rclpy", "std_msgs", "nav_msgs", "sensor_msgs", "geometry_msgs", "rosgraph_msgs",
           "diagnostic_msgs", "std_srvs", "msg_adapters", "rosbags", "mcap"}
    for path in root.rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for n in names:
                assert n.split(".")[0] not in ros, f"{path} imports {n}"


def test_static_sag_matches_spring_rates_and_motion_ratios():
    """100 kg more sprung mass at the CG: each corner sinks by its load share divided by the
    wheel rate k (dl/dz)^2 - F d2l/dz2 (motion ratio dl/dz from the linkage at design, plus
    the geometric stiffness of the preloaded spring whose line of action turns with travel)."""
    import copy
    base = VehicleModel("sedan_macpherson")
    cfg = copy.deepcopy(base.config)
    extra = 100.0
    cfg["chassis"]["mass"] += extra
    heavy = VehicleModel(cfg)
    sag = heavy.outputs.suspension_travel - base.outputs.suspension_travel   # + = sinks (bump)
    wc = base.wheel_center_design
    x_f, x_r = wc[0:2, 0].mean(), wc[2:4, 0].mean()
    x_cg = cfg["chassis"]["cg"][0]
    share_front = (x_cg - x_r) / (x_f - x_r)
    dF = extra * GRAVITY * np.array([share_front, share_front, 1 - share_front, 1 - share_front]) / 2
    # motion ratio dl/dz of each spring at design (wheel-centre vertical travel per corner)
    import numpy as _np
    X = _np.zeros((4, 2))
    val, d1, d2 = _np.zeros((4, 21)), _np.zeros((4, 21, 2)), _np.zeros((4, 21, 2, 2))
    base.surrogates.evaluate(X, val, d1, d2)
    e = val[:, 12:15] - base.spring_upper
    e /= _np.linalg.norm(e, axis=1)[:, None]
    l = _np.linalg.norm(val[:, 12:15] - base.spring_upper, axis=1)
    p1 = d1[:, 12:15, 0]
    dl = _np.einsum("ki,ki->k", e, p1)
    d2l = (_np.einsum("ki,ki->k", p1, p1) - dl ** 2) / l + _np.einsum("ki,ki->k", e, d2[:, 12:15, 0, 0])
    dz_dx0 = d1[:, 2, 0]
    k = base.suspension_forces.spring_rate
    F = base.suspension_forces.spring_force(l, _np.zeros(4))
    wheel_rate = (k * dl ** 2 - F * d2l) / dz_dx0 ** 2
    expected = dF / wheel_rate
    assert np.allclose(sag, expected, rtol=0.03), (sag, expected)
