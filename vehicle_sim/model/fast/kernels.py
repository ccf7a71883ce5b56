"""Compiled kernels of ``VehicleModel._derivative`` (numba ``@njit(cache=True)``).

The same source runs as plain Python/numpy when numba is absent or ``VEHICLE_SIM_JIT=0``
(the ``jit`` decorator then returns the function unchanged): slow, but it gives the same
numbers, which is how the equality test keeps the compiled path honest.

Data layout (``derivative.FastDerivative`` builds it): everything the kernel reads or
writes lives in three flat arrays, because numba's call overhead is ~0.2 us per array
argument and the model has ~60 small buffers:

* ``W`` float64 work space: the model's own per-evaluation buffers (``_T``, ``_R``,
  ``last[...]``, the tire result, the contact result, ...) are views into W, so the
  kernel fills exactly the arrays the numpy path fills;
* ``K`` float64 constants (masses, inertias, surrogate monomials, tire, spring, damper,
  stop, bar, brake, steering and powertrain parameters);
* ``I`` int64: offsets of every W / K slot (``o = I[:N_W]``, ``c = I[N_W:N_W + N_K]``)
  followed by the integer constants (``I_*``).

Equation numbers refer to SAE 953763 as in vehicle.py; every line below mirrors one of
vehicle.py / gim.py / road.py / force_elements.py / powertrain.py, in the same order, so
a reader can check them side by side. SI units throughout.
"""

from __future__ import annotations

import math
import os

import numpy as np

GRAVITY = 9.80665            # m/s^2, as vehicle.GRAVITY
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)

try:                                                    # pragma: no cover - depends on the venv
    if os.environ.get("VEHICLE_SIM_JIT", "1") == "0":
        raise ImportError("disabled by VEHICLE_SIM_JIT=0")
    import numba as _numba
except ImportError:
    _numba = None

JIT_ENABLED = _numba is not None
NUMBA_VERSION = _numba.__version__ if _numba is not None else None


def jit(fn):
    """numba.njit(cache=True) when available, else the plain function (same source)."""
    if _numba is None:
        return fn
    # error_model numpy: x/0 gives inf/nan like numpy under errstate(all='ignore');
    # no fastmath: it bought ~5 % here and would re-associate sums / drop NaN semantics
    return _numba.njit(cache=True, error_model="numpy", nogil=True)(fn)


# ---------------------------------------------------------------- slots of W (work space)
(W_A, W_X, W_XD, W_VAL, W_D1, W_D2, W_T, W_R, W_RHO, W_J, W_F, W_N, W_Q, W_G, W_GAMMA,
 W_MG, W_FG, W_PG, W_QX, W_QDX,
 W_LFZ, W_LFX, W_LFY, W_LMZ, W_LKAP, W_LALPHA, W_LDRIVE, W_LBRAKE, W_LSTEER, W_LTRAVEL,
 W_LACC, W_WCW, W_SPRF, W_DAMPF, W_DRIVE, W_BCAP, W_DT, W_DR, W_LS,
 W_TFZ, W_TFX, W_TFY, W_TMZ, W_TMY, W_TRE, W_TRL, W_TCL, W_TKAP, W_TALPHA, W_TMU, W_TSD,
 W_CP, W_CN, W_CDEFL, W_CFWD, W_CLAT, W_CINCL, W_UW, W_PT, W_BAR,
 W_HEAD, W_U, W_RHOC, W_XDXD, W_ACCP, W_ACCR, W_OMB, W_VELB, W_TAU,
 W_SSUR, W_SKIN, W_SF, W_XC) = range(73)
N_W = 73

# ---------------------------------------------------------------- slots of K (constants)
(K_CG, K_M, K_MCH, K_JCH, K_JCL, K_SPINI, K_PAXIS, K_RACKC, K_RACKG, K_SPRU, K_DAMPU,
 K_TRI, K_DDL, K_TRL, K_BAUM, K_BST, K_DZD,
 K_MONO, K_SMID, K_SSCALE, K_SCLO, K_SCHI,
 K_TIRE, K_H,
 K_SPRATE, K_FREEL, K_STOPS, K_BTX, K_BTY, K_RTX, K_RTY, K_BSLOPE, K_RSLOPE,
 K_ARB, K_BRMAX, K_STEER, K_PTW, K_PTSPLIT, K_GEARS, K_PT, K_PTMAPX, K_PTMAPY) = range(42)
N_K = 42

# tire parameter rows inside K_TIRE (each 4 wide)
(TP_R0, TP_HALF_R0, TP_TWO_R0, TP_KZ, TP_CZ, TP_DMU, TP_MU0, TP_KX, TP_KY, TP_CX, TP_CY,
 TP_INV_KS, TP_INV_KA, TP_TC_SX, TP_TC_SY, TP_INV_TB, TP_NEG_CRR, TP_KG) = range(18)
N_TP = 18

# ---------------------------------------------------------------- integer constants (after the offsets)
I_NQ, I_SPIN0, I_PINION, I_DUMMY, I_STEERED, I_NPOW, I_NMAP, I_ROAD_FLAT = range(8)
I_VAR = 8              # var (4, 2) row-major: corner variable -> index in q (dummy if unused)
I_BTN = 16             # damper bump table lengths per corner (4)
I_RTN = 20             # damper rebound table lengths per corner (4)
I_COLS = 24            # (10, 3) nonzero Jacobian columns of each body, -1 padded
N_I = 54


# ------------------------------------------------------------------------- small helpers
@jit
def _cross(a0, a1, a2, b0, b1, b2, out, k):
    out[k, 0] = a1 * b2 - a2 * b1
    out[k, 1] = a2 * b0 - a0 * b2
    out[k, 2] = a0 * b1 - a1 * b0


@jit
def _zero(a):
    """a[...] = 0 for a C-contiguous array (also 2-D)."""
    f = a.reshape(a.size)
    for i in range(a.size):
        f[i] = 0.0


@jit
def same_state(x, W, I):
    """True if x equals the state of the last full evaluation (kept in W_XC)."""
    o = I[:N_W]
    xc = W[o[W_XC]:o[W_XC] + x.size + 1]
    if xc[x.size] != 1.0:
        return False
    for i in range(x.size):
        if x[i] != xc[i]:
            return False
    return True


@jit
def _cholesky(M, Lc, n):
    """Lower Cholesky factor of the SPD n x n M into Lc; False if not positive definite."""
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= Lc[j, k] * Lc[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        Lc[j, j] = d
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = s / d
    return True


@jit
def _chol_solve(Lc, B, n, m):
    """Solve (Lc Lc^T) X = B in place for the m columns of B (n x m)."""
    for c in range(m):
        for i in range(n):
            s = B[i, c]
            for k in range(i):
                s -= Lc[i, k] * B[k, c]
            B[i, c] = s / Lc[i, i]
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, n):
                s -= Lc[k, i] * B[k, c]
            B[i, c] = s / Lc[i, i]


@jit
def _lu_solve(M, b, n):
    """Solve M y = b (n x n, Gaussian elimination with partial pivoting), M and b overwritten."""
    for j in range(n):
        p = j
        big = abs(M[j, j])
        for i in range(j + 1, n):
            if abs(M[i, j]) > big:
                big = abs(M[i, j])
                p = i
        if p != j:
            for k in range(n):
                t = M[j, k]
                M[j, k] = M[p, k]
                M[p, k] = t
            t = b[j]
            b[j] = b[p]
            b[p] = t
        piv = M[j, j]
        for i in range(j + 1, n):
            f = M[i, j] / piv
            if f != 0.0:
                for k in range(j + 1, n):
                    M[i, k] -= f * M[j, k]
                b[i] -= f * b[j]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= M[i, k] * b[k]
        b[i] = s / M[i, i]


@jit
def _interp(v, xs, ys, n):
    """numpy.interp(v, xs[:n], ys[:n]) for a scalar (numpy's formula, edge values hold)."""
    if v >= xs[n - 1]:
        return ys[n - 1]
    if not v >= xs[0]:
        return ys[0] if v < xs[0] else v      # NaN in, NaN out
    lo = 0
    hi = n - 1
    while hi - lo > 1:                      # xs[lo] <= v < xs[hi]
        mid = (lo + hi) // 2
        if xs[mid] <= v:
            lo = mid
        else:
            hi = mid
    if xs[lo] == v:
        return ys[lo]
    slope = (ys[lo + 1] - ys[lo]) / (xs[lo + 1] - xs[lo])
    return slope * (v - xs[lo]) + ys[lo]


@jit
def _table(xs, ys, n, v, slope):
    """force_elements.PiecewiseLinear.__call__ on a padded table row (first n points)."""
    if v > xs[n - 1]:
        return ys[n - 1] + slope * (v - xs[n - 1])
    return _interp(v, xs, ys, n)


