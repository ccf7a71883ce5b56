"""Stand-in with VehicleModel's API (docs/ARCHITECTURE.md) for tests about the ROS shell only.

Kinematic bicycle on flat ground: steering-wheel angle / steering_ratio = front road-wheel
angle, yaw rate = v tan(delta) / wheelbase, longitudinal acceleration from throttle, brake and
a small drag. Fills every ModelOutputs field the node publishes. Not physics: the node tests
that check vehicle behaviour use the real model.
"""
import math

import numpy as np

try:
    from vehicle_sim.model.outputs import ModelOutputs
except ImportError:  # model package mid-construction: load outputs.py on its own (no deps)
    import importlib.util
    from pathlib import Path
    _spec = importlib.util.spec_from_file_location(
        '_vehicle_sim_model_outputs',
        Path(__file__).resolve().parent.parent / 'vehicle_sim' / 'model' / 'outputs.py')
    _mod = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(_mod)
    ModelOutputs = _mod.ModelOutputs


class ModelDiverged(RuntimeError):
    pass


class FakeModel:
    wheelbase = 2.7          # m
    steering_ratio = 16.0    # -
    wheel_radius = 0.3       # m
    max_accel = 4.0          # m/s^2 at full throttle
    max_decel = 9.0          # m/s^2 at full brake
    steering_wheel_lock = 8.0

    def __init__(self, cfg=None, integrator='ab2', step=0.002, road=None,
                 initial_speed=0.0, initial_pose=(0.0, 0.0, 0.0)):
        self.step_size = float(step)
        self.integrator = integrator
        self.initial_speed = float(initial_speed)
        self.initial_pose = tuple(float(v) for v in initial_pose)
        self.outputs = ModelOutputs()
        self.diverge_at_step = None      # tests set this to provoke ModelDiverged
        self.diverge_on_full_throttle = False
        self._inputs = (0.0, 0.0, 0.0)
        self.reset()

    @property
    def time(self):
        return self.step_count * self.step_size

    def reset(self, pose=None, speed=None):
        self.step_count = 0
        self.x, self.y, self.yaw = self.initial_pose if pose is None else pose
        self.v = self.initial_speed if speed is None else speed
        self.spin = 0.0
        self._inputs = (0.0, 0.0, 0.0)
        self._update_outputs(0.0, 0.0, 0.0)

    def set_inputs(self, steering_wheel_angle, throttle, brake):
        sw = float(np.clip(steering_wheel_angle, -self.steering_wheel_lock, self.steering_wheel_lock))
        self._inputs = (sw, float(np.clip(throttle, 0, 1)), float(np.clip(brake, 0, 1)))

    def step(self):
        if self.diverge_at_step is not None and self.step_count >= self.diverge_at_step:
            raise ModelDiverged(f'fake divergence at step {self.step_count}')
        if self.diverge_on_full_throttle and self._inputs[1] >= 1.0:
            raise ModelDiverged(f'fake divergence at full throttle, step {self.step_count}')
        h = self.step_size
        sw, thr, brk = self._inputs
        delta = sw / self.steering_ratio
        accel = thr * self.max_accel - 0.02 * self.v - 0.0004 * self.v * self.v
        if self.v > 0.0:
            accel -= brk * self.max_decel
        v_new = max(0.0, self.v + accel * h)
        accel = (v_new - self.v) / h
        yaw_rate = self.v * math.tan(delta) / self.wheelbase
        self.x += self.v * math.cos(self.yaw) * h
        self.y += self.v * math.sin(self.yaw) * h
        self.yaw += yaw_rate * h
        self.v = v_new
        self.spin += self.v / self.wheel_radius * h
        self.step_count += 1
        self._update_outputs(delta, accel, yaw_rate)

    def _update_outputs(self, delta, accel, yaw_rate):
        o = self.outputs
        sw, thr, brk = self._inputs
        o.time[()] = self.time
        o.position[:] = (self.x, self.y, 0.55)
        o.orientation[:] = (0.0, 0.0, math.sin(self.yaw / 2), math.cos(self.yaw / 2))
        o.rpy[:] = (0.0, 0.0, self.yaw)
        o.velocity[:] = (self.v, 0.0, 0.0)
        o.angular_velocity[:] = (0.0, 0.0, yaw_rate)
        o.acceleration[:] = (accel, self.v * yaw_rate, 0.0)
        o.imu_specific_force[:] = (accel, self.v * yaw_rate, 9.81)
        o.imu_angular_velocity[:] = (0.0, 0.0, yaw_rate)
        o.speed[()] = abs(self.v)
        o.wheel_spin_angle[:] = self.spin
        o.wheel_spin_rate[:] = self.v / self.wheel_radius
        o.wheel_drive_torque[:] = (thr * 400.0, thr * 400.0, 0.0, 0.0)
        o.wheel_brake_torque[:] = -brk * 1000.0 if self.v > 0 else 0.0
        o.steer_angle[:] = (delta, delta, 0.0, 0.0)
        o.suspension_travel[:] = 0.0
        o.pinion_angle[()] = sw
        o.tire_normal_load[:] = (3600.0, 3600.0, 2800.0, 2800.0)
        o.tire_slip_ratio[:] = 0.0
        o.tire_slip_angle[:] = 0.0
        o.tire_fx[:] = 0.0
        o.tire_fy[:] = 0.0
        o.tire_mz[:] = 0.0
        o.applied_steering_wheel_angle[()] = sw
        o.applied_throttle[()] = thr
        o.applied_brake[()] = brk


def node_factory(vehicle, integrator, step, road, initial_speed, initial_pose):
    """vehicle_sim_node `model_factory` hook: -p model_factory:=test/fake_model.py:node_factory"""
    return (FakeModel(step=step, initial_speed=initial_speed, initial_pose=initial_pose),
            FakeModel.steering_wheel_lock)


def diverging_node_factory(vehicle, integrator, step, road, initial_speed, initial_pose):
    """node_factory whose model diverges at the first step with full throttle (a test sends
    throttle 1.0 to put the node into the diverged state when it wants)."""
    model, lock = node_factory(vehicle, integrator, step, road, initial_speed, initial_pose)
    model.diverge_on_full_throttle = True
    return model, lock
