"""Double wishbone (paper Fig. 2/3 front suspension; also usable unsteered at the rear).

Hardpoints (left side, chassis design frame, m):
  lower_arm_front, lower_arm_rear, lower_ball_joint   lower arm pivots + outer ball joint L
  upper_arm_front, upper_arm_rear, upper_ball_joint   upper arm pivots + outer ball joint U
  tie_rod_inner, tie_rod_outer                        steering (or toe) link, rack centred
  wheel_center
  spring_lower, damper_lower                          seats on the LOWER ARM (move with the arm)
  spring_upper, damper_upper                          chassis ends

Loop closure: U lies on the upper arm's circle at the fixed kingpin length |U - L| (closed
form per lower-arm angle); the knuckle turns about L -> U; the tie rod fixes the rotation
about that axis (kingpin.py).  On an unsteered axle the tie rod is the toe link and x1 = 0.
"""
import numpy as np

from .base import circle_distance_angle, rotation_about, unit
from .kingpin import KingpinSuspension


class DoubleWishbone(KingpinSuspension):
    type_name = 'double_wishbone'
    required_hardpoints = ('lower_arm_front', 'lower_arm_rear', 'lower_ball_joint',
                           'upper_arm_front', 'upper_arm_rear', 'upper_ball_joint',
                           'tie_rod_inner', 'tie_rod_outer', 'wheel_center',
                           'spring_lower', 'spring_upper', 'damper_lower', 'damper_upper')

    def _upper_point_design(self):
        hp = self.hardpoints
        self._uf = hp['upper_arm_front']
        self._upper_axis = unit(hp['upper_arm_rear'] - hp['upper_arm_front'])
        self._upper_arm0 = hp['upper_ball_joint'] - self._uf
        self._kingpin_length = float(np.linalg.norm(hp['upper_ball_joint'] - hp['lower_ball_joint']))
        return hp['upper_ball_joint']

    def _upper_point(self, theta, ball_joint):
        if theta == 0.0:
            return self.hardpoints['upper_ball_joint']
        tu = circle_distance_angle(self._uf, self._upper_axis, self._upper_arm0, ball_joint,
                                   self._kingpin_length)
        return self._uf + rotation_about(self._upper_axis, tu) @ self._upper_arm0

    def _seat(self, name, theta, arm_rot, knuckle_rot, ball_joint):
        # spring and damper sit on the lower arm: they follow the arm rotation, not the knuckle
        return self._lf + arm_rot @ (self.hardpoints[name] - self._lf)