# ------------------------------------------------------------------------- suspension surrogate
@jit
def surrogate_evaluate(x, mono_t, mid, scale, clip_lo, clip_hi, npow, val, d1, d2, oor, S):
    """suspension.surrogate.CornerSurrogates.evaluate for the four corners.

    x (4, 2) corner variables; mono_t (4, npow, npow * 21): the surrogate's monomial
    coefficients ``_mono`` (4, 21 * npow, npow) re-ordered [corner, x1 power, x0 power *
    21 + channel] so both contractions run over contiguous rows (vectorisable without
    re-associating any sum); fills val (4, 21), d1 (4, 21, 2), d2 (4, 21, 2, 2), oor (4,)."""
    nr = 21 * npow
    sp = 0                          # scratch S: 6 npow + 63 npow + 126 floats
    S[sp:sp + 2 * 3 * npow] = 0.0
    pw = S[sp:sp + 2 * 3 * npow].reshape((2, 3, npow))
    sp += 2 * 3 * npow
    a0 = S[sp:sp + nr]
    sp += nr
    a1 = S[sp:sp + nr]
    sp += nr
    a2 = S[sp:sp + nr]
    sp += nr
    r00 = S[sp:sp + 21]
    sp += 21
    r01 = S[sp:sp + 21]
    sp += 21
    r02 = S[sp:sp + 21]
    sp += 21
    r10 = S[sp:sp + 21]
    sp += 21
    r11 = S[sp:sp + 21]
    sp += 21
    r20 = S[sp:sp + 21]
    sp += 21
    for c in range(4):
        for v in range(2):
            xv = x[c, v]
            xc = min(max(xv, clip_lo[c, v]), clip_hi[c, v])
            if v == 0:
                oor[c] = xc != xv
            elif xc != xv:
                oor[c] = True
            t = (xc - mid[c, v]) * scale[c, v]
            p = 1.0
            for m in range(npow):
                pw[v, 0, m] = p
                p *= t
            for m in range(1, npow):
                pw[v, 1, m] = pw[v, 0, m - 1] * m
            for m in range(2, npow):
                pw[v, 2, m] = pw[v, 0, m - 2] * (m * (m - 1.0))
        # sum over the x1 powers (derivative orders 0, 1, 2), rows r = x0 power * 21 + channel;
        # the skipped terms are exact zeros (t^0 has no derivative; unused x1: t = 0)
        mc = mono_t[c]
        m0 = mc[0]
        for r in range(nr):
            a0[r] = m0[r] * pw[1, 0, 0]
            a1[r] = 0.0
            a2[r] = 0.0
        if scale[c, 1] != 0.0:
            for j in range(1, npow):
                p0 = pw[1, 0, j]
                p1 = pw[1, 1, j]
                mj = mc[j]
                if j == 1:
                    for r in range(nr):
                        cf = mj[r]
                        a0[r] += cf * p0
                        a1[r] += cf * p1
                else:
                    p2 = pw[1, 2, j]
                    for r in range(nr):
                        cf = mj[r]
                        a0[r] += cf * p0
                        a1[r] += cf * p1
                        a2[r] += cf * p2
        # sum over the x0 powers
        for k in range(21):
            r00[k] = 0.0
            r01[k] = 0.0
            r02[k] = 0.0
            r10[k] = 0.0
            r11[k] = 0.0
            r20[k] = 0.0
        for i in range(npow):
            q0 = pw[0, 0, i]
            q1 = pw[0, 1, i]
            q2 = pw[0, 2, i]
            for k in range(21):
                r = i * 21 + k
                r00[k] += a0[r] * q0
                r01[k] += a0[r] * q1
                r02[k] += a0[r] * q2
                r10[k] += a1[r] * q0
                r11[k] += a1[r] * q1
                r20[k] += a2[r] * q0
        # chain rule d/dt -> d/dx
        s0x = scale[c, 0]
        s1x = scale[c, 1]
        for k in range(21):
            val[c, k] = r00[k]
            d1[c, k, 0] = r01[k] * s0x
            d1[c, k, 1] = r10[k] * s1x
            d2[c, k, 0, 0] = r02[k] * (s0x * s0x)
            d2[c, k, 0, 1] = r11[k] * (s1x * s0x)
            d2[c, k, 1, 0] = r11[k] * (s1x * s0x)
            d2[c, k, 1, 1] = r20[k] * (s1x * s1x)


# ------------------------------------------------------------------------- road (flat)
@jit
def flat_contact(c, a, radius, cp, normal, defl, fwd, lat, incl):
    """road.Road.contact closed form for z = 0 (FlatRoad, or every wheel out of reach)."""
    for k in range(4):
        ax = a[k, 0]
        ay = a[k, 1]
        az = a[k, 2]
        cg = math.sqrt(max(1.0 - az * az, 1e-12))
        dist = c[k, 2] / cg
        defl[k] = radius[k] - dist
        kk = dist * az / cg
        cp[k, 0] = c[k, 0] + kk * ax
        cp[k, 1] = c[k, 1] + kk * ay
        cp[k, 2] = 0.0
        normal[k, 0] = 0.0
        normal[k, 1] = 0.0
        normal[k, 2] = 1.0
        fwd[k, 0] = ay / cg
        fwd[k, 1] = -ax / cg
        fwd[k, 2] = 0.0
        lat[k, 0] = ax / cg
        lat[k, 1] = ay / cg
        lat[k, 2] = 0.0
        incl[k] = math.asin(-az)


# ------------------------------------------------------------------------- Gim tire
@jit
def gim_tire(tp, h, d_, drate, vx_, vy_, omega, camber, states,
             fz_o, fx_o, fy_o, mz_o, my_o, re_o, rl_o, cl_o, kap_o, alpha_o, mu_o, sd_o):
    """tire.gim.GimTire.evaluate, corner by corner (tp: the TP_* rows of K_TIRE)."""
    inv3h = 1.0 / (3.0 * (h if h else 0.002))
    for k in range(4):
        d = d_[k]
        vx = vx_[k]
        vy = vy_[k]
        om = omega[k]
        u = states[k, 0]
        w = states[k, 1]
        dpos = min(max(d, 0.0), tp[TP_HALF_R0, k])
        fz = tp[TP_KZ, k] * d + tp[TP_CZ, k] * drate[k]
        fz = max(fz, 0.0)
        fz = fz * (1.0 if d > 0.0 else 0.0)
        fz_o[k] = fz
        rl = tp[TP_R0, k] - dpos
        rl_o[k] = rl
        re = tp[TP_R0, k] - dpos * (1.0 / 3.0)
        re_o[k] = re
        cl = math.sqrt(dpos * (tp[TP_TWO_R0, k] - dpos)) * 2.0
        cl_o[k] = cl
        vr = re * om
        vsx = vr - vx
        vabs = abs(vx)
        den = max(max(vabs, abs(vr)), 1.0)
        mu = min(math.hypot(vsx, vy) / den, 1.0)
        mu = mu * tp[TP_DMU, k]
        mu = tp[TP_MU0, k] - mu
        mu_o[k] = mu
        mufz = mu * fz
        fdx = tp[TP_KX, k] * u
        fdy = tp[TP_KY, k] * w
        q = math.hypot(fdx, fdy) / max(mufz, 1e-300)
        ln = np.cbrt(max(1.0 - q, 0.0))
        ln2 = ln * ln
        scl = 3.0 / ((1.0 + ln + ln2) * max(q, 1.0))
        kasa = scl * fdy
        ss = scl * fdx * tp[TP_INV_KS, k]
        direction = math.copysign(1.0, vx)
        sd = min(ss * direction, 0.999)
        g = 1.0 / (1.0 - max(sd, 0.0))
        kap = max(sd, -1.0) * g * direction
        tan_a = kasa * tp[TP_INV_KA, k] * g
        lf = vabs / max(ln2, 1e-3)
        bx = 1.0 / (1.0 + tp[TP_TC_SX, k] * lf)
        by = 1.0 / (1.0 + tp[TP_TC_SY, k] * lf)
        du = (vsx - vabs * kap) * bx
        dw = (-vy - vabs * tan_a) * by
        # full sliding: limit the rate of q = |F_d|/(mu F_z) to (1 - q)/(3h), the excess
        # removed along m = (b_x F_dx, b_y F_dy)
        n0 = tp[TP_KX, k] * fdx
        n1 = tp[TP_KY, k] * fdy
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
            du = -u * tp[TP_INV_TB, k]
            dw = -w * tp[TP_INV_TB, k]
        sd_o[k, 0] = du
        sd_o[k, 1] = dw
        fx = fdx + tp[TP_CX, k] * du
        fy = fdy + tp[TP_CY, k] * dw
        fy += tp[TP_KG, k] * camber[k] * ln2 * (3.0 - 2.0 * ln)
        lim = min(mufz / max(math.hypot(fx, fy), 1e-300), 1.0)
        fx_o[k] = fx * lim
        fy_o[k] = fy * lim
        mz_o[k] = cl * (-1.0 / 6.0) * ln2 * ln * kasa
        my_o[k] = tp[TP_NEG_CRR, k] * fz * rl * min(max(om * rl * (1.0 / 0.1), -1.0), 1.0)
        kap_o[k] = kap
        alpha_o[k] = math.atan(tan_a)


