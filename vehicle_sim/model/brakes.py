"""Brake pedal -> brake torque capacity per wheel (front/rear split from the config).

Units: N m. The equations of motion apply the capacity as Coulomb friction between
wheel and carrier (static when the wheel is at rest relative to the carrier,
kinetic otherwise), so here only the magnitude limit is computed.
"""

from __future__ import annotations

import numpy as np


class Brakes:
    """max_torque (4): FL, FR, RL, RR brake torque at full pedal, N m."""

    def __init__(self, max_torque_front: float, max_torque_rear: float):
        t = np.array([max_torque_front, max_torque_front, max_torque_rear, max_torque_rear], dtype=float)
        if not np.all(np.isfinite(t)) or np.any(t < 0.0):
            raise ValueError(f'brake torques must be finite and >= 0, got {t}')
        self.max_torque = t
        self._out = np.zeros(4)

    @classmethod
    def from_config(cls, cfg: dict) -> 'Brakes':
        b = cfg['brakes']
        return cls(b['max_torque_front'], b['max_torque_rear'])

    def capacity(self, pedal: float, out=None) -> np.ndarray:
        """Brake torque magnitude limit (4), N m, for pedal 0..1 (clamped; NaN -> 0)."""
        out = self._out if out is None else out
        p = float(pedal)
        p = 0.0 if not np.isfinite(p) else min(1.0, max(0.0, p))
        np.multiply(self.max_torque, p, out=out)
        return out
