"""A small stand-in for vehicle_sim.model.VehicleModel (same API, see docs/ARCHITECTURE.md).

Used by the replay tests so they do not depend on (or wait for) the full multibody model:
a kinematic bicycle with first-order longitudinal dynamics. Deterministic, cheap per step.
Load it with ``--model-factory test/replay_fake_model.py:make_model``.
"""
import math

from vehicle_sim.model.outputs import ModelOutputs

WHEELBASE = 2.7          # m
STEERING_RATIO = 16.0    # steering-wheel angle / road-wheel angle
WHEEL_RADIUS = 0.31      # m


class FakeDiverged(RuntimeError):
    """Like vehicle_sim.model.ModelDiverged."""


DIVERGE_STEERING = 7.5   # rad: the stand-in "diverges" at or beyond this steering-wheel angle


class FakeVehicleModel:
    def __init__(self, cfg=None, integrator='ab2', step=0.002, road=None,
                 initial_speed=0.0, initial_pose=(0.0, 0.0, 0.0)):
        self.cfg = cfg
        self.integrator = integrator
        self.step_size = float(step)
        self.initial_speed = float(initial_speed)
        self.initial_pose = tuple(float(v) for v in initial_pose)
        self.outputs = ModelOutputs()     # the real output arrays: same fields and shapes
        self.reset()

    @property
    def time(self):
        return self.step_count * self.step_size

    def reset(self, pose=None, speed=None):
        self.step_count = 0
        self._x, self._y, self._yaw = self.initial_pose if pose is None else pose
        self._v = self.initial_speed if speed is None else speed
        self._inputs = (0.0, 0.0, 0.0)
        self._spin = 0.0
        self._update_outputs(0.0, 0.0)

    def set_inputs(self, steering_wheel_angle, throttle, brake):
        def clean(value, lo, hi):
            value = float(value)
            return min(max(value, lo), hi) if math.isfinite(value) else 0.0
        self._inputs = (clean(steering_wheel_angle, -10.0, 10.0), clean(throttle, 0.0, 1.0),
                        clean(brake, 0.0, 1.0))

    def step(self):
        dt = self.step_size
        swa, throttle, brake = self._inputs
        if abs(swa) >= DIVERGE_STEERING:
            raise FakeDiverged(f'model diverged at t = {self.time + dt:.4f} s: stand-in limit')
        delta = swa / STEERING_RATIO
        accel = 3.0 * throttle - (8.0 * brake if self._v > 0.0 else 0.0) - 0.02 * self._v
        v_new = max(0.0, self._v + accel * dt)
        accel = (v_new - self._v) / dt
        yaw_rate = self._v * math.tan(delta) / WHEELBASE
        self._x += self._v * math.cos(self._yaw) * dt
        self._y += self._v * math.sin(self._yaw) * dt
        self._yaw += yaw_rate * dt
        self._v = v_new
        self._spin += self._v / WHEEL_RADIUS * dt
        self.step_count += 1
        self._update_outputs(accel, yaw_rate, delta)

    def _update_outputs(self, accel, yaw_rate, delta=0.0):
        o = self.outputs
        swa, throttle, brake = self._inputs
        o.time[()] = self.time
        o.position[:] = (self._x, self._y, 0.0)
        half = 0.5 * self._yaw
        o.orientation[:] = (0.0, 0.0, math.sin(half), math.cos(half))
        o.rpy[:] = (0.0, 0.0, self._yaw)
        o.velocity[:] = (self._v, 0.0, 0.0)
        o.angular_velocity[:] = (0.0, 0.0, yaw_rate)
        o.acceleration[:] = (accel, self._v * yaw_rate, 0.0)
        o.imu_specific_force[:] = (accel, self._v * yaw_rate, 9.81)
        o.imu_angular_velocity[:] = (0.0, 0.0, yaw_rate)
        o.speed[()] = self._v
        o.wheel_spin_angle[:] = self._spin
        o.wheel_spin_rate[:] = self._v / WHEEL_RADIUS
        o.wheel_drive_torque[:] = (150.0 * throttle, 150.0 * throttle, 0.0, 0.0)
        o.wheel_brake_torque[:] = 1000.0 * brake
        o.steer_angle[:] = (delta, delta, 0.0, 0.0)
        o.tire_normal_load[:] = 3700.0
        o.tire_fy[:] = 1500.0 * yaw_rate * self._v
        o.tire_fx[:] = 400.0 * accel
        o.pinion_angle[()] = swa
        o.applied_steering_wheel_angle[()] = swa
        o.applied_throttle[()] = throttle
        o.applied_brake[()] = brake


def make_model(vehicle=None, integrator='ab2', step=0.002, road=None, initial_speed=0.0,
               initial_pose=(0.0, 0.0, 0.0)):
    """Model factory with the signature replay uses for vehicle_sim.model."""
    return FakeVehicleModel(vehicle, integrator=integrator, step=step, road=road,
                            initial_speed=initial_speed, initial_pose=initial_pose)