# ------------------------------------------------------------------------- powertrain
@jit
def drive_torques(throttle, spin, weights, split, gear_ratio, pt, mapx, mapy, nmap, out, pt_out):
    """powertrain.Powertrain.drive_torques; pt = [final, idle, stall, stall TR, drag, eta].
    pt_out = [engine_speed, torque_ratio, 1 if they were updated]."""
    th = throttle
    th = 0.0 if not math.isfinite(th) else min(1.0, max(0.0, th))
    wsum = weights[0] * spin[0] + weights[1] * spin[1] + weights[2] * spin[2] + weights[3] * spin[3]
    n_t = wsum * gear_ratio * pt[0] * RPM_PER_RAD_S
    n_t = n_t if n_t > 0.0 else 0.0
    pt_out[2] = 0.0
    if not math.isfinite(n_t):
        for k in range(4):
            out[k] = 0.0
        return
    idle = pt[1]
    n_free = idle + (pt[2] - idle) * th
    if n_t < n_free:                        # converter slipping
        n_e = n_free
        tr = pt[3] + (1.0 - pt[3]) * (n_t / n_e)
    else:
        n_e = n_t
        tr = 1.0
    cpl = (n_t - idle) / (0.2 * idle)
    cpl = cpl if cpl > 0.0 else 0.0
    cpl = cpl if cpl < 1.0 else 1.0
    t_e = th * _interp(n_e, mapx, mapy, nmap) - (1.0 - th) * pt[4] * cpl
    ratio = gear_ratio * pt[0] * tr
    eta = pt[5] if t_e >= 0.0 else 1.0 / pt[5]
    total = t_e * ratio * eta
    for k in range(4):
        out[k] = split[k] * total
    pt_out[0] = n_e
    pt_out[1] = tr
    pt_out[2] = 1.0


# ------------------------------------------------------------------------- model derivative
@jit
def kinematics(x, W, K, I, oor):
    """First half of VehicleModel._derivative: surrogate poses, body Jacobians T, R
    (eq. 3-5), velocities, quadratic-velocity terms D, body inertias, gravity, and the
    wheel centres / spin axes in world axes for the road contact."""
    o = I[:N_W]
    c = I[N_W:N_W + N_K]
    ic = N_W + N_K
    nq = I[ic + I_NQ]
    nq1 = nq + 1
    spin0 = I[ic + I_SPIN0]
    pin = I[ic + I_PINION]
    dummy = I[ic + I_DUMMY]
    npow = I[ic + I_NPOW]
    var = I[ic + I_VAR:ic + I_VAR + 8].reshape((4, 2))

    A = W[o[W_A]:o[W_A] + 9].reshape((3, 3))
    X = W[o[W_X]:o[W_X] + 8].reshape((4, 2))
    Xd = W[o[W_XD]:o[W_XD] + 8].reshape((4, 2))
    val = W[o[W_VAL]:o[W_VAL] + 84].reshape((4, 21))
    d1 = W[o[W_D1]:o[W_D1] + 168].reshape((4, 21, 2))
    d2 = W[o[W_D2]:o[W_D2] + 336].reshape((4, 21, 2, 2))
    T = W[o[W_T]:o[W_T] + 30 * nq1].reshape((10, 3, nq1))
    R = W[o[W_R]:o[W_R] + 30 * nq1].reshape((10, 3, nq1))
    rho = W[o[W_RHO]:o[W_RHO] + 30].reshape((10, 3))
    J = W[o[W_J]:o[W_J] + 90].reshape((10, 3, 3))
    F = W[o[W_F]:o[W_F] + 30].reshape((10, 3))
    Nt = W[o[W_N]:o[W_N] + 30].reshape((10, 3))
    Q = W[o[W_Q]:o[W_Q] + nq1]
    qx = W[o[W_QX]:o[W_QX] + nq1]
    qdx = W[o[W_QDX]:o[W_QDX] + nq1]
    D_t = W[o[W_DT]:o[W_DT] + 30].reshape((10, 3))
    D_r = W[o[W_DR]:o[W_DR] + 30].reshape((10, 3))
    wcw = W[o[W_WCW]:o[W_WCW] + 12].reshape((4, 3))
    uw = W[o[W_UW]:o[W_UW] + 12].reshape((4, 3))
    head = W[o[W_HEAD]:o[W_HEAD] + 12].reshape((4, 3))
    u = W[o[W_U]:o[W_U] + 12].reshape((4, 3))
    rho_c = W[o[W_RHOC]:o[W_RHOC] + 12].reshape((4, 3))
    XdXd = W[o[W_XDXD]:o[W_XDXD] + 16].reshape((4, 2, 2))
    acc_pos = W[o[W_ACCP]:o[W_ACCP] + 12].reshape((4, 3))
    acc_rot = W[o[W_ACCR]:o[W_ACCR] + 12].reshape((4, 3))
    omb = W[o[W_OMB]:o[W_OMB] + 30].reshape((10, 3))
    velb = W[o[W_VELB]:o[W_VELB] + 30].reshape((10, 3))

    cg = K[c[K_CG]:c[K_CG] + 3]
    m = K[c[K_M]:c[K_M] + 10]
    Jcl = K[c[K_JCL]:c[K_JCL] + 36].reshape((4, 3, 3))
    spin_i = K[c[K_SPINI]:c[K_SPINI] + 4]
    paxis = K[c[K_PAXIS]:c[K_PAXIS] + 3]
    rack_c = K[c[K_RACKC]:c[K_RACKC] + 3]
    rack_gain = K[c[K_RACKG]]

    S = W[o[W_SKIN]:]                # scratch (no allocation per call)
    sp = 0
    # chassis orientation from the normalised quaternion (spatial.quat_to_matrix)
    pn = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    qw = x[3] / pn
    qa = x[4] / pn
    qb = x[5] / pn
    qc = x[6] / pn
    A[0, 0] = 1.0 - 2.0 * (qb * qb + qc * qc)
    A[0, 1] = 2.0 * (qa * qb - qw * qc)
    A[0, 2] = 2.0 * (qa * qc + qw * qb)
    A[1, 0] = 2.0 * (qa * qb + qw * qc)
    A[1, 1] = 1.0 - 2.0 * (qa * qa + qc * qc)
    A[1, 2] = 2.0 * (qb * qc - qw * qa)
    A[2, 0] = 2.0 * (qa * qc - qw * qb)
    A[2, 1] = 2.0 * (qb * qc + qw * qa)
    A[2, 2] = 1.0 - 2.0 * (qa * qa + qb * qb)
    iq = 7
    iv = 7 + nq
    iw = 10 + nq
    iqd = 13 + nq
    w0 = x[iw]
    w1 = x[iw + 1]
    w2 = x[iw + 2]

    # suspension super-elements (eq. 3-5)
    for i in range(nq):
        qx[i] = x[iq + i]
        qdx[i] = x[iqd + i]
    for k in range(4):
        for j in range(2):
            X[k, j] = qx[var[k, j]]
            Xd[k, j] = qdx[var[k, j]]
    surrogate_evaluate(X, K[c[K_MONO]:c[K_MONO] + 4 * 21 * npow * npow].reshape((4, npow, 21 * npow)),
                       K[c[K_SMID]:c[K_SMID] + 8].reshape((4, 2)),
                       K[c[K_SSCALE]:c[K_SSCALE] + 8].reshape((4, 2)),
                       K[c[K_SCLO]:c[K_SCLO] + 8].reshape((4, 2)),
                       K[c[K_SCHI]:c[K_SCHI] + 8].reshape((4, 2)), npow, val, d1, d2, oor,
                       W[o[W_SSUR]:o[W_SSUR] + 69 * npow + 126])
    H = S[sp:sp + 4 * 2 * 3].reshape((4, 2, 3))
    sp += 4 * 2 * 3
    Mt = S[sp:sp + 3 * 3].reshape((3, 3))
    sp += 3 * 3
    for k in range(4):
        for i in range(3):
            rho_c[k, i] = val[k, i] - cg[i]
            u[k, i] = val[k, 3 + 3 * i + 1]
            head[k, i] = val[k, 3 + 3 * i]
        for a in range(2):
            for b in range(2):
                XdXd[k, a, b] = Xd[k, a] * Xd[k, b]
        for i in range(3):
            s = 0.0
            for a in range(2):
                for b in range(2):
                    s += d2[k, i, a, b] * XdXd[k, a, b]
            acc_pos[k, i] = s
        # H_j = vee(dC/dx_j C^T): the carrier's angular-velocity Jacobian columns
        for j in range(2):
            for a in range(3):
                for cc in range(3):
                    s = 0.0
                    for b in range(3):
                        s += d1[k, 3 + 3 * a + b, j] * val[k, 3 + 3 * cc + b]
                    Mt[a, cc] = s
            H[k, j, 0] = 0.5 * (Mt[2, 1] - Mt[1, 2])
            H[k, j, 1] = 0.5 * (Mt[0, 2] - Mt[2, 0])
            H[k, j, 2] = 0.5 * (Mt[1, 0] - Mt[0, 1])
        # (d/dt R) q' = vee(C'' C^T)
        for a in range(3):
            for cc in range(3):
                s = 0.0
                for b in range(3):
                    cdd = 0.0
                    for i in range(2):
                        for j in range(2):
                            cdd += d2[k, 3 + 3 * a + b, i, j] * XdXd[k, i, j]
                    s += cdd * val[k, 3 + 3 * cc + b]
                Mt[a, cc] = s
        acc_rot[k, 0] = 0.5 * (Mt[2, 1] - Mt[1, 2])
        acc_rot[k, 1] = 0.5 * (Mt[0, 2] - Mt[2, 0])
        acc_rot[k, 2] = 0.5 * (Mt[1, 0] - Mt[0, 1])

    # body Jacobians T, R w.r.t. q (dummy column last, kept zero)
    T[:, :, :] = 0.0
    R[:, :, :] = 0.0
    for k in range(4):
        for j in range(2):
            col = var[k, j]
            for i in range(3):
                T[k, i, col] = d1[k, i, j]
                T[k + 4, i, col] = d1[k, i, j]
                R[k, i, col] = H[k, j, i]
                R[k + 4, i, col] = H[k, j, i]
    for k in range(4):
        for i in range(3):
            R[k + 4, i, spin0 + k] = u[k, i]
    T[8, 1, pin] = rack_gain
    for i in range(3):
        R[9, i, pin] = paxis[i]
        for b in range(10):
            T[b, i, dummy] = 0.0
            R[b, i, dummy] = 0.0

    for k in range(4):
        for i in range(3):
            rho[k, i] = rho_c[k, i]
            rho[k + 4, i] = rho_c[k, i]
    rack_s = rack_gain * x[iq + pin]
    for i in range(3):
        rho[8, i] = rack_c[i]
        rho[9, i] = rack_c[i]
    rho[8, 1] += rack_s

    # velocities and quadratic-velocity terms D (eq. 5)
    Tqd = S[sp:sp + 3]
    sp += 3
    Rqd = S[sp:sp + 10 * 3].reshape((10, 3))
    sp += 10 * 3
    wxr = S[sp:sp + 1 * 3].reshape((1, 3))
    sp += 1 * 3
    tmp = S[sp:sp + 1 * 3].reshape((1, 3))
    sp += 1 * 3
    for b in range(10):
        for i in range(3):
            st = 0.0
            sr = 0.0
            for n in range(nq):
                st += T[b, i, n] * qdx[n]
                sr += R[b, i, n] * qdx[n]
            Tqd[i] = st
            Rqd[b, i] = sr
        _cross(w0, w1, w2, rho[b, 0], rho[b, 1], rho[b, 2], wxr, 0)
        for i in range(3):
            velb[b, i] = x[iv + i] + wxr[0, i] + Tqd[i]
            omb[b, i] = x[iw + i] + Rqd[b, i]
        _cross(w0, w1, w2, Tqd[0], Tqd[1], Tqd[2], tmp, 0)
        _cross(w0, w1, w2, wxr[0, 0], wxr[0, 1], wxr[0, 2], D_t, b)
        for i in range(3):
            D_t[b, i] = 2.0 * tmp[0, i] + D_t[b, i]
        _cross(w0, w1, w2, Rqd[b, 0], Rqd[b, 1], Rqd[b, 2], D_r, b)
    for k in range(4):
        for i in range(3):
            D_t[k, i] += acc_pos[k, i]
            D_t[k + 4, i] += acc_pos[k, i]
            D_r[k, i] += acc_rot[k, i]
        sr = x[iqd + spin0 + k]
        _cross(Rqd[k, 0], Rqd[k, 1], Rqd[k, 2], u[k, 0], u[k, 1], u[k, 2], tmp, 0)
        for i in range(3):
            D_r[k + 4, i] += acc_rot[k, i] + tmp[0, i] * sr

    # body inertias in chassis axes
    for k in range(4):
        for a in range(3):
            for b in range(3):
                s = 0.0
                for i in range(3):
                    ci = 0.0
                    for j in range(3):
                        ci += val[k, 3 + 3 * a + j] * Jcl[k, j, i]
                    s += ci * val[k, 3 + 3 * b + i]
                J[k, a, b] = s
                J[k + 4, a, b] = spin_i[k] * (u[k, a] * u[k, b])

    # gravity (chassis axes), cleared torques and generalised forces
    for b in range(10):
        for i in range(3):
            F[b, i] = m[b] * (-GRAVITY * A[2, i])
            Nt[b, i] = 0.0
    for n in range(nq1):
        Q[n] = 0.0

    # wheel centres and spin axes in world axes for the road contact
    for k in range(4):
        for i in range(3):
            s = 0.0
            su = 0.0
            for j in range(3):
                s += rho_c[k, j] * A[i, j]
                su += u[k, j] * A[i, j]
            wcw[k, i] = x[i] + s
            uw[k, i] = su


