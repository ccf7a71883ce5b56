"""The compiler of the model's kernels: ``numba.njit(cache=True)``.

numba is required. To debug a kernel as plain Python (breakpoints, prints), run with
numba's own switch ``NUMBA_DISABLE_JIT=1``: the same source then runs uncompiled, slowly.
"""

from __future__ import annotations

import numba

NUMBA_VERSION = numba.__version__


def jit(fn):
    """Compile ``fn`` (cached on disk). error_model numpy: x/0 gives inf/nan as numpy does
    (a diverging state is caught by the step's check, never by an exception); no
    fastmath: it would re-associate sums and drop NaN semantics."""
    return numba.njit(cache=True, error_model="numpy", nogil=True)(fn)
