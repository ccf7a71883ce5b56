"""Independent reference models built from the same vehicle parameters.

* static axle/wheel loads from the CG position (lever rule),
* linear single-track (bicycle) model: cornering stiffness from the tire model at static
  load, steering ratio and pneumatic/mechanical trail from the hardpoints (through the
  absolute-coordinate kinematics, not the super-element), steering-column compliance;
  yaw-rate transfer function r/delta = (N1 s + N2)/(D1 s^2 + D2 s + D3) (THEORY.md),
* quarter car per axle: wheel rate from the spring and its motion ratio, ride
  frequency, damping ratio, wheel-hop frequency,
* signal analysis: free-decay frequency (zero crossings) and damping (log decrement),
  second-order fit of a step-steer yaw-rate response, ISO 4138 understeer gradient.

SI units throughout (m, kg, s, rad, N); gradients in rad/(m/s^2) unless named *_deg_per_g.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.tire.gim import GimTire
from .absolute import GRAVITY, MIRROR, AbsoluteVehicle, quat_matrices


# ---------------------------------------------------------------------- mass properties
def mass_properties(cfg: dict) -> dict:
    """Total mass, CG, yaw inertia, axle positions (design frame) from the config."""
    ch = cfg['chassis']
    parts = [(float(ch['mass']), np.array(ch['cg'], float), float(ch['inertia']['izz']))]
    wc = {}
    for axle in ('front', 'rear'):
        sec = cfg['axles'][axle]
        p = np.array(sec['suspension']['hardpoints']['wheel_center'], float)
        wc[axle] = p
        m = float(sec['unsprung']['mass'])
        izz = float(sec['unsprung']['inertia']['izz'])
        parts += [(m, p, izz), (m, MIRROR @ p, izz)]
    if cfg['axles']['front'].get('steered', False):
        tri = np.array(cfg['axles']['front']['suspension']['hardpoints']['tie_rod_inner'], float)
        parts.append((float(cfg['steering']['rack_mass']), np.array([tri[0], 0.0, tri[2]]), 0.0))
    m = sum(p[0] for p in parts)
    cg = sum(p[0] * p[1] for p in parts) / m
    iz = sum(p[2] + p[0] * ((p[1][0] - cg[0]) ** 2 + (p[1][1] - cg[1]) ** 2) for p in parts)
    L = float(wc['front'][0] - wc['rear'][0])
    a = float(wc['front'][0] - cg[0])
    return {'mass': m, 'cg': cg, 'yaw_inertia': iz, 'wheelbase': L, 'a': a, 'b': L - a,
            'track_front': 2 * float(wc['front'][1]), 'track_rear': 2 * float(wc['rear'][1]),
            'sprung_mass': float(ch['mass'])}


def static_loads_lever(cfg: dict) -> np.ndarray:
    """Wheel loads (4) FL FR RL RR from the lever rule on the total CG, N."""
    mp = mass_properties(cfg)
    W = mp['mass'] * GRAVITY
    f = W * mp['b'] / mp['wheelbase'] / 2.0
    r = W * mp['a'] / mp['wheelbase'] / 2.0
    return np.array([f, f, r, r])


def _static_loads(ref: AbsoluteVehicle, static_loads=None):
    """The given tire loads, else the reference's static equilibrium (computed once), N."""
    if static_loads is None:
        if not hasattr(ref, 'static_loads'):
            ref.static_equilibrium()
        static_loads = ref.static_loads
    return static_loads


