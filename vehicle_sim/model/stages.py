"""The model derivative x' = f(x) as named compiled stages of (params, data).

Formulation after Choi, Lee & Yoo, SAE 953763 (see vehicle.py). Each stage reads the
fields of ``P`` (VehicleParams) and ``D`` (VehicleData) it needs (layout.py) and writes
its own; ``derivative`` runs them in order:

1. ``corner_kinematics``: the suspension super-elements' surrogates -> carrier poses and
   their first/second derivatives (the B and D ingredients of eq. 3-5);
2. ``velocity_transformation`` (eq. 3-5): body Jacobians T, R, reference points rho,
   velocities, quadratic-velocity terms D, inertias, gravity, wheel centres in world;
3. ``road.road_contact`` (flat, circular bump, profile): contact frames and deflections;
4. ``tire_forces``: contact velocities -> Gim tire (tire/gim.py) -> body forces;
5. ``suspension_forces``: coil springs, dampers + stops, anti-roll bars -> Q;
6. ``tie_rod_constraints`` (eq. 6-8): G and gamma;
7. ``assembly`` (eq. 6 -> 7): M_g, P_g, M_p, F_g and the state part of tau;
8. ``mass_factorisation`` (eq. 8-9): Cholesky of M_p, N P_g, the 6x6 matrix;
9. ``driveline_and_brakes``: drive torques, Coulomb brakes, steering column -> Q;
10. ``reduced_solve`` (eq. 8-9): Y1 from the 6x6 system, then q'';
11. ``state_derivative``: x' and the captures the outputs read.

Stages 1-8 depend on the state only, 9-11 on the inputs too: a call at the state of the
previous full evaluation (an integrator's refresh after an input change) skips 1-8.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import jit, jit_inline
from .layout import N_CHANNELS, SUR_NPOW
from .road import road_contact
from .tire.gim import gim_tire
from .force_elements import antiroll_forces, damper_force, spring_force
from .powertrain import drive_torques
from .defects import DRIVE_REACTION_ON_CARRIER, FROZEN_SURROGATE, RELATIVE_SPIN, STEP_DEPENDENT

GRAVITY = 9.80665            # m/s^2


@jit
def cross_into(a0, a1, a2, b0, b1, b2, out, k):
    """out[k] = a x b."""
    out[k, 0] = a1 * b2 - a2 * b1
    out[k, 1] = a2 * b0 - a0 * b2
    out[k, 2] = a0 * b1 - a1 * b0


@jit
def quat_matrix(x, i0, A, normalise):
    """A = rotation (body -> world) of the quaternion x[i0:i0+4] (w, x, y, z), normalised first
    if asked."""
    pn = math.sqrt(x[i0] * x[i0] + x[i0 + 1] * x[i0 + 1] + x[i0 + 2] * x[i0 + 2] + x[i0 + 3] * x[i0 + 3]) \
        if normalise else 1.0
    qw = x[i0] / pn
    qa = x[i0 + 1] / pn
    qb = x[i0 + 2] / pn
    qc = x[i0 + 3] / pn
    A[0, 0] = 1.0 - 2.0 * (qb * qb + qc * qc)
    A[0, 1] = 2.0 * (qa * qb - qw * qc)
    A[0, 2] = 2.0 * (qa * qc + qw * qb)
    A[1, 0] = 2.0 * (qa * qb + qw * qc)
    A[1, 1] = 1.0 - 2.0 * (qa * qa + qc * qc)
    A[1, 2] = 2.0 * (qb * qc - qw * qa)
    A[2, 0] = 2.0 * (qa * qc - qw * qb)
    A[2, 1] = 2.0 * (qb * qc + qw * qa)
    A[2, 2] = 1.0 - 2.0 * (qa * qa + qb * qb)


# ------------------------------------------------------------------------- 1. corner kinematics
@jit(contract=True)
def surrogate_evaluate(p, d):
    """Tensor Chebyshev surrogates of the four corners (suspension/surrogate.py) at d.X:
    d.sur_val, sur_d1, sur_d2 (values, first and second derivatives), d.out_of_range.
    The monomials are ordered [corner, x1 power, x0 power * 21 + channel] so both
    contractions run over contiguous rows.
    The powers and partial sums are local arrays, not fields of D: the compiler can then
    tell that the sums' stores do not overwrite the coefficients and powers they read
    (every field of D shares one buffer), and vectorises the contractions (three small
    allocations per call; docs/PERFORMANCE.md, "Second round")."""
    nr = p.sur_mono.shape[2]
    pw = np.empty((2, 3, SUR_NPOW))     # powers of the scaled variables, orders 0, 1, 2
    a = np.empty((3, nr))               # sums over the x1 powers (orders 0, 1, 2)
    r = np.empty((6, N_CHANNELS))       # sums over the x0 powers
    for c in range(4):
        for v in range(2):
            xv = d.X[c, v]
            xc = min(max(xv, p.sur_clip_lo[c, v]), p.sur_clip_hi[c, v])
            if v == 0:
                d.out_of_range[c] = xc != xv
            elif xc != xv:
                d.out_of_range[c] = True
            d.sur_beyond[c, v] = xv - xc if p.sur_scale[c, v] != 0.0 else 0.0
            t = (xc - p.sur_mid[c, v]) * p.sur_scale[c, v]
            pp = 1.0
            for m in range(SUR_NPOW):
                pw[v, 0, m] = pp
                pp *= t
            pw[v, 1, 0] = 0.0
            pw[v, 2, 0] = 0.0
            pw[v, 2, 1] = 0.0
            for m in range(1, SUR_NPOW):
                pw[v, 1, m] = pw[v, 0, m - 1] * m
            for m in range(2, SUR_NPOW):
                pw[v, 2, m] = pw[v, 0, m - 2] * (m * (m - 1.0))
        # sum over the x1 powers (orders 0, 1, 2) for every (x0 power, channel) column: the
        # power loop has the compile-time length SUR_NPOW, so it is unrolled with the three
        # sums in registers and the loop over the columns vectorises (one load per
        # coefficient, one store per sum); the same terms in the same order as a row-by-row
        # sum, and the x1-derivative sums stay exact zeros where x1 is unused
        mc = p.sur_mono[c]
        a0, a1, a2 = a[0], a[1], a[2]
        if p.sur_scale[c, 1] != 0.0:
            w0, w1, w2 = pw[1, 0], pw[1, 1], pw[1, 2]
            for i in range(nr):
                s0 = 0.0
                s1 = 0.0
                s2 = 0.0
                for j in range(SUR_NPOW):
                    cf = mc[j, i]
                    s0 += cf * w0[j]
                    s1 += cf * w1[j]
                    s2 += cf * w2[j]
                a0[i] = s0
                a1[i] = s1
                a2[i] = s2
        else:
            m0 = mc[0]
            for i in range(nr):
                a0[i] = m0[i]
                a1[i] = 0.0
                a2[i] = 0.0
        # sum over the x0 powers: r = [00, 01, 02, 10, 11, 20] (x1 order, x0 order), the
        # power loop unrolled likewise, the 21 channels vectorised
        q0, q1, q2 = pw[0, 0], pw[0, 1], pw[0, 2]
        r0, r1, r2, r3, r4, r5 = r[0], r[1], r[2], r[3], r[4], r[5]
        for k in range(N_CHANNELS):
            t0 = 0.0
            t1 = 0.0
            t2 = 0.0
            t3 = 0.0
            t4 = 0.0
            t5 = 0.0
            for i in range(SUR_NPOW):
                b0 = a0[i * N_CHANNELS + k]
                b1 = a1[i * N_CHANNELS + k]
                t0 += b0 * q0[i]
                t1 += b0 * q1[i]
                t2 += b0 * q2[i]
                t3 += b1 * q0[i]
                t4 += b1 * q1[i]
                t5 += a2[i * N_CHANNELS + k] * q0[i]
            r0[k] = t0
            r1[k] = t1
            r2[k] = t2
            r3[k] = t3
            r4[k] = t4
            r5[k] = t5
        s0x = p.sur_scale[c, 0]
        s1x = p.sur_scale[c, 1]
        for k in range(21):                 # chain rule d/dt -> d/dx
            d.sur_val[c, k] = r[0, k]
            d.sur_d1[c, k, 0] = r[1, k] * s0x
            d.sur_d1[c, k, 1] = r[3, k] * s1x
            d.sur_d2[c, k, 0, 0] = r[2, k] * (s0x * s0x)
            d.sur_d2[c, k, 0, 1] = r[4, k] * (s1x * s0x)
            d.sur_d2[c, k, 1, 0] = r[4, k] * (s1x * s0x)
            d.sur_d2[c, k, 1, 1] = r[5, k] * (s1x * s1x)
        if d.out_of_range[c] and (p.defects & FROZEN_SURROGATE) == 0:
            surrogate_extrapolate(d, c)


@jit
def surrogate_extrapolate(d, c):
    """Beyond the fit range: the first-order Taylor extension from the boundary point in
    each variable that left the range (the bilinear term where both did), so that value,
    first and second derivatives stay those of one function -- never a frozen value with
    a live derivative. Exact in value and first derivative; d2 across the in-range
    variable keeps its boundary value (the third derivatives are not fitted)."""
    e0 = d.sur_beyond[c, 0]
    e1 = d.sur_beyond[c, 1]
    for k in range(21):
        f0 = d.sur_d1[c, k, 0]
        f1 = d.sur_d1[c, k, 1]
        f01 = d.sur_d2[c, k, 0, 1]
        d.sur_val[c, k] += f0 * e0 + f1 * e1 + f01 * e0 * e1
        d.sur_d1[c, k, 0] = f0 + f01 * e1
        d.sur_d1[c, k, 1] = f1 + f01 * e0
        if e0 != 0.0:
            d.sur_d2[c, k, 0, 0] = 0.0
        if e1 != 0.0:
            d.sur_d2[c, k, 1, 1] = 0.0


@jit
def corner_kinematics(p, d, x):
    """Carrier poses from the super-elements (eq. 3-5): corner variables, surrogate,
    carrier CG rho_c, spin axes, headings, angular-velocity Jacobian columns H_j =
    vee(dC/dx_j C^T), and the velocity-quadratic accelerations (d/dt T) q', (d/dt R) q'."""
    nq = p.nq
    iq = p.x_q
    iqd = p.x_qd
    for i in range(nq):
        d.qx[i] = x[iq + i]
        d.qdx[i] = x[iqd + i]
    for k in range(4):
        for j in range(2):
            d.X[k, j] = d.qx[p.var[k, j]]
            d.Xd[k, j] = d.qdx[p.var[k, j]]
    surrogate_evaluate(p, d)
    val, d1, d2, XdXd, Mt = d.sur_val, d.sur_d1, d.sur_d2, d.XdXd, d.Mt
    for k in range(4):
        for i in range(3):
            d.rho_c[k, i] = val[k, i] - p.cg[i]
            d.spin_axis[k, i] = val[k, 3 + 3 * i + 1]
            d.heading[k, i] = val[k, 3 + 3 * i]
        for a in range(2):
            for b in range(2):
                XdXd[k, a, b] = d.Xd[k, a] * d.Xd[k, b]
        for i in range(3):
            s = 0.0
            for a in range(2):
                for b in range(2):
                    s += d2[k, i, a, b] * XdXd[k, a, b]
            d.acc_pos[k, i] = s
        for j in range(2):
            for a in range(3):
                for cc in range(3):
                    s = 0.0
                    for b in range(3):
                        s += d1[k, 3 + 3 * a + b, j] * val[k, 3 + 3 * cc + b]
                    Mt[a, cc] = s
            d.H[k, j, 0] = 0.5 * (Mt[2, 1] - Mt[1, 2])
            d.H[k, j, 1] = 0.5 * (Mt[0, 2] - Mt[2, 0])
            d.H[k, j, 2] = 0.5 * (Mt[1, 0] - Mt[0, 1])
        Cdd = d.Cdd                         # C'' = d2C/dx dx : x' x'
        for a in range(3):
            for b in range(3):
                cdd = 0.0
                for i in range(2):
                    for j in range(2):
                        cdd += d2[k, 3 + 3 * a + b, i, j] * XdXd[k, i, j]
                Cdd[a, b] = cdd
        for a in range(3):                  # (d/dt R) q' = vee(C'' C^T)
            for cc in range(3):
                s = 0.0
                for b in range(3):
                    s += Cdd[a, b] * val[k, 3 + 3 * cc + b]
                Mt[a, cc] = s
        d.acc_rot[k, 0] = 0.5 * (Mt[2, 1] - Mt[1, 2])
        d.acc_rot[k, 1] = 0.5 * (Mt[0, 2] - Mt[2, 0])
        d.acc_rot[k, 2] = 0.5 * (Mt[1, 0] - Mt[0, 1])


# ------------------------------------------------------------------------- 2. velocity transformation
@jit
def body_jacobians(p, d, x):
    """T, R (eq. 4: B2 = [T; R]) of every body w.r.t. q and the reference points rho."""
    T, R, d1, u = d.T, d.R, d.sur_d1, d.spin_axis
    T[:, :, :] = 0.0
    R[:, :, :] = 0.0
    for k in range(4):
        for j in range(2):
            col = p.var[k, j]
            for i in range(3):
                T[k, i, col] = d1[k, i, j]
                T[k + 4, i, col] = d1[k, i, j]
                R[k, i, col] = d.H[k, j, i]
                R[k + 4, i, col] = d.H[k, j, i]
    for k in range(4):
        for i in range(3):
            R[k + 4, i, p.spin0 + k] = u[k, i]
    T[8, 1, p.pinion] = p.rack_gain
    for i in range(3):
        R[9, i, p.pinion] = p.pinion_axis[i]
        for b in range(10):
            T[b, i, p.dummy] = 0.0
            R[b, i, p.dummy] = 0.0
    for k in range(4):
        for i in range(3):
            d.rho[k, i] = d.rho_c[k, i]
            d.rho[k + 4, i] = d.rho_c[k, i]
    rack_s = p.rack_gain * x[p.x_q + p.pinion]
    for i in range(3):
        d.rho[8, i] = p.rack_center[i]
        d.rho[9, i] = p.rack_center[i]
    d.rho[8, 1] += rack_s


@jit
def velocity_transformation(p, d, x):
    """Eq. 3-5: Y_b = B1_b Y_1 + B2_b q' (velocities) and the quadratic-velocity terms
    D_b; body inertias in chassis axes, gravity, wheel centres and spin axes in world."""
    nq = p.nq
    iv = p.x_v
    iw = p.x_w
    iqd = p.x_qd
    body_jacobians(p, d, x)
    T, R, rho, D_t, D_r, tmp = d.T, d.R, d.rho, d.D_t, d.D_r, d.tmp
    u, A = d.spin_axis, d.A
    w0 = x[iw]
    w1 = x[iw + 1]
    w2 = x[iw + 2]
    for b in range(10):
        t0 = 0.0
        t1 = 0.0
        t2 = 0.0
        for i in range(3):
            st = 0.0
            sr = 0.0
            for c in range(3):              # the body's nonzero columns, ascending
                n = p.cols[b, c]
                if n >= 0:
                    st += T[b, i, n] * d.qdx[n]
                    sr += R[b, i, n] * d.qdx[n]
            if i == 0:
                t0 = st
            elif i == 1:
                t1 = st
            else:
                t2 = st
            d.Rqd[b, i] = sr
        cross_into(w0, w1, w2, rho[b, 0], rho[b, 1], rho[b, 2], tmp, 1)
        d.vel_b[b, 0] = x[iv] + tmp[1, 0] + t0
        d.vel_b[b, 1] = x[iv + 1] + tmp[1, 1] + t1
        d.vel_b[b, 2] = x[iv + 2] + tmp[1, 2] + t2
        for i in range(3):
            d.omega_b[b, i] = x[iw + i] + d.Rqd[b, i]
        cross_into(w0, w1, w2, t0, t1, t2, tmp, 0)
        cross_into(w0, w1, w2, tmp[1, 0], tmp[1, 1], tmp[1, 2], D_t, b)
        for i in range(3):
            D_t[b, i] = 2.0 * tmp[0, i] + D_t[b, i]
        cross_into(w0, w1, w2, d.Rqd[b, 0], d.Rqd[b, 1], d.Rqd[b, 2], D_r, b)
    for k in range(4):
        for i in range(3):
            D_t[k, i] += d.acc_pos[k, i]
            D_t[k + 4, i] += d.acc_pos[k, i]
            D_r[k, i] += d.acc_rot[k, i]
        sr = x[iqd + p.spin0 + k]
        cross_into(d.Rqd[k, 0], d.Rqd[k, 1], d.Rqd[k, 2], u[k, 0], u[k, 1], u[k, 2], tmp, 0)
        for i in range(3):
            D_r[k + 4, i] += d.acc_rot[k, i] + tmp[0, i] * sr
    val = d.sur_val
    CJ = d.CJ                                # C J_local
    for k in range(4):                       # J = C J_local C^T; wheels: I_spin u u^T
        for a in range(3):
            for i in range(3):
                ci = 0.0
                for j in range(3):
                    ci += val[k, 3 + 3 * a + j] * p.J_carrier_local[k, j, i]
                CJ[a, i] = ci
        for a in range(3):
            for b in range(3):
                s = 0.0
                for i in range(3):
                    s += CJ[a, i] * val[k, 3 + 3 * b + i]
                d.J[k, a, b] = s
                d.J[k + 4, a, b] = p.spin_inertia[k] * (u[k, a] * u[k, b])
    for a in range(3):
        for b in range(3):
            d.J[8, a, b] = 0.0
            d.J[9, a, b] = p.J_pinion[a, b]
    for b in range(10):                      # gravity; torques and Q cleared
        for i in range(3):
            d.F[b, i] = p.m_body[b] * (-GRAVITY * A[2, i])
            d.N[b, i] = 0.0
    for k in range(4):
        for i in range(3):
            s = 0.0
            su = 0.0
            for j in range(3):
                s += d.rho_c[k, j] * A[i, j]
                su += u[k, j] * A[i, j]
            d.wc_world[k, i] = x[i] + s
            d.spin_axis_world[k, i] = su


# ------------------------------------------------------------------------- 4. tires
@jit
def tire_forces(p, d, x):
    """Contact-point velocities in the contact frame -> Gim tire -> forces on the carriers
    and moments on the wheels (chassis axes); the tires' torques about the spin axes."""
    A, tmp = d.A, d.tmp
    for k in range(4):
        for i in range(3):
            s = 0.0
            so = 0.0
            for j in range(3):
                s += d.vel_b[k, j] * A[i, j]
                so += d.omega_b[k, j] * A[i, j]
            d.v_wc[k, i] = s
            tmp[0, i] = so
            d.arm[k, i] = d.contact_point[k, i] - d.wc_world[k, i]
        cross_into(tmp[0, 0], tmp[0, 1], tmp[0, 2], d.arm[k, 0], d.arm[k, 1], d.arm[k, 2], tmp, 1)
        sx = 0.0
        sy = 0.0
        sn = 0.0
        for i in range(3):
            sx += d.v_wc[k, i] * d.forward[k, i]
            sy += (d.v_wc[k, i] + tmp[1, i]) * d.lateral[k, i]
            sn += d.v_wc[k, i] * d.normal[k, i]
        d.v_x[k] = sx
        d.v_y[k] = sy
        d.deflection_rate[k] = -sn
    # the slip needs the wheel's absolute spin: the carrier's own rotation about the spin
    # axis (a trailing arm turns ~2 rad per metre of travel, chassis pitch) adds to q'_spin
    relative = (p.defects & RELATIVE_SPIN) != 0
    for k in range(4):
        s = 0.0
        for i in range(3):
            s += d.omega_b[4 + k, i] * d.spin_axis[k, i]
        d.spin_abs[k] = x[p.x_qd + p.spin0 + k] if relative else s
    itire = p.x_tire
    inv_tq = 1.0 / (3.0 * p.h) if (p.defects & STEP_DEPENDENT) != 0 else 0.0
    gim_tire(p, d, d.spin_abs, x[itire:itire + 8].reshape((4, 2)), inv_tq)
    fw = d.tmp[0]
    for k in range(4):
        for i in range(3):
            fw[i] = d.fx[k] * d.forward[k, i] + d.fy[k] * d.lateral[k, i] + d.fz[k] * d.normal[k, i]
        cross_into(d.arm[k, 0], d.arm[k, 1], d.arm[k, 2], fw[0], fw[1], fw[2], tmp, 1)
        for i in range(3):
            tmp[1, i] = tmp[1, i] + d.mz[k] * d.normal[k, i] + d.my[k] * d.spin_axis_world[k, i]
        for j in range(3):
            sf = 0.0
            sm = 0.0
            for i in range(3):
                sf += fw[i] * A[i, j]
                sm += tmp[1, i] * A[i, j]
            d.F[k, j] += sf
            d.N[4 + k, j] += sm
    for k in range(4):
        d.tire_spin_torque[k] = (d.N[4 + k, 0] * d.spin_axis[k, 0] + d.N[4 + k, 1] * d.spin_axis[k, 1]
                                 + d.N[4 + k, 2] * d.spin_axis[k, 2])


