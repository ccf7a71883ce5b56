"""Absolute-coordinate (Cartesian) reference formulation of the vehicle.

An independent check of the relative-coordinate super-element model (paper eq. 1-9):
every rigid body has 6 coordinates (CG position + Euler parameters), the suspension
linkages are algebraic constraints written directly from the YAML hardpoints, and the
constrained equations of motion are the index-1 DAE

    M(q) Y' + Phi_q^T lambda = F(q, Y, t)
    Phi_q Y' = gamma - 2 alpha Phi' - beta^2 Phi        (Baumgarte stabilisation)

integrated by scipy's ``solve_ivp`` (DOP853, tight tolerances). Nothing of the
super-element model's kinematics (``model/suspension``) or its surrogate is used; only
the force laws are shared (``force_elements.py``, ``tire/gim.py``, ``road.py``,
``powertrain.py``, ``steering.py``), so a wrong velocity-transformation matrix B or
quadratic-velocity term D in the super-element model shows up as a difference.

Bodies (world axes for all vectors, SI units: m, kg, s, rad, N):
* chassis (sprung mass at its CG),
* one carrier per independent corner (knuckle / trailing arm: unsprung mass at the
  wheel centre, as in the super-element model), or one beam for a solid axle (both
  corners' unsprung masses and inertias, rigidly joined),
* the steering rack (translational joint along chassis y, coupled to the pinion).
Spinning parts are revolute "spinners" on a host body with one angle each: the four
wheels (spin inertia about the carrier's spin axis) and the pinion (on the chassis).
Arms and links are massless, i.e. distance constraints:
* MacPherson strut: lower ball joint L at fixed distances from both lower-arm pivots (2),
  the top mount T on the strut axis (the line through L along L->T at design, fixed in
  the knuckle: 2 point-on-line equations), tie-rod length between knuckle and rack (1).
* solid axle on four links: the four link lengths between chassis and axle (4).
* trailing arm: revolute joint to the chassis (point coincidence 3 + axis parallel 2).
* double wishbone: the lower arm is a massless body (it carries the spring and damper
  seats) with a revolute joint to the chassis (5) and a ball joint to the knuckle (3); the
  upper ball joint at fixed distances from both upper-arm pivots (2); tie rod or toe link (1).
* rack: translational joint (3 orientation + 2 position), rack travel = gain * pinion (1).
Massless bodies (the double-wishbone lower arm) are fine in the KKT system: the kinetic
energy is positive on the constraint null space.

Kinematics shared with the plant: none (issue 12). The tire's slip comes from this model's
own Cartesian velocities: the wheel's absolute angular velocity (host body + spin about the
axis) and the contact-point velocity; the drive-shaft reaction is applied here per
``powertrain.differential`` (inboard: the torque on the wheel about its axis, the reaction on
the chassis; outboard: the spinner's internal carrier-wheel torque); the brake's stick time
is ``brakes.stick_time``; the initial state is this model's own static equilibrium with a
horizontal velocity and each wheel free rolling on its own effective radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..model.config import load_vehicle_config
from ..model.force_elements import AntiRollBar, SuspensionForces
from ..model.powertrain import Powertrain
from ..model.road import road_from_spec
from ..model.steering import SteeringSystem
from ..model.tire.gim import GimTire

GRAVITY = 9.80665
MIRROR = np.diag([1.0, -1.0, 1.0])
EX, EY, EZ = np.eye(3)
# pinion axis in chassis axes: along the steering column, rearward and up 25 deg. The
# super-element model makes the same (config-less) assumption; it only matters for the
# pinion's tiny gyroscopic coupling with the chassis rotation.
PINION_AXIS = np.array([-math.cos(math.radians(25.0)), 0.0, math.sin(math.radians(25.0))])
RACK_INERTIA = 1e-4      # kg m^2: rack rotation is fully constrained; keeps M regular


def _cross(a, b):
    """Cross product along the last axis (numpy's np.cross is slow for small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(a.shape if a.ndim >= b.ndim else b.shape)
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def static_rotation(susp: dict, side: int) -> np.ndarray:
    """Carrier rotation at design from static toe/camber (docs: left Rz(-toe) Rx(-camber),
    right = mirror image)."""
    r = _rot_z(-float(susp.get('static_toe', 0.0))) @ _rot_x(-float(susp.get('static_camber', 0.0)))
    return r if side == 0 else MIRROR @ r @ MIRROR


def quat_matrices(p: np.ndarray) -> np.ndarray:
    """Rotation matrices (n,3,3) of Euler parameters p (n,4) = [w, x, y, z] (normalised here)."""
    p = p / np.linalg.norm(p, axis=1)[:, None]
    w, x, y, z = p.T
    A = np.empty((p.shape[0], 3, 3))
    A[:, 0, 0] = 1 - 2 * (y * y + z * z)
    A[:, 0, 1] = 2 * (x * y - w * z)
    A[:, 0, 2] = 2 * (x * z + w * y)
    A[:, 1, 0] = 2 * (x * y + w * z)
    A[:, 1, 1] = 1 - 2 * (x * x + z * z)
    A[:, 1, 2] = 2 * (y * z - w * x)
    A[:, 2, 0] = 2 * (x * z - w * y)
    A[:, 2, 1] = 2 * (y * z + w * x)
    A[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return A


def quat_rate_world(p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """p' = 1/2 [0, w] (x) p for world-axes angular velocities w (n,3)."""
    pw, pv = p[:, 0], p[:, 1:]
    out = np.empty_like(p)
    out[:, 0] = -0.5 * np.einsum('ij,ij->i', w, pv)
    out[:, 1:] = 0.5 * (pw[:, None] * w + _cross(w, pv))
    return out


def quat_from_rotvec(v: np.ndarray) -> np.ndarray:
    a = float(np.linalg.norm(v))
    if a < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate(([math.cos(a / 2)], math.sin(a / 2) * v / a))


def quat_mul(q, p):
    w1, v1 = q[0], q[1:]
    w2, v2 = p[0], p[1:]
    return np.concatenate(([w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + _cross(v1, v2)))


def rpy(A: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (z-y-x) of a rotation matrix."""
    return np.array([math.atan2(A[2, 1], A[2, 2]), -math.asin(max(-1.0, min(1.0, A[2, 0]))),
                     math.atan2(A[1, 0], A[0, 0])])


@dataclass
class Driver:
    """Continuous driver for the reference: steering-wheel ramp and PI cruise control.

    Same law as ``scenarios.SpeedController`` / the step-steer driver, but evaluated at
    every instant (the integral is an extra ODE state) instead of once per fixed step.
    steer(t) = sign * min(|angle|, rate (t - t_start)) after t_start."""
    target_speed: float
    steer_angle: float = 0.0
    steer_start: float = 1.0
    steer_rate: float = math.radians(200.0)
    kp: float = 0.6
    ki: float = 0.15
    brake_gain: float = 0.15
    constant_throttle: float | None = None   # open loop (no PI) when given

    def steering(self, t: float) -> float:
        if self.steer_angle == 0.0 or t < self.steer_start:
            return 0.0
        if self.steer_rate is None or not math.isfinite(self.steer_rate):
            return self.steer_angle
        return math.copysign(min(abs(self.steer_angle), self.steer_rate * (t - self.steer_start)),
                             self.steer_angle)

    def pedals(self, speed: float, integral: float):
        if self.constant_throttle is not None:
            return self.constant_throttle, 0.0
        u = self.kp * (self.target_speed - speed) + integral
        if u >= 0.0:
            return min(1.0, u), 0.0
        return 0.0, min(1.0, -self.brake_gain * u / max(self.kp, 1e-9))

    def integral_rate(self, speed: float, integral: float) -> float:
        if self.constant_throttle is not None:
            return 0.0
        r = self.ki * (self.target_speed - speed)
        if (integral >= 1.0 and r > 0.0) or (integral <= -0.3 and r < 0.0):
            return 0.0
        return r


class AbsoluteVehicle:
    """The vehicle in absolute coordinates (see module docstring).

    State x = [r (nb,3) | p (nb,4) | theta (ns) | v (nb,3) | w (nb,3) | theta' (ns) |
    tire (8) | driver integral (1)], all world axes. ``derivative(t, x)`` is the ODE
    right-hand side for ``solve_ivp``; ``simulate`` runs a manoeuvre.
    """

    def __init__(self, config, road=None, baumgarte=(20.0, 20.0), tire_model=None):
        if isinstance(config, str):
            config = load_vehicle_config(config)
        self.cfg = cfg = config
        self.road = road_from_spec(road) if not hasattr(road, 'contact') else road
        self.alpha, self.beta = baumgarte
        # the shared force law; tire_model 'steady' (the paper's tire) leaves its states unused
        self.tire = GimTire.from_config(cfg, tire_model)
        self.forces = SuspensionForces.from_config(cfg)
        self.arb = AntiRollBar.from_config(cfg)
        self.powertrain = Powertrain.from_config(cfg)
        self.steering_sys = SteeringSystem.from_config(cfg)
        self.gear_schedule = None        # [(t, gear_index)], replayed when set
        # drive-shaft reaction: chassis (inboard differential) or carrier (outboard)
        self.differential = cfg['powertrain']['differential']
        # brake stick time (s) of the semi-implicit Coulomb brake: a vehicle parameter
        self.brake_stick_time = float(cfg['brakes']['stick_time'])
        self._bodies = []                # dicts: name, mass, inertia (3,3 body frame), cg (design)
        self._points = []                # (body, design point)
        self._spinners = []              # (host, axis in host frame, inertia)
        self._dist, self._dot1, self._dot2 = [], [], []
        self.cg_design = np.array(cfg['chassis']['cg'], dtype=float)
        ch = cfg['chassis']
        I = ch['inertia']
        Jc = np.array([[I['ixx'], -I.get('ixy', 0.0), -I.get('ixz', 0.0)],
                       [-I.get('ixy', 0.0), I['iyy'], -I.get('iyz', 0.0)],
                       [-I.get('ixz', 0.0), -I.get('iyz', 0.0), I['izz']]], dtype=float)
        self.chassis = self._add_body('chassis', float(ch['mass']), Jc, self.cg_design)
        self.wheel_host = [None] * 4
        self.wheel_point = [None] * 4
        self.wheel_spinner = [None] * 4
        self.wheel_axis_local = [None] * 4
        self.wheel_heading_local = [None] * 4
        self.spring_pts = [None] * 4     # (lower point idx, upper point idx)
        self.damper_pts = [None] * 4
        self.rack = None
        self.pinion = None
        self._tie_rods = []              # (corner, knuckle point idx)
        self._build_rack_if_steered()
        for axle, k0 in (('front', 0), ('rear', 2)):
            sec = cfg['axles'][axle]
            typ = sec['suspension']['type']
            build = {'macpherson': self._build_macpherson, 'solid_axle': self._build_solid_axle,
                     'trailing_arm': self._build_trailing_arm,
                     'double_wishbone': self._build_double_wishbone}.get(typ)
            if build is None:
                raise NotImplementedError(f'absolute-coordinate reference: suspension type {typ!r} not built')
            build(sec, k0)
        self._finish()

    # ------------------------------------------------------------------ construction
    def _add_body(self, name, mass, inertia, cg):
        self._bodies.append({'name': name, 'mass': float(mass), 'inertia': np.array(inertia, float),
                             'cg': np.array(cg, float)})
        return len(self._bodies) - 1

    def _pt(self, body, design_point):
        self._points.append((body, np.array(design_point, dtype=float)))
        return len(self._points) - 1

    def _spinner(self, host, axis_local, inertia):
        self._spinners.append((host, np.array(axis_local, float), float(inertia)))
        return len(self._spinners) - 1

    def _add_dist(self, pi, pj):
        L = float(np.linalg.norm(self._points[pj][1] - self._points[pi][1]))
        self._dist.append((pi, pj, L))

    def _add_dot1(self, bi, ni, bj, nj):
        self._dot1.append((bi, np.array(ni, float), bj, np.array(nj, float)))

    def _add_dot2(self, bn, n, pi, pj, spinner=-1, gain=0.0):
        """n (on body bn) . (P_j - P_i) - gain theta_spinner = design value."""
        n = np.array(n, float)
        c = float(n @ (self._points[pj][1] - self._points[pi][1]))
        self._dot2.append((bn, n, pi, pj, c, spinner, gain))

    def _corner_carrier(self, sec, side):
        susp = sec['suspension']
        R = static_rotation(susp, side)
        ui = sec['unsprung']['inertia']
        J = R @ np.diag([ui['ixx'], ui['iyy'], ui['izz']]) @ R.T
        return R, J, float(sec['unsprung']['mass'])

    def _hp(self, sec, name, side):
        p = np.array(sec['suspension']['hardpoints'][name], dtype=float)
        return p if side == 0 else MIRROR @ p

    def _wheel(self, k, sec, host, wc, R):
        self.wheel_host[k] = host
        self.wheel_point[k] = self._pt(host, wc)
        self.wheel_axis_local[k] = R[:, 1].copy()
        self.wheel_heading_local[k] = R[:, 0].copy()
        self.wheel_spinner[k] = self._spinner(host, R[:, 1], float(sec['wheel']['spin_inertia']))

    def _seats(self, k, sec, host, side):
        c = self.chassis
        self.spring_pts[k] = (self._pt(host, self._hp(sec, 'spring_lower', side)),
                              self._pt(c, self._hp(sec, 'spring_upper', side)))
        self.damper_pts[k] = (self._pt(host, self._hp(sec, 'damper_lower', side)),
                              self._pt(c, self._hp(sec, 'damper_upper', side)))

    def _build_rack_if_steered(self):
        if not self.cfg['axles']['front'].get('steered', False):
            return
        hp = self.cfg['axles']['front']['suspension']['hardpoints']
        tri = np.array(hp['tie_rod_inner'], float)
        centre = np.array([tri[0], 0.0, tri[2]])
        st = self.steering_sys
        self.rack = self._add_body('rack', st.rack_mass, RACK_INERTIA * np.eye(3), centre)
        self.pinion = self._spinner(self.chassis, PINION_AXIS, st.pinion_inertia)
        c, r = self.chassis, self.rack
        # translational joint: rack axes stay parallel to the chassis axes ...
        self._add_dot1(r, EX, c, EY)
        self._add_dot1(r, EX, c, EZ)
        self._add_dot1(r, EY, c, EZ)
        # ... its centre stays on the chassis-fixed y line through the design centre ...
        p_c = self._pt(c, centre)
        p_r = self._pt(r, centre)
        self._add_dot2(c, EX, p_c, p_r)
        self._add_dot2(c, EZ, p_c, p_r)
        # ... and its travel is gain * pinion angle (gain sign fixed in _finish)
        self._rack_pinion_row = len(self._dot2)
        self._add_dot2(c, EY, p_c, p_r, spinner=self.pinion, gain=float(st.pinion_radius))
        self._tri_pts = [self._pt(r, tri), self._pt(r, MIRROR @ tri)]

    def _build_macpherson(self, sec, k0):
        c = self.chassis
        for side in (0, 1):
            k = k0 + side
            R, J, m = self._corner_carrier(sec, side)
            wc = self._hp(sec, 'wheel_center', side)
            body = self._add_body(f'knuckle{k}', m, J, wc)
            self._wheel(k, sec, body, wc, R)
            L = self._hp(sec, 'lower_ball_joint', side)
            T = self._hp(sec, 'strut_top', side)
            pL = self._pt(body, L)
            # lower ball joint on the lower arm: fixed distances to both chassis pivots
            for name in ('lower_arm_front', 'lower_arm_rear'):
                self._add_dist(pL, self._pt(c, self._hp(sec, name, side)))
            # strut: T (chassis) on the knuckle-fixed line through L along L->T (design)
            a = (T - L) / np.linalg.norm(T - L)
            n1 = _cross(a, EX)
            n1 /= np.linalg.norm(n1)
            n2 = _cross(a, n1)
            pT = self._pt(c, T)
            self._add_dot2(body, n1, pL, pT)
            self._add_dot2(body, n2, pL, pT)
            # tie rod between the knuckle's steering arm and the rack end
            if self.rack is not None and sec.get('steered', False):
                pO = self._pt(body, self._hp(sec, 'tie_rod_outer', side))
                self._add_dist(pO, self._tri_pts[side])
                self._tie_rods.append((k, pO))
            else:   # unsteered strut: toe link to the chassis
                pO = self._pt(body, self._hp(sec, 'tie_rod_outer', side))
                self._add_dist(pO, self._pt(c, self._hp(sec, 'tie_rod_inner', side)))
            self._seats(k, sec, body, side)

    def _build_solid_axle(self, sec, k0):
        c = self.chassis
        wcs = [self._hp(sec, 'wheel_center', s) for s in (0, 1)]
        centre = 0.5 * (wcs[0] + wcs[1])
        J = np.zeros((3, 3))
        m_tot = 0.0
        Rs = []
        for side in (0, 1):
            R, Jk, m = self._corner_carrier(sec, side)
            d = wcs[side] - centre
            J += Jk + m * (d @ d * np.eye(3) - np.outer(d, d))   # parallel axes: rigid pair
            m_tot += m
            Rs.append(R)
        body = self._add_body('axle', m_tot, J, centre)
        for side in (0, 1):
            self._wheel(k0 + side, sec, body, wcs[side], Rs[side])
            for name in ('lower_link', 'upper_link'):
                self._add_dist(self._pt(body, self._hp(sec, f'{name}_axle', side)),
                               self._pt(c, self._hp(sec, f'{name}_chassis', side)))
            self._seats(k0 + side, sec, body, side)

    def _revolute(self, body, pin, pout):
        """Revolute joint body-chassis about the line pin -> pout (design points)."""
        c = self.chassis
        a = (pout - pin) / np.linalg.norm(pout - pin)
        p_c, p_a = self._pt(c, pin), self._pt(body, pin)
        for e in (EX, EY, EZ):
            self._add_dot2(c, e, p_c, p_a)
        n1 = _cross(a, EZ if abs(a[2]) < 0.9 else EX)
        n1 /= np.linalg.norm(n1)
        n2 = _cross(a, n1)
        self._add_dot1(body, a, c, n1)
        self._add_dot1(body, a, c, n2)

    def _ball(self, body_i, body_j, point):
        """Spherical joint: the same design point on both bodies stays coincident (3)."""
        pi, pj = self._pt(body_i, point), self._pt(body_j, point)
        for e in (EX, EY, EZ):
            self._add_dot2(body_i, e, pi, pj)

    def _build_trailing_arm(self, sec, k0):
        for side in (0, 1):
            k = k0 + side
            R, J, m = self._corner_carrier(sec, side)
            wc = self._hp(sec, 'wheel_center', side)
            body = self._add_body(f'arm{k}', m, J, wc)
            self._wheel(k, sec, body, wc, R)
            self._revolute(body, self._hp(sec, 'pivot_inner', side), self._hp(sec, 'pivot_outer', side))
            self._seats(k, sec, body, side)

    def _build_double_wishbone(self, sec, k0):
        """Knuckle + a massless lower-arm body (it carries the spring and damper seats):
        arm revolute to the chassis (5), ball joint arm-knuckle (3), upper ball joint at fixed
        distances from both upper-arm pivots (2), tie rod / toe link (1)."""
        c = self.chassis
        for side in (0, 1):
            k = k0 + side
            R, J, m = self._corner_carrier(sec, side)
            wc = self._hp(sec, 'wheel_center', side)
            knuckle = self._add_body(f'knuckle{k}', m, J, wc)
            self._wheel(k, sec, knuckle, wc, R)
            lf, lr = self._hp(sec, 'lower_arm_front', side), self._hp(sec, 'lower_arm_rear', side)
            arm = self._add_body(f'lower_arm{k}', 0.0, np.zeros((3, 3)), lf)
            self._revolute(arm, lf, lr)
            self._ball(arm, knuckle, self._hp(sec, 'lower_ball_joint', side))
            pU = self._pt(knuckle, self._hp(sec, 'upper_ball_joint', side))
            for name in ('upper_arm_front', 'upper_arm_rear'):
                self._add_dist(pU, self._pt(c, self._hp(sec, name, side)))
            pO = self._pt(knuckle, self._hp(sec, 'tie_rod_outer', side))
            if self.rack is not None and sec.get('steered', False):
                self._add_dist(pO, self._tri_pts[side])
                self._tie_rods.append((k, pO))
            else:
                self._add_dist(pO, self._pt(c, self._hp(sec, 'tie_rod_inner', side)))
            self._seats(k, sec, arm, side)      # spring and damper seats on the lower arm

    def _finish(self):
        B = self._bodies
        self.nb = nb = len(B)
        self.ns = ns = len(self._spinners)
        self.nv = 6 * nb + ns
        self.mass = np.array([b['mass'] for b in B])
        self.J_body = np.array([b['inertia'] for b in B])
        self.cg_b = np.array([b['cg'] for b in B])
        self.pt_body = np.array([p[0] for p in self._points], dtype=np.intp)
        self.pt_local = np.array([p[1] for p in self._points]) - self.cg_b[self.pt_body]
        self.sp_host = np.array([s[0] for s in self._spinners], dtype=np.intp)
        self.sp_axis = np.array([s[1] / np.linalg.norm(s[1]) for s in self._spinners])
        self.sp_inertia = np.array([s[2] for s in self._spinners])
        d = self._dist
        self.d_i = np.array([x[0] for x in d], dtype=np.intp)
        self.d_j = np.array([x[1] for x in d], dtype=np.intp)
        self.d_L = np.array([x[2] for x in d])
        o = self._dot1
        self.o_bi = np.array([x[0] for x in o], dtype=np.intp)
        self.o_ni = np.array([x[1] for x in o]).reshape(-1, 3)
        self.o_bj = np.array([x[2] for x in o], dtype=np.intp)
        self.o_nj = np.array([x[3] for x in o]).reshape(-1, 3)
        t = self._dot2
        self.t_bn = np.array([x[0] for x in t], dtype=np.intp)
        self.t_n = np.array([x[1] for x in t]).reshape(-1, 3)
        self.t_pi = np.array([x[2] for x in t], dtype=np.intp)
        self.t_pj = np.array([x[3] for x in t], dtype=np.intp)
        self.t_c = np.array([x[4] for x in t])
        self.t_sp = np.array([x[5] for x in t], dtype=np.intp)
        self.t_g = np.array([x[6] for x in t])
        self.nc = len(d) + len(o) + len(t)
        self.wheel_host = np.array(self.wheel_host, dtype=np.intp)
        self.wheel_point = np.array(self.wheel_point, dtype=np.intp)
        self.wheel_spinner = np.array(self.wheel_spinner, dtype=np.intp)
        self.spring_lo = np.array([s[0] for s in self.spring_pts], dtype=np.intp)
        self.spring_up = np.array([s[1] for s in self.spring_pts], dtype=np.intp)
        self.damper_lo = np.array([s[0] for s in self.damper_pts], dtype=np.intp)
        self.damper_up = np.array([s[1] for s in self.damper_pts], dtype=np.intp)
        P0 = np.array([p[1] for p in self._points])
        self.damper_design = np.linalg.norm(P0[self.damper_lo] - P0[self.damper_up], axis=1)
        self.wc_design_z = P0[self.wheel_point, 2]
        # layout of the state
        self.i_r = slice(0, 3 * nb)
        self.i_p = slice(3 * nb, 7 * nb)
        self.i_th = slice(7 * nb, 7 * nb + ns)
        n0 = 7 * nb + ns
        self.i_v = slice(n0, n0 + 3 * nb)
        self.i_w = slice(n0 + 3 * nb, n0 + 6 * nb)
        self.i_thd = slice(n0 + 6 * nb, n0 + 6 * nb + ns)
        n1 = n0 + 6 * nb + ns
        self.i_tire = slice(n1, n1 + 8)
        self.i_int = n1 + 8
        self.n = n1 + 9
        self._mi_t = (6 * np.arange(nb)[:, None] + np.arange(3)).ravel()
        self._mi_r = 6 * np.arange(nb)[:, None] + 3 + np.arange(3)
        self.dof = self.nv - self.nc
        # design state
        x = np.zeros(self.n)
        x[self.i_r] = self.cg_b.ravel()
        x[self.i_p] = np.tile([1.0, 0.0, 0.0, 0.0], nb)
        self.x_design = x
        if self.rack is not None:
            self._fix_rack_sign()

    def _fix_rack_sign(self):
        """Sign of the rack-pinion gain so that + pinion steers left (own kinematics)."""
        x = self.x_design.copy()
        s = 1e-3
        x[self.i_r.start + 3 * self.rack + 1] += s
        x = self.project(x, fixed_bodies=(self.chassis, self.rack), fix_spinners=True, skip_rows=(
            len(self._dist) + len(self._dot1) + self._rack_pinion_row,))
        k = self._tie_rods[0][0]
        A = quat_matrices(x[self.i_p].reshape(-1, 4))
        h = A[self.wheel_host[k]] @ self.wheel_heading_local[k]
        sign = 1.0 if math.atan2(h[1], h[0]) > 0.0 else -1.0
        row = self._rack_pinion_row
        self.t_g[row] = sign * self.steering_sys.pinion_radius

    # ------------------------------------------------------------------ kinematics
    def _unpack(self, x):
        nb = self.nb
        r = x[self.i_r].reshape(nb, 3)
        A = quat_matrices(x[self.i_p].reshape(nb, 4))
        th = x[self.i_th]
        v = x[self.i_v].reshape(nb, 3)
        w = x[self.i_w].reshape(nb, 3)
        thd = x[self.i_thd]
        return r, A, th, v, w, thd

    def _point_kinematics(self, r, A, v, w):
        b = self.pt_body
        s = np.einsum('kij,kj->ki', A[b], self.pt_local)
        P = r[b] + s
        wb = w[b]
        vP = v[b] + _cross(wb, s)
        aP_vel = _cross(wb, _cross(wb, s))        # centripetal part of the point acceleration
        return s, P, vP, aP_vel

    def constraints(self, x, need_jacobian=True):
        """Phi (nc), G = dPhi/dY (nc, nv), gamma (nc): velocity-independent acceleration RHS."""
        r, A, th, v, w, thd = self._unpack(x)
        s, P, vP, aPv = self._point_kinematics(r, A, v, w)
        nc, nv = self.nc, self.nv
        G = np.zeros((nc, nv))
        phi = np.zeros(nc)
        gam = np.zeros(nc)
        pb = self.pt_body
        row = 0
        # distance constraints: Phi = (d.d - L^2) / 2L
        nd = len(self.d_L)
        if nd:
            i, j, L = self.d_i, self.d_j, self.d_L
            d = P[j] - P[i]
            dd = vP[j] - vP[i]
            rows = np.arange(nd)
            phi[:nd] = (np.einsum('ki,ki->k', d, d) - L * L) / (2 * L)
            gam[:nd] = -(np.einsum('ki,ki->k', dd, dd) + np.einsum('ki,ki->k', d, aPv[j] - aPv[i])) / L
            if need_jacobian:
                dl = d / L[:, None]
                self._add_point_rows(G, rows, pb[j], s[j], dl)
                self._add_point_rows(G, rows, pb[i], s[i], -dl)
            row = nd
        # perpendicular unit vectors: Phi = n_i . n_j
        no = len(self.o_bi)
        if no:
            bi, bj = self.o_bi, self.o_bj
            ni = np.einsum('kij,kj->ki', A[bi], self.o_ni)
            nj = np.einsum('kij,kj->ki', A[bj], self.o_nj)
            wi, wj = w[bi], w[bj]
            rows = row + np.arange(no)
            phi[rows] = np.einsum('ki,ki->k', ni, nj)
            gam[rows] = -(np.einsum('ki,ki->k', _cross(wi, _cross(wi, ni)), nj)
                          + 2 * np.einsum('ki,ki->k', _cross(wi, ni), _cross(wj, nj))
                          + np.einsum('ki,ki->k', ni, _cross(wj, _cross(wj, nj))))
            if need_jacobian:
                c = _cross(ni, nj)
                np.add.at(G, (rows[:, None], 6 * bi[:, None] + 3 + np.arange(3)), c)
                np.add.at(G, (rows[:, None], 6 * bj[:, None] + 3 + np.arange(3)), -c)
            row += no
        # n . (P_j - P_i) - gain theta = c
        nt = len(self.t_bn)
        if nt:
            bn, i, j = self.t_bn, self.t_pi, self.t_pj
            n = np.einsum('kij,kj->ki', A[bn], self.t_n)
            d = P[j] - P[i]
            dd = vP[j] - vP[i]
            wn = w[bn]
            rows = row + np.arange(nt)
            thv = np.where(self.t_sp >= 0, th[np.maximum(self.t_sp, 0)], 0.0)
            phi[rows] = np.einsum('ki,ki->k', n, d) - self.t_c - self.t_g * thv
            gam[rows] = -(np.einsum('ki,ki->k', _cross(wn, _cross(wn, n)), d)
                          + 2 * np.einsum('ki,ki->k', _cross(wn, n), dd)
                          + np.einsum('ki,ki->k', n, aPv[j] - aPv[i]))
            if need_jacobian:
                np.add.at(G, (rows[:, None], 6 * bn[:, None] + 3 + np.arange(3)), _cross(n, d))
                self._add_point_rows(G, rows, pb[j], s[j], n)
                self._add_point_rows(G, rows, pb[i], s[i], -n)
                has = self.t_sp >= 0
                G[rows[has], 6 * self.nb + self.t_sp[has]] -= self.t_g[has]
        return phi, G, gam

    @staticmethod
    def _add_point_rows(G, rows, bodies, s, c):
        """Rows += c . v_P for points P = body + s: c on v_body, (s x c) on w_body."""
        cols = 6 * bodies[:, None] + np.arange(3)
        np.add.at(G, (rows[:, None], cols), c)
        np.add.at(G, (rows[:, None], cols + 3), _cross(s, c))

    def project(self, x, fixed_bodies=(), fix_spinners=True, skip_rows=(), tol=1e-13, iters=30):
        """Gauss-Newton projection of the positions onto Phi = 0 (minimum-norm corrections)."""
        x = x.copy()
        free = np.ones(self.nv, bool)
        for b in fixed_bodies:
            free[6 * b:6 * b + 6] = False
        if fix_spinners:
            free[6 * self.nb:] = False
        keep = np.ones(self.nc, bool)
        keep[list(skip_rows)] = False
        for _ in range(iters):
            phi, G, _ = self.constraints(x)
            phi, G = phi[keep], G[keep][:, free]
            if np.max(np.abs(phi)) < tol:
                break
            dz = np.zeros(self.nv)
            dz[free] = -np.linalg.lstsq(G, phi, rcond=None)[0]
            x = self.displace(x, dz)
        return x

    def displace(self, x, dz):
        """Apply a velocity-space displacement dz (nv): translations, world rotation vectors, spins."""
        x = x.copy()
        nb = self.nb
        r = x[self.i_r].reshape(nb, 3)
        p = x[self.i_p].reshape(nb, 4)
        for b in range(nb):
            r[b] += dz[6 * b:6 * b + 3]
            p[b] = quat_mul(quat_from_rotvec(dz[6 * b + 3:6 * b + 6]), p[b])
            p[b] /= np.linalg.norm(p[b])
        x[self.i_r] = r.ravel()
        x[self.i_p] = p.ravel()
        x[self.i_th] += dz[6 * nb:]
        return x

    # ------------------------------------------------------------------ dynamics
    def gear_at(self, t):
        if self.gear_schedule is None:
            return self.powertrain.gear_index
        g = self.gear_schedule[0][1]
        for tc, gi in self.gear_schedule:
            if t + 1e-12 >= tc:
                g = gi
        return g

    def evaluate(self, t, x, driver: Driver | None):
        """Everything at (t, x): accelerations (nv), lambda, forces, tire result, outputs."""
        nb, ns = self.nb, self.ns
        r, A, th, v, w, thd = self._unpack(x)
        s, P, vP, aPv = self._point_kinematics(r, A, v, w)
        c = self.chassis
        Ac = A[c]
        speed_body = float(Ac[:, 0] @ v[c])
        integral = float(x[self.i_int])
        if driver is None:
            sw, throttle, brake = 0.0, 0.0, 0.0
        else:
            sw = driver.steering(t)
            throttle, brake = driver.pedals(speed_body, integral)
        F = np.zeros((nb, 3))
        N = np.zeros((nb, 3))
        F[:] = -GRAVITY * self.mass[:, None] * EZ
        T_sp = np.zeros(ns)
        pb = self.pt_body

        def apply(points, f):
            np.add.at(F, pb[points], f)
            np.add.at(N, pb[points], _cross(s[points], f))

        # --- tires (shared force law and road contact)
        hw = self.wheel_host
        u = np.einsum('kij,kj->ki', A[hw], np.array(self.wheel_axis_local))
        wp = self.wheel_point
        wc = P[wp]
        con = self.road.contact(wc, u, self.tire.R0)
        nrm = con.normal.copy()
        # road.py can return a degenerate normal (zero when nothing penetrates, or along the
        # spin axis at a grazing contact on a bump edge; H7_FINDINGS.md): use the road
        # surface normal under the contact point there (the force is ~0 in those cases)
        bad = (np.einsum('ki,ki->k', nrm, nrm) < 0.25) | (np.abs(np.einsum('ki,ki->k', nrm, u)) > 0.5)
        if np.any(bad):
            cp = con.contact_point[bad]
            gx, gy = self.road.gradient(cp[:, 0], cp[:, 1]) if hasattr(self.road, 'gradient') else (0.0, 0.0)
            nn = np.column_stack([-np.broadcast_to(gx, cp[:, 0].shape), -np.broadcast_to(gy, cp[:, 0].shape),
                                  np.ones(len(cp))])
            nrm[bad] = nn / np.linalg.norm(nn, axis=1)[:, None]
        xc = _cross(u, nrm)
        xc /= np.linalg.norm(xc, axis=1)[:, None]
        yc = _cross(nrm, xc)
        vwc = vP[wp]
        arm = con.contact_point - wc
        # the wheel's ABSOLUTE angular velocity: host (carrier / axle) rotation + spin about
        # u (THEORY.md, slip kinematics); the carrier's own rotation about u (travel, pitch)
        # changes the contact-point velocity like a spin does
        spin = thd[self.wheel_spinner]                      # relative to the host
        w_wheel = w[hw] + spin[:, None] * u
        spin_abs = np.einsum('ki,ki->k', w_wheel, u)
        vcp = vwc + _cross(w_wheel, arm)                    # contact-point material velocity
        v_x = np.einsum('ki,ki->k', vwc, xc)                # rolling: R_e spin_abs = v_x
        v_y = np.einsum('ki,ki->k', vcp, yc)
        defl_rate = -np.einsum('ki,ki->k', vwc, nrm)
        camber = np.arcsin(np.clip(-np.einsum('ki,ki->k', u, nrm), -1.0, 1.0))
        tstate = x[self.i_tire].reshape(4, 2)
        tr = self.tire.evaluate(con.deflection, defl_rate, v_x, v_y, spin_abs, camber, tstate)
        f_t = tr.fx[:, None] * xc + tr.fy[:, None] * yc + tr.fz[:, None] * nrm
        m_t = _cross(arm, f_t) + tr.mz[:, None] * nrm + tr.my[:, None] * u
        apply(wp, f_t)
        np.add.at(N, hw, m_t)
        tire_spin = np.einsum('ki,ki->k', m_t, u)
        T_sp[self.wheel_spinner] += tire_spin

        # --- springs, dampers + stops (+ pushes the seats apart)
        e = P[self.spring_lo] - P[self.spring_up]
        ls = np.linalg.norm(e, axis=1)
        fs = self.forces.spring_force(ls, np.zeros(4))
        e /= ls[:, None]
        apply(self.spring_lo, fs[:, None] * e)
        apply(self.spring_up, -fs[:, None] * e)
        e = P[self.damper_lo] - P[self.damper_up]
        ld = np.linalg.norm(e, axis=1)
        e /= ld[:, None]
        ldot = np.einsum('ki,ki->k', vP[self.damper_lo] - vP[self.damper_up], e)
        fd = self.forces.damper_force(ld, self.damper_design, ldot, np.zeros(4))
        apply(self.damper_lo, fd[:, None] * e)
        apply(self.damper_up, -fd[:, None] * e)
        # --- anti-roll bars on the wheel-centre travel (chassis z) L - R
        zc = Ac[:, 2]
        dz = (wc - r[c]) @ zc + self.cg_design[2] - self.wc_design_z
        f_bar = np.zeros(4)                    # FL, FR, RL, RR
        self.arb.forces(dz[0::2], dz[1::2], f_bar)
        fb = f_bar[:, None] * zc[None, :]
        apply(wp, fb)
        # reaction on the chassis at the same points
        np.add.at(F, np.full(4, c), -fb)
        np.add.at(N, np.full(4, c), _cross(wc - r[c], -fb))

        # --- driveline: the drive shaft turns the wheel about its axis; its reaction goes to
        # the chassis (inboard differential: anti-squat/lift from the linkage alone) or to the
        # host carrier (outboard: the spinner's internal carrier-wheel torque)
        pt = self.powertrain
        saved_gear = pt.gear_index
        pt.gear_index = self.gear_at(t)
        drive = pt.drive_torques(throttle, spin, np.zeros(4))
        pt.gear_index = saved_gear
        T_sp[self.wheel_spinner] += drive
        if self.differential == 'inboard':
            tq = drive[:, None] * u
            np.add.at(N, hw, tq)               # the spinner's torque acts on the host too ...
            N[c] -= tq.sum(axis=0)             # ... and the shaft's reaction on the chassis
        # --- brakes: Coulomb friction between carrier and wheel, the plant's semi-implicit
        # law with the configured stick time (brakes.stick_time)
        cap = np.full(4, 0.0) if brake <= 0.0 else self._brake_capacity(brake)
        if np.any(cap > 0.0):
            need = -self.sp_inertia[self.wheel_spinner] * spin / self.brake_stick_time - drive - tire_spin
            brake_t = np.clip(need, -cap, cap)
        else:
            brake_t = np.zeros(4)
        T_sp[self.wheel_spinner] += brake_t
        # --- steering column on the pinion (internal chassis-pinion torque)
        if self.pinion is not None:
            T_sp[self.pinion] += self.steering_sys.column_torque(sw, 0.0, th[self.pinion], thd[self.pinion])

        # --- mass matrix (bodies + spinners) and velocity terms
        nv = self.nv
        M = np.zeros((nv, nv))
        Jw = np.einsum('bij,bjk,blk->bil', A, self.J_body, A)
        rhs = np.zeros(nv)
        rv = rhs[:6 * nb].reshape(nb, 6)
        rv[:, :3] = F
        rv[:, 3:] = N - _cross(w, np.einsum('bij,bj->bi', Jw, w))
        M[self._mi_t, self._mi_t] = np.repeat(self.mass, 3)
        M[self._mi_r[:, :, None], self._mi_r[:, None, :]] = Jw
        a_sp = np.einsum('kij,kj->ki', A[self.sp_host], self.sp_axis)
        I = self.sp_inertia
        hr = self._mi_r[self.sp_host]                  # (ns,3) rotational columns of the host
        js = 6 * nb + np.arange(self.ns)
        np.add.at(M, (hr[:, :, None], hr[:, None, :]), I[:, None, None] * a_sp[:, :, None] * a_sp[:, None, :])
        M[hr, js[:, None]] = I[:, None] * a_sp
        M[js[:, None], hr] = I[:, None] * a_sp
        M[js, js] = I
        sabs = np.einsum('ki,ki->k', a_sp, w[self.sp_host]) + thd
        np.add.at(rhs, hr, -(I * sabs)[:, None] * _cross(w[self.sp_host], a_sp))
        rhs[js] = T_sp
        phi, G, gam = self.constraints(x)
        Y = np.concatenate([np.column_stack((v, w)).ravel(), thd])
        gam = gam - 2.0 * self.alpha * (G @ Y) - self.beta ** 2 * phi
        nc = self.nc
        K = np.zeros((nv + nc, nv + nc))
        K[:nv, :nv] = M
        K[:nv, nv:] = G.T
        K[nv:, :nv] = G
        sol = np.linalg.solve(K, np.concatenate([rhs, gam]))
        acc = sol[:nv]
        res = {'acc': acc, 'lambda': sol[nv:], 'tire': tr, 'phi': phi, 'A': A, 'r': r, 'v': v, 'w': w,
               'inputs': (sw, throttle, brake), 'speed_body': speed_body, 'drive': drive,
               'gen_force': rhs, 'G': G, 'travel': dz, 'wc': wc, 'u': u, 'contact_forward': xc,
               'spin_abs': spin_abs}
        return res

    def _brake_capacity(self, pedal):
        if not hasattr(self, '_brakes'):
            from ..model.brakes import Brakes
            self._brakes = Brakes.from_config(self.cfg)
        return self._brakes.capacity(pedal, np.zeros(4)).copy()

    def derivative(self, t, x, driver=None):
        ev = self.evaluate(t, x, driver)
        nb = self.nb
        out = np.empty_like(x)
        out[self.i_r] = x[self.i_v]
        out[self.i_p] = quat_rate_world(x[self.i_p].reshape(nb, 4), x[self.i_w].reshape(nb, 3)).ravel()
        out[self.i_th] = x[self.i_thd]
        acc = ev['acc']
        a6 = acc[:6 * nb].reshape(nb, 6)
        out[self.i_v] = a6[:, :3].ravel()
        out[self.i_w] = a6[:, 3:].ravel()
        out[self.i_thd] = acc[6 * nb:]
        out[self.i_tire] = ev['tire'].state_derivative.ravel()
        out[self.i_int] = 0.0 if driver is None else driver.integral_rate(ev['speed_body'], x[self.i_int])
        return out

    # ------------------------------------------------------------------ static equilibrium
    def static_equilibrium(self, tol=1e-9, iters=25):
        """Newton on F(q) - G^T lambda = 0, Phi = 0 at rest (zero tire states), chassis x, y
        and yaw held, wheel spin angles free (no equation). Returns the state."""
        x = self.x_design.copy()
        nb, nv, nc = self.nb, self.nv, self.nc
        free = np.ones(nv, bool)
        c = self.chassis
        free[[6 * c, 6 * c + 1, 6 * c + 5]] = False
        free[6 * nb + self.wheel_spinner] = False
        idx = np.nonzero(free)[0]
        lam = np.zeros(nc)

        def residual(xx, lam):
            ev = self.evaluate(0.0, xx, None)
            Fq = ev['gen_force']
            G = ev['G']
            return np.concatenate([(Fq - G.T @ lam)[idx], ev['phi']]), G

        for it in range(iters):
            R, G = residual(x, lam)
            if np.max(np.abs(R)) < tol:
                break
            n = len(idx)
            Jm = np.zeros((n + nc, n + nc))
            eps = 1e-7
            for col, k in enumerate(idx):
                dz = np.zeros(nv)
                dz[k] = eps
                Rp, _ = residual(self.displace(x, dz), lam)
                dz[k] = -eps
                Rm, _ = residual(self.displace(x, dz), lam)
                Jm[:, col] = (Rp - Rm) / (2 * eps)
            Jm[:n, n:] = -G.T[idx]
            step = np.linalg.solve(Jm, -R)
            dz = np.zeros(nv)
            dz[idx] = step[:n]
            x = self.displace(x, dz)
            lam = lam + step[n:]
        self.static_residual = float(np.max(np.abs(residual(x, lam)[0])))
        ev = self.evaluate(0.0, x, None)
        self.static_loads = ev['tire'].fz.copy()
        self.static_rolling_radius = ev['tire'].effective_rolling_radius.copy()
        self.static_contact_forward = ev['contact_forward'].copy()
        self.x_static = x
        return x

    def initial_state(self, speed=0.0):
        """Steady straight running from this model's own static solve: chassis CG at world
        (0, 0), every body translating at ``speed`` along the world x axis (horizontal, not
        along the statically pitched chassis x), each wheel free rolling on its own effective
        rolling radius: spin = (v . x_contact) / R_e (no longitudinal slip)."""
        if not hasattr(self, 'x_static'):
            self.static_equilibrium()
        x = self.x_static.copy()
        nb = self.nb
        r = x[self.i_r].reshape(nb, 3)
        r[:, :2] -= r[self.chassis, :2]
        x[self.i_r] = r.ravel()
        x[self.i_v] = np.tile(speed * EX, nb)
        x[self.i_w] = 0.0
        thd = np.zeros(self.ns)
        heading = self.static_contact_forward @ EX          # v_x per unit speed, per wheel
        thd[self.wheel_spinner] = speed * heading / self.static_rolling_radius
        x[self.i_thd] = thd
        x[self.i_tire] = 0.0
        x[self.i_int] = 0.0
        return x

    # ------------------------------------------------------------------ outputs
    def outputs(self, t, x, driver=None):
        ev = self.evaluate(t, x, driver)
        c = self.chassis
        A = ev['A'][c]
        acc = ev['acc'][6 * c:6 * c + 6]
        w_b = A.T @ ev['w'][c]
        heading = np.einsum('kij,kj->ki', ev['A'][self.wheel_host], np.array(self.wheel_heading_local))
        hb = heading @ A
        e = rpy(A)
        return {
            't': t, 'x': ev['r'][c, 0], 'y': ev['r'][c, 1], 'z': ev['r'][c, 2],
            'roll': e[0], 'pitch': e[1], 'yaw': e[2],
            'vx': float(A[:, 0] @ ev['v'][c]), 'vy': float(A[:, 1] @ ev['v'][c]),
            'roll_rate': w_b[0], 'pitch_rate': w_b[1], 'yaw_rate': w_b[2],
            'ax': float(A[:, 0] @ acc[:3]), 'ay': float(A[:, 1] @ acc[:3]), 'az': float(A[:, 2] @ acc[:3]),
            'steering_wheel_angle': ev['inputs'][0], 'throttle': ev['inputs'][1],
            'fz': ev['tire'].fz.copy(), 'fx': ev['tire'].fx.copy(), 'fy': ev['tire'].fy.copy(),
            'spin_abs': ev['spin_abs'].copy(),
            'steer': np.arctan2(hb[:, 1], hb[:, 0]), 'travel': ev['travel'].copy(),
            'phi_max': float(np.max(np.abs(ev['phi']))),
        }

    def simulate(self, duration, driver: Driver, speed, t_eval, rtol=1e-8, atol=1e-10,
                 method='DOP853', max_step=0.01):
        """Integrate from initial_state(speed); returns dict of arrays at t_eval."""
        x0 = self.initial_state(speed)
        # piecewise integration: restart at gear changes (a discontinuity of the drive torque)
        breaks = [0.0]
        if self.gear_schedule:
            breaks += [tc for tc, _ in self.gear_schedule if 0.0 < tc < duration]
        if driver.steer_angle and driver.steer_rate and 0 < driver.steer_start < duration:
            breaks.append(driver.steer_start)
            t_end_ramp = driver.steer_start + abs(driver.steer_angle) / driver.steer_rate
            if t_end_ramp < duration:
                breaks.append(t_end_ramp)
        breaks = sorted(set(breaks)) + [duration]
        t_eval = np.asarray(t_eval, float)
        xs = np.zeros((len(t_eval), self.n))
        x = x0
        self.n_evaluations = 0
        for a, b in zip(breaks[:-1], breaks[1:]):
            if b <= a:
                continue
            sol = solve_ivp(lambda t, y: self.derivative(t, y, driver), (a, b), x, method=method,
                            rtol=rtol, atol=atol, dense_output=True, max_step=max_step)
            if not sol.success:
                raise RuntimeError(f'absolute-coordinate reference failed at t = {sol.t[-1]:.4f}: {sol.message}')
            self.n_evaluations += sol.nfev
            last = b >= breaks[-1]
            sel = (t_eval >= a) & ((t_eval < b) | last)
            if np.any(sel):
                xs[sel] = sol.sol(np.clip(t_eval[sel], a, b)).T
            x = sol.y[:, -1]
        out = {}
        for i, t in enumerate(t_eval):
            o = self.outputs(t, xs[i], driver)
            for k, val in o.items():
                out.setdefault(k, []).append(val)
        return {k: np.array(v) for k, v in out.items()}
