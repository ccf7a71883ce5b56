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
  camber: an equivalent slip, K_a S_a -> K_a S_a + K_g gamma inside l_n and the sliding
  share, so the camber thrust takes its part of the friction budget (not added on top).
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
* the slip velocity uses the wheel's ABSOLUTE angular velocity about its spin axis (the
  carrier's own rotation included: a trailing arm turns ~2 rad per metre of travel).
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
sedan_macpherson rear wheel with the MF 5.2 slip stiffnesses (I = 1.1 kg m^2, corner mass
362 kg), h lambda at h = 2 ms: wheel/contact mode -0.34 +- 0.31j at 0 m/s (the 40 Hz bound
on sigma_x is active: K_s0 = 86.7 kN), -0.30 +- 0.28j at 5 m/s, -0.23 +- 0.17j at 30 m/s;
at 0.3 F_z real -0.26 / -0.21 at 30 m/s; lateral contact mode -0.004 +- 0.051j at 0 m/s.
All inside the regions of
Euler, AB2 (real limit -1), AB3 (-0.545) and RK4; other limits: sliding -1/3,
airborne relaxation -0.2, rolling-resistance ramp about -0.06.
Full sliding: the deflection force cannot exceed mu F_z (the whole patch slides). The
rate of q = |F_d|/(mu F_z) is limited to (1 - q)/t_q (t_q = sliding_limit_time, a tire
parameter, 6 ms): the state approaches the limit geometrically and is brought back to it
when the limit shrinks (load or friction drop), with a continuous right-hand side
(eigenvalue -1/t_q: h lambda = -1/3 at 2 ms, inside every offered method's region; the
equations do not depend on the step) instead of a hard projection,
which makes the multistep methods chatter. The excess rate is removed along the
direction that makes the steady sliding force oppose the sliding velocity. In the rate of q
|F_d| is taken as sqrt(|F_d|^2 + (0.001 mu F_z)^2): d|F_d|/dt has no limit at F_d = 0, and
without the floor a launch from rest (carcass undeflected) followed the sign of rounding
noise in u, w (1e-15 m/s of initial speed changed the wheel speed 3 s later by 1 rad/s);
with it the limit acts from q ~ 0.001 on, as before above that. Airborne (F_z = 0) the deflections relax to
0 with tau_b = 10 ms. So a wheel that locks and stops springs the car back only by the
carcass deflection mu F_z / k_x (~1 cm).

Outputs slip_ratio / slip_angle are the transient slips kappa', alpha' implied by the
deflections: equal to the kinematic slips in steady state, defined at rest (there they
show a residual carcass deflection, e.g. after braking to a stop).

Load dependence (optional, ``nominal_load`` > 0): K_s(F_z), K_a(F_z) by the Magic Formula
5.2 laws (slip_stiffnesses; Pacejka 2006 eq. 4.E15, 4.E25), the carcass stiffnesses
k = K(F_z0)/sigma fixed, so the relaxation lengths follow the load. The carcass damper's
series factor uses the local slip stiffness K(F_z) l_n^2, which keeps the decay rate of the
deflections <= 1/tau_c at every load.

``model="steady"`` (tire_model: steady): the paper's tire -- Gim's law at the kinematic
slips kappa = V_sx/max(|v_x|, 1 m/s), tan(alpha) = -v_y/max(|v_x|, 1 m/s), no carcass
states (their rates are 0). Its wheel-spin mode is the stiff one the paper's Table 2 is about
(-K_s R^2/(I |v|)).

Not modelled: camber moment, the Fx * lateral-deflection part of M_z, turn slip.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import jit
from ..layout import DATA, PARAMS, allocate, fields

# the optional tire keys' defaults: the vehicle file schema's
from ..config import (DEFAULT_CARCASS_DAMPING_TIME, DEFAULT_SLIDING_LIMIT_TIME,
                      DEFAULT_SLIDING_RELAXATION_TIME)
from ..force_elements import per_corner