@jit
def forces_and_solve(x, out, W, K, I, inputs, gear, reuse):
    """Second half of VehicleModel._derivative (after the road contact is in W): tires,
    springs, dampers, stops, bars, driveline, brakes, column, tie-rod constraints
    (eq. 6-8), assembly (eq. 6 -> 7), reduction (eq. 8-9), state derivative, captures.

    reuse: x is the state of the previous call (only the inputs or the gear changed, as
    in an integrator's refresh): the state-only work (tires, springs, assembly, M_p
    factorisation, the 6x6 matrix) is taken from that call's scratch, and only the
    driveline, brakes, column and the right-hand sides are recomputed."""
    o = I[:N_W]
    c = I[N_W:N_W + N_K]
    ic = N_W + N_K
    nq = I[ic + I_NQ]
    nq1 = nq + 1
    spin0 = I[ic + I_SPIN0]
    pin = I[ic + I_PINION]
    dummy = I[ic + I_DUMMY]
    steered = I[ic + I_STEERED]
    var = I[ic + I_VAR:ic + I_VAR + 8].reshape((4, 2))
    iq = 7
    iv = 7 + nq
    iw = 10 + nq
    iqd = 13 + nq
    itire = 13 + 2 * nq
    sw_angle = inputs[0]
    throttle = inputs[1]
    brake = inputs[2]

    A = W[o[W_A]:o[W_A] + 9].reshape((3, 3))
    Xd = W[o[W_XD]:o[W_XD] + 8].reshape((4, 2))
    val = W[o[W_VAL]:o[W_VAL] + 84].reshape((4, 21))
    d1 = W[o[W_D1]:o[W_D1] + 168].reshape((4, 21, 2))
    d2 = W[o[W_D2]:o[W_D2] + 336].reshape((4, 21, 2, 2))
    T = W[o[W_T]:o[W_T] + 30 * nq1].reshape((10, 3, nq1))
    R = W[o[W_R]:o[W_R] + 30 * nq1].reshape((10, 3, nq1))
    rho = W[o[W_RHO]:o[W_RHO] + 30].reshape((10, 3))
    J = W[o[W_J]:o[W_J] + 90].reshape((10, 3, 3))
    F = W[o[W_F]:o[W_F] + 30].reshape((10, 3))
    Nt = W[o[W_N]:o[W_N] + 30].reshape((10, 3))
    Q = W[o[W_Q]:o[W_Q] + nq1]
    G = W[o[W_G]:o[W_G] + 2 * nq1].reshape((2, nq1))
    gamma = W[o[W_GAMMA]:o[W_GAMMA] + 2]
    Mg = W[o[W_MG]:o[W_MG] + 36].reshape((6, 6))
    Fg = W[o[W_FG]:o[W_FG] + 6]
    Pg = W[o[W_PG]:o[W_PG] + 6 * nq].reshape((nq, 6))
    D_t = W[o[W_DT]:o[W_DT] + 30].reshape((10, 3))
    D_r = W[o[W_DR]:o[W_DR] + 30].reshape((10, 3))
    wcw = W[o[W_WCW]:o[W_WCW] + 12].reshape((4, 3))
    uw = W[o[W_UW]:o[W_UW] + 12].reshape((4, 3))
    head = W[o[W_HEAD]:o[W_HEAD] + 12].reshape((4, 3))
    u = W[o[W_U]:o[W_U] + 12].reshape((4, 3))
    XdXd = W[o[W_XDXD]:o[W_XDXD] + 16].reshape((4, 2, 2))
    omb = W[o[W_OMB]:o[W_OMB] + 30].reshape((10, 3))
    velb = W[o[W_VELB]:o[W_VELB] + 30].reshape((10, 3))
    cp = W[o[W_CP]:o[W_CP] + 12].reshape((4, 3))
    cn = W[o[W_CN]:o[W_CN] + 12].reshape((4, 3))
    cdefl = W[o[W_CDEFL]:o[W_CDEFL] + 4]
    cfwd = W[o[W_CFWD]:o[W_CFWD] + 12].reshape((4, 3))
    clat = W[o[W_CLAT]:o[W_CLAT] + 12].reshape((4, 3))
    cincl = W[o[W_CINCL]:o[W_CINCL] + 4]
    tfz = W[o[W_TFZ]:o[W_TFZ] + 4]
    tfx = W[o[W_TFX]:o[W_TFX] + 4]
    tfy = W[o[W_TFY]:o[W_TFY] + 4]
    tmz = W[o[W_TMZ]:o[W_TMZ] + 4]
    tmy = W[o[W_TMY]:o[W_TMY] + 4]
    tkap = W[o[W_TKAP]:o[W_TKAP] + 4]
    talpha = W[o[W_TALPHA]:o[W_TALPHA] + 4]
    tsd = W[o[W_TSD]:o[W_TSD] + 8].reshape((4, 2))
    l_s = W[o[W_LS]:o[W_LS] + 4]
    sprf = W[o[W_SPRF]:o[W_SPRF] + 4]
    dampf = W[o[W_DAMPF]:o[W_DAMPF] + 4]
    drive = W[o[W_DRIVE]:o[W_DRIVE] + 4]
    bcap = W[o[W_BCAP]:o[W_BCAP] + 4]
    bar = W[o[W_BAR]:o[W_BAR] + 4]
    tau = W[o[W_TAU]:o[W_TAU] + nq]

    m = K[c[K_M]:c[K_M] + 10]
    m_ch = K[c[K_MCH]]
    Jch = K[c[K_JCH]:c[K_JCH] + 9].reshape((3, 3))
    spin_i = K[c[K_SPINI]:c[K_SPINI] + 4]
    rack_gain = K[c[K_RACKG]]
    spr_u = K[c[K_SPRU]:c[K_SPRU] + 12].reshape((4, 3))
    dmp_u = K[c[K_DAMPU]:c[K_DAMPU] + 12].reshape((4, 3))
    tri = K[c[K_TRI]:c[K_TRI] + 6].reshape((2, 3))
    ddl = K[c[K_DDL]:c[K_DDL] + 4]
    trl = K[c[K_TRL]:c[K_TRL] + 2]
    baum_a = K[c[K_BAUM]]
    baum_b = K[c[K_BAUM] + 1]
    bst = K[c[K_BST]]
    dzd = K[c[K_DZD]:c[K_DZD] + 4]
    h = K[c[K_H]]
    sp_rate = K[c[K_SPRATE]:c[K_SPRATE] + 4]
    free_l = K[c[K_FREEL]:c[K_FREEL] + 4]
    stops = K[c[K_STOPS]:c[K_STOPS] + 24].reshape((6, 4))
    btx = K[c[K_BTX]:c[K_BTY]].reshape((4, -1))
    bty = K[c[K_BTY]:c[K_RTX]].reshape((4, -1))
    rtx = K[c[K_RTX]:c[K_RTY]].reshape((4, -1))
    rty = K[c[K_RTY]:c[K_BSLOPE]].reshape((4, -1))
    bslope = K[c[K_BSLOPE]:c[K_BSLOPE] + 4]
    rslope = K[c[K_RSLOPE]:c[K_RSLOPE] + 4]
    arb = K[c[K_ARB]:c[K_ARB] + 2]
    brmax = K[c[K_BRMAX]:c[K_BRMAX] + 4]
    steer_p = K[c[K_STEER]:c[K_STEER] + 3]
    nmap = I[ic + I_NMAP]

    w0 = x[iw]
    w1 = x[iw + 1]
    w2 = x[iw + 2]
    S = W[o[W_SF]:]                  # scratch (no allocation per call)
    sp = 0
    tmp = S[sp:sp + 2 * 3].reshape((2, 3))
    sp += 2 * 3
    # persistent between calls (reuse): state part of Q, tire spin torques, solve pieces
    Qs = S[sp:sp + nq1]
    sp += nq1
    tsts = S[sp:sp + 4]
    sp += 4
    scal = S[sp:sp + 8]             # [Cholesky ok, W^-1 (4)]
    sp += 8
    Ms0 = S[sp:sp + 36].reshape((6, 6))
    sp += 36
    zt = S[sp:sp + nq].reshape((nq, 1))
    sp += nq
    spin_rate = S[sp:sp + 4]
    sp += 4
    e = S[sp:sp + 3]
    sp += 3
    e_dot = S[sp:sp + 3]
    sp += 3
    NPg = S[sp:sp + nq * 6].reshape((nq, 6))
    sp += nq * 6
    Ntau = S[sp:sp + nq]
    sp += nq
    cterm = S[sp:sp + nq]
    sp += nq
    Ms = S[sp:sp + 6 * 6].reshape((6, 6))
    sp += 6 * 6
    rhs = S[sp:sp + 6]
    sp += 6
    rr = S[sp:sp + nq * 1].reshape((nq, 1))
    sp += nq * 1

    v_wc = S[sp:sp + 4 * 3].reshape((4, 3))
    sp += 4 * 3
    arm = S[sp:sp + 4 * 3].reshape((4, 3))
    sp += 4 * 3
    v_x = S[sp:sp + 4]
    sp += 4
    v_y = S[sp:sp + 4]
    sp += 4
    drate = S[sp:sp + 4]
    sp += 4
    fw = S[sp:sp + 3]
    sp += 3
    mw = S[sp:sp + 1 * 3].reshape((1, 3))
    sp += 1 * 3
    gen = S[sp:sp + 4 * 2].reshape((4, 2))
    sp += 4 * 2
    ld_x = S[sp:sp + 2]
    sp += 2
    dz = S[sp:sp + 4]
    sp += 4
    bins = S[sp:sp + nq1]
    sp += nq1
    for k in range(4):
        spin_rate[k] = x[iqd + spin0 + k]
    if not reuse:
        # --- tires (contact in world axes)
        for k in range(4):
            for i in range(3):
                s = 0.0
                so = 0.0
                for j in range(3):
                    s += velb[k, j] * A[i, j]
                    so += omb[k, j] * A[i, j]
                v_wc[k, i] = s
                tmp[0, i] = so
                arm[k, i] = cp[k, i] - wcw[k, i]
            _cross(tmp[0, 0], tmp[0, 1], tmp[0, 2], arm[k, 0], arm[k, 1], arm[k, 2], tmp, 1)
            sx = 0.0
            sy = 0.0
            sn = 0.0
            for i in range(3):
                sx += v_wc[k, i] * cfwd[k, i]
                sy += (v_wc[k, i] + tmp[1, i]) * clat[k, i]
                sn += v_wc[k, i] * cn[k, i]
            v_x[k] = sx
            v_y[k] = sy
            drate[k] = -sn
        tstate = x[itire:itire + 8].reshape((4, 2))
        gim_tire(K[c[K_TIRE]:c[K_TIRE] + 4 * N_TP].reshape((N_TP, 4)), h, cdefl, drate, v_x, v_y,
                 spin_rate, cincl, tstate, tfz, tfx, tfy, tmz, tmy,
                 W[o[W_TRE]:o[W_TRE] + 4], W[o[W_TRL]:o[W_TRL] + 4], W[o[W_TCL]:o[W_TCL] + 4],
                 tkap, talpha, W[o[W_TMU]:o[W_TMU] + 4], tsd)
        for k in range(4):
            for i in range(3):
                fw[i] = tfx[k] * cfwd[k, i] + tfy[k] * clat[k, i] + tfz[k] * cn[k, i]
            _cross(arm[k, 0], arm[k, 1], arm[k, 2], fw[0], fw[1], fw[2], mw, 0)
            for i in range(3):
                mw[0, i] = mw[0, i] + tmz[k] * cn[k, i] + tmy[k] * uw[k, i]
            for j in range(3):
                sf = 0.0
                sm = 0.0
                for i in range(3):
                    sf += fw[i] * A[i, j]
                    sm += mw[0, i] * A[i, j]
                F[k, j] += sf
                Nt[4 + k, j] += sm

        # --- coil springs, dampers and stops: Q = F_el dl/dq (virtual work)
        for k in range(4):
            es0 = val[k, 12] - spr_u[k, 0]
            es1 = val[k, 13] - spr_u[k, 1]
            es2 = val[k, 14] - spr_u[k, 2]
            ls = math.sqrt(es0 * es0 + es1 * es1 + es2 * es2)
            l_s[k] = ls
            sprf[k] = (free_l[k] - ls) * sp_rate[k]
            ed0 = val[k, 15] - dmp_u[k, 0]
            ed1 = val[k, 16] - dmp_u[k, 1]
            ed2 = val[k, 17] - dmp_u[k, 2]
            ld = math.sqrt(ed0 * ed0 + ed1 * ed1 + ed2 * ed2)
            rate = 0.0
            for j in range(2):
                ld_x[j] = ed0 / ld * d1[k, 15, j] + ed1 / ld * d1[k, 16, j] + ed2 / ld * d1[k, 17, j]
                rate += ld_x[j] * Xd[k, j]
            # stops (force_elements.SuspensionForces.stop_force) + damper tables
            xb = (ddl[k] - ld) - stops[0, k]
            xb = max(xb, 0.0)
            f = xb * (stops[1, k] + stops[2, k] * xb * xb)
            xr = (ld - ddl[k]) - stops[3, k]
            xr = max(xr, 0.0)
            f -= xr * (stops[4, k] + stops[5, k] * xr * xr)
            if rate < 0.0:
                f += _table(btx[k], bty[k], I[ic + I_BTN + k], -rate, bslope[k])
            else:
                f -= _table(rtx[k], rty[k], I[ic + I_RTN + k], rate, rslope[k])
            dampf[k] = f
            for j in range(2):
                lsx = es0 / ls * d1[k, 12, j] + es1 / ls * d1[k, 13, j] + es2 / ls * d1[k, 14, j]
                gen[k, j] = sprf[k] * lsx + f * ld_x[j]
            dz[k] = val[k, 2] - dzd[k]
        # anti-roll bars: V = k/2 (dz_L - dz_R)^2 on wheel-centre vertical travel
        db0 = arb[0] * (dz[0] - dz[1])
        db1 = arb[1] * (dz[2] - dz[3])
        bar[0] = -db0
        bar[1] = db0
        bar[2] = -db1
        bar[3] = db1
        for k in range(4):
            for j in range(2):
                gen[k, j] += bar[k] * d1[k, 2, j]
        _zero(bins)
        for k in range(4):
            for j in range(2):
                bins[var[k, j]] += gen[k, j]
        for n in range(nq1):
            Q[n] += bins[n]
        for n in range(nq1):
            Qs[n] = Q[n]
        for k in range(4):
            tsts[k] = Nt[4 + k, 0] * u[k, 0] + Nt[4 + k, 1] * u[k, 1] + Nt[4 + k, 2] * u[k, 2]
    else:
        for n in range(nq1):
            Q[n] = Qs[n]

    # --- driveline and brakes on the spin coordinates
    drive_torques(throttle, spin_rate, K[c[K_PTW]:c[K_PTW] + 4], K[c[K_PTSPLIT]:c[K_PTSPLIT] + 4],
                  K[c[K_GEARS] + gear], K[c[K_PT]:c[K_PT] + 6], K[c[K_PTMAPX]:c[K_PTMAPX] + nmap],
                  K[c[K_PTMAPY]:c[K_PTMAPY] + nmap], nmap, drive, W[o[W_PT]:o[W_PT] + 3])
    pb = brake
    pb = 0.0 if not math.isfinite(pb) else min(1.0, max(0.0, pb))
    brake_t = S[sp:sp + 4]
    sp += 4
    for k in range(4):
        bcap[k] = brmax[k] * pb
        tst = tsts[k]
        # Coulomb brake, semi-implicit (stick within brake_stick_time, capacity-limited)
        need = -spin_i[k] * spin_rate[k] / bst - drive[k] - tst
        brake_t[k] = min(max(need, -bcap[k]), bcap[k])
        Q[spin0 + k] += drive[k] + brake_t[k]
    # steering column: steering wheel (position input) -> torsion spring -> pinion
    sw = sw_angle
    if sw > steer_p[2] or sw < -steer_p[2]:
        sw = steer_p[2] if sw > 0 else -steer_p[2]
    Q[pin] += -(steer_p[0] * (x[iq + pin] - sw) + steer_p[1] * (x[iqd + pin] - 0.0))

    JR = S[sp:sp + 10 * 3 * 3].reshape((10, 3, 3))
    sp += 10 * 3 * 3
    Mp = S[sp:sp + nq * nq].reshape((nq, nq))
    sp += nq * nq
    f_b = S[sp:sp + 10 * 3].reshape((10, 3))
    sp += 10 * 3
    n_b = S[sp:sp + 10 * 3].reshape((10, 3))
    sp += 10 * 3
    jw = S[sp:sp + 3]
    sp += 3
    sT = S[sp:sp + nq]
    sp += nq
    sR = S[sp:sp + nq]
    sp += nq
    if not reuse:
        # --- tie-rod constraints Phi = (|e|^2 - L^2) / 2L, G = dPhi/dq, gamma (eq. 6-8)
        if steered:
            G[:, :] = 0.0
            rack_s = rack_gain * x[iq + pin]
            qd_p = x[iqd + pin]
            for k in range(2):
                for i in range(3):
                    e[i] = val[k, 18 + i] - tri[k, i]
                e[1] -= rack_s
                Lt = trl[k]
                for j in range(2):
                    G[k, var[k, j]] += (e[0] * d1[k, 18, j] + e[1] * d1[k, 19, j] + e[2] * d1[k, 20, j]) / Lt
                G[k, pin] = -e[1] * rack_gain / Lt
                G[k, dummy] = 0.0
                ee = 0.0
                eed = 0.0
                eded = 0.0
                eedd = 0.0
                for i in range(3):
                    e_dot[i] = d1[k, 18 + i, 0] * Xd[k, 0] + d1[k, 18 + i, 1] * Xd[k, 1]
                e_dot[1] -= rack_gain * qd_p
                for i in range(3):
                    edd = 0.0
                    for a in range(2):
                        for b in range(2):
                            edd += d2[k, 18 + i, a, b] * XdXd[k, a, b]
                    ee += e[i] * e[i]
                    eed += e[i] * e_dot[i]
                    eded += e_dot[i] * e_dot[i]
                    eedd += e[i] * edd
                phi = (ee - Lt ** 2) / (2.0 * Lt)
                phi_dot = eed / Lt
                gamma[k] = (-(eded + eedd) / Lt - 2.0 * baum_a * phi_dot - baum_b ** 2 * phi)

        # --- assembly (eq. 6 -> 7)
        S0 = 0.0
        S1 = 0.0
        S2 = 0.0
        msum = 0.0
        mr2 = 0.0
        for b in range(10):
            S0 += m[b] * rho[b, 0]
            S1 += m[b] * rho[b, 1]
            S2 += m[b] * rho[b, 2]
            msum += m[b]
            mr2 += m[b] * (rho[b, 0] * rho[b, 0] + rho[b, 1] * rho[b, 1] + rho[b, 2] * rho[b, 2])
        mtot = m_ch + msum
        for i in range(3):
            for j in range(3):
                Mg[i, j] = mtot if i == j else 0.0
        # S~ = skew(S): Mg[:3, 3:] = -S~, Mg[3:, :3] = S~
        Mg[0, 3] = 0.0
        Mg[0, 4] = S2
        Mg[0, 5] = -S1
        Mg[1, 3] = -S2
        Mg[1, 4] = 0.0
        Mg[1, 5] = S0
        Mg[2, 3] = S1
        Mg[2, 4] = -S0
        Mg[2, 5] = 0.0
        for i in range(3):
            for j in range(3):
                Mg[3 + i, j] = -Mg[i, 3 + j]
        for i in range(3):
            for j in range(3):
                sj = 0.0
                smr = 0.0
                for b in range(10):
                    sj += J[b, i, j]
                    smr += m[b] * rho[b, i] * rho[b, j]
                Mg[3 + i, 3 + j] = Jch[i, j] + sj + (mr2 if i == j else 0.0) - smr
        # P_g, M_p (eq. 7) over each body's nonzero Jacobian columns (<= 3: its corner's
        # variables and spin, or the pinion), JR = J R_q
        cols = I[ic + I_COLS:ic + I_COLS + 30].reshape((10, 3))
        _zero(Mp)
        for n in range(nq):
            for j in range(6):
                Pg[n, j] = 0.0
        for b in range(10):
            mb = m[b]
            r0 = rho[b, 0]
            r1 = rho[b, 1]
            r2 = rho[b, 2]
            for ca in range(3):
                a = cols[b, ca]
                if a < 0:
                    continue
                for i in range(3):
                    JR[b, i, ca] = J[b, i, 0] * R[b, 0, a] + J[b, i, 1] * R[b, 1, a] + J[b, i, 2] * R[b, 2, a]
                t0 = mb * T[b, 0, a]
                t1 = mb * T[b, 1, a]
                t2 = mb * T[b, 2, a]
                Pg[a, 0] += t0
                Pg[a, 1] += t1
                Pg[a, 2] += t2
                # JR^T - (m T)^T rho~
                Pg[a, 3] += JR[b, 0, ca] - (t1 * r2 - t2 * r1)
                Pg[a, 4] += JR[b, 1, ca] - (-t0 * r2 + t2 * r0)
                Pg[a, 5] += JR[b, 2, ca] - (t0 * r1 - t1 * r0)
            for ca in range(3):
                a = cols[b, ca]
                if a < 0:
                    continue
                for cn_ in range(3):
                    n = cols[b, cn_]
                    if n < 0:
                        continue
                    s = 0.0
                    for i in range(3):
                        s += T[b, i, a] * (mb * T[b, i, n]) + R[b, i, a] * JR[b, i, cn_]
                    Mp[a, n] += s
        for b in range(10):
            for i in range(3):
                jw[i] = J[b, i, 0] * omb[b, 0] + J[b, i, 1] * omb[b, 1] + J[b, i, 2] * omb[b, 2]
                f_b[b, i] = F[b, i] - m[b] * D_t[b, i]
            _cross(omb[b, 0], omb[b, 1], omb[b, 2], jw[0], jw[1], jw[2], tmp, 0)
            for i in range(3):
                n_b[b, i] = (Nt[b, i] - (J[b, i, 0] * D_r[b, 0] + J[b, i, 1] * D_r[b, 1] + J[b, i, 2] * D_r[b, 2])
                             - tmp[0, i])
        gz0 = -GRAVITY * A[2, 0]
        gz1 = -GRAVITY * A[2, 1]
        gz2 = -GRAVITY * A[2, 2]
        sf0 = 0.0
        sf1 = 0.0
        sf2 = 0.0
        sn0 = 0.0
        sn1 = 0.0
        sn2 = 0.0
        for b in range(10):
            sf0 += f_b[b, 0]
            sf1 += f_b[b, 1]
            sf2 += f_b[b, 2]
            _cross(rho[b, 0], rho[b, 1], rho[b, 2], f_b[b, 0], f_b[b, 1], f_b[b, 2], tmp, 0)
            sn0 += tmp[0, 0] + n_b[b, 0]
            sn1 += tmp[0, 1] + n_b[b, 1]
            sn2 += tmp[0, 2] + n_b[b, 2]
        Fg[0] = m_ch * gz0 + sf0
        Fg[1] = m_ch * gz1 + sf1
        Fg[2] = m_ch * gz2 + sf2
        for i in range(3):
            jw[i] = Jch[i, 0] * w0 + Jch[i, 1] * w1 + Jch[i, 2] * w2
        _cross(w0, w1, w2, jw[0], jw[1], jw[2], tmp, 0)
        Fg[3] = -tmp[0, 0] + sn0
        Fg[4] = -tmp[0, 1] + sn1
        Fg[5] = -tmp[0, 2] + sn2
        _zero(sT)
        _zero(sR)
        for b in range(10):
            for ca in range(3):
                a = cols[b, ca]
                if a < 0:
                    continue
                sT[a] += T[b, 0, a] * f_b[b, 0] + T[b, 1, a] * f_b[b, 1] + T[b, 2, a] * f_b[b, 2]
                sR[a] += R[b, 0, a] * n_b[b, 0] + R[b, 1, a] * n_b[b, 1] + R[b, 2, a] * n_b[b, 2]
    for n in range(nq):
        tau[n] = Q[n] + sT[n] + sR[n]

    Lc = S[sp:sp + nq * nq].reshape((nq, nq))
    sp += nq * nq
    Z = S[sp:sp + nq * 9].reshape((nq, 9))
    sp += nq * 9
    Y1 = S[sp:sp + 6]
    sp += 6
    qdd = S[sp:sp + nq]
    sp += nq
    # --- reduction (eq. 8-9): M_p^-1 by Cholesky on [G^T | P_g] (state) and tau (inputs),
    # 2x2 W = G M_p^-1 G^T, 6x6 chassis system
    if not reuse:
        _zero(Lc)
        ok = _cholesky(Mp, Lc, nq)
        scal[0] = 1.0 if ok else 0.0
        if ok:
            for n in range(nq):
                Z[n, 0] = G[0, n]
                Z[n, 1] = G[1, n]
                for j in range(6):
                    Z[n, 2 + j] = Pg[n, j]
            _chol_solve(Lc, Z, nq, 8)           # Z = M_p^-1 [G^T | P_g]
            # N X = M_p^-1 X - MiGt W^-1 (G M_p^-1 X), c = MiGt W^-1 gamma
            _zero(cterm)
            if steered:
                W00 = 0.0
                W01 = 0.0
                W10 = 0.0
                W11 = 0.0
                for n in range(nq):
                    W00 += G[0, n] * Z[n, 0]
                    W01 += G[0, n] * Z[n, 1]
                    W10 += G[1, n] * Z[n, 0]
                    W11 += G[1, n] * Z[n, 1]
                det = W00 * W11 - W01 * W10
                scal[1] = W11 / det
                scal[2] = -W01 / det
                scal[3] = -W10 / det
                scal[4] = W00 / det
                cg0 = scal[1] * gamma[0] + scal[2] * gamma[1]
                cg1 = scal[3] * gamma[0] + scal[4] * gamma[1]
                for n in range(nq):
                    cterm[n] = Z[n, 0] * cg0 + Z[n, 1] * cg1
                for j in range(6):                      # columns P_g
                    g0 = 0.0
                    g1 = 0.0
                    for n in range(nq):
                        g0 += G[0, n] * Z[n, 2 + j]
                        g1 += G[1, n] * Z[n, 2 + j]
                    h0 = scal[1] * g0 + scal[2] * g1
                    h1 = scal[3] * g0 + scal[4] * g1
                    for n in range(nq):
                        NPg[n, j] = Z[n, 2 + j] - (Z[n, 0] * h0 + Z[n, 1] * h1)
            else:
                for n in range(nq):
                    for j in range(6):
                        NPg[n, j] = Z[n, 2 + j]
            for i in range(6):
                for j in range(6):
                    s = 0.0
                    for n in range(nq):
                        s += Pg[n, i] * NPg[n, j]
                    Ms0[i, j] = Mg[i, j] - s
    Wi00 = scal[1]
    Wi01 = scal[2]
    Wi10 = scal[3]
    Wi11 = scal[4]
    if scal[0] == 0.0:               # singular mass matrix: NaN => the model reports divergence
        Y1[:] = np.nan
        qdd[:] = np.nan
    else:
        for n in range(nq):
            zt[n, 0] = tau[n]
        _chol_solve(Lc, zt, nq, 1)           # M_p^-1 tau
        if steered:
            g0 = 0.0
            g1 = 0.0
            for n in range(nq):
                g0 += G[0, n] * zt[n, 0]
                g1 += G[1, n] * zt[n, 0]
            h0 = Wi00 * g0 + Wi01 * g1
            h1 = Wi10 * g0 + Wi11 * g1
            for n in range(nq):
                Ntau[n] = zt[n, 0] - (Z[n, 0] * h0 + Z[n, 1] * h1)
        else:
            for n in range(nq):
                Ntau[n] = zt[n, 0]
        for i in range(6):
            s = 0.0
            for n in range(nq):
                s += Pg[n, i] * (Ntau[n] + cterm[n])
            rhs[i] = Fg[i] - s
            for j in range(6):
                Ms[i, j] = Ms0[i, j]
        _lu_solve(Ms, rhs, 6)
        for i in range(6):
            Y1[i] = rhs[i]
        # qdd = N (tau - P_g Y1) + c
        for n in range(nq):
            s = 0.0
            for j in range(6):
                s += Pg[n, j] * Y1[j]
            rr[n, 0] = tau[n] - s
        _chol_solve(Lc, rr, nq, 1)
        if steered:
            g0 = 0.0
            g1 = 0.0
            for n in range(nq):
                g0 += G[0, n] * rr[n, 0]
                g1 += G[1, n] * rr[n, 0]
            h0 = Wi00 * g0 + Wi01 * g1
            h1 = Wi10 * g0 + Wi11 * g1
            for n in range(nq):
                qdd[n] = rr[n, 0] - (Z[n, 0] * h0 + Z[n, 1] * h1) + cterm[n]
        else:
            for n in range(nq):
                qdd[n] = rr[n, 0]

    # --- state derivative
    for i in range(3):
        out[i] = A[i, 0] * x[iv] + A[i, 1] * x[iv + 1] + A[i, 2] * x[iv + 2]
    pw = x[3]
    pa = x[4]
    pb_ = x[5]
    pc = x[6]
    out[3] = 0.5 * (-pa * w0 - pb_ * w1 - pc * w2)
    out[4] = 0.5 * (pw * w0 + pb_ * w2 - pc * w1)
    out[5] = 0.5 * (pw * w1 + pc * w0 - pa * w2)
    out[6] = 0.5 * (pw * w2 + pa * w1 - pb_ * w0)
    for n in range(nq):
        out[iq + n] = x[iqd + n]
        out[iqd + n] = qdd[n]
    _cross(w0, w1, w2, x[iv], x[iv + 1], x[iv + 2], tmp, 0)
    for i in range(3):
        out[iv + i] = Y1[i] - tmp[0, i]
        out[iw + i] = Y1[3 + i]
    for k in range(4):
        out[itire + 2 * k] = tsd[k, 0]
        out[itire + 2 * k + 1] = tsd[k, 1]

    # --- capture for outputs
    lfz = W[o[W_LFZ]:o[W_LFZ] + 4]
    lfx = W[o[W_LFX]:o[W_LFX] + 4]
    lfy = W[o[W_LFY]:o[W_LFY] + 4]
    lmz = W[o[W_LMZ]:o[W_LMZ] + 4]
    lkap = W[o[W_LKAP]:o[W_LKAP] + 4]
    lalpha = W[o[W_LALPHA]:o[W_LALPHA] + 4]
    ldrive = W[o[W_LDRIVE]:o[W_LDRIVE] + 4]
    lbrake = W[o[W_LBRAKE]:o[W_LBRAKE] + 4]
    lsteer = W[o[W_LSTEER]:o[W_LSTEER] + 4]
    ltravel = W[o[W_LTRAVEL]:o[W_LTRAVEL] + 4]
    lacc = W[o[W_LACC]:o[W_LACC] + 6]
    for k in range(4):
        lfz[k] = tfz[k]
        lfx[k] = tfx[k]
        lfy[k] = tfy[k]
        lmz[k] = tmz[k]
        lkap[k] = tkap[k]
        lalpha[k] = talpha[k]
        ldrive[k] = drive[k]
        lbrake[k] = brake_t[k]
        lsteer[k] = math.atan2(head[k, 1], head[k, 0])
        ltravel[k] = dz[k]
    for i in range(6):
        lacc[i] = Y1[i]
    if not reuse:                    # remember the state for a reuse call
        xc = W[o[W_XC]:o[W_XC] + x.size + 1]
        for i in range(x.size):
            xc[i] = x[i]
        xc[x.size] = 1.0


