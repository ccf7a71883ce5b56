"""Gim's analytical tire model (Gim 1988; Gim & Nikravesh, IJVD 1990-91; the MSC Adams
"UA tire"), the paper's tire (section 2.3, ref. 7), with transient-slip states.

Units: m, m/s, rad, rad/s, N, N m. Arrays are per corner (FL, FR, RL, RR).

Frames and signs (contact frame, ISO 8855 / REP-103 axes)
---------------------------------------------------------
x along the wheel heading in the road plane, y to the left in the road plane, z along
the road normal. Forces and moments act ON the tire at the contact point.
* slip ratio kappa = (R_e omega - v_x) / |v_x| (SAE sense, + when driving: Fx > 0).
* slip angle alpha = -atan(v_y / |v_x|): alpha > 0 gives Fy > 0 (v_y = lateral
  velocity of the contact centre, + left).
* camber: inclination angle gamma, + when the top of the wheel leans to the wheel's
  left (+y); the camber thrust is toward the lean, Fy = +C_gamma gamma at small slip.
* mz: aligning moment about the contact normal (negative for Fy > 0: it turns the
  wheel back toward its direction of travel).
* my: rolling-resistance moment about the spin axis, opposing the spin.

Steady-state law (the brush-model closed form Gim's model reduces to)
--------------------------------------------------------------------
Gim's slips are bounded 0..1: braking S_s = (V - R_e W)/V, S_a = tan(alpha);
driving S_s = (R_e W - V)/(R_e W), S_a = (1 - S_s) tan(alpha). In kappa terms both are
S_s = kappa / max(1, 1 + kappa), S_a = tan(alpha) / max(1, 1 + kappa) (kappa taken
relative to the direction of travel). With K_s = CSLIP, K_a = CALPHA:
  l_n = 1 - sqrt((K_s S_s)^2 + (K_a S_a)^2) / (3 mu F_z)     (adhesion-length ratio)
  adhesion: F_x = K_s S_s l_n^2, F_y = K_a S_a l_n^2
  sliding:  mu F_z (1 - 3 l_n^2 + 2 l_n^3) along (K_s S_s, K_a S_a)
  => |F| = mu F_z (1 - l_n^3) (parabolic pressure), dF/dS = K at S = 0, |F| = mu F_z
     with zero slope at the critical slip (l_n = 0), continuous.
  M_z = -(l/6) K_a S_a l_n^3   (pneumatic trail l/6 at small slip, 0 when sliding)
  camber thrust F_yc = K_g gamma l_n^2 (3 - 2 l_n); the total |F| is then limited to mu F_z.
  mu = mu0 - (mu0 - mu1) min(S, 1), S = |(V_sx, v_y)| / max(|v_x|, |R_e W|, 1 m/s)
  from the kinematic (sliding) slips; the 1 m/s floor only keeps mu defined at rest.
  M_y = -C_rr F_z R_l sgn(W), with sgn smoothed over |R_l W| < 0.1 m/s (rolling
  resistance vanishes with the rolling speed: no stick-slip chatter at rest).
  Contact length l = chord of the rigid disc at the deflection: 2 sqrt(2 R d - d^2).
  Effective rolling radius R_e = R - d/3; loaded radius R_l = R - d.
Vertical: F_z = max(0, k_z d + c_z d'), and 0 whenever d <= 0 (loss of contact).

Transient slip and low speed (the stiff mode: wheel spin at low speed)
---------------------------------------------------------------------
States per corner: u, w = longitudinal and lateral deflection of the carcass (contact
patch relative to the rim), m. Carcass springs k_x = K_s/sigma_x, k_y = K_a/sigma_y
(sigma = relaxation length at small slip) with carcass dampers c = tau_c k, in series
with the slipping contact (Pacejka, Tire and Vehicle Dynamics, ch. 7, single contact
point model; nonlinear version with the relaxation length following the local slip
stiffness):
* the deflection force (k_x u, k_y w) is what the contact transmits in steady state,
  so Gim's law is inverted in closed form for the slips it implies: with
  q = |(k_x u, k_y w)|/(mu F_z): l_n = (1 - q)^(1/3), (K_s S_s, K_a S_a) =
  3 (k_x u, k_y w)/(1 + l_n + l_n^2) (no cancellation at small q), then kappa',
  tan(alpha') from S_s, S_a (inverse of the bounded-slip mapping above);
* the contact slip follows from the force balance linearised with the local slip
  stiffness C_loc = K l_n^2 (dF/dS of Gim's law):
    du/dt = (V_sx - |v_x| kappa') / (1 + c_x |v_x| / C_loc_x),  V_sx = R_e W - v_x
    dw/dt = (-v_y - |v_x| tan alpha') / (1 + c_y |v_x| / C_loc_y)
* forces F_x = k_x u + c_x du/dt, F_y = k_y w + c_y dw/dt + camber thrust, limited to
  |F| <= mu F_z.
No division by speed anywhere. In steady state du/dt = 0: kappa' = V_sx/|v_x|, the
kinematic slip, and F = Gim's steady-state force exactly. At small slip this is the
classical sigma du/dt + |v| u = sigma V_sx (with damping). At v = 0 the tire is a
damped spring (k, c): the vehicle stands still without creep (u integrates the contact
displacement) and starts from rest. The decay rate of u is
|v| k / (C_loc + c |v|) <= 1/tau_c at every speed and slip (without the carcass damper it
is |v|/sigma, growing without bound and leaving AB2/AB3's region at high speed, and
worse near the force peak where C_loc -> 0). tau_c = 10 ms: h lambda >= -0.2 at h = 2 ms.
With the wheel spin inertia I known (from_config), the standstill wheel mode
(k_x on m_w = I/R^2) is kept at omega_n <= 250 rad/s (40 Hz; sigma_x raised to
C_s/(m_w 250^2) if needed: only for very stiff CSLIP/sigma or light wheels) and tau_c is
reduced where needed so its damping ratio stays <= 0.8.
Linearised wheel-spin / contact mode of a free-rolling wheel (spin inertia I, radius R,
m_w = I/R^2, k = k_x): lambda^2 + b(|v|/sigma + c/m_w) lambda + b k/m_w = 0,
b = 1/(1 + tau_c |v|/sigma). Explicit Euler needs c > h k at v = 0 (tau_c > h); the slow
root tends to -K_s R^2/(I |v|), the fast one to -1/tau_c. ``rolling_eigenvalues``
computes them; test_tire_stability checks them against each integrator's region.
sedan_macpherson front wheel (I = 1.1 kg m^2, corner mass 362 kg, F_z = 3.56 kN), h lambda
at h = 2 ms: wheel/contact mode -0.244 +- 0.195j at 0 m/s, -0.196 +- 0.163j at 5 m/s,
-0.136 +- 0.077j at 30 m/s, -0.124 (+-0.03j) at 50 m/s; lateral contact mode
-0.007 +- 0.052j at 0 m/s, real -0.09 / -0.015 at 30 m/s. All inside the regions of
Euler, AB2 (real limit -1), AB3 (-0.545) and RK4; other limits: sliding -1/3,
airborne relaxation -0.2, rolling-resistance ramp about -0.06.
Full sliding: the deflection force cannot exceed mu F_z (the whole patch slides). The
rate of q = |F_d|/(mu F_z) is limited to (1 - q)/(3h) (h = the integrator step): the state
approaches the limit geometrically and is brought back to it when the limit shrinks
(load or friction drop), with a continuous right-hand side (eigenvalue -1/(3h):
h lambda = -1/3, inside every offered method's region) instead of a hard projection,
which makes the multistep methods chatter. The excess rate is removed along the
direction that makes the steady sliding force oppose the sliding velocity. Airborne (F_z = 0) the deflections relax to
0 with tau_b = 10 ms. So a wheel that locks and stops springs the car back only by the
carcass deflection mu F_z / k_x (~1 cm).

Outputs slip_ratio / slip_angle are the transient slips kappa', alpha' implied by the
deflections: equal to the kinematic slips in steady state, defined at rest (there they
show a residual carcass deflection, e.g. after braking to a stop).

Not modelled: camber moment, the Fx * lateral-deflection part of M_z, load-dependent
stiffnesses (the Gim/UA set has constant K_s, K_a), turn slip.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import jit
from ..layout import DATA, PARAMS, allocate, fields

from ..force_elements import per_corner

# Optional tire keys (not in the YAML schema yet) and their defaults.
DEFAULT_CARCASS_DAMPING_TIME = 0.010     # tau_c, s
DEFAULT_SLIDING_RELAXATION_TIME = 0.010  # tau_b, s
ROLLING_RESISTANCE_SPEED = 0.1           # m/s over which sgn(W) in M_y is smoothed
MAX_WHEEL_MODE_DAMPING_RATIO = 0.8
MAX_WHEEL_MODE_FREQUENCY = 250.0         # rad/s (40 Hz): h omega <= 0.5 at h = 2 ms
DEFAULT_STEP = 0.002                     # s, if evaluate() is not given the step
#: the tire's fields of VehicleParams / VehicleData (layout.py): what gim_tire reads and writes
TIRE_PARAMS = ("tire_R0", "tire_half_R0", "tire_two_R0", "tire_kz", "tire_cz", "tire_dmu", "tire_mu0",
               "tire_kx", "tire_ky", "tire_cx", "tire_cy", "tire_inv_Ks", "tire_inv_Ka", "tire_tc_sx",
               "tire_tc_sy", "tire_inv_tb", "tire_neg_crr", "tire_Kg")
TIRE_INPUTS = ("deflection", "deflection_rate", "v_x", "v_y", "inclination")
#: TireResult field <- VehicleData field
TIRE_RESULTS = {"fz": "fz", "fx": "fx", "fy": "fy", "mz": "mz", "my": "my",
                "effective_rolling_radius": "rolling_radius", "loaded_radius": "loaded_radius",
                "contact_length": "contact_length", "slip_ratio": "slip_ratio", "slip_angle": "slip_angle",
                "friction": "friction", "state_derivative": "tire_state_rate"}
FRICTION_SLIP_SPEED = 1.0                # m/s: floor of the speed dividing the sliding
#                                           velocity in the friction law (mu only)


class TireResult:
    """Outputs of GimTire.evaluate, arrays (4,) preallocated and updated in place."""

    __slots__ = ('fz', 'fx', 'fy', 'mz', 'my', 'effective_rolling_radius', 'loaded_radius',
                 'contact_length', 'slip_ratio', 'slip_angle', 'friction', 'state_derivative')

    def __init__(self):
        for name in self.__slots__:
            setattr(self, name, np.zeros(4))
        self.state_derivative = np.zeros((4, 2))


class GimTire:
    """Four Gim tires (FL, FR, RL, RR) with 2 transient-slip states each (n_states = 8)."""

    n_states = 8

    def __init__(self, unloaded_radius, vertical_stiffness, vertical_damping,
                 longitudinal_stiffness, cornering_stiffness, camber_stiffness,
                 rolling_resistance, friction_static, friction_sliding,
                 relaxation_length_longitudinal, relaxation_length_lateral,
                 carcass_damping_time=DEFAULT_CARCASS_DAMPING_TIME,
                 sliding_relaxation_time=DEFAULT_SLIDING_RELAXATION_TIME, width=None,
                 spin_inertia=None):
        def arr(v, name, positive=True):
            a = np.broadcast_to(np.asarray(v, dtype=float), (4,)).copy()
            bad = ~np.isfinite(a) | ((a <= 0.0) if positive else (a < 0.0))
            if np.any(bad):
                raise ValueError(f'tire {name}: must be finite and {">" if positive else ">="} 0, got {a}')
            return a
        self.R0 = arr(unloaded_radius, 'unloaded_radius')
        self.unloaded_radius = self.R0                # public alias (4,), m
        self.kz = arr(vertical_stiffness, 'vertical_stiffness')
        self.cz = arr(vertical_damping, 'vertical_damping', positive=False)
        self.Ks = arr(longitudinal_stiffness, 'longitudinal_stiffness')
        self.Ka = arr(cornering_stiffness, 'cornering_stiffness')
        self.Kg = arr(camber_stiffness, 'camber_stiffness', positive=False)
        self.crr = arr(rolling_resistance, 'rolling_resistance', positive=False)
        self.mu0 = arr(friction_static, 'friction_static')
        self.mu1 = arr(friction_sliding, 'friction_sliding')
        self.sigma_x = arr(relaxation_length_longitudinal, 'relaxation_length_longitudinal')
        self.sigma_y = arr(relaxation_length_lateral, 'relaxation_length_lateral')
        self.tau_c = arr(carcass_damping_time, 'carcass_damping_time', positive=False)
        if spin_inertia is not None:
            # standstill wheel-spin mode = carcass spring k_x on m_w = I/R^2: bound its
            # frequency (longitudinal relaxation length at least C_s/(m_w w_max^2)) and keep
            # it at most moderately overdamped (tau_c <= 2 zeta_max / omega_n)
            m_w = arr(spin_inertia, 'spin_inertia') / self.R0 ** 2
            self.sigma_x = np.maximum(self.sigma_x, self.Ks / (m_w * MAX_WHEEL_MODE_FREQUENCY ** 2))
            omega_n = np.sqrt(self.Ks / self.sigma_x / m_w)
            self.tau_c = np.minimum(self.tau_c, 2.0 * MAX_WHEEL_MODE_DAMPING_RATIO / omega_n)
        self.tau_b = arr(sliding_relaxation_time, 'sliding_relaxation_time')
        self.width = None if width is None else arr(width, 'width')
        self.result = TireResult()
        self._records = None             # the tire's own params/data records (evaluate)
        # derived constants for the hot path
        self._half_R0 = 0.5 * self.R0
        self._two_R0 = 2.0 * self.R0
        self._dmu = self.mu0 - self.mu1
        self._tc_sx = self.tau_c / self.sigma_x
        self._tc_sy = self.tau_c / self.sigma_y
        self._inv_tb = 1.0 / self.tau_b
        self._neg_crr = -self.crr
        self.kx = self.Ks / self.sigma_x              # carcass stiffnesses, N/m
        self.ky = self.Ka / self.sigma_y
        self.cx = self.tau_c * self.kx                # carcass damping, N s/m
        self.cy = self.tau_c * self.ky
        self._inv_Ks = 1.0 / self.Ks
        self._inv_Ka = 1.0 / self.Ka

    @classmethod
    def from_config(cls, cfg: dict) -> 'GimTire':
        """From the validated vehicle dict (axles.front.tire, axles.rear.tire)."""
        def p(key, default=None):
            return per_corner(cfg, 'tire', key, default=default)
        return cls(
            unloaded_radius=p('unloaded_radius'), vertical_stiffness=p('vertical_stiffness'),
            vertical_damping=p('vertical_damping'), longitudinal_stiffness=p('longitudinal_stiffness'),
            cornering_stiffness=p('cornering_stiffness'), camber_stiffness=p('camber_stiffness'),
            rolling_resistance=p('rolling_resistance'), friction_static=p('friction_static'),
            friction_sliding=p('friction_sliding'),
            relaxation_length_longitudinal=p('relaxation_length_longitudinal'),
            relaxation_length_lateral=p('relaxation_length_lateral'),
            carcass_damping_time=p('carcass_damping_time', DEFAULT_CARCASS_DAMPING_TIME),
            sliding_relaxation_time=p('sliding_relaxation_time', DEFAULT_SLIDING_RELAXATION_TIME),
            width=p('width', 0.2),
            spin_inertia=per_corner(cfg, 'wheel', 'spin_inertia', default=0.0) if _has_spin(cfg) else None,
        )

    def initial_states(self) -> np.ndarray:
        """Transient states (4, 2): [u, w] deflections, zero (unstrained)."""
        return np.zeros((4, 2))

    # ------------------------------------------------------------------ main
    def evaluate(self, deflection, deflection_rate, v_x, v_y, omega, camber, states, h=None,
                 out=None):
        """Tire forces and state derivatives for the four corners.

        deflection (4): radial compression, m (<= 0: airborne); deflection_rate (4), m/s;
        v_x (4): wheel-centre velocity along the wheel heading in the road plane, m/s;
        v_y (4): lateral velocity of the contact centre in the road plane, + left, m/s;
        omega (4): spin rate, rad/s, + forward; camber (4): inclination, rad (module doc);
        states (4, 2): [u, w]; h: integrator step, s (only sets the rate at which a
        sliding deflection approaches the friction limit; default 2 ms). Returns ``out`` (default: the tire's own TireResult),
        state_derivative (4, 2) included."""
        r = self.result if out is None else out
        if self._records is None:
            self._records = (allocate(fields(PARAMS, TIRE_PARAMS), {}),
                             allocate(fields(DATA, TIRE_INPUTS + tuple(TIRE_RESULTS.values())), {}))
        (P, p), (D, dv) = self._records
        self.write_params(p)              # attributes may have been changed since
        for name, value in zip(TIRE_INPUTS, (deflection, deflection_rate, v_x, v_y, camber)):
            setattr(dv, name, value)
        omega = np.ascontiguousarray(np.broadcast_to(np.asarray(omega, dtype=float), (4,)))
        states = np.ascontiguousarray(np.broadcast_to(np.asarray(states, dtype=float), (4, 2)))
        gim_tire_records(P, D, omega, states, float(h) if h else 0.0)
        for name, field in TIRE_RESULTS.items():
            getattr(r, name)[...] = getattr(dv, field)
        return r

    def write_params(self, p) -> None:
        """The tire_* fields of a params record's views (VehicleParams or the tire's own)."""
        for name in TIRE_PARAMS:
            attr = name[len("tire_"):]
            setattr(p, name, getattr(self, attr) if hasattr(self, attr) else getattr(self, "_" + attr))

    def _gim_slips(self, kappa, tan_alpha, direction):
        """(K_s S_s, K_a S_a) with Gim's bounded slips from kappa, tan(alpha) (signed)."""
        g = 1.0 / np.maximum(1.0, 1.0 + kappa * direction)   # driving: 1/(1 + kappa)
        ss = np.minimum(np.maximum(kappa * g, -1.0), 1.0)
        return self.Ks * ss, self.Ka * tan_alpha * g

    def gim_force(self, fz, kappa, alpha, camber=0.0, mu=None):
        """Gim's steady-state law (4,) -> (fx, fy, mz): the closed form of the module doc,
        slips kappa (SAE) and alpha (rad), friction mu (default mu0)."""
        fz = np.broadcast_to(np.asarray(fz, dtype=float), (4,))
        mu = self.mu0 if mu is None else np.broadcast_to(np.asarray(mu, dtype=float), (4,))
        ksss, kasa = self._gim_slips(np.broadcast_to(kappa, (4,)).astype(float),
                                     np.tan(np.broadcast_to(alpha, (4,)).astype(float)), 1.0)
        mag = np.hypot(ksss, kasa)
        f3 = 3.0 * mu * fz
        ln = np.maximum(1.0 - mag / np.maximum(f3, 1e-300), 0.0)
        ln2 = ln * ln
        slide = mu * fz * (1.0 - 3.0 * ln2 + 2.0 * ln2 * ln) / np.maximum(mag, 1e-300)
        fx = ksss * (ln2 + slide)
        fy = kasa * (ln2 + slide) + self.Kg * np.broadcast_to(camber, (4,)) * ln2 * (3.0 - 2.0 * ln)
        lim = np.minimum(mu * fz / np.maximum(np.hypot(fx, fy), 1e-300), 1.0)
        d = fz / self.kz
        length = 2.0 * np.sqrt(d * (2.0 * self.R0 - d))
        return fx * lim, fy * lim, -(length / 6.0) * kasa * ln2 * ln

    def steady_state(self, fz, kappa, alpha, camber=0.0, speed=10.0):
        """Steady-state forces (fx, fy, mz) (4,) of evaluate() at constant slips: the
        states set to the deflections that carry Gim's force (friction from the sliding
        speed as in evaluate); for tests and plots."""
        fz = np.broadcast_to(np.asarray(fz, dtype=float), (4,))
        kappa = np.broadcast_to(np.asarray(kappa, dtype=float), (4,))
        alpha = np.broadcast_to(np.asarray(alpha, dtype=float), (4,))
        d = fz / self.kz
        vx = np.full(4, float(speed))
        re = self.R0 - d / 3.0
        omega = vx * (1.0 + kappa) / re
        vy = -np.tan(alpha) * np.abs(vx)
        vsx = re * omega - vx
        den = np.maximum(np.maximum(np.abs(vx), np.abs(re * omega)), FRICTION_SLIP_SPEED)
        mu = self.mu0 - self._dmu * np.minimum(np.hypot(vsx, vy) / den, 1.0)
        fx, fy, _ = self.gim_force(fz, kappa, alpha, 0.0, mu)
        states = np.stack([fx / self.kx, fy / self.ky], axis=1)
        out = TireResult()
        self.evaluate(d, np.zeros(4), vx, vy, omega, np.broadcast_to(camber, (4,)), states, out=out)
        return out.fx.copy(), out.fy.copy(), out.mz.copy()


