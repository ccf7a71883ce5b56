"""Suspension super-element kinematics: the loop-closure interface (one object per axle).

Every suspension type answers one question (THEORY.md "Linkage kinematics"): for a corner
(0 = left, 1 = right of the axle) and that corner's local variables ``(x0, x1)``, where are
the wheel carrier (knuckle + non-spinning wheel) and its force-element attachment points, in
the chassis design frame (docs/ARCHITECTURE.md: x forward, y left, z up, metres)?  The
surrogate (surrogate.py) fits these answers once; the equations of motion (paper eq. 4-9)
only ever see the fit.

Conventions (all types):
- Hardpoints are given for the LEFT side; the right side is their mirror image y -> -y.
- Carrier frame: ``rotation @ [0, 1, 0]`` is the wheel spin axis, pointing LEFT on both sides
  (so forward rolling is a positive spin rate on every wheel); ``rotation @ [1, 0, 0]`` is the
  wheel heading.  At design (x = 0) the rotation is ``Rz(psi) @ Rx(phi)`` with, on the left
  wheel, ``psi = -static_toe`` and ``phi = -static_camber`` (toe-in positive = front of the
  wheel towards the centre line; negative camber = top of the wheel towards the centre line).
  The right wheel is the mirror image: ``R_right = M R_left M``, ``M = diag(1, -1, 1)``, so the
  same toe/camber values mean the same (symmetric) alignment on both sides.
- Steer (x1 of steered corners): + = the wheel yaws to the left (REP-103), on both sides.
- Travel (x0 of independent corners): wheel-centre vertical displacement from design,
  + = bump (wheel up relative to the body), at zero steer.
"""
from abc import ABC, abstractmethod

import numpy as np

MIRROR = np.diag([1.0, -1.0, 1.0])   # y -> -y: left-side geometry to right-side geometry
LOOP_TOLERANCE = 1e-12               # loop-closure residual tolerance, m (or rad)
CHASSIS_KEYS = ('spring_upper', 'damper_upper', 'tie_rod_inner')


class KinematicsError(ValueError):
    """Loop closure has no solution (linkage locked or out of its range)."""


# ---------------------------------------------------------------------------- geometry helpers
def unit(v):
    n = np.linalg.norm(v)
    if not n > 0.0:
        raise KinematicsError('zero-length direction')
    return v / n


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rotation_about(axis, angle):
    """Rodrigues: rotation by ``angle`` (rad, right hand) about the unit vector ``axis``."""
    k = skew(axis)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def align_rotation(a0, a):
    """Smallest rotation taking unit vector ``a0`` onto unit vector ``a`` (no twist about them)."""
    v = np.cross(a0, a)
    c = float(np.dot(a0, a))
    if c <= -1.0 + 1e-12:
        raise KinematicsError('axis flipped over')
    k = skew(v)
    return np.eye(3) + k + (k @ k) / (1.0 + c)


def static_carrier_rotation(static_toe, static_camber):
    """Left-wheel carrier rotation at design (see module docstring for the signs)."""
    return rot_z(-static_toe) @ rot_x(-static_camber)


def solve_trig(b, c, d, near=0.0):
    """Solve ``b cos(t) + c sin(t) = d`` for the root closest to ``near`` (rad).

    Closed form of every 'point on a circle at a fixed distance from another point' loop:
    |p + Rot(axis, t) v - q|^2 = const reduces to this.
    """
    r = np.hypot(b, c)
    if not r > 0.0 or abs(d) > r * (1.0 + 1e-12):
        raise KinematicsError('linkage cannot close (required distance out of reach)')
    base = np.arctan2(c, b)
    half = np.arccos(np.clip(d / r, -1.0, 1.0))
    roots = np.array([base + half, base - half])
    roots = (roots - near + np.pi) % (2.0 * np.pi) - np.pi + near   # wrap near 'near'
    return float(roots[np.argmin(np.abs(roots - near))])


def circle_distance_angle(center, axis, arm, target, length, near=0.0):
    """Angle t such that |center + Rot(axis, t) arm - target| = length (closed form).

    ``axis`` unit; ``arm`` the point's offset from ``center`` at t = 0.
    """
    par = np.dot(arm, axis) * axis
    perp = arm - par
    w = center + par - target
    # |w + cos t perp + sin t (axis x arm)|^2 = |w|^2 + |perp|^2 + 2 cos t w.perp + 2 sin t w.(axis x arm)
    b = 2.0 * np.dot(w, perp)
    c = 2.0 * np.dot(w, np.cross(axis, arm))
    d = length ** 2 - np.dot(w, w) - np.dot(perp, perp)
    return solve_trig(b, c, d, near)


