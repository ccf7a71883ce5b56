"""Model outputs: preallocated arrays, refreshed in place after every step.

Frames (docs/ARCHITECTURE.md): ``odom`` world frame (z up), ``base_link`` at the
sprung-mass CG with chassis axes, corners ordered FL, FR, RL, RR. SI units.
Scalars are 0-d arrays so consumers holding a reference see the update.
"""

from __future__ import annotations

import numpy as np

CORNER_NAMES = ("front_left", "front_right", "rear_left", "rear_right")

_VECTORS = {                     # name: (size, unit and meaning)
    "position": (3, "m, base_link origin in odom"),
    "orientation": (4, "quaternion x y z w, base_link -> odom"),
    "rpy": (3, "rad, roll pitch yaw (z-y-x)"),
    "velocity": (3, "m/s, base_link axes"),
    "angular_velocity": (3, "rad/s, base_link axes"),
    "acceleration": (3, "m/s^2, absolute, base_link axes"),
    "angular_acceleration": (3, "rad/s^2"),
    "imu_specific_force": (3, "m/s^2, at the IMU point (acceleration minus gravity)"),
    "imu_angular_velocity": (3, "rad/s"),
    "wheel_spin_angle": (4, "rad"),
    "wheel_spin_rate": (4, "rad/s, + rolling forward"),
    "wheel_drive_torque": (4, "N m, from the driveline"),
    "wheel_brake_torque": (4, "N m, applied brake torque (signed, opposing spin)"),
    "steer_angle": (4, "rad, road-wheel heading relative to the chassis, + left"),
    "suspension_travel": (4, "m, wheel-centre vertical displacement, + bump"),
    "tire_normal_load": (4, "N"),
    "tire_slip_ratio": (4, "-, + driving"),
    "tire_slip_angle": (4, "rad"),
    "tire_fx": (4, "N, contact frame"),
    "tire_fy": (4, "N, contact frame"),
    "tire_mz": (4, "N m, aligning moment"),
}
_SCALARS = {
    "time": "s, sim time of the state",
    "speed": "m/s, |velocity|",
    "pinion_angle": "rad",
    "applied_steering_wheel_angle": "rad, in force during the last step",
    "applied_throttle": "0..1",
    "applied_brake": "0..1",
}
#: (name, shape, meaning) of every field, scalars first (the model's layout table uses it)
OUTPUT_FIELDS = (tuple((k, (), v) for k, v in _SCALARS.items())
                 + tuple((k, (n,), v) for k, (n, v) in _VECTORS.items()))


def _columns():
    at, columns = 0, {}
    for name, shape, _ in OUTPUT_FIELDS:
        size = shape[0] if shape else 1
        columns[name] = at if not shape else slice(at, at + size)
        at += size
    return columns, at


#: {field: column (scalar) or slice of columns (vector)} of a row of outputs, OUTPUT_FIELDS
#: order: the layout of the model's record of its out_* fields and of a block's output rows
OUTPUT_COLUMNS, OUTPUT_SIZE = _columns()


class ModelOutputs:
    """Named output arrays (see module docstring for units and frames)."""

    __slots__ = tuple(_VECTORS) + tuple(_SCALARS)

    def __init__(self, views=None):
        """Fresh arrays, or (``views``: the model's VehicleData views) the ``out_*``
        fields of the model's data, which the compiled step writes in place."""
        for name, shape, _ in OUTPUT_FIELDS:
            setattr(self, name, np.zeros(shape) if views is None else getattr(views, "out_" + name))
        if views is None:
            self.orientation[3] = 1.0

    @classmethod
    def of_rows(cls, rows):
        """The fields of many steps: ``rows`` ((n, OUTPUT_SIZE), one row of outputs per step,
        OUTPUT_COLUMNS) as views named as ModelOutputs' fields, a scalar an (n,) column and
        a vector (n, size) columns."""
        rows = np.asarray(rows)
        self = cls.__new__(cls)
        for name, column in OUTPUT_COLUMNS.items():
            setattr(self, name, rows[:, column])
        return self

    @classmethod
    def field_names(cls):
        return tuple(_SCALARS) + tuple(_VECTORS)

    def as_dict(self) -> dict:
        """A copy of every field (floats and lists), for logs and tests."""
        d = {}
        for name in self.field_names():
            v = getattr(self, name)
            d[name] = float(v) if v.ndim == 0 else v.tolist()
        return d