ROLLING_RESISTANCE_SPEED = 0.1           # m/s over which sgn(W) in M_y is smoothed
MAX_WHEEL_MODE_DAMPING_RATIO = 0.8
MAX_WHEEL_MODE_FREQUENCY = 250.0         # rad/s (40 Hz): h omega <= 0.5 at h = 2 ms
STEADY_SLIP_SPEED = 1.0                  # m/s: least speed dividing the slips of the steady tire
TIRE_MODELS = ("transient", "steady")
#: the tire's fields of VehicleParams / VehicleData (layout.py): what gim_tire reads and writes
TIRE_PARAMS = ("tire_R0", "tire_half_R0", "tire_two_R0", "tire_kz", "tire_cz", "tire_dmu", "tire_mu0",
               "tire_kx", "tire_ky", "tire_cx", "tire_cy", "tire_Ks0", "tire_Ka0", "tire_fz0", "tire_ks_var",
               "tire_ks_exp", "tire_ka_peak", "tire_ka_norm", "tire_inv_tb",
               "tire_inv_tq", "tire_neg_crr", "tire_Kg", "tire_steady")
TIRE_INPUTS = ("deflection", "deflection_rate", "v_x", "v_y", "inclination")
#: TireResult field <- VehicleData field
TIRE_RESULTS = {"fz": "fz", "fx": "fx", "fy": "fy", "mz": "mz", "my": "my",
                "effective_rolling_radius": "rolling_radius", "loaded_radius": "loaded_radius",
                "contact_length": "contact_length", "slip_ratio": "slip_ratio", "slip_angle": "slip_angle",
                "friction": "friction", "state_derivative": "tire_state_rate"}
