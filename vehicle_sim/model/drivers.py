"""The offline manoeuvres' drivers (scenarios.py), written once for Python and the compiled block.

A driver turns the simulation time t (s, at the step's start) and the forward speed the
model output after the last step (m/s, base_link x) into the step's commands: steering-wheel
angle (rad), throttle and brake (0..1). Two laws cover the shipped manoeuvres:

* ``DRIVER_SPEED_STEER``: a PI cruise control on the forward speed (throttle, or brake when
  the PI output is negative) and a steering-wheel ramp from ``t_start`` at ``rate`` to
  ``angle`` (angle 0: straight ahead): the paper's bump runs and step steer;
* ``DRIVER_LAUNCH_STOP``: full throttle until the speed reaches ``top_speed``, then the brake
  pedal at ``brake_pedal`` (launch-and-stop).

Each law is one plain function. The Python drivers run it as Python (``ProgramDriver``, the
``SpeedController`` the validation uses); the model's block of steps runs it compiled
(stepper.model_call, MODE_BLOCK with D.driver_kind set: ``VehicleModel.drive_block``), so a
scenario runs without a Python call per step. The same operations in the same order, and
Python's min/max written out as the pick they make: the compiled run is the Python run bit
for bit (test_drivers.py). A driver program is a kind and up to N_DRIVER_PARAMS numbers;
its state (the PI integral, the launch phase) starts at zero.
"""

from __future__ import annotations

from dataclasses import dataclass

from .jit import jit_inline

DRIVER_NONE, DRIVER_SPEED_STEER, DRIVER_LAUNCH_STOP = 0, 1, 2
N_DRIVER_PARAMS = 8
N_DRIVER_STATE = 2
#: the parameters of each law, in the order of the program's numbers
DRIVER_PARAMS = {
    DRIVER_SPEED_STEER: ("target_speed", "kp", "ki", "brake_gain", "t_start", "rate", "angle"),
    DRIVER_LAUNCH_STOP: ("top_speed", "brake_pedal"),
}
INTEGRAL_LO, INTEGRAL_HI = -0.3, 1.0     # the PI integral's clamp (pedal fraction)
KP_FLOOR = 1e-9                           # the brake mapping divides by kp
KP, KI, BRAKE_GAIN = 0.6, 0.15, 0.15      # the cruise control's gains (1/(m/s), 1/m, -)


def speed_pi(target, kp, ki, brake_gain, integral, speed, h):
    """PI cruise control on forward speed -> (throttle, brake, the new integral): the integral
    of ki * error clamped to [INTEGRAL_LO, INTEGRAL_HI]; a negative PI output u brakes with
    brake_gain * |u| / kp. Pedals within 0..1."""
    err = target - speed
    v = integral + ki * err * h
    v = v if v > INTEGRAL_LO else INTEGRAL_LO          # max(INTEGRAL_LO, v)
    integral = v if v < INTEGRAL_HI else INTEGRAL_HI   # min(INTEGRAL_HI, v)
    u = kp * err + integral
    if u >= 0.0:
        return (u if u < 1.0 else 1.0), 0.0, integral
    gain = kp if not KP_FLOOR > kp else KP_FLOOR        # max(kp, KP_FLOOR)
    b = -brake_gain * u / gain
    return 0.0, (b if b < 1.0 else 1.0), integral


def steer_ramp(t, t_start, rate, angle):
    """Steering-wheel angle: 0 before t_start, then a ramp at ``rate`` (rad/s) held at ``angle``."""
    if t < t_start:
        return 0.0
    if angle >= 0:
        r = rate * (t - t_start)
        return r if r < angle else angle                # min(angle, r)
    r = -rate * (t - t_start)
    return r if r > angle else angle                    # max(angle, r)


def _driver_command_of(speed_pi, steer_ramp):
    """driver_command over the given laws: the Python functions, or their compiled forms."""
    def driver_command(kind, params, state, t, speed, h):
        """The commands (steering-wheel angle, throttle, brake) of driver program ``kind`` with
        ``params`` at time t for the forward speed ``speed``; advances ``state`` (2 numbers)."""
        if kind == DRIVER_SPEED_STEER:
            th, br, integral = speed_pi(params[0], params[1], params[2], params[3], state[0],
                                        speed, h)
            state[0] = integral
            return steer_ramp(t, params[4], params[5], params[6]), th, br
        # DRIVER_LAUNCH_STOP: state[1] = 1 once braking
        if state[1] == 0.0 and speed >= params[0]:
            state[1] = 1.0
        if state[1] == 0.0:
            return 0.0, 1.0, 0.0
        return 0.0, 0.0, params[1]
    return driver_command


driver_command = _driver_command_of(speed_pi, steer_ramp)
_driver_command = jit_inline(_driver_command_of(jit_inline(speed_pi), jit_inline(steer_ramp)))


@jit_inline
def driver_stage(p, d, row):
    """The block's driver (D.driver_kind): its commands for step ``row`` into D.block_inputs
    (then applied as set_inputs would), from the time at the step's start and the forward
    speed of the outputs after the last step."""
    sw, th, br = _driver_command(d.driver_kind, d.driver_params, d.driver_state,
                                 d.step_count * p.h, d.out_velocity[0], p.h)
    u = d.block_inputs
    u[row, 0] = sw
    u[row, 1] = th
    u[row, 2] = br


@dataclass(frozen=True)
class DriverProgram:
    """A driver law (DRIVER_*) and its numbers (DRIVER_PARAMS[kind] order)."""

    kind: int
    params: tuple

    @classmethod
    def speed_steer(cls, target_speed, t_start=0.0, rate=0.0, angle=0.0, kp=KP, ki=KI,
                    brake_gain=BRAKE_GAIN):
        return cls(DRIVER_SPEED_STEER, tuple(float(v) for v in (target_speed, kp, ki, brake_gain,
                                                                  t_start, rate, angle)))

    @classmethod
    def launch_stop(cls, top_speed, brake_pedal):
        return cls(DRIVER_LAUNCH_STOP, (float(top_speed), float(brake_pedal)))

    def __post_init__(self):
        if self.kind not in DRIVER_PARAMS or len(self.params) != len(DRIVER_PARAMS[self.kind]):
            raise ValueError(f"driver program {self.kind}: needs {DRIVER_PARAMS.get(self.kind)}")

    def __call__(self, model=None):
        """A fresh Python driver of this program: a Scenario's ``make_driver(model)``."""
        return ProgramDriver(self)


class ProgramDriver:
    """A driver program run as Python: ``drive(t, outputs, h) -> (sw, throttle, brake)``."""

    def __init__(self, program: DriverProgram):
        self.program = program
        self.state = [0.0] * N_DRIVER_STATE

    def __call__(self, t, out, h):
        return driver_command(self.program.kind, self.program.params, self.state, t,
                              float(out.velocity[0]), h)


class SpeedController:
    """PI cruise control on forward speed -> (throttle, brake) pedals (speed_pi)."""

    def __init__(self, target: float, kp: float = KP, ki: float = KI, brake_gain: float = BRAKE_GAIN):
        self.target = float(target)
        self.kp, self.ki, self.brake_gain = kp, ki, brake_gain
        self.integral = 0.0

    def __call__(self, speed: float, h: float):
        th, br, self.integral = speed_pi(self.target, self.kp, self.ki, self.brake_gain,
                                         self.integral, speed, h)
        return th, br