# ------------------------------------------------------------------------- 5. suspension force elements
@jit
def suspension_forces(p, d):
    """Coil springs, dampers with bump/rebound stops and anti-roll bars as generalised
    forces on the corner variables (virtual work: Q = F dl/dq, + pushes apart)."""
    val, d1, gen = d.sur_val, d.sur_d1, d.gen_force
    for k in range(4):
        es0 = val[k, 12] - p.spring_upper[k, 0]
        es1 = val[k, 13] - p.spring_upper[k, 1]
        es2 = val[k, 14] - p.spring_upper[k, 2]
        ls = math.sqrt(es0 * es0 + es1 * es1 + es2 * es2)
        d.spring_length[k] = ls
        d.spring_force[k] = spring_force(p, k, ls)
        ed0 = val[k, 15] - p.damper_upper[k, 0]
        ed1 = val[k, 16] - p.damper_upper[k, 1]
        ed2 = val[k, 17] - p.damper_upper[k, 2]
        ld = math.sqrt(ed0 * ed0 + ed1 * ed1 + ed2 * ed2)
        rate = 0.0
        ldx0 = ed0 / ld * d1[k, 15, 0] + ed1 / ld * d1[k, 16, 0] + ed2 / ld * d1[k, 17, 0]
        rate += ldx0 * d.Xd[k, 0]
        ldx1 = ed0 / ld * d1[k, 15, 1] + ed1 / ld * d1[k, 16, 1] + ed2 / ld * d1[k, 17, 1]
        rate += ldx1 * d.Xd[k, 1]
        f = damper_force(p, k, ld, rate)
        d.damper_force[k] = f
        for j in range(2):
            lsx = es0 / ls * d1[k, 12, j] + es1 / ls * d1[k, 13, j] + es2 / ls * d1[k, 14, j]
            gen[k, j] = d.spring_force[k] * lsx + f * (ldx0 if j == 0 else ldx1)
        d.travel[k] = val[k, 2] - p.travel_design[k]
    # anti-roll bars: V = k/2 (dz_L - dz_R)^2 on wheel-centre vertical travel
    antiroll_forces(p.antiroll_rate, d.travel, d.bar_force)
    for k in range(4):
        for j in range(2):
            gen[k, j] += d.bar_force[k] * d1[k, 2, j]
    d.Q_state[:] = 0.0
    for k in range(4):
        for j in range(2):
            d.Q_state[p.var[k, j]] += gen[k, j]