def _has_spin(cfg) -> bool:
    try:
        return all(float(cfg['axles'][a]['wheel']['spin_inertia']) > 0 for a in ('front', 'rear'))
    except (KeyError, TypeError, ValueError):
        return False


def rolling_eigenvalues(tire: GimTire, corner: int, speed: float, spin_inertia: float,
                        mass: float, fz: float, eps: float = 1e-6) -> np.ndarray:
    """Eigenvalues (1/s) of one free-rolling wheel on a point mass, linearised by finite
    differences: states [u, w, omega, v_x, v_y]; I omega' = -R_e F_x, m v_x' = F_x,
    m v_y' = F_y (mass = the corner's share of the vehicle)."""
    d = np.full(4, fz) / tire.kz
    re = float(tire.R0[corner] - d[corner] / 3.0)
    x0 = np.array([0.0, 0.0, speed / re, speed, 0.0])

    def f(x):
        st = np.zeros((4, 2))
        st[corner] = x[0:2]
        vx = np.full(4, x[3])
        vy = np.full(4, x[4])
        om = np.full(4, x[2])
        out = TireResult()
        tire.evaluate(d, np.zeros(4), vx, vy, om, np.zeros(4), st, out=out)
        fx, fy = out.fx[corner], out.fy[corner]
        return np.array([out.state_derivative[corner, 0], out.state_derivative[corner, 1],
                         -out.effective_rolling_radius[corner] * fx / spin_inertia,
                         fx / mass, fy / mass])

    jac = np.zeros((5, 5))
    for j in range(5):
        dx = np.zeros(5)
        dx[j] = eps * max(1.0, abs(x0[j]))
        jac[:, j] = (f(x0 + dx) - f(x0 - dx)) / (2.0 * dx[j])
    return np.linalg.eigvals(jac)


