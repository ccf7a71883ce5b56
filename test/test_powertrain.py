"""Powertrain (engine map, converter, automatic gearbox, open differential) and brakes."""

import copy

import numpy as np
import pytest

from vehicle_sim.model import load_vehicle_config
from vehicle_sim.model.brakes import Brakes
from vehicle_sim.model.powertrain import RPM_PER_RAD_S, Powertrain
from vehicle_sim.validation.references import mass_properties


@pytest.fixture(scope='module')
def cfg():
    return load_vehicle_config('sedan_macpherson')


def test_full_throttle_from_rest_gives_torque_and_idle_floor(cfg):
    pt = Powertrain.from_config(cfg)
    t = pt.drive_torques(1.0, np.zeros(4), np.zeros(4))
    assert t[0] > 0 and t[0] == pytest.approx(t[1]) and np.all(t[2:] == 0.0)     # fwd, open diff
    assert pt.engine_speed >= pt.idle_speed
    assert pt.torque_ratio > 1.0                                                  # converter multiplies
    # zero throttle at rest: no creep and no drag
    t0 = pt.drive_torques(0.0, np.zeros(4), np.zeros(4))
    assert np.all(t0 == 0.0)
    assert pt.engine_speed == pt.idle_speed


def test_engine_braking_at_speed(cfg):
    pt = Powertrain.from_config(cfg)
    w = np.full(4, 20.0)
    pt.update(w)
    t = pt.drive_torques(0.0, w, np.zeros(4))
    assert t[0] < 0 and t[1] < 0


@pytest.mark.parametrize('drive,share', [('fwd', None), ('rwd', None), ('awd', 0.4)])
def test_torque_split(cfg, drive, share):
    c = copy.deepcopy(cfg)
    c['powertrain']['drive'] = drive
    if share is not None:
        c['powertrain']['awd_front_share'] = share
    pt = Powertrain.from_config(c)
    t = pt.drive_torques(0.7, np.full(4, 10.0), np.zeros(4))
    assert t[0] == pytest.approx(t[1]) and t[2] == pytest.approx(t[3])
    total = t.sum()
    front = (t[0] + t[1]) / total
    assert front == pytest.approx({'fwd': 1.0, 'rwd': 0.0, 'awd': 0.4}[drive])


def test_bad_input_is_safe(cfg):
    pt = Powertrain.from_config(cfg)
    t = pt.drive_torques(float('nan'), np.full(4, np.nan), np.zeros(4))
    assert np.all(np.isfinite(t))
    pt.update(np.full(4, np.nan))
    assert pt.gear == 1


def _launch(cfg, t_end=40.0, h=0.002, target=None):
    """Point-mass sedan with rolling wheels (no slip), front traction limit mu * static
    front load, rolling resistance; gear selection once per step. Returns a log."""
    pt = Powertrain.from_config(cfg)
    m = mass_properties(cfg)['mass']                 # whole car, rack included
    tire = cfg['axles']['front']['tire']
    R = tire['unloaded_radius'] - 0.015
    inertia = 2 * cfg['axles']['front']['wheel']['spin_inertia'] + 2 * cfg['axles']['rear']['wheel']['spin_inertia']
    m_eq = m + inertia / R ** 2
    front_load = 0.6 * m * 9.81
    v = 0.0
    out = np.zeros(4)
    log = []
    t100 = None
    for i in range(int(t_end / h)):
        w = np.full(4, v / R)
        pt.update(w, h)
        throttle = 1.0 if target is None else min(1.0, max(0.0, 0.5 * (target - v)))
        torque = pt.drive_torques(throttle, w, out).sum()
        force = min(torque / R, tire['friction_static'] * front_load)
        v += h * (force - tire['rolling_resistance'] * m * 9.81) / m_eq
        v = max(v, 0.0)
        log.append((i * h, v, pt.gear, pt.engine_speed, throttle))
        if t100 is None and v >= 100 / 3.6:
            t100 = (i + 1) * h
            if target is None:
                break
    return np.array(log), t100


def test_launch_zero_to_hundred_and_shifts(cfg):
    log, t100 = _launch(cfg)
    print(f'\n0-100 km/h: {t100:.2f} s (point mass, no aero), gears used: {sorted(set(log[:, 2].astype(int)))}')
    assert t100 is not None and 6.0 < t100 < 14.0
    gears = log[:, 2]
    assert np.all(np.diff(gears) >= 0)                    # full-throttle run: upshifts only
    assert gears[-1] >= 3
    assert np.all(log[:, 3] >= cfg['powertrain']['engine']['idle_speed'] - 1e-9)
    assert np.max(log[:, 3]) <= cfg['powertrain']['engine']['speed'][-1] + 1e-9


def test_holds_eighty(cfg):
    target = 80 / 3.6
    log, _ = _launch(cfg, t_end=40.0, target=target)
    tail = log[-2500:]                                    # last 5 s
    assert np.all(np.abs(tail[:, 1] - target) < 0.5)
    assert 0.0 < tail[-1, 4] < 1.0                        # part throttle holds it
    assert np.ptp(tail[:, 2]) == 0                        # no gear hunting at cruise


def test_gear_constant_within_drive_torques(cfg):
    pt = Powertrain.from_config(cfg)
    pt.update(np.zeros(4))                                # first update after reset: at rest -> 1st
    assert pt.gear == 1
    w = np.full(4, 60.0)                                  # far above the up-shift speed in 1st
    for _ in range(5):
        pt.drive_torques(1.0, w, np.zeros(4))
    assert pt.gear == 1                                   # only update() shifts
    pt.update(w)
    assert pt.gear == 2
    pt.update(w)
    assert pt.gear == 2                                   # minimum interval between shifts
    pt.reset()
    assert pt.gear == 1 and pt.engine_speed == pt.idle_speed


def test_starting_at_speed_selects_a_cruising_gear(cfg):
    pt = Powertrain.from_config(cfg)
    w = np.full(4, 40.0)                                  # ~42 km/h
    pt.update(w)
    n = pt.schedule_speed(w)
    assert pt.gear > 1 and cfg['powertrain']['shift_down_speed'] < n < cfg['powertrain']['shift_up_speed']
    assert pt.schedule_speed(w, pt.gear_index + 1 if pt.gear < len(pt.gear_ratios) else pt.gear_index) \
        <= 1.1 * cfg['powertrain']['shift_down_speed'] or pt.gear == len(pt.gear_ratios)


def test_brakes_capacity(cfg):
    b = Brakes.from_config(cfg)
    out = np.zeros(4)
    assert b.capacity(1.0, out) is out
    assert np.allclose(out, [cfg['brakes']['max_torque_front']] * 2 + [cfg['brakes']['max_torque_rear']] * 2)
    assert np.allclose(b.capacity(0.5, out)[0], 0.5 * cfg['brakes']['max_torque_front'])
    assert np.all(b.capacity(-3.0, out) == 0.0)
    assert np.allclose(b.capacity(7.0, out), b.max_torque)
    assert np.all(b.capacity(float('nan'), out) == 0.0)


def test_engine_speed_follows_wheels_when_coupled(cfg):
    pt = Powertrain.from_config(cfg)
    w = np.full(4, 30.0)
    pt.update(w)
    pt.drive_torques(0.1, w, np.zeros(4))                # light throttle: converter coupled
    expected = 30.0 * pt.gear_ratios[pt.gear_index] * pt.final_drive * RPM_PER_RAD_S
    assert pt.engine_speed == pytest.approx(expected)
    assert pt.torque_ratio == 1.0