# ------------------------------------------------------------------------- 6. tie-rod constraints
@jit
def tie_rod_constraints(p, d, x):
    """Phi = (|e|^2 - L^2) / 2L per tie rod, G = dPhi/dq and gamma = -G' q' with
    Baumgarte stabilisation (eq. 6-8)."""
    if not p.steered:
        return
    G, e, e_dot = d.G, d.tmp[0], d.tmp[1]
    val, d1, d2, Xd, XdXd = d.sur_val, d.sur_d1, d.sur_d2, d.Xd, d.XdXd
    G[:, :] = 0.0
    rack_s = p.rack_gain * x[p.x_q + p.pinion]
    qd_p = x[p.x_qd + p.pinion]
    for k in range(2):
        for i in range(3):
            e[i] = val[k, 18 + i] - p.tie_rod_inner[k, i]
        e[1] -= rack_s
        Lt = p.tie_rod_length[k]
        for j in range(2):
            G[k, p.var[k, j]] += (e[0] * d1[k, 18, j] + e[1] * d1[k, 19, j] + e[2] * d1[k, 20, j]) / Lt
        G[k, p.pinion] = -e[1] * p.rack_gain / Lt
        G[k, p.dummy] = 0.0
        ee = 0.0
        eed = 0.0
        eded = 0.0
        eedd = 0.0
        for i in range(3):
            e_dot[i] = d1[k, 18 + i, 0] * Xd[k, 0] + d1[k, 18 + i, 1] * Xd[k, 1]
        e_dot[1] -= p.rack_gain * qd_p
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
        d.gamma[k] = (-(eded + eedd) / Lt - 2.0 * p.baumgarte[0] * phi_dot - p.baumgarte[1] ** 2 * phi)


