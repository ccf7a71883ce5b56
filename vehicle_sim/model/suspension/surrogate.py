"""Polynomial surrogate of the loop-closure solutions, evaluated for all four corners at once.

The exact kinematics (``SuspensionKinematics.pose``) is a nested Newton solve: far too slow
for a 2 ms step.  Once per vehicle, each corner's 21 channels (docs/ARCHITECTURE.md)

    wheel_center 0:3 | rotation 3:12 (3x3 row-major, carrier->chassis) |
    spring_lower 12:15 | damper_lower 15:18 | tie_rod_outer 18:21 (zeros if none)

are fitted as a tensor Chebyshev series in the corner's variables (x0, x1), least squares on
a Chebyshev-node grid over the declared ranges (1-D in x0 when x1 is unused).  Evaluation gives
values and first/second derivatives (the rho_z, rho_zz, C_z ... of paper eq. 4-5) for the four
corners with two batched matmuls on preallocated buffers.

Internally the Chebyshev coefficients (``coefficients``, shape (4, 21, n0*n1)) are converted
once to the equivalent monomial coefficients in the scaled variable t in [-1, 1]; for degree
<= ~10 that loses at most a couple of digits (|T_k| coefficients < 2^(k-1)) and makes the
derivative basis a single power table.
"""
import numpy as np
from numpy.polynomial import chebyshev as npcheb

from ..outputs import CORNER_NAMES
from .base import IndependentSuspension, mirror_pose

N_CHANNELS = 21
CHANNELS = {'wheel_center': slice(0, 3), 'rotation': slice(3, 12), 'spring_lower': slice(12, 15),
            'damper_lower': slice(15, 18), 'tie_rod_outer': slice(18, 21)}


def pose_channels(pose, out=None):
    """Pack a pose dict into the 21-channel vector."""
    out = np.zeros(N_CHANNELS) if out is None else out
    for key, sl in CHANNELS.items():
        val = pose[key]
        if val is None:
            out[sl] = 0.0
        else:
            out[sl] = np.ravel(val)
    return out


def _cheb_nodes(n, lo, hi):
    k = np.arange(n)
    t = np.cos(np.pi * (2 * k + 1) / (2 * n))[::-1]
    t = 0.5 * (t - t[::-1])          # exactly antisymmetric (mirror reuse in _fit_axle)
    return t, 0.5 * (lo + hi) + 0.5 * (hi - lo) * t


def _cheb_to_mono(n):
    """C[k, m]: T_k(t) = sum_m C[k, m] t^m, k, m < n."""
    c = np.zeros((n, n))
    for k in range(n):
        unit = np.zeros(k + 1)
        unit[k] = 1.0
        c[k, :k + 1] = npcheb.cheb2poly(unit)
    return c