def newton_scalar(f, x, tol=LOOP_TOLERANCE, h=1e-7, max_iter=30, what='loop closure'):
    """Newton on a smooth scalar f with a central-difference derivative; |f| <= tol on return."""
    fx = f(x)
    for _ in range(max_iter):
        if abs(fx) <= tol:
            return x
        df = (f(x + h) - f(x - h)) / (2.0 * h)
        if not df != 0.0 or not np.isfinite(df):
            break
        step = fx / df
        x -= step
        fx = f(x)
        if not np.isfinite(fx):
            break
    if abs(fx) <= tol:
        return x
    raise KinematicsError(f'{what}: Newton did not converge (residual {fx:.3e})')


def mirror_pose(pose):
    """Left-side pose dict -> right-side pose dict (points y -> -y, rotation M R M)."""
    out = {}
    for key, val in pose.items():
        if val is None:
            out[key] = None
        elif key == 'rotation':
            out[key] = MIRROR @ val @ MIRROR
        else:
            out[key] = MIRROR @ val
    return out


# ---------------------------------------------------------------------------- interface
class SuspensionKinematics(ABC):
    """Loop closure of one axle's suspension (both corners).

    Built from the axle's YAML section (``axles.front`` / ``axles.rear``, validated by
    config.py).  Subclasses
    declare ``type_name``, ``required_hardpoints`` (left side, the names config.py accepts)
    and ``can_steer``.
    """
    type_name = ''
    required_hardpoints = ()
    can_steer = False        # the type has a steer variable (kingpin + tie rod)

    def __init__(self, axle_section):
        susp = axle_section['suspension']
        self.steered = bool(axle_section.get('steered', False))
        if self.steered and not self.can_steer:
            raise KinematicsError(f'{self.type_name} cannot be steered')
        self.hardpoints = {k: np.array(susp['hardpoints'][k], dtype=float)
                           for k in self.required_hardpoints}
        self.travel_range = tuple(float(v) for v in susp['travel_range'])
        self.static_toe = float(susp.get('static_toe', 0.0))
        self.static_camber = float(susp.get('static_camber', 0.0))
        self.static_rotation = static_carrier_rotation(self.static_toe, self.static_camber)

    # -- coordinates -------------------------------------------------------------------
    @property
    @abstractmethod
    def n_coords(self):
        """Number of the axle's relative coordinates."""

    @abstractmethod
    def corner_variables(self, corner):
        """Indices (i0, i1) into the axle's coordinates giving the corner's (x0, x1); i1 may be None."""

    @abstractmethod
    def variable_ranges(self, corner):
        """((lo0, hi0), (lo1, hi1) or None): fit range of the corner's (x0, x1)."""

    # -- poses --------------------------------------------------------------------------
    @abstractmethod
    def pose(self, corner, x0, x1=0.0):
        """Carrier pose by loop closure: dict wheel_center (3,), rotation (3, 3) carrier->chassis,
        spring_lower (3,), damper_lower (3,), tie_rod_outer (3,) or None; chassis design frame."""

    @abstractmethod
    def chassis_points(self, corner):
        """Chassis-fixed attachment points: dict spring_upper, damper_upper, tie_rod_inner or None."""


def _check_corner(corner):
    if corner not in (0, 1):
        raise ValueError(f'corner must be 0 (left) or 1 (right), got {corner!r}')


class IndependentSuspension(SuspensionKinematics):
    """Left and right corners independent; the right corner is the mirror of the left.

    Coordinates: steered (z_L, delta_L, z_R, delta_R), unsteered (z_L, z_R).  Subclasses
    implement ``_left_pose(z, delta)`` and ``_left_chassis_points()``; mirroring a left pose
    at steer -delta gives the right pose at steer +delta (a reflection reverses the sense of
    rotation), so steer + = yaw left on both sides.
    """

    @property
    def n_coords(self):
        return 4 if self.steered else 2

    def corner_variables(self, corner):
        _check_corner(corner)
        if self.steered:
            return (2 * corner, 2 * corner + 1)
        return (corner, None)

    def variable_ranges(self, corner):
        _check_corner(corner)
        return (self.travel_range, self.steer_range if self.steered else None)

    def pose(self, corner, x0, x1=0.0):
        _check_corner(corner)
        delta = float(x1) if self.steered else 0.0
        if corner == 0:
            return self._left_pose(float(x0), delta)
        return mirror_pose(self._left_pose(float(x0), -delta))

    def chassis_points(self, corner):
        _check_corner(corner)
        pts = self._left_chassis_points()
        return pts if corner == 0 else mirror_pose(pts)

    @abstractmethod
    def _left_pose(self, z, delta):
        """Left-corner pose for travel z (m) and steer delta (rad)."""

    @abstractmethod
    def _left_chassis_points(self):
        """Left-corner chassis points (dict of CHASSIS_KEYS)."""