# ------------------------------------------------------------------------- 7. assembly
@jit
def chassis_block(p, d):
    """M_g = [[m I, -S~], [S~, J_1 + sum(J_b + m_b (rho.rho I - rho rho^T))]] (eq. 7)."""
    m, rho, Mg = p.m_body, d.rho, d.Mg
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
    mtot = p.m_chassis + msum
    for i in range(3):
        for j in range(3):
            Mg[i, j] = mtot if i == j else 0.0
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
                sj += d.J[b, i, j]
                smr += m[b] * rho[b, i] * rho[b, j]
            Mg[3 + i, 3 + j] = p.J_chassis[i, j] + sj + (mr2 if i == j else 0.0) - smr


@jit
def coupling_blocks(p, d):
    """P_g and M_p (eq. 7) over each body's <= 3 nonzero Jacobian columns."""
    T, R, J, JR, Pg, Mp, rho, cols = d.T, d.R, d.J, d.JR, d.Pg, d.Mp, d.rho, p.cols
    Mp[:, :] = 0.0
    Pg[:, :] = 0.0
    for b in range(10):
        mb = p.m_body[b]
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
            Pg[a, 3] += JR[b, 0, ca] - (t1 * r2 - t2 * r1)      # JR^T - (m T)^T rho~
            Pg[a, 4] += JR[b, 1, ca] - (-t0 * r2 + t2 * r0)
            Pg[a, 5] += JR[b, 2, ca] - (t0 * r1 - t1 * r0)
        for ca in range(3):
            a = cols[b, ca]
            if a < 0:
                continue
            for cn in range(3):
                n = cols[b, cn]
                if n < 0:
                    continue
                s = 0.0
                for i in range(3):
                    s += T[b, i, a] * (mb * T[b, i, n]) + R[b, i, a] * JR[b, i, cn]
                Mp[a, n] += s


