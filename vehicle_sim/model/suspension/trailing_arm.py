"""Trailing arm (semi-trailing when the pivot axis is skewed in plan view), unsteered.

Hardpoints (left side, chassis design frame, m):
  pivot_inner, pivot_outer       the two chassis bushes of the arm; their line is the arm axis
  wheel_center                   wheel centre (the carrier is rigid with the arm)
  spring_lower, damper_lower     seats on the arm
  spring_upper, damper_upper     chassis ends

One coordinate per corner: x0 = travel z.  The arm angle for a given z is closed form (the
wheel centre moves on a circle about the pivot axis).  With a skewed axis the wheel also
changes toe and camber with travel (semi-trailing arm).
"""
import numpy as np

from .base import IndependentSuspension, rotation_about, solve_trig, unit


class TrailingArm(IndependentSuspension):
    type_name = 'trailing_arm'
    required_hardpoints = ('pivot_inner', 'pivot_outer', 'wheel_center',
                           'spring_lower', 'spring_upper', 'damper_lower', 'damper_upper')
    can_steer = False

    def __init__(self, axle_section):
        super().__init__(axle_section)
        hp = self.hardpoints
        self.steer_range = None
        self._p = hp['pivot_inner']
        self._axis = unit(hp['pivot_outer'] - hp['pivot_inner'])
        arm = hp['wheel_center'] - self._p
        self._par_z = float(np.dot(arm, self._axis) * self._axis[2])
        perp = arm - np.dot(arm, self._axis) * self._axis
        # z(t) = p_z + par_z + cos t perp_z + sin t (axis x arm)_z
        self._b = float(perp[2])
        self._c = float(np.cross(self._axis, arm)[2])

    def arm_angle(self, z):
        if z == 0.0:
            return 0.0
        d = self.hardpoints['wheel_center'][2] + z - self._p[2] - self._par_z
        return solve_trig(self._b, self._c, d)

    def _left_pose(self, z, delta):
        rot = rotation_about(self._axis, self.arm_angle(z))
        hp = self.hardpoints
        moved = {k: self._p + rot @ (hp[k] - self._p)
                 for k in ('wheel_center', 'spring_lower', 'damper_lower')}
        moved['rotation'] = rot @ self.static_rotation
        moved['tie_rod_outer'] = None
        return moved

    def _left_chassis_points(self):
        hp = self.hardpoints
        return {'spring_upper': hp['spring_upper'].copy(), 'damper_upper': hp['damper_upper'].copy(),
                'tie_rod_inner': None}
