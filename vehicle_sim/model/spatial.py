"""Small rotation helpers (quaternions as [w, x, y, z], right-handed, body -> world)."""

from __future__ import annotations

import numpy as np


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """[w, x, y, z] of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def rpy_from_matrix(A: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (z-y-x) of a rotation matrix."""
    out[0] = np.arctan2(A[2, 1], A[2, 2])
    out[1] = -np.arcsin(max(-1.0, min(1.0, A[2, 0])))
    out[2] = np.arctan2(A[1, 0], A[0, 0])
    return out


def cross(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Row-wise cross product of (..., 3) arrays; numpy.cross without its axis handling
    overhead (which dominates for the model's small stacks)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    if out is None:
        out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out