@jit
def assembly(p, d, x):
    """Eq. 6 -> 7: M_g, P_g, M_p; F_g and the state part of tau (T^T f_b + R^T n_b) from
    the body forces less the inertia of the D terms and the gyroscopic torques."""
    iw = p.x_w
    chassis_block(p, d)
    coupling_blocks(p, d)
    J, f_b, n_b, tmp, A, rho = d.J, d.f_b, d.n_b, d.tmp, d.A, d.rho
    jw = tmp[0]
    for b in range(10):
        for i in range(3):
            jw[i] = J[b, i, 0] * d.omega_b[b, 0] + J[b, i, 1] * d.omega_b[b, 1] + J[b, i, 2] * d.omega_b[b, 2]
            f_b[b, i] = d.F[b, i] - p.m_body[b] * d.D_t[b, i]
        cross_into(d.omega_b[b, 0], d.omega_b[b, 1], d.omega_b[b, 2], jw[0], jw[1], jw[2], tmp, 1)
        for i in range(3):
            n_b[b, i] = (d.N[b, i] - (J[b, i, 0] * d.D_r[b, 0] + J[b, i, 1] * d.D_r[b, 1]
                                      + J[b, i, 2] * d.D_r[b, 2])) - tmp[1, i]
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
        cross_into(rho[b, 0], rho[b, 1], rho[b, 2], f_b[b, 0], f_b[b, 1], f_b[b, 2], tmp, 1)
        sn0 += tmp[1, 0] + n_b[b, 0]
        sn1 += tmp[1, 1] + n_b[b, 1]
        sn2 += tmp[1, 2] + n_b[b, 2]
    d.Fg[0] = p.m_chassis * (-GRAVITY * A[2, 0]) + sf0
    d.Fg[1] = p.m_chassis * (-GRAVITY * A[2, 1]) + sf1
    d.Fg[2] = p.m_chassis * (-GRAVITY * A[2, 2]) + sf2
    w0 = x[iw]
    w1 = x[iw + 1]
    w2 = x[iw + 2]
    for i in range(3):
        jw[i] = p.J_chassis[i, 0] * w0 + p.J_chassis[i, 1] * w1 + p.J_chassis[i, 2] * w2
    cross_into(w0, w1, w2, jw[0], jw[1], jw[2], tmp, 1)
    d.Fg[3] = -tmp[1, 0] + sn0
    d.Fg[4] = -tmp[1, 1] + sn1
    d.Fg[5] = -tmp[1, 2] + sn2
    d.tau_T[:] = 0.0
    d.tau_R[:] = 0.0
    for b in range(10):
        for ca in range(3):
            a = p.cols[b, ca]
            if a < 0:
                continue
            d.tau_T[a] += d.T[b, 0, a] * f_b[b, 0] + d.T[b, 1, a] * f_b[b, 1] + d.T[b, 2, a] * f_b[b, 2]
            d.tau_R[a] += d.R[b, 0, a] * n_b[b, 0] + d.R[b, 1, a] * n_b[b, 1] + d.R[b, 2, a] * n_b[b, 2]


