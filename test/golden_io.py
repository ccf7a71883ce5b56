"""Reading the model for the golden-data test (test/test_golden.py, tools/make_golden.py).

``evaluate`` is the one place that knows how to ask the model for its state derivative
at a given state, inputs and gear; everything else goes through the public API.
"""

from __future__ import annotations

import numpy as np

from vehicle_sim.model import ModelOutputs

OUTPUT_FIELDS = ModelOutputs.field_names()
TIRE_CHANNELS = ("fz", "fx", "fy", "mz", "slip_ratio", "slip_angle")
RTOL = 1e-10


def evaluate(model, x, inputs, gear) -> dict:
    """State derivative of ``model`` at state x with the given inputs in force and gear
    engaged: {"xdot": (n,), "tire": (6, 4) TIRE_CHANNELS, "acc": (6,) chassis Y1}."""
    model._inputs[:] = inputs
    model.powertrain.gear_index = int(gear)
    out = np.zeros(model.L.n)
    model._derivative(np.array(x, dtype=float), out)
    return {"xdot": out,
            "tire": np.array([model.last[k] for k in TIRE_CHANNELS]),
            "acc": np.array(model.last_acc)}


def flat_outputs(outputs) -> np.ndarray:
    """ModelOutputs as one vector (OUTPUT_FIELDS order, each field flattened)."""
    return np.concatenate([np.ravel(getattr(outputs, k)) for k in OUTPUT_FIELDS])


def mismatches(key, ref, got, rtol=RTOL):
    """Lines naming the elements of ``got`` that differ from ``ref`` by more than rtol
    relative. The first axis indexes samples (states, steps); the absolute floor is rtol
    times the largest magnitude of the same component over all samples, so a component
    that is zero in theory and rounding noise in practice is compared on its own scale; a
    component that is zero in every sample gets rtol x 1e-6 x the array's largest magnitude."""
    ref = np.asarray(ref, dtype=float)
    got = np.asarray(got, dtype=float)
    if ref.shape != got.shape:
        return [f"{key}: shape {ref.shape}, expected {got.shape}"]
    finite = np.isfinite(ref)
    mag = np.where(finite, np.abs(ref), 0.0)
    scale = np.maximum(mag.max(axis=0), 1e-6 * mag.max()) if mag.ndim else mag
    tol = rtol * (mag + scale)
    same = (np.abs(got - ref) <= tol) | (ref == got) | (np.isnan(ref) & np.isnan(got))
    lines = []
    for idx in np.argwhere(~same)[:5]:
        i = tuple(idx)
        rel = abs(got[i] - ref[i]) / max(abs(ref[i]), 1e-300)
        lines.append(f"{key}{list(i)}: golden {ref[i]!r}, now {got[i]!r} (rel {rel:.1e})")
    return lines
