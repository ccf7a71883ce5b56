"""Any in-range command sequence keeps the plant physical (issue 17, defect 1): random
commands through every input convention's adapter, standing and moving, for a simulated
minute each, never make the model diverge or leave finite, physical states.

The commands are the worst a careless driver or a stray publisher can send inside the
declared ranges: steering flicks between the locks at random intervals (20-400 ms), pedals
jumping between 0 and 1, speed and yaw-rate / road-wheel targets jumping across their
range; held for random times, as a joystick or a looping script would."""

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from msg_adapters.inputs import CONVENTIONS, CommandInputs, JoyMapping
from vehicle_sim.model import ModelDiverged, VehicleModel
from vehicle_sim.recording import topics as tp
from vehicle_sim.vehicle_geometry import motion_options, vehicle_geometry

STEP = 0.002
DURATION = 60.0                 # s simulated per case ("for minutes" over the whole test)


def _messages(convention, rng, lock, max_steer):
    """{topic key: message} of one random in-range command set of `convention`."""
    f = lambda v: NS(data=float(v))                                   # noqa: E731
    flick = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.0))     # of the lock
    pedal = lambda: float(rng.choice([0.0, 1.0, rng.uniform(0.0, 1.0)]))   # noqa: E731
    speed = float(rng.uniform(0.0, 40.0))
    if convention.startswith("float"):
        sw = flick if convention.endswith("normalized") else flick * lock
        return {"cmd_steering": f(sw), "cmd_throttle": f(pedal()), "cmd_brake": f(pedal() * (rng.random() < 0.3))}
    if convention == "joy":
        axes = [0.0] * 8
        m = JoyMapping()
        axes[m.steering_axis] = flick
        for axis in (m.throttle_axis, m.brake_axis):
            if axis >= 0:
                axes[axis] = float(rng.uniform(-1.0, 1.0))
        return {"cmd_joy": NS(axes=axes, buttons=[1] * 12)}
    steer = flick * max_steer
    if convention in ("twist", "twist_stamped"):
        tw = NS(linear=NS(x=speed, y=0.0, z=0.0), angular=NS(x=0.0, y=0.0, z=float(rng.uniform(-1.5, 1.5))))
        msg = tw if convention == "twist" else NS(header=None, twist=tw)
        return {"cmd_twist": msg}
    if convention == "ackermann":
        return {"cmd_ackermann": NS(header=None, drive=NS(
            speed=speed, steering_angle=steer, steering_angle_velocity=float(rng.choice([0.0, 5.0])),
            acceleration=float(rng.choice([0.0, 3.0])), jerk=0.0))}
    return {"cmd_control": NS(
        lateral=NS(steering_tire_angle=steer, steering_tire_rotation_rate=float(rng.choice([0.0, 5.0])),
                   is_defined_steering_tire_rotation_rate=True),
        longitudinal=NS(velocity=speed, acceleration=float(rng.choice([0.0, 3.0])), jerk=0.0,
                        is_defined_acceleration=True, is_defined_jerk=False))}


CASES = ([(c, v, "sedan_macpherson") for c in CONVENTIONS for v in (0.0, 15.0)]
         + [("float64", 15.0, v) for v in ("sedan_trailing_arm", "sedan_double_wishbone", "bmw320i_commonroad")])


@pytest.mark.parametrize("convention,initial_speed,vehicle", CASES,
                         ids=[f"{c}-{'moving' if v else 'standing'}-{veh}" for c, v, veh in CASES])
def test_random_in_range_commands_for_a_minute_never_make_the_plant_diverge(convention, initial_speed, vehicle):
    model = VehicleModel(vehicle, step=STEP, initial_speed=initial_speed)
    geo = vehicle_geometry(vehicle)              # the node's and the replay's adapter settings
    lock = geo.steering_wheel_lock
    cmd = CommandInputs(convention, steering_lock=lock, **motion_options(convention, vehicle, STEP))
    keys = {spec.key for spec in tp.command_topics(convention)}
    rng = np.random.default_rng([CONVENTIONS.index(convention), int(initial_speed), len(vehicle)])
    out = model.outputs
    next_change = 0.0
    steps = int(round(DURATION / STEP))
    try:
        for k in range(steps):
            now = k * STEP
            if now >= next_change:
                for key, msg in _messages(convention, rng, lock, geo.max_steer).items():
                    assert key in keys, key
                    assert cmd.handler(key)(msg, now), (key, cmd.last_reason)
                next_change = now + rng.uniform(0.02, 0.4)
            sw, th, br, _ = cmd.applied(now, 0.0, measured=out)
            model.set_inputs(sw, th, br)
            model.step()
    except ModelDiverged as exc:
        pytest.fail(f"{convention}, {initial_speed} m/s: diverged at {model.time:.2f} s: {exc}")
    x = model.state
    assert np.all(np.isfinite(x))
    assert abs(out.velocity[0]) < 60.0          # a 2-t car on full throttle for a minute: < 216 km/h
    assert abs(out.rpy[0]) < math.radians(30.0)  # no roll-over on a flat road
    assert cmd.rejected_total() == 0             # every command was in range (nothing silently dropped)
