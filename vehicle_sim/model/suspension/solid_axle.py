"""Solid (beam) axle on four links (paper section 5 and Fig. 3 rear suspension), unsteered.

Hardpoints (left side, chassis design frame, m; the right side is the mirror image):
  lower_link_chassis, lower_link_axle   lower trailing link: chassis bush, axle bush
  upper_link_chassis, upper_link_axle   upper link (angled inward in plan view, so the pair
                                        also locates the axle laterally)
  wheel_center                          left wheel centre (on the axle)
  spring_lower, damper_lower            seats on the axle
  spring_upper, damper_upper            chassis ends

Coordinates of the axle: (bounce, roll) = vertical displacement of the axle centre (midpoint
of the wheel centres) and axle rotation about the chassis x axis (+ = left wheel up).  The
axle pose is c = c0 + (dx, dy, bounce), R = Rz(yaw) Ry(pitch) Rx(roll); loop closure solves
(dx, dy, pitch, yaw) from the four link lengths (Newton, numerical 4x4 Jacobian), so roll
steer, axle wind-up and lateral shift come from the link geometry.  Both corners depend on
both coordinates.
"""
import numpy as np

from .base import (MIRROR, KinematicsError, LOOP_TOLERANCE, SuspensionKinematics, _check_corner,
                   rot_x, rot_y, rot_z)


class SolidAxle(SuspensionKinematics):
    type_name = 'solid_axle'
    required_hardpoints = ('lower_link_chassis', 'lower_link_axle', 'upper_link_chassis',
                           'upper_link_axle', 'wheel_center',
                           'spring_lower', 'spring_upper', 'damper_lower', 'damper_upper')
    can_steer = False

    def __init__(self, axle_section):
        super().__init__(axle_section)
        susp = axle_section['suspension']
        hp = self.hardpoints
        self.roll_range = tuple(float(v) for v in susp.get('roll_range', (-0.2, 0.2)))
        wc = hp['wheel_center']
        self._c0 = np.array([wc[0], 0.0, wc[2]])
        left = lambda p: p                      # noqa: E731
        right = lambda p: MIRROR @ p            # noqa: E731
        links = []
        for side in (left, right):
            for name in ('lower_link', 'upper_link'):
                chassis = side(hp[f'{name}_chassis'])
                axle = side(hp[f'{name}_axle'])
                links.append((chassis, axle - self._c0, float(np.linalg.norm(chassis - axle))))
        self._link_chassis = np.array([l[0] for l in links])     # (4, 3)
        self._link_axle = np.array([l[1] for l in links])        # (4, 3) in axle frame
        self._link_length = np.array([l[2] for l in links])      # (4,)
        self._offsets = {0: {k: hp[k] - self._c0 for k in ('wheel_center', 'spring_lower', 'damper_lower')}}
        self._offsets[1] = {k: MIRROR @ hp[k] - self._c0 for k in self._offsets[0]}
        self._static = {0: self.static_rotation, 1: MIRROR @ self.static_rotation @ MIRROR}
        jac = self._jacobian(np.zeros(4), 0.0, 0.0)
        if np.linalg.cond(jac) > 1e8:
            raise KinematicsError('solid-axle links do not locate the axle '
                                  '(need lower and angled upper links)')
        # linear predictor of the solved parameters per unit (bounce, roll), for the Newton start
        h = 1e-6
        cols = []
        for db, dr in ((h, 0.0), (0.0, h)):
            dres = (self._residual(np.zeros(4), db, dr) - self._residual(np.zeros(4), -db, -dr)) / (2 * h)
            cols.append(-np.linalg.solve(jac, dres))
        self._predictor = np.array(cols).T                        # (4, 2)
        self._cache_key = None
        self._cache_val = None

    # -- coordinates -------------------------------------------------------------------
    @property
    def n_coords(self):
        return 2

    def corner_variables(self, corner):
        _check_corner(corner)
        return (0, 1)

    def variable_ranges(self, corner):
        _check_corner(corner)
        return (self.travel_range, self.roll_range)

    # -- loop closure --------------------------------------------------------------------
    @staticmethod
    def _rotation(roll, pitch, yaw):
        return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)

    def _residual(self, u, bounce, roll):
        dx, dy, pitch, yaw = u
        c = self._c0 + np.array([dx, dy, bounce])
        rot = self._rotation(roll, pitch, yaw)
        ends = c + self._link_axle @ rot.T
        return np.linalg.norm(ends - self._link_chassis, axis=1) - self._link_length

    def _jacobian(self, u, bounce, roll, h=1e-7):
        jac = np.empty((4, 4))
        for j in range(4):
            du = np.zeros(4)
            du[j] = h
            jac[:, j] = (self._residual(u + du, bounce, roll) - self._residual(u - du, bounce, roll)) / (2 * h)
        return jac

    def solve_axle(self, bounce, roll):
        """(centre (3,), rotation (3, 3)) of the axle for (bounce m, roll rad)."""
        key = (float(bounce), float(roll))
        if key == self._cache_key:
            return self._cache_val
        if key == (0.0, 0.0):
            u = np.zeros(4)
        else:
            u = self._predictor @ np.array(key)
            for _ in range(30):
                res = self._residual(u, *key)
                if np.max(np.abs(res)) <= LOOP_TOLERANCE:
                    break
                u = u - np.linalg.solve(self._jacobian(u, *key), res)
            else:
                res = self._residual(u, *key)
                if not np.max(np.abs(res)) <= LOOP_TOLERANCE:
                    raise KinematicsError(f'solid_axle loop closure failed at bounce {key[0]:+.4f} m, '
                                          f'roll {key[1]:+.4f} rad (residual {np.max(np.abs(res)):.2e})')
        centre = self._c0 + np.array([u[0], u[1], key[0]])
        rot = self._rotation(key[1], u[2], u[3])
        self._cache_key, self._cache_val = key, (centre, rot, u)
        return self._cache_val

    def loop_residual(self, bounce, roll):
        return self._residual(self.solve_axle(bounce, roll)[2], bounce, roll)

    def pose(self, corner, x0, x1=0.0):
        _check_corner(corner)
        centre, rot, _ = self.solve_axle(x0, x1)
        out = {k: centre + rot @ off for k, off in self._offsets[corner].items()}
        out['rotation'] = rot @ self._static[corner]
        out['tie_rod_outer'] = None
        return out

    def chassis_points(self, corner):
        _check_corner(corner)
        hp = self.hardpoints
        m = np.eye(3) if corner == 0 else MIRROR
        return {'spring_upper': m @ hp['spring_upper'], 'damper_upper': m @ hp['damper_upper'],
                'tie_rod_inner': None}