@jit
def derivative_flat(x, out, W, K, I, oor, inputs, gear):
    """The whole derivative on a flat road (closed-form contact, all compiled); the
    state-only part is skipped when x equals the previous call's state."""
    o = I[:N_W]
    c = I[N_W:N_W + N_K]
    reuse = same_state(x, W, I)
    if not reuse:
        kinematics(x, W, K, I, oor)
        flat_contact(W[o[W_WCW]:o[W_WCW] + 12].reshape((4, 3)), W[o[W_UW]:o[W_UW] + 12].reshape((4, 3)),
                     K[c[K_TIRE] + 4 * TP_R0:c[K_TIRE] + 4 * TP_R0 + 4],
                     W[o[W_CP]:o[W_CP] + 12].reshape((4, 3)), W[o[W_CN]:o[W_CN] + 12].reshape((4, 3)),
                     W[o[W_CDEFL]:o[W_CDEFL] + 4], W[o[W_CFWD]:o[W_CFWD] + 12].reshape((4, 3)),
                     W[o[W_CLAT]:o[W_CLAT] + 12].reshape((4, 3)), W[o[W_CINCL]:o[W_CINCL] + 4])
    forces_and_solve(x, out, W, K, I, inputs, gear, reuse)


# ------------------------------------------------------------------------- step tail (outputs, checks)
# ModelOutputs fields in one flat array OW: (name, offset, size); then two constants
OUTPUT_LAYOUT = (
    ("time", 0, 1), ("speed", 1, 1), ("pinion_angle", 2, 1), ("applied_steering_wheel_angle", 3, 1),
    ("applied_throttle", 4, 1), ("applied_brake", 5, 1), ("position", 6, 3), ("orientation", 9, 4),
    ("rpy", 13, 3), ("velocity", 16, 3), ("angular_velocity", 19, 3), ("acceleration", 22, 3),
    ("angular_acceleration", 25, 3), ("imu_specific_force", 28, 3), ("imu_angular_velocity", 31, 3),
    ("wheel_spin_angle", 34, 4), ("wheel_spin_rate", 38, 4), ("wheel_drive_torque", 42, 4),
    ("wheel_brake_torque", 46, 4), ("steer_angle", 50, 4), ("suspension_travel", 54, 4),
    ("tire_normal_load", 58, 4), ("tire_slip_ratio", 62, 4), ("tire_slip_angle", 66, 4),
    ("tire_fx", 70, 4), ("tire_fy", 74, 4), ("tire_mz", 78, 4))
