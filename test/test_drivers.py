"""The offline manoeuvres' drivers (model/drivers.py): each law as its definition says, and
the compiled driver of the model's block of steps the Python driver bit for bit."""

import math

import numpy as np
import pytest

from vehicle_sim.model import VehicleModel
from vehicle_sim.model import scenarios
from vehicle_sim.model.drivers import DriverProgram, ProgramDriver, SpeedController, speed_pi, steer_ramp
from vehicle_sim.model.scenarios import SCENARIOS, make_scenario, run_scenario

KP, KI, GAIN, H = 0.6, 0.15, 0.15, 0.002


def test_the_speed_pi_gives_throttle_below_the_target_and_brake_above_it():
    """u = kp e + integral(ki e); throttle min(1, u) for u >= 0, else brake gain |u| / kp:
    the numbers by hand (1e-15: a few roundings of numbers of order 1)."""
    th, br, integral = speed_pi(10.0, KP, KI, GAIN, 0.0, 9.9, H)
    assert integral == pytest.approx(KI * 0.1 * H, abs=1e-15)
    assert (th, br) == (pytest.approx(KP * 0.1 + KI * 0.1 * H, abs=1e-15), 0.0)
    th, br, integral = speed_pi(10.0, KP, KI, GAIN, 0.0, 10.5, H)
    u = KP * -0.5 + KI * -0.5 * H
    assert (th, br) == (0.0, pytest.approx(GAIN * -u / KP, abs=1e-15))
    assert speed_pi(10.0, KP, KI, GAIN, 0.0, 0.0, H)[:2] == (1.0, 0.0)        # saturated
    assert speed_pi(10.0, KP, KI, GAIN, 0.0, 30.0, H)[:2] == (0.0, 1.0)


def test_the_speed_pi_integral_is_held_within_minus_0_3_and_1():
    """Anti-windup: far below the target for long the integral stops at 1.0, far above at -0.3."""
    pi = SpeedController(10.0)
    for _ in range(100_000):
        pi(0.0, H)
    assert pi.integral == 1.0
    for _ in range(100_000):
        pi(40.0, H)
    assert pi.integral == -0.3


@pytest.mark.parametrize("angle", [0.7, -0.7])
def test_the_steering_ramp_is_zero_then_rises_at_its_rate_then_holds_the_angle(angle):
    rate, t0 = math.radians(200.0), 1.0
    assert steer_ramp(0.999, t0, rate, angle) == 0.0
    assert steer_ramp(1.1, t0, rate, angle) == pytest.approx(math.copysign(rate * 0.1, angle), rel=1e-12)
    assert steer_ramp(1.0 + abs(angle) / rate + 1e-6, t0, rate, angle) == angle
    assert steer_ramp(9.0, t0, rate, angle) == angle


def test_launch_and_stop_brakes_from_the_top_speed_on_even_when_the_speed_drops():
    drive = ProgramDriver(DriverProgram.launch_stop(top_speed=10.0, brake_pedal=0.6))

    class Out:
        velocity = np.zeros(3)
    out = Out()
    commands = []
    for v in (0.0, 9.99, 10.0, 9.0, 0.0):
        out.velocity[0] = v
        commands.append(drive(0.0, out, H))
    assert commands == [(0.0, 1.0, 0.0)] * 2 + [(0.0, 0.0, 0.6)] * 3


def _python_driver(scenario):
    """The scenario with its DriverProgram run as Python before every step."""
    program = scenario.make_driver
    scenario.make_driver = lambda model: program(model)
    return scenario


@pytest.mark.parametrize("name", SCENARIOS)
def test_each_scenario_runs_its_compiled_driver_bit_for_bit_as_its_python_driver(name):
    """run_scenario runs a DriverProgram inside the model's block of steps (no Python per step):
    every kept signal after every step is the Python driver's run, bit for bit (the same
    operations in the same order), and so are the commands the driver gave."""
    runs, commands = [], []
    for compiled in (True, False):
        sc = make_scenario(name, steering_wheel_angle=0.5 if name == "step-steer" else None)
        if not compiled:
            sc = _python_driver(sc)
        given = []
        run = run_scenario(sc, on_block=lambda rows, cmds: given.append(cmds.copy()))
        runs.append(run)
        commands.append(np.concatenate(given))
    compiled, python = runs
    assert compiled.diverged is None and python.diverged is None
    assert np.array_equal(compiled.time, python.time)
    for key, values in python.signals.items():
        assert np.array_equal(compiled.signals[key], values), key
    assert np.array_equal(commands[0], commands[1])
    assert compiled.metrics.keys() == python.metrics.keys()


def test_a_compiled_driver_diverges_at_the_step_and_with_the_words_of_the_python_driver(monkeypatch):
    """euler at 20 ms with 2 rad of steering diverges: the same steps run, the same reason;
    blocks of 7 steps so that the failing step is inside a block."""
    monkeypatch.setattr(scenarios, "DRIVEN_BLOCK", 7)
    runs = []
    for compiled in (True, False):
        sc = make_scenario("step-steer", steering_wheel_angle=2.0)
        sc = sc if compiled else _python_driver(sc)
        runs.append(run_scenario(sc, integrator="euler", step=0.02))
    assert runs[0].diverged and runs[0].diverged == runs[1].diverged
    assert np.array_equal(runs[0].time, runs[1].time)
    assert np.array_equal(runs[0].signals["vx"], runs[1].signals["vx"])


def test_the_model_refuses_a_block_that_mixes_driver_and_given_inputs():
    """step_block (given inputs) with a driver set, drive_block without one: a RuntimeError,
    never a block that silently runs stale rows; reset() clears the driver."""
    model = VehicleModel("sedan_macpherson")
    with pytest.raises(RuntimeError, match="without a driver"):
        model.drive_block(3)
    model.set_driver(DriverProgram.speed_steer(5.0))
    with pytest.raises(RuntimeError, match="with a driver set"):
        model.step_block(np.zeros((3, 3)))
    model.drive_block(3)
    assert model.step_count == 3
    model.reset()
    model.step_block(np.zeros((3, 3)))
    assert model.step_count == 3