# ---------------------------------------------------------------------- steering geometry
def steering_geometry(ref: AbsoluteVehicle, ds: float = 1e-4) -> dict:
    """Road-wheel angle per rack travel (FL, FR), overall ratio, kingpin trail, from the
    absolute-coordinate kinematics (constraint projection with the chassis held)."""
    x0 = ref.x_design
    out = []
    for s in (ds, -ds):
        x = x0.copy()
        x[ref.i_r.start + 3 * ref.rack + 1] += s
        skip = (len(ref._dist) + len(ref._dot1) + ref._rack_pinion_row,)
        x = ref.project(x, fixed_bodies=(ref.chassis, ref.rack), skip_rows=skip)
        A = quat_matrices(x[ref.i_p].reshape(-1, 4))
        ang = []
        for k in (0, 1):
            h = A[ref.wheel_host[k]] @ ref.wheel_heading_local[k]
            ang.append(math.atan2(h[1], h[0]))
        out.append(ang)
    d = (np.array(out[0]) - np.array(out[1])) / (2 * ds)        # rad per m of rack (+y)
    gain = float(np.mean(d))
    ratio = abs(1.0 / (gain * ref.steering_sys.pinion_radius))
    # mechanical trail: kingpin axis (lower ball joint -> strut top) ground intersection
    hp = ref.cfg['axles']['front']['suspension']['hardpoints']
    L = np.array(hp['lower_ball_joint'], float)
    T = np.array(hp.get('strut_top', hp.get('upper_ball_joint')), float)
    e = (T - L) / np.linalg.norm(T - L)
    ground = L - e * (L[2] / e[2])
    wc = np.array(hp['wheel_center'], float)
    return {'rack_gain_per_wheel': d.tolist(), 'steering_ratio': ratio,
            'mechanical_trail': float(ground[0] - wc[0]), 'scrub_radius': float(wc[1] - ground[1]),
            'kingpin_inclination': math.atan2(-e[1], e[2]), 'caster': math.atan2(-e[0], e[2])}


# ---------------------------------------------------------------------- bicycle model
def bicycle_parameters(cfg: dict, ref: AbsoluteVehicle | None = None, static_loads=None) -> dict:
    """Linear single-track parameters of the vehicle (see module docstring).

    C_f, C_r: axle cornering stiffness dFy/dalpha at the static loads from the Gim tire;
    C_f_eff: front stiffness seen from the steering wheel, reduced by the column
    compliance: the aligning moment (pneumatic + mechanical trail) twists the column
    (stiffness k) through the ratio G: C_f_eff = C_f / (1 + C_f t / (k G^2))."""
    ref = ref or AbsoluteVehicle(cfg)
    static_loads = _static_loads(ref, static_loads)
    mp = mass_properties(cfg)
    tire = GimTire.from_config(cfg)
    fz = np.asarray(static_loads, float)
    da = 1e-4
    _, fy_p, mz_p = tire.steady_state(fz, 0.0, da)
    _, fy_m, mz_m = tire.steady_state(fz, 0.0, -da)
    c_alpha = (fy_p - fy_m) / (2 * da)                      # per tire
    trail_pn = -(mz_p - mz_m) / (fy_p - fy_m)               # pneumatic trail, m
    geo = steering_geometry(ref) if ref.rack is not None else {'steering_ratio': float('nan'),
                                                              'mechanical_trail': 0.0}
    Cf = float(c_alpha[0] + c_alpha[1])
    Cr = float(c_alpha[2] + c_alpha[3])
    k_col = float(cfg['steering']['column_stiffness'])
    G = geo['steering_ratio']
    t_tot = float(np.mean(trail_pn[:2])) + geo['mechanical_trail']
    Cf_eff = Cf / (1.0 + Cf * t_tot / (k_col * G * G)) if np.isfinite(G) else Cf
    return dict(mp, C_f=Cf, C_r=Cr, C_f_eff=Cf_eff, steering_ratio=G, pneumatic_trail=float(np.mean(trail_pn[:2])),
                mechanical_trail=geo['mechanical_trail'], column_stiffness=k_col,
                static_loads=fz.tolist(), geometry=geo)