# ------------------------------------------------------------------------- compiled
@jit
def gim_tire(p, d, omega, states, h):
    """Gim's tire (module doc) for the four corners on records: reads p.tire_* and d.deflection,
    deflection_rate, v_x, v_y, inclination, spin rates ``omega`` (4) and transient
    states ``states`` (4, 2); writes d.fz, fx, fy, mz, my, rolling_radius, loaded_radius,
    contact_length, slip_ratio, slip_angle, friction, tire_state_rate."""
    inv3h = 1.0 / (3.0 * (h if h else DEFAULT_STEP))
    for k in range(4):
        dk = d.deflection[k]
        vx = d.v_x[k]
        vy = d.v_y[k]
        om = omega[k]
        u = states[k, 0]
        w = states[k, 1]
        # vertical (never pulling, zero when airborne)
        dpos = min(max(dk, 0.0), p.tire_half_R0[k])
        fz = p.tire_kz[k] * dk + p.tire_cz[k] * d.deflection_rate[k]
        fz = max(fz, 0.0)
        fz = fz * (1.0 if dk > 0.0 else 0.0)
        d.fz[k] = fz
        rl = p.tire_R0[k] - dpos
        d.loaded_radius[k] = rl
        re = p.tire_R0[k] - dpos * (1.0 / 3.0)
        d.rolling_radius[k] = re
        cl = math.sqrt(dpos * (p.tire_two_R0[k] - dpos)) * 2.0
        d.contact_length[k] = cl
        # kinematic slips -> friction coefficient (sliding-speed dependent)
        vr = re * om
        vsx = vr - vx
        vabs = abs(vx)
        den = max(max(vabs, abs(vr)), FRICTION_SLIP_SPEED)
        mu = min(math.hypot(vsx, vy) / den, 1.0)
        mu = p.tire_mu0[k] - mu * p.tire_dmu[k]
        d.friction[k] = mu
        mufz = mu * fz
        # slips implied by the carcass deflection force (closed-form inverse of Gim's law)
        fdx = p.tire_kx[k] * u
        fdy = p.tire_ky[k] * w
        q = math.hypot(fdx, fdy) / max(mufz, 1e-300)
        ln = np.cbrt(max(1.0 - q, 0.0))
        ln2 = ln * ln
        scl = 3.0 / ((1.0 + ln + ln2) * max(q, 1.0))
        kasa = scl * fdy
        ss = scl * fdx * p.tire_inv_Ks[k]
        direction = math.copysign(1.0, vx)
        sd = min(ss * direction, 0.999)
        g = 1.0 / (1.0 - max(sd, 0.0))
        kap = max(sd, -1.0) * g * direction
        tan_a = kasa * p.tire_inv_Ka[k] * g
        # transient deflection rates (carcass spring-damper in series with the contact)
        lf = vabs / max(ln2, 1e-3)
        bx = 1.0 / (1.0 + p.tire_tc_sx[k] * lf)
        by = 1.0 / (1.0 + p.tire_tc_sy[k] * lf)
        du = (vsx - vabs * kap) * bx
        dw = (-vy - vabs * tan_a) * by
        # full sliding: the rate of q = |F_d|/(mu F_z) is limited to (1 - q)/(3h); the
        # excess is removed along m = (b_x F_dx, b_y F_dy) (module doc)
        n0 = p.tire_kx[k] * fdx
        n1 = p.tire_ky[k] * fdy
        m0 = bx * fdx
        m1 = by * fdy
        mn = m0 * n0 + m1 * n1
        g_den = math.hypot(fdx, fdy) * max(mufz, 1e-300)
        rate_q = (n0 * du + n1 * dw) / max(g_den, 1e-300)
        excess = rate_q - (1.0 - q) * inv3h
        excess = excess * (1.0 if (excess > 0.0 and mn > 0.0) else 0.0)
        corr = excess * g_den / max(mn, 1e-300)
        du -= corr * m0
        dw -= corr * m1
        if fz <= 0.0:                       # airborne: relax to the unstrained state
            du = -u * p.tire_inv_tb[k]
            dw = -w * p.tire_inv_tb[k]
        d.tire_state_rate[k, 0] = du
        d.tire_state_rate[k, 1] = dw
        # forces: carcass spring + damper, camber thrust, friction circle
        fx = fdx + p.tire_cx[k] * du
        fy = fdy + p.tire_cy[k] * dw
        fy += p.tire_Kg[k] * d.inclination[k] * ln2 * (3.0 - 2.0 * ln)
        lim = min(mufz / max(math.hypot(fx, fy), 1e-300), 1.0)
        d.fx[k] = fx * lim
        d.fy[k] = fy * lim
        d.mz[k] = cl * (-1.0 / 6.0) * ln2 * ln * kasa
        d.my[k] = p.tire_neg_crr[k] * fz * rl * min(max(om * rl * (1.0 / ROLLING_RESISTANCE_SPEED), -1.0), 1.0)
        d.slip_ratio[k] = kap
        d.slip_angle[k] = math.atan(tan_a)


@jit
def gim_tire_records(P, D, omega, states, h):
    """gim_tire on the first records of P and D (GimTire.evaluate)."""
    gim_tire(P[0], D[0], omega, states, h)
