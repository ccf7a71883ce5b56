"""Shared loop closure of the kingpin-knuckle suspensions (MacPherson strut, double wishbone).

The knuckle hangs on the lower ball joint L (on a lower arm turning about the chassis axis
lower_arm_front -> lower_arm_rear) and on an upper kingpin point U (strut top mount or upper
ball joint).  For a lower-arm angle theta:
  L(theta) = rotation of L0 about the arm axis;  U(theta) from the subclass;
  the knuckle axis a = unit(U - L) is fixed in the knuckle, so the knuckle rotation is
  R = Rot(a, phi) @ Align(a0 -> a) for some rotation phi about the kingpin axis;
  the tie rod (rack centred) fixes phi = phi_0(theta) (closed form, |TRO - TRI| = design);
  the steer variable is delta = phi - phi_0(theta), so delta = 0 is the tie-rod-closed pose at
  every travel and bump steer comes out of the geometry.
Travel z (wheel-centre vertical displacement at delta = 0) is solved for theta by Newton
(the inner tie-rod closure is closed form, so this is the 'nested Newton' of the brief).
The 6 pose unknowns of THEORY.md's MacPherson loop are thereby (theta, 3 for the axis
direction via L and U, phi via the tie rod), with travel driven.
"""
from abc import abstractmethod

import numpy as np

from .base import (IndependentSuspension, KinematicsError, LOOP_TOLERANCE, align_rotation,
                   circle_distance_angle, newton_scalar, rotation_about, unit)

_EY = np.array([0.0, 1.0, 0.0])


class KingpinSuspension(IndependentSuspension):
    can_steer = True

    def __init__(self, axle_section):
        super().__init__(axle_section)
        hp = self.hardpoints
        susp = axle_section['suspension']
        self.steer_range = tuple(float(v) for v in susp.get('steer_range', (-0.7, 0.7)))
        self._lf = hp['lower_arm_front']
        self._arm_axis = unit(hp['lower_arm_rear'] - hp['lower_arm_front'])
        self._l0 = hp['lower_ball_joint']
        self._u0 = self._upper_point_design()
        self._a0 = unit(self._u0 - self._l0)
        self._tri = hp['tie_rod_inner']
        self._tro_arm0 = hp['tie_rod_outer'] - self._l0
        self._tie_rod_length = float(np.linalg.norm(hp['tie_rod_outer'] - hp['tie_rod_inner']))
        self._wc0 = hp['wheel_center']
        # slope of wheel-centre height vs arm angle at design, for the Newton start guess
        h = 1e-6
        dz = (self._wheel_z(h) - self._wheel_z(-h)) / (2 * h)
        if abs(dz) < 1e-4:
            raise KinematicsError('lower arm does not move the wheel vertically '
                                  '(arm axis and ball joint badly placed)')
        self._dz_dtheta = dz

    # -- subclass hooks ------------------------------------------------------------------
    @abstractmethod
    def _upper_point_design(self):
        """Upper kingpin point at design."""

    @abstractmethod
    def _upper_point(self, theta, ball_joint):
        """Upper kingpin point for lower-arm angle theta (ball joint position given)."""

    def _seat(self, name, theta, arm_rot, knuckle_rot, ball_joint):
        """Position of a spring/damper lower seat (default: fixed in the knuckle)."""
        return ball_joint + knuckle_rot @ (self.hardpoints[name] - self._l0)

    # -- loop closure --------------------------------------------------------------------
    def _arm(self, theta):
        rot = rotation_about(self._arm_axis, theta)
        return rot, self._lf + rot @ (self._l0 - self._lf)

    def _knuckle_base(self, theta):
        arm_rot, ball = self._arm(theta)
        upper = self._upper_point(theta, ball)
        axis = unit(upper - ball)
        return arm_rot, ball, axis, align_rotation(self._a0, axis)

    def _phi_for_inner(self, ball, axis, base_rot, inner, near=0.0):
        """Rotation about the kingpin axis that gives the tie rod its design length."""
        return circle_distance_angle(ball, axis, base_rot @ self._tro_arm0, inner,
                                     self._tie_rod_length, near)

    def _knuckle(self, theta, delta=0.0):
        arm_rot, ball, axis, base = self._knuckle_base(theta)
        phi0 = self._phi_for_inner(ball, axis, base, self._tri)
        rot = rotation_about(axis, phi0 + delta) @ base
        return arm_rot, ball, rot, axis, base, phi0

    def _wheel_z(self, theta):
        _, ball, rot, *_ = self._knuckle(theta)
        return float(ball[2] + rot[2] @ (self._wc0 - self._l0))

    def _theta_for_travel(self, z):
        if z == 0.0:
            return 0.0
        target = self._wc0[2] + z
        # pure function of z (no warm start): the surrogate fit stays bit-reproducible
        return newton_scalar(lambda t: self._wheel_z(t) - target, z / self._dz_dtheta,
                             tol=LOOP_TOLERANCE, what=f'{self.type_name} travel {z:+.4f} m')

    def _left_pose(self, z, delta):
        theta = self._theta_for_travel(z)
        arm_rot, ball, rot, *_ = self._knuckle(theta, delta)
        hp = self.hardpoints
        return {
            'wheel_center': ball + rot @ (self._wc0 - self._l0),
            'rotation': rot @ self.static_rotation,
            'spring_lower': self._seat('spring_lower', theta, arm_rot, rot, ball),
            'damper_lower': self._seat('damper_lower', theta, arm_rot, rot, ball),
            'tie_rod_outer': ball + rot @ (hp['tie_rod_outer'] - self._l0),
        }

    def _left_chassis_points(self):
        hp = self.hardpoints
        return {'spring_upper': hp['spring_upper'].copy(), 'damper_upper': hp['damper_upper'].copy(),
                'tie_rod_inner': hp['tie_rod_inner'].copy()}

    def tie_rod_length(self):
        return self._tie_rod_length

    def steer_for_rack(self, corner, z, rack_displacement):
        """Steer x1 (rad) of ``corner`` at travel z (m) with the rack moved by s (m) along +y.

        Keeps the tie rod at its design length (the rack is one rigid piece: both inner
        joints move by +s in y).  Used for initial conditions and the steering-ratio check.
        """
        if corner not in (0, 1):
            raise ValueError(f'corner must be 0 or 1, got {corner!r}')
        theta = self._theta_for_travel(float(z))
        _, ball, axis, base = self._knuckle_base(theta)
        phi0 = self._phi_for_inner(ball, axis, base, self._tri)
        # right corner: work in the mirrored (left) geometry, where the rack moves by -s
        s = float(rack_displacement) if corner == 0 else -float(rack_displacement)
        phi = self._phi_for_inner(ball, axis, base, self._tri + s * _EY, near=phi0)
        delta_left = phi - phi0
        return delta_left if corner == 0 else -delta_left
