"""The model reproduces the golden data of test/golden/ to 1e-10 relative.

The files were written by tools/make_golden.py from the code before the one-implementation
rewrite (issue 11, main d3fc334): state derivatives at 12 fixed states and 100-step
trajectories (state and every ModelOutputs field every 10 steps) for every shipped vehicle,
on a flat road and over a bump, with every integrator. 1e-10 relative (absolute floor: 1e-10
x the component's largest magnitude) is rounding-level agreement: a changed formula, a
re-ordered sum that matters or a changed step sequence shows up as 1e-6 or more. A
deliberate change of the physics regenerates the files (and says so in its commit).
"""

import math

import numpy as np
import pytest

from vehicle_sim.model import INTEGRATORS, VehicleModel, list_vehicles

from golden_io import evaluate, mismatches

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
from make_golden import INITIAL_SPEED, ROADS, trajectory  # noqa: E402

VEHICLES = list(list_vehicles())


def _golden(vehicle):
    path = ROOT / "test" / "golden" / f"{vehicle}.npz"
    with np.load(path) as f:
        return {k: f[k] for k in f.files}


def _report(problems):
    return f"{len(problems)} mismatches; first:\n  " + "\n  ".join(problems[:12])


def test_every_shipped_vehicle_has_golden_data():
    stored = sorted(p.stem for p in (ROOT / "test" / "golden").glob("*.npz"))
    assert stored == sorted(VEHICLES)


@pytest.mark.parametrize("road", list(ROADS))
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_state_derivative_matches_golden(vehicle, road):
    g = _golden(vehicle)
    model = VehicleModel(vehicle, road=ROADS[road], initial_speed=INITIAL_SPEED)
    got = [evaluate(model, x, inputs, gear)
           for x, inputs, gear in zip(g[f"{road}/x"], g[f"{road}/inputs"], g[f"{road}/gear"])]
    problems = []
    for key in got[0]:      # indices: [sample, ...]
        problems += mismatches(f"{road} {key}", g[f"{road}/{key}"], np.array([r[key] for r in got]))
    assert not problems, _report(problems)


@pytest.mark.parametrize("road", list(ROADS))
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_trajectories_match_golden_for_every_integrator(vehicle, road):
    g = _golden(vehicle)
    problems = []
    for integrator in INTEGRATORS:
        model = VehicleModel(vehicle, integrator=integrator, road=ROADS[road], initial_speed=INITIAL_SPEED)
        states, outputs = trajectory(model)          # the generator's own driver run
        key = f"{road}/{integrator}"
        problems += mismatches(f"{key} state", g[f"{key}/states"], states)
        problems += mismatches(f"{key} outputs", g[f"{key}/outputs"], outputs)
    assert not problems, _report(problems)


def test_golden_comparison_can_fail():
    """The comparison sees a change of 1e-9 relative in the largest longitudinal tire force."""
    g = _golden(VEHICLES[0])
    ref = g["flat/tire"]                  # [sample, channel, corner]
    j, k = np.unravel_index(np.argmax(np.abs(ref[:, 1, :])), (ref.shape[0], 4))
    changed = ref.copy()
    changed[j, 1, k] *= 1.0 + 1e-9
    assert mismatches("tire", ref, ref.copy()) == []
    assert mismatches("tire", ref, changed)
    assert math.isfinite(ref[j, 1, k]) and ref[j, 1, k] != 0.0
