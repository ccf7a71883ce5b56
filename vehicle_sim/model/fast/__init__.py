"""Compiled (numba) derivative of the vehicle model; see docs/PERFORMANCE.md.

``make_derivative(model)`` returns a callable ``f(x, out)`` equal to
``model._derivative`` (to rounding: <= 1e-9 relative, test/test_fast_derivative.py),
or None when numba is unavailable, disabled (``VEHICLE_SIM_JIT=0``) or the model uses
something the kernels do not implement. The same kernels run uncompiled (slowly)
when numba is off, for the equality test: ``FastDerivative(model)`` directly.
"""

from __future__ import annotations

from .kernels import JIT_ENABLED, NUMBA_VERSION
from .derivative import FastDerivative, NotSupported, StepTail

__all__ = ["make_derivative", "make_step_tail", "FastDerivative", "StepTail", "NotSupported",
           "JIT_ENABLED", "NUMBA_VERSION"]


def make_derivative(model):
    """FastDerivative(model) if the compiled path is available and supports the model, else None.

    Note: re-binds the model's per-evaluation buffers to views of the kernel work array
    (same shapes and contents; see derivative.py)."""
    if not JIT_ENABLED:
        return None
    try:
        return FastDerivative(model)
    except NotSupported:
        return None


def make_step_tail(model, fast):
    """StepTail(model, fast) (compiled outputs update and state check) or None.

    ``fast``: the model's FastDerivative (from make_derivative). Wire with
    ``model._update_outputs = tail.update_outputs; model._check_state = tail.check_state``."""
    if fast is None or not JIT_ENABLED:
        return None
    try:
        return StepTail(model, fast)
    except NotSupported:
        return None