SLIDING_LIMIT_FLOOR = 1e-3              # of mu F_z: |F_d| in the rate of q is never below it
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
    """Four Gim tires (FL, FR, RL, RR) with 2 transient-slip states each (n_states = 8).

    ``longitudinal_stiffness`` / ``cornering_stiffness`` are K_s, K_a at ``nominal_load``;
    without a nominal load they are constant (the Gim / UA set). ``model``: "transient"
    (carcass states) or "steady" (the paper's steady-slip Gim, states unused)."""

    n_states = 8

    def __init__(self, unloaded_radius, vertical_stiffness, vertical_damping,
                 longitudinal_stiffness, cornering_stiffness, camber_stiffness,
                 rolling_resistance, friction_static, friction_sliding,
                 relaxation_length_longitudinal, relaxation_length_lateral,
                 carcass_damping_time=DEFAULT_CARCASS_DAMPING_TIME,
                 sliding_relaxation_time=DEFAULT_SLIDING_RELAXATION_TIME, width=None,
                 spin_inertia=None, sliding_limit_time=DEFAULT_SLIDING_LIMIT_TIME,
                 nominal_load=0.0, longitudinal_stiffness_load_variation=0.0,
                 longitudinal_stiffness_load_exponent=0.0, cornering_stiffness_peak_load=1.0,
                 model="transient"):
        def arr(v, name, positive=True):
            a = np.broadcast_to(np.asarray(v, dtype=float), (4,)).copy()
            bad = ~np.isfinite(a) | ((a <= 0.0) if positive else (a < 0.0))
            if np.any(bad):
                raise ValueError(f'tire {name}: must be finite and {">" if positive else ">="} 0, got {a}')
            return a
        if model not in TIRE_MODELS:
            raise ValueError(f'tire model must be one of {", ".join(TIRE_MODELS)}, got {model!r}')
        self.model = model
        self.steady = 1 if model == "steady" else 0
        self.R0 = arr(unloaded_radius, 'unloaded_radius')
        self.unloaded_radius = self.R0                # public alias (4,), m
        self.kz = arr(vertical_stiffness, 'vertical_stiffness')
        self.cz = arr(vertical_damping, 'vertical_damping', positive=False)
        self.Ks0 = arr(longitudinal_stiffness, 'longitudinal_stiffness')
        self.Ka0 = arr(cornering_stiffness, 'cornering_stiffness')
        self.fz0 = arr(nominal_load, 'nominal_load', positive=False)
        self.ks_var = np.broadcast_to(np.asarray(longitudinal_stiffness_load_variation, float), (4,)).copy()
        self.ks_exp = np.broadcast_to(np.asarray(longitudinal_stiffness_load_exponent, float), (4,)).copy()
        self.ka_peak = arr(cornering_stiffness_peak_load, 'cornering_stiffness_peak_load')
        self.ka_norm = 1.0 / np.sin(2.0 * np.arctan(1.0 / self.ka_peak))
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
            self.sigma_x = np.maximum(self.sigma_x, self.Ks0 / (m_w * MAX_WHEEL_MODE_FREQUENCY ** 2))
            omega_n = np.sqrt(self.Ks0 / self.sigma_x / m_w)
            self.tau_c = np.minimum(self.tau_c, 2.0 * MAX_WHEEL_MODE_DAMPING_RATIO / omega_n)
        self.tau_b = arr(sliding_relaxation_time, 'sliding_relaxation_time')
        self.t_q = arr(sliding_limit_time, 'sliding_limit_time')
        self.width = None if width is None else arr(width, 'width')
        self.result = TireResult()
        self._records = None             # the tire's own params/data records (evaluate)
        # derived constants for the hot path
        self._half_R0 = 0.5 * self.R0
        self._two_R0 = 2.0 * self.R0
        self._dmu = self.mu0 - self.mu1
        self._inv_tb = 1.0 / self.tau_b
        self._inv_tq = 1.0 / self.t_q
        self._neg_crr = -self.crr
        self.kx = self.Ks0 / self.sigma_x             # carcass stiffnesses (load-independent), N/m
        self.ky = self.Ka0 / self.sigma_y
        self.cx = self.tau_c * self.kx                # carcass damping, N s/m
        self.cy = self.tau_c * self.ky

    @classmethod
    def from_config(cls, cfg: dict, model: str | None = None) -> 'GimTire':
        """From the validated vehicle dict (axles.front.tire, axles.rear.tire); ``model``
        overrides the config's ``tire_model``."""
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
            sliding_limit_time=p('sliding_limit_time', DEFAULT_SLIDING_LIMIT_TIME),
            nominal_load=p('nominal_load', 0.0),
            longitudinal_stiffness_load_variation=p('longitudinal_stiffness_load_variation', 0.0),
            longitudinal_stiffness_load_exponent=p('longitudinal_stiffness_load_exponent', 0.0),
            cornering_stiffness_peak_load=p('cornering_stiffness_peak_load', 1.0),
            width=p('width', 0.2),
            spin_inertia=per_corner(cfg, 'wheel', 'spin_inertia', default=0.0) if _has_spin(cfg) else None,
            model=model or cfg.get('tire_model', 'transient'),
        )

    def initial_states(self) -> np.ndarray:
        """Transient states (4, 2): [u, w] deflections, zero (unstrained)."""
        return np.zeros((4, 2))

    def slip_stiffnesses(self, fz) -> tuple:
        """(K_s, K_a) (4,) at the normal loads fz (4,): the compiled law of the plant."""
        fz = np.broadcast_to(np.asarray(fz, dtype=float), (4,))
        P, p = self._own_records()[0]
        self.write_params(p)
        out = np.array([slip_stiffnesses_record(P, k, float(fz[k])) for k in range(4)])
        return out[:, 0].copy(), out[:, 1].copy()

    def _own_records(self):
        if self._records is None:
            self._records = (allocate(fields(PARAMS, TIRE_PARAMS), {}),
                             allocate(fields(DATA, TIRE_INPUTS + tuple(TIRE_RESULTS.values())), {}))
        return self._records

    # ------------------------------------------------------------------ main
    def evaluate(self, deflection, deflection_rate, v_x, v_y, omega, camber, states, out=None):
        """Tire forces and state derivatives for the four corners.

        deflection (4): radial compression, m (<= 0: airborne); deflection_rate (4), m/s;
        v_x (4): wheel-centre velocity along the wheel heading in the road plane, m/s;
        v_y (4): lateral velocity of the contact centre in the road plane, + left, m/s;
        omega (4): the wheel's ABSOLUTE angular velocity about its spin axis, rad/s, + forward;
        camber (4): inclination, rad (module doc); states (4, 2): [u, w]. Returns ``out``
        (default: the tire's own TireResult), state_derivative (4, 2) included."""
        r = self.result if out is None else out
        (P, p), (D, dv) = self._own_records()
        self.write_params(p)              # attributes may have been changed since
        for name, value in zip(TIRE_INPUTS, (deflection, deflection_rate, v_x, v_y, camber)):
            setattr(dv, name, value)
        omega = np.ascontiguousarray(np.broadcast_to(np.asarray(omega, dtype=float), (4,)))
        states = np.ascontiguousarray(np.broadcast_to(np.asarray(states, dtype=float), (4, 2)))
        gim_tire_records(P, D, omega, states)
        for name, field in TIRE_RESULTS.items():
            getattr(r, name)[...] = getattr(dv, field)
        return r

    def write_params(self, p) -> None:
        """The tire_* fields of a params record's views (VehicleParams or the tire's own)."""
        for name in TIRE_PARAMS:
            attr = name[len("tire_"):]
            setattr(p, name, getattr(self, attr) if hasattr(self, attr) else getattr(self, "_" + attr))

    def gim_force(self, fz, kappa, alpha, camber=0.0, mu=None):
        """Gim's steady-state law (4,) -> (fx, fy, mz) at slips kappa (SAE) and alpha (rad),
        friction mu (default mu0): the steady tire's force at these slips (for tests/plots)."""
        fz = np.broadcast_to(np.asarray(fz, dtype=float), (4,))
        mu = self.mu0 if mu is None else np.broadcast_to(np.asarray(mu, dtype=float), (4,))
        kappa = np.broadcast_to(np.asarray(kappa, dtype=float), (4,))
        tan_a = np.tan(np.broadcast_to(np.asarray(alpha, dtype=float), (4,)))
        ks, ka = self.slip_stiffnesses(fz)
        g = 1.0 / np.maximum(1.0, 1.0 + kappa)
        kg_gamma = self.Kg * np.broadcast_to(camber, (4,))
        out = np.zeros((4, 3))
        for k in range(4):
            ksss = ks[k] * min(max(kappa[k] * g[k], -1.0), 1.0)
            kasa = ka[k] * tan_a[k] * g[k] + kg_gamma[k]
            fx, fy, ln = gim_force_law(ksss, kasa, float(mu[k] * fz[k]))
            d = fz[k] / self.kz[k]
            length = 2.0 * np.sqrt(d * (2.0 * self.R0[k] - d))
            out[k] = fx, fy, -(length / 6.0) * (kasa - kg_gamma[k]) * ln ** 3
        return out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy()

    def steady_state(self, fz, kappa, alpha, camber=0.0, speed=10.0):
        """Steady-state forces (fx, fy, mz) (4,) of evaluate() at constant slips: the
        states set to the deflections that carry Gim's force (friction from the sliding
        speed as in evaluate); for tests and plots."""
        fz = np.broadcast_to(np.asarray(fz, dtype=float), (4,))
        kappa = np.broadcast_to(np.asarray(kappa, dtype=float), (4,))
        alpha = np.broadcast_to(np.asarray(alpha, dtype=float), (4,))
        camber = np.broadcast_to(np.asarray(camber, dtype=float), (4,))
        d = fz / self.kz
        vx = np.full(4, float(speed))
        re = self.R0 - d / 3.0
        omega = vx * (1.0 + kappa) / re
        vy = -np.tan(alpha) * np.abs(vx)
        vsx = re * omega - vx
        den = np.maximum(np.maximum(np.abs(vx), np.abs(re * omega)), FRICTION_SLIP_SPEED)
        mu = self.mu0 - self._dmu * np.minimum(np.hypot(vsx, vy) / den, 1.0)
        fx, fy, _ = self.gim_force(fz, kappa, alpha, camber, mu)
        states = np.stack([fx / self.kx, fy / self.ky], axis=1)
        out = TireResult()
        self.evaluate(d, np.zeros(4), vx, vy, omega, camber, states, out=out)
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
def slip_stiffnesses(p, k, fz):
    """(K_s, K_a) of corner k at the normal load fz: the nominal values, or with a nominal
    load set the Magic Formula 5.2 load dependence (Pacejka 2006, eq. 4.E15 and 4.E25):
    K_s = K_s0 r (1 + a dfz) exp(b dfz), K_a = K_a0 sin(2 atan(r/c)) / sin(2 atan(1/c)),
    r = F_z/F_z0, dfz = r - 1 (floored at r = 0.1: a stiffness is still defined airborne)."""
    fz0 = p.tire_fz0[k]
    if fz0 <= 0.0:
        return p.tire_Ks0[k], p.tire_Ka0[k]
    r = max(fz / fz0, 0.1)
    dfz = r - 1.0
    ks = p.tire_Ks0[k] * r * (1.0 + p.tire_ks_var[k] * dfz) * math.exp(p.tire_ks_exp[k] * dfz)
    c = p.tire_ka_peak[k]
    ka = p.tire_Ka0[k] * (2.0 * r * c / (c * c + r * r)) * p.tire_ka_norm[k]   # sin(2 atan(r/c))
    return ks, ka