OW_IMU = 82            # imu offset from the CG (3), chassis axes, m
OW_ORIGIN_Z = 85       # initial base_link height (odom z = 0 there), m
N_OW = 86


@jit
def update_outputs(x, W, I, OW, inputs_eval, time):
    """VehicleModel._update_outputs: state + the last evaluation's captures -> OW."""
    o = I[:N_W]
    ic = N_W + N_K
    nq = I[ic + I_NQ]
    spin0 = I[ic + I_SPIN0]
    pin = I[ic + I_PINION]
    iq = 7
    iv = 7 + nq
    iw = 10 + nq
    iqd = 13 + nq
    A = W[o[W_A]:o[W_A] + 9].reshape((3, 3))
    pw = x[3]
    pa = x[4]
    pb = x[5]
    pc = x[6]
    # spatial.quat_to_matrix of the (un-normalised) state quaternion, into the model's _A
    A[0, 0] = 1.0 - 2.0 * (pb * pb + pc * pc)
    A[0, 1] = 2.0 * (pa * pb - pw * pc)
    A[0, 2] = 2.0 * (pa * pc + pw * pb)
    A[1, 0] = 2.0 * (pa * pb + pw * pc)
    A[1, 1] = 1.0 - 2.0 * (pa * pa + pc * pc)
    A[1, 2] = 2.0 * (pb * pc - pw * pa)
    A[2, 0] = 2.0 * (pa * pc - pw * pb)
    A[2, 1] = 2.0 * (pb * pc + pw * pa)
    A[2, 2] = 1.0 - 2.0 * (pa * pa + pb * pb)
    OW[0] = time
    for i in range(3):
        OW[6 + i] = x[i]
    OW[8] -= OW[OW_ORIGIN_Z]
    OW[9] = pa
    OW[10] = pb
    OW[11] = pc
    OW[12] = pw
    OW[13] = math.atan2(A[2, 1], A[2, 2])
    OW[14] = -math.asin(max(-1.0, min(1.0, A[2, 0])))
    OW[15] = math.atan2(A[1, 0], A[0, 0])
    acc = W[o[W_LACC]:o[W_LACC] + 6]
    w0 = x[iw]
    w1 = x[iw + 1]
    w2 = x[iw + 2]
    r0 = OW[OW_IMU]
    r1 = OW[OW_IMU + 1]
    r2 = OW[OW_IMU + 2]
    # a_imu = a + alpha x r + w x (w x r)
    c0 = acc[4] * r2 - acc[5] * r1
    c1 = acc[5] * r0 - acc[3] * r2
    c2 = acc[3] * r1 - acc[4] * r0
    e0 = w1 * r2 - w2 * r1
    e1 = w2 * r0 - w0 * r2
    e2 = w0 * r1 - w1 * r0
    f0 = w1 * e2 - w2 * e1
    f1 = w2 * e0 - w0 * e2
    f2 = w0 * e1 - w1 * e0
    OW[28] = acc[0] + c0 + f0 + GRAVITY * A[2, 0]
    OW[29] = acc[1] + c1 + f1 + GRAVITY * A[2, 1]
    OW[30] = acc[2] + c2 + f2 + GRAVITY * A[2, 2]
    for i in range(3):
        OW[16 + i] = x[iv + i]
        OW[19 + i] = x[iw + i]
        OW[22 + i] = acc[i]
        OW[25 + i] = acc[3 + i]
        OW[31 + i] = x[iw + i]
    OW[1] = math.sqrt(x[iv] * x[iv] + x[iv + 1] * x[iv + 1] + x[iv + 2] * x[iv + 2])
    for k in range(4):
        OW[34 + k] = x[iq + spin0 + k]
        OW[38 + k] = x[iqd + spin0 + k]
        OW[42 + k] = W[o[W_LDRIVE] + k]
        OW[46 + k] = W[o[W_LBRAKE] + k]
        OW[50 + k] = W[o[W_LSTEER] + k]
        OW[54 + k] = W[o[W_LTRAVEL] + k]
        OW[58 + k] = W[o[W_LFZ] + k]
        OW[62 + k] = W[o[W_LKAP] + k]
        OW[66 + k] = W[o[W_LALPHA] + k]
        OW[70 + k] = W[o[W_LFX] + k]
        OW[74 + k] = W[o[W_LFY] + k]
        OW[78 + k] = W[o[W_LMZ] + k]
    OW[2] = x[iq + pin]
    OW[3] = inputs_eval[0]
    OW[4] = inputs_eval[1]
    OW[5] = inputs_eval[2]


@jit
def check_state(x, nq, oor):
    """VehicleModel._check_state up to the message: (code, value). 0 ok, 1 non-finite,
    2 chassis speed, 3 angular velocity, 4 relative velocity, 5 some corner out of
    its fit range (the caller then applies the far-out-of-range test)."""
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return 1, 0.0
    vmax = max(abs(x[7 + nq]), abs(x[8 + nq]), abs(x[9 + nq]))
    if vmax > 150.0:
        return 2, vmax
    wmax = max(abs(x[10 + nq]), abs(x[11 + nq]), abs(x[12 + nq]))
    if wmax > 50.0:
        return 3, wmax
    for i in range(nq):
        if abs(x[13 + nq + i]) > 2000.0:
            return 4, abs(x[13 + nq + i])
    for k in range(4):
        if oor[k]:
            return 5, 0.0
    return 0, 0.0
