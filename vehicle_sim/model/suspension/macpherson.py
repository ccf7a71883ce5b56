"""MacPherson strut (paper section 5 front suspension).

Hardpoints (left side, chassis design frame, m):
  lower_arm_front, lower_arm_rear   lower control arm chassis pivots (arm rotation axis)
  lower_ball_joint                  L, arm outer ball joint (on the knuckle)
  strut_top                         T, strut top mount (chassis, spherical)
  tie_rod_inner                     rack-end joint, rack centred (chassis)
  tie_rod_outer                     steering-arm joint (knuckle)
  wheel_center                      wheel centre (knuckle)
  spring_lower, damper_lower        spring seat / damper lower mount on the strut (knuckle)
  spring_upper, damper_upper        their chassis ends (usually at or near strut_top)

Simplification: the strut (sliding) axis is taken to pass through L, i.e. it coincides with
the kingpin axis L -> T; the knuckle + strut body can slide along it and turn about it.  Real
struts are offset from L by a few cm, which changes the kingpin/strut angles slightly but not
the structure of the loop.  Steer x1 rotates the knuckle about L -> T (see kingpin.py).
"""
from .kingpin import KingpinSuspension


class MacPhersonStrut(KingpinSuspension):
    type_name = 'macpherson'
    required_hardpoints = ('lower_arm_front', 'lower_arm_rear', 'lower_ball_joint', 'strut_top',
                           'tie_rod_inner', 'tie_rod_outer', 'wheel_center',
                           'spring_lower', 'spring_upper', 'damper_lower', 'damper_upper')

    def _upper_point_design(self):
        return self.hardpoints['strut_top']

    def _upper_point(self, theta, ball_joint):
        return self.hardpoints['strut_top']