# ------------------------------------------------------------------------- 8. mass factorisation
@jit
def cholesky(M, Lc, p):
    """Lower Cholesky factor of the SPD M_p into Lc; False if not positive definite. Only the
    factor's structural nonzeros are visited (p.lc_row, p.lc_col: the bodies' Jacobian columns
    and their fill-in); the dense algorithm adds exact zeros elsewhere, so no bit changes.
    Lc's other entries stay the zeros they were allocated with."""
    for j in range(p.nq):
        s = M[j, j]
        for t in range(p.lc_nrow[j]):
            k = p.lc_row[j, t]
            s -= Lc[j, k] * Lc[j, k]
        if not s > 0.0:
            return False
        dj = math.sqrt(s)
        Lc[j, j] = dj
        for u in range(p.lc_ncol[j]):
            i = p.lc_col[j, u]
            s = M[i, j]
            for t in range(p.lc_nrow[j]):
                k = p.lc_row[j, t]
                s -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = s / dj
    return True


@jit
def cholesky_solve(p, Lc, B, m):
    """Solve (Lc Lc^T) X = B in place for the first m columns of B (nq x m), over the
    factor's structural nonzeros (as ``cholesky``). Row by row with the m columns innermost
    in a local array (the compiler vectorises them: nothing of D is written in the inner
    loops); each column sees the same operations in the same order as a column-by-column
    solve."""
    n = p.nq
    acc = np.empty(m)
    for i in range(n):                          # L y = b
        for c in range(m):
            acc[c] = B[i, c]
        for t in range(p.lc_nrow[i]):
            k = p.lc_row[i, t]
            f = Lc[i, k]
            for c in range(m):
                acc[c] -= f * B[k, c]
        dii = Lc[i, i]
        for c in range(m):
            B[i, c] = acc[c] / dii
    for i in range(n - 1, -1, -1):              # L^T x = y
        for c in range(m):
            acc[c] = B[i, c]
        for u in range(p.lc_ncol[i]):
            k = p.lc_col[i, u]
            f = Lc[k, i]
            for c in range(m):
                acc[c] -= f * B[k, c]
        dii = Lc[i, i]
        for c in range(m):
            B[i, c] = acc[c] / dii


@jit
def dense_cholesky(M, L, n):
    """Lower Cholesky factor of the SPD n x n M into L; False if not positive definite."""
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        dj = math.sqrt(s)
        L[j, j] = dj
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / dj
    return True


