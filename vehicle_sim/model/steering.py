"""Rack-and-pinion steering with a torsionally compliant column (paper: the pinion keeps
its DOF; the steering-wheel angle is a position input driving it through the column).

Units: m, rad, kg, kg m^2, N m. Steering-wheel angle + = left (REP-103). Rack travel
s = pinion_radius * pinion_angle (+ toward the left, steering the wheels left when
the linkage is built that way by the suspension geometry).
"""

from __future__ import annotations

import numpy as np

from .force_elements import RotationalSpringDamper


class SteeringSystem:
    """Parameters of the steering column, pinion and rack."""

    def __init__(self, pinion_radius, pinion_inertia, rack_mass, column_stiffness,
                 column_damping, steering_wheel_lock, rack_stop_stiffness=None, rack_stop_damping=20.0):
        vals = dict(pinion_radius=pinion_radius, pinion_inertia=pinion_inertia, rack_mass=rack_mass,
                    column_stiffness=column_stiffness, column_damping=column_damping,
                    steering_wheel_lock=steering_wheel_lock)
        for k, v in vals.items():
            v = float(v)
            if not np.isfinite(v) or v < 0.0 or (v == 0.0 and k not in ('rack_mass', 'column_damping')):
                raise ValueError(f'steering.{k}: must be finite and > 0, got {v}')
            setattr(self, k, v)
        self.column = RotationalSpringDamper(self.column_stiffness, self.column_damping)
        # rack end stops: the rack cannot travel past the lock; a steering-wheel step (the
        # command is a position) would otherwise throw the pinion far beyond it (issue 17)
        k_stop = 10.0 * self.column_stiffness if rack_stop_stiffness is None else float(rack_stop_stiffness)
        if not (np.isfinite(k_stop) and k_stop > 0.0 and np.isfinite(rack_stop_damping)
                and rack_stop_damping >= 0.0):
            raise ValueError(f'steering.rack_stop_*: stiffness > 0 and damping >= 0, got {k_stop}, '
                             f'{rack_stop_damping}')
        self.rack_stop_stiffness, self.rack_stop_damping = k_stop, float(rack_stop_damping)

    @classmethod
    def from_config(cls, cfg: dict) -> 'SteeringSystem':
        s = cfg['steering']
        return cls(s['pinion_radius'], s['pinion_inertia'], s['rack_mass'], s['column_stiffness'],
                   s['column_damping'], s['steering_wheel_lock'], s.get('rack_stop_stiffness'),
                   s.get('rack_stop_damping', 20.0))

    @property
    def pinion_equivalent_inertia(self) -> float:
        """Pinion + column inertia plus the rack mass reflected to the pinion, kg m^2."""
        return self.pinion_inertia + self.rack_mass * self.pinion_radius ** 2

    def column_torque(self, steering_wheel_angle, steering_wheel_rate, pinion_angle, pinion_rate) -> float:
        """Torque on the pinion from the column, N m: k (theta_sw - theta_p) + c (w_sw - w_p).

        The steering-wheel angle is clamped to the lock (its rate ignored beyond it)."""
        sw = float(steering_wheel_angle)
        lock = self.steering_wheel_lock
        if sw > lock or sw < -lock:
            sw = lock if sw > 0 else -lock
            steering_wheel_rate = 0.0
        return float(self.column.torque(float(pinion_angle) - sw, float(pinion_rate) - float(steering_wheel_rate)))

    def column_eigenvalues(self, extra_inertia: float = 0.0) -> np.ndarray:
        """Eigenvalues (1/s) of the pinion on the column alone (steering wheel held)."""
        j = self.pinion_equivalent_inertia + extra_inertia
        return np.roots([j, self.column_damping, self.column_stiffness])