class CornerSurrogates:
    """Tensor-Chebyshev fit of the four corners' kinematics.

    front, rear: ``SuspensionKinematics`` of each axle.  ``degree = (d0, d1)`` in x0 and x1.
    Attributes after construction:
      coefficients (4, 21, n0*n1) Chebyshev coefficients (index i*n1 + j for T_i(t0) T_j(t1))
      lo, hi (4, 2)   fit ranges of (x0, x1) per corner (x1 of unused corners: 0)
      has_x1 (4,)     corner uses x1
      variable_index (4, 2) indices of (x0, x1) into [front coords | rear coords], -1 = unused
      chassis_points (4, 3, 3) spring_upper, damper_upper, tie_rod_inner (zeros if none)
      has_tie_rod (4,)
      out_of_range (4,) set by every evaluate(): x was clamped to the fit range
    """

    def __init__(self, front, rear, degree=(8, 8), grid=None, coefficients=None):
        """``coefficients``: a stored fit of the same axles, degree and grid (the disk cache of
        model/vehicle.py), used instead of solving the loop closures again."""
        self.axles = (front, rear)
        self.degree = (int(degree[0]), int(degree[1]))
        n0, n1 = self.degree[0] + 1, self.degree[1] + 1
        self._n = n = max(n0, n1)
        self.n0, self.n1 = n0, n1
        self.grid = grid if grid is not None else (2 * n0, 2 * n1)
        self.lo = np.zeros((4, 2))
        self.hi = np.zeros((4, 2))
        self.has_x1 = np.zeros(4, dtype=bool)
        self.variable_index = -np.ones((4, 2), dtype=int)
        self.chassis_points = np.zeros((4, 3, 3))
        self.has_tie_rod = np.zeros(4, dtype=bool)
        offset = (0, front.n_coords)
        for c in range(4):
            kin, side = self.axles[c // 2], c % 2
            (lo0, hi0), r1 = kin.variable_ranges(side)
            i0, i1 = kin.corner_variables(side)
            self.lo[c, 0], self.hi[c, 0] = lo0, hi0
            self.variable_index[c, 0] = offset[c // 2] + i0
            if r1 is not None and i1 is not None:
                self.has_x1[c] = True
                self.lo[c, 1], self.hi[c, 1] = r1
                self.variable_index[c, 1] = offset[c // 2] + i1
            pts = kin.chassis_points(side)
            for k, key in enumerate(('spring_upper', 'damper_upper', 'tie_rod_inner')):
                if pts[key] is not None:
                    self.chassis_points[c, k] = pts[key]
            self.has_tie_rod[c] = pts['tie_rod_inner'] is not None
        self._mid = 0.5 * (self.lo + self.hi)
        half = 0.5 * (self.hi - self.lo)
        self._scale = np.where(half > 0, 1.0 / np.where(half > 0, half, 1.0), 0.0)   # dt/dx
        # clamp bounds: unused x1 accepts anything (its t is forced to 0 by scale 0)
        self._clip_lo = np.where(self.has_x1[:, None] | (np.arange(2) == 0), self.lo, -np.inf)
        self._clip_hi = np.where(self.has_x1[:, None] | (np.arange(2) == 0), self.hi, np.inf)
        if coefficients is not None and np.shape(coefficients) == (4, N_CHANNELS, n0 * n1):
            self.coefficients = np.array(coefficients, dtype=float)
        else:
            self.coefficients = np.zeros((4, N_CHANNELS, n0 * n1))
            for c in (0, 2):
                self.coefficients[c:c + 2] = self._fit_axle(c)
        # monomial form, padded to n x n
        cheb = np.zeros((4, N_CHANNELS, n, n))
        cheb[:, :, :n0, :n1] = self.coefficients.reshape(4, N_CHANNELS, n0, n1)
        conv = _cheb_to_mono(n)
        mono = np.einsum('zkab,ai,bj->zkij', cheb, conv, conv)
        self._mono = np.ascontiguousarray(mono.reshape(4, N_CHANNELS * n, n))
        # --- preallocated work buffers (evaluate allocates nothing else of size)
        self._exps = np.arange(n, dtype=float)
        self._mm1 = self._exps * (self._exps - 1.0)
        self._xc = np.zeros((4, 2))
        self._t = np.zeros((4, 2))
        self._neq = np.zeros((4, 2), dtype=bool)
        self._q = np.zeros((4, 2, 3, n))        # [corner, var, derivative order, power]
        self._a = np.zeros((4, N_CHANNELS * n, 3))
        self._r = np.zeros((4, N_CHANNELS, 3, 3))  # [corner, channel, d-order x1, d-order x0]
        s0, s1 = self._scale[:, 0], self._scale[:, 1]
        self._chain = (s1[:, None, None] ** np.arange(3)[None, :, None]
                       * s0[:, None, None] ** np.arange(3)[None, None, :])[:, None]   # (4,1,3,3)
        self._q1t = self._q[:, 1].transpose(0, 2, 1)                  # (4, n, 3) view
        self._q0t = self._q[:, 0].transpose(0, 2, 1)[:, None]         # (4, 1, n, 3) view
        self._a4 = self._a.reshape(4, N_CHANNELS, n, 3).transpose(0, 1, 3, 2)  # (4,21,3,n) view
        self.out_of_range = np.zeros(4, dtype=bool)
        # fixed views of the work buffers (built once: view creation costs per call)
        self._t3 = self._t[:, :, None]
        self._p = self._q[:, :, 0, :]
        self._p_lo1, self._p_lo2 = self._p[:, :, :-1], self._p[:, :, :-2]
        self._dp, self._ddp = self._q[:, :, 1, 1:], self._q[:, :, 2, 2:]
        r = self._r
        self._r00, self._r01, self._r10 = r[:, :, 0, 0], r[:, :, 0, 1], r[:, :, 1, 0]
        self._r02, self._r11, self._r20 = r[:, :, 0, 2], r[:, :, 1, 1], r[:, :, 2, 0]

    # ---------------------------------------------------------------------------- fit
    def _exact(self, c, x0, x1):
        kin, side = self.axles[c // 2], c % 2
        return pose_channels(kin.pose(side, x0, x1 if self.has_x1[c] else 0.0))

    def _fit_axle(self, c):
        """Fit both corners (c, c + 1) of one axle on the same Chebyshev grid.

        The right corner's samples are mirrored left samples where the mirror relation of
        base.py holds (independent: right(z, d) = M left(z, -d); the x1 grid is symmetric
        when its range is), else solved directly; solid axles share each axle solve between
        the corners.  Halves the fit time and makes the two fits exact mirrors.
        """
        kin = self.axles[c // 2]
        t0, x0s = _cheb_nodes(self.grid[0], self.lo[c, 0], self.hi[c, 0])
        if self.has_x1[c]:
            t1, x1s = _cheb_nodes(self.grid[1], self.lo[c, 1], self.hi[c, 1])
            d1 = self.degree[1]
        else:
            t1, x1s, d1 = np.zeros(1), np.zeros(1), 0
        mirrored = isinstance(kin, IndependentSuspension) and np.allclose(x1s, -x1s[::-1], rtol=0, atol=1e-15)
        m0, m1 = len(x0s), len(x1s)
        vals = np.zeros((2, m0, m1, N_CHANNELS))
        for i, a in enumerate(x0s):
            for j, b in enumerate(x1s):
                left = kin.pose(0, a, b)
                pose_channels(left, vals[0, i, j])
                if mirrored:
                    pose_channels(mirror_pose(left), vals[1, i, m1 - 1 - j])
                else:
                    pose_channels(kin.pose(1, a, b), vals[1, i, j])
        # least squares on the tensor grid separates: C = pinv(V0) Y pinv(V1)^T (kron identity);
        # tiny 1-D pseudo-inverses instead of one big lstsq (which threads badly on busy CPUs)
        p0 = np.linalg.pinv(npcheb.chebvander(t0, self.degree[0]))     # (n0, m0)
        p1 = np.linalg.pinv(npcheb.chebvander(t1, d1))                 # (d1+1, m1)
        out = np.zeros((2, N_CHANNELS, self.n0 * self.n1))
        for side in (0, 1):
            full = np.zeros((N_CHANNELS, self.n0, self.n1))
            full[:, :, :d1 + 1] = np.einsum('ai,bj,ijk->kab', p0, p1, vals[side])
            out[side] = full.reshape(N_CHANNELS, self.n0 * self.n1)
        return out

    # ---------------------------------------------------------------------------- evaluate
    def evaluate(self, x, val, d1, d2):
        """Fill val (4, 21), d1 (4, 21, 2) = d/dx, d2 (4, 21, 2, 2) = d^2/dx^2 in place.

        x (4, 2): each corner's (x0, x1) (x1 ignored where unused; must be finite).  x is
        clamped to the fit range; ``out_of_range[c]`` tells whether corner c was clamped.
        """
        xc, t = self._xc, self._t
        np.clip(x, self._clip_lo, self._clip_hi, out=xc)
        np.not_equal(xc, x, out=self._neq)
        np.logical_or(self._neq[:, 0], self._neq[:, 1], out=self.out_of_range)
        np.subtract(xc, self._mid, out=t)
        np.multiply(t, self._scale, out=t)
        p = self._p
        np.power(self._t3, self._exps, out=p)                  # t^m
        np.multiply(self._p_lo1, self._exps[1:], out=self._dp)   # m t^(m-1)
        np.multiply(self._p_lo2, self._mm1[2:], out=self._ddp)   # m (m-1) t^(m-2)
        np.matmul(self._mono, self._q1t, out=self._a)          # sum over x1 powers
        r = self._r
        np.matmul(self._a4, self._q0t, out=r)                  # sum over x0 powers
        np.multiply(r, self._chain, out=r)                     # d/dt -> d/dx
        val[...] = self._r00
        d1[:, :, 0] = self._r01
        d1[:, :, 1] = self._r10
        d2[:, :, 0, 0] = self._r02
        d2[:, :, 0, 1] = self._r11
        d2[:, :, 1, 0] = self._r11
        d2[:, :, 1, 1] = self._r20

    def evaluate_corner(self, corner, x0, x1=0.0):
        """Convenience (allocating): (val (21,), d1 (21, 2), d2 (21, 2, 2)) of one corner."""
        x = (self.lo + self.hi) * 0.5
        x[corner] = (x0, x1)
        val, d1, d2 = np.zeros((4, N_CHANNELS)), np.zeros((4, N_CHANNELS, 2)), np.zeros((4, N_CHANNELS, 2, 2))
        self.evaluate(x, val, d1, d2)
        return val[corner].copy(), d1[corner].copy(), d2[corner].copy()

    # ---------------------------------------------------------------------------- checks
    def fit_report(self, check_points=(15, 15)):
        """Max |surrogate - exact| per channel group and corner on a uniform check grid
        (denser than and different from the fit nodes, ends included), plus the max
        orthonormality error |R^T R - I| of the fitted rotation.  Units: m for points, - for
        rotation.  Returns {corner_name: {group: max_error}}."""
        report = {}
        val, d1, d2 = np.zeros((4, N_CHANNELS)), np.zeros((4, N_CHANNELS, 2)), np.zeros((4, N_CHANNELS, 2, 2))
        for c in range(4):
            x0s = np.linspace(self.lo[c, 0], self.hi[c, 0], check_points[0])
            x1s = np.linspace(self.lo[c, 1], self.hi[c, 1], check_points[1]) if self.has_x1[c] else [0.0]
            err = {k: 0.0 for k in CHANNELS}
            err['orthonormality'] = 0.0
            x = self._mid.copy()
            for a in x0s:
                for b in x1s:
                    x[c] = (a, b)
                    self.evaluate(x, val, d1, d2)
                    exact = self._exact(c, a, b)
                    for k, sl in CHANNELS.items():
                        err[k] = max(err[k], float(np.max(np.abs(val[c, sl] - exact[sl]))))
                    rot = val[c, 3:12].reshape(3, 3)
                    err['orthonormality'] = max(err['orthonormality'],
                                                float(np.max(np.abs(rot.T @ rot - np.eye(3)))))
            report[CORNER_NAMES[c]] = err
        return report