@jit
def dense_cholesky_solve(L, b, x, n):
    """x = (L L^T)^-1 b for dense_cholesky's factor L; b is overwritten by L^-1 b."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@jit
def g_dot(p, G, k, B, c):
    """G[k] . B[:, c] over the nonzeros of tie rod k's constraint row (its corner's variables,
    ascending, then the pinion, the last coordinate): the dense sum adds only exact zeros."""
    s = 0.0
    for t in range(3):
        a = p.cols[k, t]
        if a >= 0:
            s += G[k, a] * B[a, c]
    return s + G[k, p.pinion] * B[p.pinion, c]


@jit
def mass_factorisation(p, d):
    """Eq. 8-9, the state part: M_p = Lc Lc^T, Z = M_p^-1 [G^T | P_g], W^-1 = (G M_p^-1
    G^T)^-1, c = M_p^-1 G^T W^-1 gamma, N P_g and the 6x6 matrix M_g - P_g^T N P_g."""
    nq = p.nq
    G, Z, Wi, Pg = d.G, d.Z, d.W_inv, d.Pg
    d.mp_ok = cholesky(d.Mp, d.Lc, p)
    if not d.mp_ok:
        return
    for n in range(nq):
        Z[n, 0] = G[0, n]
        Z[n, 1] = G[1, n]
        for j in range(6):
            Z[n, 2 + j] = Pg[n, j]
    cholesky_solve(p, d.Lc, Z, 8)
    d.c_term[:] = 0.0
    if p.steered:
        W00 = g_dot(p, G, 0, Z, 0)
        W01 = g_dot(p, G, 0, Z, 1)
        W10 = g_dot(p, G, 1, Z, 0)
        W11 = g_dot(p, G, 1, Z, 1)
        det = W00 * W11 - W01 * W10
        Wi[0] = W11 / det
        Wi[1] = -W01 / det
        Wi[2] = -W10 / det
        Wi[3] = W00 / det
        cg0 = Wi[0] * d.gamma[0] + Wi[1] * d.gamma[1]
        cg1 = Wi[2] * d.gamma[0] + Wi[3] * d.gamma[1]
        for n in range(nq):
            d.c_term[n] = Z[n, 0] * cg0 + Z[n, 1] * cg1
        for j in range(6):                      # N P_g, column by column
            g0 = g_dot(p, G, 0, Z, 2 + j)
            g1 = g_dot(p, G, 1, Z, 2 + j)
            h0 = Wi[0] * g0 + Wi[1] * g1
            h1 = Wi[2] * g0 + Wi[3] * g1
            for n in range(nq):
                d.NPg[n, j] = Z[n, 2 + j] - (Z[n, 0] * h0 + Z[n, 1] * h1)
    else:
        for n in range(nq):
            for j in range(6):
                d.NPg[n, j] = Z[n, 2 + j]
    for i in range(6):
        for j in range(6):
            s = 0.0
            for n in range(nq):
                s += Pg[n, i] * d.NPg[n, j]
            d.Ms0[i, j] = d.Mg[i, j] - s
    # the reduced 6x6 mass matrix is symmetric positive definite (a Schur complement of the
    # whole system's): factored here, with the state, and only solved per input change
    d.mp_ok = dense_cholesky(d.Ms0, d.Ls, 6)


# ------------------------------------------------------------------------- 9. driveline, brakes, column
@jit
def driveline_and_brakes(p, d, x):
    """Q = state part + drive torques + Coulomb brakes on the spin coordinates (internal
    carrier-wheel torques) + steering column torque on the pinion."""
    nq = p.nq
    iqd = p.x_qd
    for n in range(nq + 1):
        d.Q[n] = d.Q_state[n]
    spin = x[iqd + p.spin0:iqd + p.spin0 + 4]
    drive_torques(p, d, d.inputs[1], spin, d.gear)
    pb = d.inputs[2]
    pb = 0.0 if not math.isfinite(pb) else min(1.0, max(0.0, pb))
    stick = 4.0 * p.h if (p.defects & STEP_DEPENDENT) != 0 else p.brake_stick_time
    on_carrier = (p.defects & DRIVE_REACTION_ON_CARRIER) != 0
    for k in range(4):
        d.brake_cap[k] = p.brake_max[k] * pb
        # Coulomb brake, semi-implicit: the torque that brings the wheel to rest relative to
        # the carrier within brake_stick_time, limited by the capacity (stiff stick mode)
        need = -p.spin_inertia[k] * spin[k] / stick - d.drive[k] - d.tire_spin_torque[k]
        d.brake_torque[k] = min(max(need, -d.brake_cap[k]), d.brake_cap[k])
        d.Q[p.spin0 + k] += d.drive[k] + d.brake_torque[k]
        # drive torque T u on the wheel; its reaction -T u on the carrier (outboard: the
        # spin coordinate alone, above) or on the chassis (inboard differential): then the
        # carrier is spared it, Q_j += T u . H_j on its own variables (sets anti-squat/lift)
        if p.drive_reaction_on_chassis[k] != 0.0 and not on_carrier:
            for j in range(2):
                h = 0.0
                for i in range(3):
                    h += d.spin_axis[k, i] * d.H[k, j, i]
                d.Q[p.var[k, j]] += d.drive[k] * h
    # steering column: steering wheel (position input, its rate an input too) -> torsion
    # spring and damper on the relative angle and rate -> pinion. The steering wheel's
    # inertia is on the driver's side of the input (it moves as commanded), not in J_pinion.
    sw = d.inputs[0]
    sw_rate = d.steering_wheel_rate
    lock = p.steering_lock
    if sw > lock or sw < -lock:
        sw = lock if sw > 0 else -lock
        sw_rate = 0.0
    theta = x[p.x_q + p.pinion]
    omega = x[iqd + p.pinion]
    d.Q[p.pinion] += -(p.column_k * (theta - sw) + p.column_c * (omega - sw_rate))
    # rack end stops at the lock (pinion angle = lock): spring + damping while pressed, never
    # pulling; inactive inside the lock, so ordinary driving is unchanged
    over = abs(theta) - lock
    if over > 0.0:
        sgn = 1.0 if theta > 0.0 else -1.0
        push = p.rack_stop_k * over + p.rack_stop_c * sgn * omega
        if push > 0.0:
            d.Q[p.pinion] -= sgn * push


# ------------------------------------------------------------------------- 10. reduced solve
@jit
def apply_N(p, d, v, out, add):
    """out = N v (+ c_term if add) with N = M_p^-1 - M_p^-1 G^T W^-1 G M_p^-1; v (nq, 1)
    is overwritten by M_p^-1 v."""
    nq = p.nq
    cholesky_solve(p, d.Lc, v, 1)
    if p.steered:
        g0 = g_dot(p, d.G, 0, v, 0)
        g1 = g_dot(p, d.G, 1, v, 0)
        h0 = d.W_inv[0] * g0 + d.W_inv[1] * g1
        h1 = d.W_inv[2] * g0 + d.W_inv[3] * g1
        for n in range(nq):
            out[n] = v[n, 0] - (d.Z[n, 0] * h0 + d.Z[n, 1] * h1) + (d.c_term[n] if add else 0.0)
    else:
        for n in range(nq):
            out[n] = v[n, 0]


@jit
def reduced_solve(p, d):
    """Eq. 8-9: (M_g - P_g^T N P_g) Y1 = F_g - P_g^T (N tau + c), q'' = N (tau - P_g Y1) + c.
    A singular M_p or reduced matrix gives NaN (the step's check reports divergence)."""
    nq = p.nq
    for n in range(nq):
        d.tau[n] = d.Q[n] + d.tau_T[n] + d.tau_R[n]
    if not d.mp_ok:
        d.acc[:] = np.nan
        d.qdd[:] = np.nan
        return
    for n in range(nq):
        d.zt[n, 0] = d.tau[n]
    apply_N(p, d, d.zt, d.Ntau, False)
    for i in range(6):
        s = 0.0
        for n in range(nq):
            s += d.Pg[n, i] * (d.Ntau[n] + d.c_term[n])
        d.rhs[i] = d.Fg[i] - s
    dense_cholesky_solve(d.Ls, d.rhs, d.acc, 6)
    for n in range(nq):
        s = 0.0
        for j in range(6):
            s += d.Pg[n, j] * d.acc[j]
        d.rr[n, 0] = d.tau[n] - s
    apply_N(p, d, d.rr, d.qdd, True)


# ------------------------------------------------------------------------- 11. state derivative
@jit
def state_derivative(p, d, x, out):
    """x' = [A v, quaternion rate, q', Y1_a - w x v, Y1_alpha, q'', tire state rates];
    road-wheel steer angles for the outputs."""
    nq = p.nq
    iq = p.x_q
    iv = p.x_v
    iw = p.x_w
    iqd = p.x_qd
    itire = p.x_tire
    A = d.A
    w0 = x[iw]
    w1 = x[iw + 1]
    w2 = x[iw + 2]
    for i in range(3):
        out[i] = A[i, 0] * x[iv] + A[i, 1] * x[iv + 1] + A[i, 2] * x[iv + 2]
    ip = p.x_p
    pw = x[ip]
    pa = x[ip + 1]
    pb = x[ip + 2]
    pc = x[ip + 3]
    out[ip] = 0.5 * (-pa * w0 - pb * w1 - pc * w2)
    out[ip + 1] = 0.5 * (pw * w0 + pb * w2 - pc * w1)
    out[ip + 2] = 0.5 * (pw * w1 + pc * w0 - pa * w2)
    out[ip + 3] = 0.5 * (pw * w2 + pa * w1 - pb * w0)
    for n in range(nq):
        out[iq + n] = x[iqd + n]
        out[iqd + n] = d.qdd[n]
    cross_into(w0, w1, w2, x[iv], x[iv + 1], x[iv + 2], d.tmp, 0)
    for i in range(3):
        out[iv + i] = d.acc[i] - d.tmp[0, i]
        out[iw + i] = d.acc[3 + i]
    for k in range(4):
        out[itire + 2 * k] = d.tire_state_rate[k, 0]
        out[itire + 2 * k + 1] = d.tire_state_rate[k, 1]
        d.steer[k] = math.atan2(d.heading[k, 1], d.heading[k, 0])


# ------------------------------------------------------------------------- the derivative
@jit
def same_state(d, x):
    """x is the state of the last full evaluation."""
    if not d.x_eval_valid:
        return False
    for i in range(x.size):
        if x[i] != d.x_eval[i]:
            return False
    return True


@jit_inline
def derivative(P, D, road_table, x, out):
    """out = f(x) with D.inputs and D.gear in force (stages in the module doc). x and out
    reach the stages as plain 1-D arrays whatever the caller holds (a record's own field,
    a row of one, an array from Python): numba compiles a kernel per argument type, so
    this keeps the derivative to one compilation."""
    evaluate_stages(P, D, road_table, x[:], out[:])


@jit
def evaluate_stages(P, D, road_table, x, out):
    """The stages in order (``derivative``)."""
    p = P[0]
    d = D[0]
    if not same_state(d, x):
        quat_matrix(x, p.x_p, d.A, True)
        corner_kinematics(p, d, x)
        velocity_transformation(p, d, x)
        road_contact(p, d, road_table)
        tire_forces(p, d, x)
        suspension_forces(p, d)
        tie_rod_constraints(p, d, x)
        assembly(p, d, x)
        mass_factorisation(p, d)
        for i in range(x.size):
            d.x_eval[i] = x[i]
        d.x_eval_valid = True
    driveline_and_brakes(p, d, x)
    reduced_solve(p, d)
    state_derivative(p, d, x, out)