def bicycle_response(p: dict, speed: float, compliant: bool = True) -> dict:
    """Yaw-rate transfer function and steady gains of the linear bicycle model.

    Gains are per steering-WHEEL angle (rad); K in rad/(m/s^2) of road-wheel angle."""
    m, Iz, a, b, L, u = p['mass'], p['yaw_inertia'], p['a'], p['b'], p['wheelbase'], float(speed)
    Cf = p['C_f_eff'] if compliant else p['C_f']
    Cr = p['C_r']
    G = p['steering_ratio']
    N1 = a * m * u * Cf
    N2 = L * Cf * Cr
    D1 = m * u * Iz
    D2 = Iz * (Cf + Cr) + m * (a * a * Cf + b * b * Cr)
    D3 = L * L * Cf * Cr / u + m * u * (b * Cr - a * Cf)
    K = (m / (L * L)) * (b / Cf - a / Cr)
    yaw_gain_road = (u / L) / (1.0 + K * u * u)
    wn = math.sqrt(D3 / D1)
    zeta = D2 / (2.0 * math.sqrt(D1 * D3))
    Wf, Wr = m * GRAVITY * b / L, m * GRAVITY * a / L
    return {'speed': u, 'compliant_steering': compliant, 'num': [N1, N2], 'den': [D1, D2, D3],
            'yaw_rate_gain': yaw_gain_road / G, 'lateral_acceleration_gain': yaw_gain_road * u / G,
            'natural_frequency_hz': wn / (2 * math.pi), 'damping_ratio': zeta,
            'stability_factor': K, 'understeer_gradient': K * L,      # rad road wheel per m/s^2
            'understeer_gradient_deg_per_g': math.degrees((Wf / Cf - Wr / Cr)),
            'steering_wheel_gradient_deg_per_g': math.degrees(G * (L / u ** 2 + K * L) * GRAVITY)}


def bicycle_state_space(p: dict, speed: float, sigma_f: float, sigma_r: float, compliant: bool = True):
    """Linear bicycle with first-order tire lag (relaxation lengths sigma_f, sigma_r, m):
    states [v, r, alpha_f', alpha_r'], (sigma/u) alpha' ' + alpha' = alpha (Pacejka, Tire and
    Vehicle Dynamics, ch. 7), F_y = C alpha'; input road-wheel angle, output yaw rate. Same
    steady gain as ``bicycle_response``; (A, B, C, D) for scipy.signal.lsim."""
    m, Iz, a, b, u = p['mass'], p['yaw_inertia'], p['a'], p['b'], float(speed)
    Cf = p['C_f_eff'] if compliant else p['C_f']
    Cr = p['C_r']
    kf, kr = u / sigma_f, u / sigma_r                       # 1 / lag time constants
    A = np.array([[0.0, -u, Cf / m, Cr / m],
                  [0.0, 0.0, a * Cf / Iz, -b * Cr / Iz],
                  [-kf / u, -kf * a / u, -kf, 0.0],
                  [-kr / u, kr * b / u, 0.0, -kr]])
    B = np.array([[0.0], [0.0], [kf], [0.0]])
    return A, B, np.array([[0.0, 1.0, 0.0, 0.0]]), np.zeros((1, 1))


# ---------------------------------------------------------------------- quarter car
def motion_ratios(ref: AbsoluteVehicle, lo=None, up=None) -> np.ndarray:
    """d(spring length)/d(wheel-centre vertical travel) per corner (4), by moving each
    axle's carrier with the chassis (and rack) held, from the absolute kinematics.
    lo, up: point indices of the element's ends (default the springs)."""
    lo = ref.spring_lo if lo is None else lo
    up = ref.spring_up if up is None else up
    r, A, *_ = ref._unpack(ref.x_design)
    s_all = np.einsum('kij,kj->ki', A[ref.pt_body], ref.pt_local)
    out = np.zeros(4)
    for k in range(4):
        host = ref.wheel_host[k]
        # the host velocity that moves wheel k's centre up; for a solid axle the partner
        # wheel moves up equally (axle bounce: the ride motion)
        partner = [kk for kk in range(4) if ref.wheel_host[kk] == host and kk != k]
        zdot = _host_null_motion(ref, host, {k: 1.0, **{kk: 1.0 for kk in partner}})
        e = s_all[lo[k]] + r[host] - (s_all[up[k]] + r[ref.chassis])
        e /= np.linalg.norm(e)
        out[k] = -float(e @ (zdot[:3] + np.cross(zdot[3:], s_all[lo[k]])))   # compression per unit bump
    return out


