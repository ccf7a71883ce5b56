"""Actuator dynamics (issue 15, opt-in; vehicle_sim/model/actuators.py): step responses of
the real model's actuator states against the analytic dead-time / first-order / rate-limit
responses, the defaults change nothing, the commands stay what is logged as applied.

The actuator equation is solved exactly per step, so the analytic responses are met to
rounding (rel 1e-12: a few ulps of exp and of the sums), not to a discretisation error."""
import copy
import math

import numpy as np
import pytest

from vehicle_sim.model import VehicleModel, load_vehicle_config
from vehicle_sim.model.config import VehicleConfigError, validate_vehicle_config

H = 0.002
BASE = load_vehicle_config('sedan_macpherson')


def with_actuators(**channels):
    cfg = copy.deepcopy(BASE)
    for name, values in channels.items():
        cfg['actuators'][name].update(values)
    return cfg


def positions(cfg, command, n, initial_speed=10.0):
    """Actuator positions (model.inputs) after each of n steps of a step command at t = 0."""
    model = VehicleModel(cfg, initial_speed=initial_speed)
    model.set_inputs(*command)
    out = np.empty((n, 3))
    for k in range(n):
        model.step()
        out[k] = model.inputs
        assert (model.outputs.applied_steering_wheel_angle, model.outputs.applied_throttle,
                model.outputs.applied_brake) == command    # logged: the commands as given
    return out


def t_end(n):
    """The end time of each step (the actuator position in force during step k is y(t_k+1))."""
    return H * np.arange(1, n + 1)


def rate_limited_lag(t, u, tau, rate):
    """Analytic step response of y' = sat_r((u - y) / tau) from y = 0 at t = 0 (0 before):
    a ramp at r while u - y > r tau (until t1 = (u - r tau) / r), then
    u - y = r tau exp(-(t - t1) / tau)."""
    t1 = (u - rate * tau) / rate
    return np.where(t <= 0.0, 0.0, np.where(t < t1, rate * t, u - rate * tau * np.exp(-(t - t1) / tau)))


def test_the_shipped_files_have_no_actuator_dynamics_and_an_all_default_section_is_the_exact_plant():
    assert not VehicleModel(BASE).actuated
    cfg = copy.deepcopy(BASE)
    del cfg['actuators']
    explicit = with_actuators(steering={'dead_time': 0.0, 'time_constant': 0.0, 'rate_limit': None})
    runs = []
    for c in (validate_vehicle_config(cfg), explicit):
        m = VehicleModel(c, initial_speed=15.0)
        m.set_inputs(1.0, 0.3, 0.0)
        for _ in range(200):
            m.step()
        runs.append((m.state, m.outputs.tire_fy.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_a_steering_lag_follows_the_first_order_step_response():
    tau, n = 0.05, 150
    y = positions(with_actuators(steering={'time_constant': tau}), (1.0, 0.0, 0.0), n)[:, 0]
    np.testing.assert_allclose(y, 1.0 - np.exp(-t_end(n) / tau), rtol=1e-12)


def test_a_steering_rate_limit_ramps_at_the_limit_then_holds_the_command():
    rate, n = 5.0, 150
    y = positions(with_actuators(steering={'rate_limit': rate}), (1.0, 0.0, 0.0), n)[:, 0]
    np.testing.assert_allclose(y, np.minimum(rate * t_end(n), 1.0), rtol=1e-12)
    assert y[-1] == 1.0


def test_a_steering_dead_time_delays_the_command_by_whole_steps():
    y = positions(with_actuators(steering={'dead_time': 0.02}), (1.0, 0.0, 0.0), 30)[:, 0]
    # the command set before step 0 is in force from step 10 (t = 0.02 s) on
    assert np.all(y[:10] == 0.0) and np.all(y[10:] == 1.0)


def test_a_rate_limited_lag_ramps_until_the_error_is_rate_times_tau_then_decays_exponentially():
    """After a dead time of 3 steps (rate_limited_lag)."""
    tau, rate, dead, u, n = 0.1, 4.0, 0.006, 1.0, 400
    y = positions(with_actuators(steering={'time_constant': tau, 'rate_limit': rate, 'dead_time': dead}),
                  (u, 0.0, 0.0), n)[:, 0]
    np.testing.assert_allclose(y, rate_limited_lag(t_end(n) - dead, u, tau, rate), rtol=1e-12, atol=1e-15)


def test_pedal_lag_and_brake_pressure_build_up_act_on_their_own_channels():
    cfg = with_actuators(throttle={'time_constant': 0.2},
                         brake={'dead_time': 0.01, 'time_constant': 0.08, 'rate_limit': 6.0})
    n = 100
    y = positions(cfg, (0.0, 0.5, 0.0), n)
    np.testing.assert_allclose(y[:, 1], 0.5 * (1.0 - np.exp(-t_end(n) / 0.2)), rtol=1e-12)
    assert np.all(y[:, 0] == 0.0) and np.all(y[:, 2] == 0.0)
    b = positions(cfg, (0.0, 0.0, 0.8), n)[:, 2]
    np.testing.assert_allclose(b, rate_limited_lag(t_end(n) - 0.01, 0.8, 0.08, 6.0), rtol=1e-12, atol=1e-15)


def test_the_brake_torque_builds_up_with_the_brake_actuator():
    """The plant sees the actuator position: brake capacity = max torque x position."""
    cfg = with_actuators(brake={'time_constant': 0.1})
    model = VehicleModel(cfg, initial_speed=20.0)
    model.set_inputs(0.0, 0.0, 1.0)
    for _ in range(25):                           # 0.05 s: 1 - exp(-0.5) = 39 % of the pressure
        model.step()
    front = abs(model.outputs.wheel_brake_torque[0])
    assert front == pytest.approx(BASE['brakes']['max_torque_front'] * (1.0 - math.exp(-0.5)), rel=1e-9)


def test_a_reset_puts_the_actuators_at_rest_and_empties_the_delay_lines():
    cfg = with_actuators(steering={'dead_time': 0.02, 'time_constant': 0.05})
    model = VehicleModel(cfg, initial_speed=10.0)
    first = []
    for run in range(2):
        model.reset()
        model.set_inputs(1.0, 0.0, 0.0)
        ys = []
        for _ in range(40):
            model.step()
            ys.append(model.inputs[0])
        first.append(ys)
    assert first[0] == first[1] and first[0][9] == 0.0 and first[0][10] > 0.0


@pytest.mark.parametrize('key, value, reason', [
    ('dead_time', -0.01, 'must be in'), ('dead_time', 0.6, 'must be in'),
    ('time_constant', 3.0, 'must be in'), ('rate_limit', 0.0, 'must be in')])
def test_actuator_values_outside_their_physical_range_are_refused_with_the_key_path(key, value, reason):
    raw = copy.deepcopy(BASE)
    raw.pop('source_path', None)
    raw['actuators'] = {'steering': {key: value}}
    with pytest.raises(VehicleConfigError, match=rf'actuators\.steering\.{key}: {reason}'):
        validate_vehicle_config(raw)


def test_a_dead_time_longer_than_the_delay_line_is_refused():
    cfg = with_actuators(brake={'dead_time': 0.45})
    with pytest.raises(ValueError, match='delay line holds at most 1023'):
        VehicleModel(cfg, step=0.0004)