@jit
def gim_force_law(ksss, kasa, mufz):
    """Gim's steady-state law (module doc) from the stiffness-weighted slips
    (K_s S_s, K_a S_a + K_g gamma) -> (F_x, F_y, l_n); |F| = mu F_z (1 - l_n^3) <= mu F_z."""
    mag = math.sqrt(ksss * ksss + kasa * kasa)
    ln = max(1.0 - mag / max(3.0 * mufz, 1e-300), 0.0)
    ln2 = ln * ln
    share = ln2 + mufz * (1.0 - 3.0 * ln2 + 2.0 * ln2 * ln) / max(mag, 1e-300)
    return ksss * share, kasa * share, ln


@jit
def gim_tire(p, d, omega, states, inv_tq_override):
    """Gim's tire (module doc) for the four corners on records: reads p.tire_* and d.deflection,
    deflection_rate, v_x, v_y, inclination, the wheels' ABSOLUTE spin rates ``omega`` (4)
    and transient states ``states`` (4, 2); writes d.fz, fx, fy, mz, my, rolling_radius,
    loaded_radius, contact_length, slip_ratio, slip_angle, friction, tire_state_rate.
    ``inv_tq_override`` > 0 replaces 1/sliding_limit_time (test-only: model/defects.py)."""
    steady = p.tire_steady != 0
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
        ks, ka = slip_stiffnesses(p, k, fz)
        # camber as an equivalent slip angle: the camber thrust K_g gamma takes its share of
        # the friction budget (l_n) like a slip does
        kg_gamma = p.tire_Kg[k] * d.inclination[k]
        # kinematic slips -> friction coefficient (sliding-speed dependent)
        vr = re * om
        vsx = vr - vx
        vabs = abs(vx)
        den = max(max(vabs, abs(vr)), FRICTION_SLIP_SPEED)
        mu = min(math.sqrt(vsx * vsx + vy * vy) / den, 1.0)
        mu = p.tire_mu0[k] - mu * p.tire_dmu[k]
        d.friction[k] = mu
        mufz = mu * fz
        direction = math.copysign(1.0, vx)
        if steady:
            # the paper's tire: Gim's law at the kinematic slips, no carcass states (the
            # slips are divided by at least STEADY_SLIP_SPEED: defined, not exact, near rest)
            vden = max(vabs, STEADY_SLIP_SPEED)
            kap = vsx / vden
            tan_a = -vy / vden
            g = 1.0 / max(1.0, 1.0 + kap * direction)
            ss = min(max(kap * g, -1.0), 1.0)
            kasa = ka * tan_a * g + kg_gamma
            fx, fy, ln = gim_force_law(ks * ss, kasa, mufz)
            d.tire_state_rate[k, 0] = 0.0
            d.tire_state_rate[k, 1] = 0.0
            d.fx[k] = fx
            d.fy[k] = fy
            d.mz[k] = cl * (-1.0 / 6.0) * ln * ln * ln * (kasa - kg_gamma)
            d.slip_ratio[k] = kap
            d.slip_angle[k] = math.atan(tan_a)
        else:
            # slips implied by the carcass deflection force (closed-form inverse of Gim's law)
            fdx = p.tire_kx[k] * u
            fdy = p.tire_ky[k] * w
            q = math.sqrt(fdx * fdx + fdy * fdy) / max(mufz, 1e-300)
            ln = np.cbrt(max(1.0 - q, 0.0))
            ln2 = ln * ln
            scl = 3.0 / ((1.0 + ln + ln2) * max(q, 1.0))
            kasa = scl * fdy
            ss = scl * fdx / ks
            sd = min(ss * direction, 0.999)
            g = 1.0 / (1.0 - max(sd, 0.0))
            kap = max(sd, -1.0) * g * direction
            tan_a = (kasa - kg_gamma) / ka * g
            # transient deflection rates (carcass spring-damper in series with the contact)
            # (c |v_x| / C_loc with the local slip stiffness C_loc = K(F_z) l_n^2)
            lf = vabs / max(ln2, 1e-3)
            bx = 1.0 / (1.0 + p.tire_cx[k] / ks * lf)
            by = 1.0 / (1.0 + p.tire_cy[k] / ka * lf)
            du = (vsx - vabs * kap) * bx
            dw = (-vy - vabs * tan_a) * by
            # full sliding: the rate of q = |F_d|/(mu F_z) is limited to (1 - q)/t_q (t_q =
            # sliding_limit_time); the excess is removed along m = (b_x F_dx, b_y F_dy)
            inv_tq = inv_tq_override if inv_tq_override > 0.0 else p.tire_inv_tq[k]
            n0 = p.tire_kx[k] * fdx
            n1 = p.tire_ky[k] * fdy
            m0 = bx * fdx
            m1 = by * fdy
            mn = m0 * n0 + m1 * n1
            # |F_d| regularised at SLIDING_LIMIT_FLOOR mu F_z: d|F_d|/dt has no limit at
            # F_d = 0 (it depends on the direction F_d leaves 0 from), so an undeflected
            # carcass (a launch from rest) would take the sign of rounding noise in u, w
            fmag = math.sqrt(fdx * fdx + fdy * fdy + (SLIDING_LIMIT_FLOOR * mufz) ** 2)
            g_den = fmag * max(mufz, 1e-300)
            rate_q = (n0 * du + n1 * dw) / max(g_den, 1e-300)
            excess = rate_q - (1.0 - q) * inv_tq
            excess = excess * (1.0 if (excess > 0.0 and mn > 0.0) else 0.0)
            corr = excess * g_den / max(mn, 1e-300)
            du -= corr * m0
            dw -= corr * m1
            if fz <= 0.0:                       # airborne: relax to the unstrained state
                du = -u * p.tire_inv_tb[k]
                dw = -w * p.tire_inv_tb[k]
            d.tire_state_rate[k, 0] = du
            d.tire_state_rate[k, 1] = dw
            # forces: carcass spring + damper (camber thrust included), friction circle; the
            # aligning moment is scaled with the force when the circle clips it
            fx = fdx + p.tire_cx[k] * du
            fy = fdy + p.tire_cy[k] * dw
            lim = min(mufz / max(math.sqrt(fx * fx + fy * fy), 1e-300), 1.0)
            d.fx[k] = fx * lim
            d.fy[k] = fy * lim
            d.mz[k] = cl * (-1.0 / 6.0) * ln2 * ln * (kasa - kg_gamma) * lim
            d.slip_ratio[k] = kap
            d.slip_angle[k] = math.atan(tan_a)
        d.my[k] = p.tire_neg_crr[k] * fz * rl * min(max(om * rl * (1.0 / ROLLING_RESISTANCE_SPEED), -1.0), 1.0)


@jit
def slip_stiffnesses_record(P, k, fz):
    """slip_stiffnesses on the first record of P (GimTire.slip_stiffnesses)."""
    return slip_stiffnesses(P[0], k, fz)


@jit
def gim_tire_records(P, D, omega, states):
    """gim_tire on the first records of P and D (GimTire.evaluate)."""
    gim_tire(P[0], D[0], omega, states, 0.0)