def damper_ratios(ref: AbsoluteVehicle) -> np.ndarray:
    """d(damper length)/d(travel) per corner, same method as motion_ratios."""
    return motion_ratios(ref, ref.damper_lo, ref.damper_up)


def _table_slope(sec, curve):
    t = sec['suspension']['damper'][curve]
    v, f = np.asarray(t['velocities'], float), np.asarray(t['forces'], float)
    i = 1 if v[0] == 0.0 else 0
    return float((f[i] - (f[0] if v[0] == 0.0 else 0.0)) / (v[i] - (v[0] if v[0] == 0.0 else 0.0)))


def quarter_car(cfg: dict, ref: AbsoluteVehicle | None = None, static_loads=None) -> dict:
    """Per axle: wheel rate, ride rate, ride frequency, damping ratio, wheel hop, and the
    exact eigenvalues of the linear 2-DOF quarter car (sprung share + unsprung)."""
    ref = ref or AbsoluteVehicle(cfg)
    static_loads = _static_loads(ref, static_loads)
    mr = motion_ratios(ref)
    dr = damper_ratios(ref)
    res = {}
    for axle, k in (('front', 0), ('rear', 2)):
        sec = cfg['axles'][axle]
        mu = float(sec['unsprung']['mass'])
        ms = float(static_loads[k]) / GRAVITY - mu
        ks = float(sec['suspension']['spring']['rate']) * mr[k] ** 2
        kt = float(sec['tire']['vertical_stiffness'])
        cb, cr = _table_slope(sec, 'bump'), _table_slope(sec, 'rebound')
        c = 0.5 * (cb + cr) * dr[k] ** 2                      # mean of bump/rebound, at the wheel
        kr = ks * kt / (ks + kt)
        fr = math.sqrt(kr / ms) / (2 * math.pi)
        zeta = c / (2 * math.sqrt(ks * ms))
        # 2-DOF eigenvalues (sprung ms on ks, c; unsprung mu on kt)
        Mq = np.diag([ms, mu])
        Kq = np.array([[ks, -ks], [-ks, ks + kt]])
        Cq = np.array([[c, -c], [-c, c]])
        Asys = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(Mq, Kq), -np.linalg.solve(Mq, Cq)]])
        ev = np.linalg.eigvals(Asys)
        ev = ev[np.imag(ev) > 0]
        ev = ev[np.argsort(np.abs(ev))]
        body = ev[0]
        res[axle] = {'sprung_mass': ms, 'unsprung_mass': mu, 'motion_ratio_spring': float(mr[k]),
                     'motion_ratio_damper': float(dr[k]), 'wheel_rate': ks, 'tire_rate': kt,
                     'ride_rate': kr, 'ride_frequency_hz': fr, 'damping_ratio': zeta,
                     'wheel_hop_hz': math.sqrt((ks + kt) / mu) / (2 * math.pi),
                     'damper_rate_at_wheel': c,
                     'two_dof_body_frequency_hz': float(abs(body) / (2 * math.pi)),
                     'two_dof_body_damping': float(-body.real / abs(body))}
    return res


