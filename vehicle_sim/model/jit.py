"""The compiler of the model's kernels: ``numba.njit(cache=True)``.

numba is required. To debug a kernel as plain Python (breakpoints, prints), run with
numba's own switch ``NUMBA_DISABLE_JIT=1``: the same source then runs uncompiled, slowly.

The on-disk cache lives in a directory named after a hash of every source file of the
model package (and the numba version): numba keys a cached function on its own file's
time stamp only, so a kernel that inlines a stage from another file (stages.derivative
calls road.road_contact, tire.gim.gim_tire, ...) would otherwise keep running the old
version of a changed callee. Base directory: $NUMBA_CACHE_DIR if set, else the package's
__pycache__ (if writable), else ~/.cache/vehicle_sim.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba.core import config as _numba_config
from numba.core import types as _types

NUMBA_VERSION = numba.__version__


def _cache_dir() -> str:
    package = Path(__file__).resolve().parent
    digest = hashlib.sha1(NUMBA_VERSION.encode())
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    base = os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        pycache = package / "__pycache__"
        base = str(pycache) if os.access(pycache if pycache.exists() else package, os.W_OK) \
            else str(Path.home() / ".cache" / "vehicle_sim")
    return str(Path(base) / f"numba-{digest.hexdigest()[:16]}")


CACHE_DIR = _cache_dir()


def _typed_without_literals(dispatcher):
    """Compile calls from other kernels for the plain argument types: numba otherwise
    compiles one specialization per constant argument value (``cross_into(..., 0)`` and
    ``(..., 1)``, ``quat_matrix(..., True)``: two compilations each), which only costs
    compile time (cold start)."""
    resolve = getattr(dispatcher, "get_call_template", None)
    if resolve is None:                      # NUMBA_DISABLE_JIT=1: a plain function
        return dispatcher

    def get_call_template(args, kws):
        return resolve(tuple(_types.unliteral(a) for a in args),
                       {k: _types.unliteral(v) for k, v in kws.items()})
    dispatcher.get_call_template = get_call_template
    return dispatcher


def jit_inline(fn):
    """Compile ``fn`` into each kernel that calls it (numba ``inline="always"``) instead of as
    a kernel of its own: numba links and optimises a kernel together with everything it
    calls, so every kernel on the way from the entry point to the derivative (integrator,
    history push, step) compiled the whole derivative again (cold start). For the thin
    layers above the derivative only; never called from Python."""
    return numba.njit(inline="always", error_model="numpy", nogil=True)(fn)


def jit(fn=None, *, contract=False):
    """Compile ``fn`` (cached on disk in CACHE_DIR). error_model numpy: x/0 gives inf/nan
    as numpy does (a diverging state is caught by the step's check, never by an
    exception); no fastmath: it would re-associate sums and drop NaN semantics.
    ``contract=True`` (``@jit(contract=True)``) lets a * b + c become one fused multiply-add
    (fastmath "contract" alone: no re-association, NaN and inf as before): for the long
    multiply-add loops only (the surrogate's contractions); the results then depend on the
    CPU having FMA, one more reason bit-for-bit is per platform (float_platform)."""
    if fn is None:
        return lambda f: jit(f, contract=contract)
    saved = _numba_config.CACHE_DIR
    _numba_config.CACHE_DIR = CACHE_DIR      # read when the dispatcher's cache is created
    try:
        return _typed_without_literals(numba.njit(cache=True, error_model="numpy", nogil=True,
                                                  fastmath={"contract"} if contract else False)(fn))
    finally:
        _numba_config.CACHE_DIR = saved


def entry_point(dispatcher, *args):
    """The compiled ``dispatcher`` for these arguments' types, to be called without numba's
    per-call type dispatch (typing the model's two record arrays costs ~0.6 us a call, a
    tenth of a step): for arguments whose types never change, the model's own records and
    road table. A plain function (NUMBA_DISABLE_JIT=1) is returned as it is."""
    if not hasattr(dispatcher, "overloads"):
        return dispatcher
    signature = tuple(dispatcher.typeof_pyval(a) for a in args)
    dispatcher.compile(signature)            # compiled, or loaded from the disk cache
    return dispatcher.overloads[signature].entry_point


def float_platform() -> str:
    """What decides the model's floating-point results beyond its source: the CPU (numba
    compiles for the host; glibc's libm picks its sin/exp/... variant by CPU feature, e.g.
    with FMA), the C library and the numerics packages. Two runs with the same code, inputs
    and platform give the same bits; across platforms results agree to rounding, which a
    long closed-loop run grows (docs/REPLAY.md, "Bit for bit"). Recorded in every bag's
    metadata (vehicle_sim.platform)."""
    import platform

    import llvmlite.binding as llvm
    import numpy

    libc, version = platform.libc_ver()
    features = sorted(f for f, on in llvm.get_host_cpu_features().items() if on)
    digest = hashlib.sha1(" ".join(features).encode()).hexdigest()[:8]   # a VM may mask some
    return (f"{platform.machine()} {llvm.get_host_cpu_name()}+{digest} "
            f"{libc or 'libc'}-{version or '?'} numpy-{numpy.__version__} numba-{NUMBA_VERSION}")
