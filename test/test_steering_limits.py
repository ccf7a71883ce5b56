"""Rack end stops (issue 17, defect 1): steering-wheel flicks inside the declared lock must
never stop the plant. Before the stops, flicks between -7.5 and +7.5 rad every 50 ms at
standstill threw the pinion to +-10.5 rad, the inner wheel past its kinematic range, and the
model diverged after ~0.3 s ("suspension travel far outside its kinematic range")."""
import pytest

from vehicle_sim.model import VehicleModel, load_vehicle_config
from vehicle_sim.model.steering import SteeringSystem

VEHICLES = ('sedan_macpherson', 'sedan_double_wishbone', 'sedan_trailing_arm', 'bmw320i_commonroad')


@pytest.mark.parametrize('initial_speed', [0.0, 10.0])
@pytest.mark.parametrize('vehicle', VEHICLES)
def test_full_lock_flicks_every_50_ms_for_3_s_never_diverge(vehicle, initial_speed):
    """And the pinion stays below lock + 1.5 rad: inside the front corners' kinematic range,
    which ends near lock + 1.9 rad (the inner wheel at its 0.69 rad fit limit). The stops'
    dynamic penetration with AB2 at 2 ms is 1.1-1.4 rad (RK4: 0.6-0.8 rad)."""
    m = VehicleModel(vehicle, initial_speed=initial_speed)
    lock = float(load_vehicle_config(vehicle)['steering']['steering_wheel_lock'])
    worst = 0.0
    for k in range(1500):
        m.set_inputs(lock if (k // 25) % 2 == 0 else -lock, 0.0, 0.0)
        m.step()
        worst = max(worst, abs(float(m.outputs.pinion_angle)))
    assert worst < lock + 1.5


def test_rack_stops_default_to_ten_times_the_column_and_take_the_vehicle_file():
    cfg = load_vehicle_config('sedan_macpherson')
    st = SteeringSystem.from_config(cfg)
    assert st.rack_stop_stiffness == 10.0 * st.column_stiffness and st.rack_stop_damping == 20.0
    cfg['steering'].update(rack_stop_stiffness=3000.0, rack_stop_damping=5.0)
    st = SteeringSystem.from_config(cfg)
    assert (st.rack_stop_stiffness, st.rack_stop_damping) == (3000.0, 5.0)