# ---------------------------------------------------------------------- signal analysis
def free_decay(t, y, t_start=None):
    """Damped natural frequency (zero crossings), damping ratio (log decrement of
    successive same-sign peaks) and undamped frequency of a free decay y(t) (mean removed
    from the tail). Returns dict with fd_hz, zeta, fn_hz, n_crossings."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t_start is not None:
        sel = t >= t_start
        t, y = t[sel], y[sel]
    y = y - np.mean(y[-max(5, len(y) // 5):])
    s = np.sign(y)
    idx = np.nonzero(s[1:] * s[:-1] < 0)[0]
    tz = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    if len(tz) < 3:
        return {'fd_hz': float('nan'), 'zeta': float('nan'), 'fn_hz': float('nan'), 'n_crossings': len(tz)}
    tz = tz[:5]
    half = np.diff(tz)
    fd = 1.0 / (2.0 * np.mean(half))
    # extreme between consecutive crossings
    peaks = []
    for a, b in zip(tz[:-1], tz[1:]):
        sel = (t >= a) & (t <= b)
        if np.any(sel):
            peaks.append(np.max(np.abs(y[sel])))
    peaks = np.array(peaks)
    if len(peaks) >= 2:
        # successive half-cycle peaks: ratio exp(-pi zeta / sqrt(1 - zeta^2)) (mean of bump/rebound halves)
        delta = 2.0 * np.mean(np.log(peaks[:-1] / peaks[1:]))
        zeta = delta / math.sqrt(4 * math.pi ** 2 + delta ** 2)
    else:
        zeta = float('nan')
    fn = fd / math.sqrt(max(1e-12, 1 - zeta ** 2)) if np.isfinite(zeta) else float('nan')
    return {'fd_hz': float(fd), 'zeta': float(zeta), 'fn_hz': float(fn), 'n_crossings': int(len(tz)),
            'peaks': peaks.tolist()}


def fit_second_order(t, u, r, t0=0.0):
    """Fit r = H(s) u with H = K (1 + T s) wn^2 / (s^2 + 2 zeta wn s + wn^2) (+ a pure
    delay tau) to a response r(t) to input u(t) by least squares. Returns K, wn_hz, zeta, T, tau."""
    from scipy.optimize import least_squares
    from scipy.signal import lsim
    t = np.asarray(t, float)
    sel = t >= t0
    tt = t[sel] - t[sel][0]
    uu = np.asarray(u, float)[sel]
    rr = np.asarray(r, float)[sel] - np.asarray(r, float)[sel][0]
    uu = uu - uu[0]
    K0 = rr[-1] / uu[-1] if uu[-1] else 1.0

    def model(p):
        K, wn, zeta, T, tau = p
        num = [K * T * wn * wn, K * wn * wn]
        den = [1.0, 2 * zeta * wn, wn * wn]
        ud = np.interp(tt - tau, tt, uu, left=0.0)
        return lsim((num, den), ud, tt)[1]

    p0 = [K0, 2 * math.pi * 1.0, 0.6, 0.05, 0.01]
    sol = least_squares(lambda p: model(p) - rr, p0,
                        bounds=([-np.inf, 0.5, 0.05, -0.5, 0.0], [np.inf, 60.0, 3.0, 1.0, 0.1]))
    K, wn, zeta, T, tau = sol.x
    rms = float(np.sqrt(np.mean(sol.fun ** 2)) / max(1e-12, np.max(np.abs(rr))))
    return {'gain': float(K), 'natural_frequency_hz': float(wn / (2 * math.pi)), 'damping_ratio': float(zeta),
            'zero_time_constant': float(T), 'delay': float(tau), 'relative_rms_residual': rms}


def understeer_gradient_from_sweep(sw, ay, speed, wheelbase, ratio, ay_max=3.0):
    """ISO 4138 (constant speed, slowly increasing steer): steering-wheel angle gradient
    d delta_H / d a_y in the linear range (|a_y| <= ay_max), and the understeer gradient
    K_us = gradient / G - L / u^2 (rad/(m/s^2)), also in deg/g."""
    sw = np.asarray(sw, float)
    ay = np.asarray(ay, float)
    sel = (np.abs(ay) > 0.3) & (np.abs(ay) <= ay_max)
    if np.count_nonzero(sel) < 5:
        return {'steering_wheel_gradient': float('nan'), 'understeer_gradient': float('nan')}
    slope = np.polyfit(ay[sel], sw[sel], 1)[0]
    kus = slope / ratio - wheelbase / speed ** 2
    return {'steering_wheel_gradient': float(slope),
            'steering_wheel_gradient_deg_per_g': math.degrees(slope * GRAVITY),
            'understeer_gradient': float(kus), 'understeer_gradient_deg_per_g': math.degrees(kus * GRAVITY),
            'ay_range': [float(np.min(np.abs(ay[sel]))), float(np.max(np.abs(ay[sel])))]}


# ---------------------------------------------------------------------- roll steer / camber
def _host_null_motion(ref: AbsoluteVehicle, host: int, targets: dict):
    """Host velocity (6) from the constraint null space (chassis, rack held) that gives the
    wheel centres of ``targets`` {corner: vertical velocity in chassis axes}."""
    x = ref.x_design
    _, G, _ = ref.constraints(x)
    Gh = G[:, 6 * host:6 * host + 6]
    Gh = Gh[np.any(Gh != 0, axis=1)]
    _, sv, vt = np.linalg.svd(Gh)
    null = vt[np.sum(sv > 1e-9 * sv[0]):]
    r, A, *_ = ref._unpack(x)
    s_all = np.einsum('kij,kj->ki', A[ref.pt_body], ref.pt_local)
    rows, rhs = [], []
    for k, vz in targets.items():
        rows.append([n[2] + np.cross(n[3:], s_all[ref.wheel_point[k]])[2] for n in null])
        rhs.append(vz)
    coef = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
    return coef @ null


def roll_coefficients(ref: AbsoluteVehicle) -> dict:
    """Per axle, for a body roll phi (+ = right side down, ISO) with the wheels staying on
    level ground: mean road-wheel steer per roll (eps, rad/rad, + = left) and mean camber to
    the ground per roll (kappa, rad/rad, + = top to the wheel's left), from the absolute
    kinematics (first order, about design)."""
    out = {}
    for axle, ks in (('front', (0, 1)), ('rear', (2, 3))):
        hosts = sorted({int(ref.wheel_host[k]) for k in ks})
        half = [abs(float(ref.cg_b[ref.wheel_host[k]][1] + ref.pt_local[ref.wheel_point[k]][1])) for k in ks]
        # roll phi' = 1: relative to the body the left wheel rebounds, the right one bumps
        vz = {ks[0]: -half[0], ks[1]: +half[1]}
        steer, camber = [], []
        # one carrier for both wheels (solid axle): one motion; else each wheel's own
        for group in ([ks] if len(hosts) == 1 else [(k,) for k in ks]):
            w = _host_null_motion(ref, int(ref.wheel_host[group[0]]), {k: vz[k] for k in group})[3:]
            for k in group:
                steer.append(w[2])
                u = ref.wheel_axis_local[k]
                camber.append(-np.cross(w, u)[2] - 1.0)        # relative + the body's own roll
        out[axle] = {'roll_steer': float(np.mean(steer)), 'roll_camber': float(np.mean(camber))}
    return out


def bicycle_with_roll(p: dict, coeffs: dict, roll_gradient: float, camber_stiffness, speed: float) -> dict:
    """Bicycle model (compliant steering) plus roll steer and roll camber thrust, for a
    given roll gradient (rad per m/s^2). camber_stiffness: per tire (front, rear), N/rad.
    Returns the corrected understeer gradient and steady gains (per steering-wheel rad)."""
    base = bicycle_response(p, speed, compliant=True)
    Cf, Cr = p['C_f_eff'], p['C_r']
    cgf, cgr = 2 * camber_stiffness[0], 2 * camber_stiffness[1]
    f, r = coeffs['front'], coeffs['rear']
    dK = roll_gradient * (-(cgf / Cf) * f['roll_camber'] + (cgr / Cr) * r['roll_camber']
                          - f['roll_steer'] + r['roll_steer'])
    kus = base['understeer_gradient'] + dK                     # rad road wheel per m/s^2
    L, u, G = p['wheelbase'], float(speed), p['steering_ratio']
    ay_gain = 1.0 / (G * (L / u ** 2 + kus))                   # m/s^2 per steering-wheel rad
    return dict(base, understeer_gradient=kus, understeer_gradient_deg_per_g=math.degrees(kus * GRAVITY),
                lateral_acceleration_gain=ay_gain, yaw_rate_gain=ay_gain / u, roll_gradient=roll_gradient,
                roll_understeer=dK)


def quarter_car_decay(q: dict, c_bump: float, c_rebound: float, z0: float = 0.003, duration: float = 4.0):
    """Free decay of the 2-DOF quarter car with a bilinear damper (wheel-referred slopes
    c_bump in compression, c_rebound in extension), analysed by ``free_decay`` exactly like
    the plant's signal, so asymmetric-damper effects on the estimator cancel out."""
    from scipy.integrate import solve_ivp
    ms, mu, ks, kt = q['sprung_mass'], q['unsprung_mass'], q['wheel_rate'], q['tire_rate']

    def f(t, y):
        zs, zu, vs, vu = y
        rel = vu - vs                                  # > 0: compression (bump)
        fd = (c_bump if rel > 0 else c_rebound) * rel
        fs = ks * (zu - zs) + fd                       # on the body, up
        return [vs, vu, fs / ms, (-fs - kt * zu) / mu]
    t = np.linspace(0.0, duration, int(duration * 1000) + 1)
    sol = solve_ivp(f, (0, duration), [z0, 0.0, 0.0, 0.0], t_eval=t, rtol=1e-9, atol=1e-12, max_step=0.002)
    return free_decay(sol.t, sol.y[0])


def two_mode_decay(t, y, f_guess):
    """Least-squares fit of y = sum_i A_i exp(-zeta_i w_i t) cos(w_i sqrt(1 - zeta_i^2) t + phi_i) + c
    with two modes (start frequencies f_guess, Hz): separates the ride mode of interest from
    a second component (the other axle's mode or a slow drift, e.g. the speed controller's
    pitch trim) that spoils zero crossings and log decrements. The mode nearest
    f_guess[0] is returned first."""
    from scipy.optimize import least_squares
    t = np.asarray(t, float) - float(t[0])
    y = np.asarray(y, float)
    amp = float(np.max(np.abs(y - y[-1])))

    def model(p):
        c = p[0]
        out = np.full_like(t, c)
        for i in range(2):
            A, f, z, ph = p[1 + 4 * i:5 + 4 * i]
            w = 2 * math.pi * f
            out += A * np.exp(-z * w * t) * np.cos(w * math.sqrt(max(1e-9, 1 - z * z)) * t + ph)
        return out
    best = None
    for ph0 in (0.0, math.pi / 2, math.pi, -math.pi / 2):
        p0 = [float(y[-1]), amp, f_guess[0], 0.25, ph0, 0.3 * amp, f_guess[1], 0.25, 0.0]
        lo = [-np.inf, 0.0, 0.5 * f_guess[0], 0.01, -10, 0.0, 0.5 * f_guess[1], 0.01, -10]
        hi = [np.inf, np.inf, 1.5 * f_guess[0], 0.9, 10, np.inf, 1.5 * f_guess[1], 0.9, 10]
        sol = least_squares(lambda p: model(p) - y, p0, bounds=(lo, hi))
        if best is None or sol.cost < best.cost:
            best = sol
    p = best.x
    modes = [{'amplitude': float(p[1 + 4 * i]), 'fn_hz': float(p[2 + 4 * i]), 'zeta': float(p[3 + 4 * i])}
             for i in range(2)]
    # the mode nearest the first guess first (the fit may swap them)
    modes.sort(key=lambda m: abs(m['fn_hz'] - f_guess[0]))
    return {'modes': modes, 'relative_rms_residual': float(np.sqrt(np.mean(best.fun ** 2)) / max(amp, 1e-12))}
