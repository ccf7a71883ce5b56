"""Compiled integrator bookkeeping for the explicit multistep methods: the
Adams-Bashforth update x += h sum_j c_j f_{n-j} fused with the chassis quaternion
projection and the history shift, one call per step instead of ~6 numpy calls."""

from __future__ import annotations

import math

from .kernels import jit


@jit
def ab_update_project(x, hist, hcoef, p0):
    """x += sum_j hcoef[j] hist[j]; then normalise the quaternion x[p0:p0+4]."""
    n = x.shape[0]
    k = hcoef.shape[0]
    for i in range(n):
        acc = 0.0
        for j in range(k):
            acc += hcoef[j] * hist[j, i]
        x[i] += acc
    s = 0.0
    for i in range(p0, p0 + 4):
        s += x[i] * x[i]
    s = 1.0 / math.sqrt(s)
    for i in range(p0, p0 + 4):
        x[i] *= s


@jit
def shift_history(hist):
    """hist[j] = hist[j-1] for j = k-1 .. 1 (slot 0 is then overwritten with f(x_n+1))."""
    k, n = hist.shape
    for j in range(k - 1, 0, -1):
        for i in range(n):
            hist[j, i] = hist[j - 1, i]
