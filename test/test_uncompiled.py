"""The model's one source also runs uncompiled (numba's NUMBA_DISABLE_JIT=1, for stepping
through the physics in a debugger): the same trajectory as the compiled model, to rounding.

Tolerance: 1e-12 of each state variable's magnitude (at least 1). The compiled surrogate
contracts its multiply-adds into fused multiply-adds (jit(contract=True)), plain Python
rounds every product: rounding-level differences (~1e-15 seen after 20 steps), nothing an
error in the uncompiled path would stay under.
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from vehicle_sim.model import VehicleModel

ROADS = ["flat", "bump:start=-10,width=400,height=0.05"]   # flat closed form; sampled contact
STEPS = 12

_CHILD = r"""
import json, sys
import numpy as np
from vehicle_sim.model import VehicleModel
import numba
assert numba.config.DISABLE_JIT
m = VehicleModel("sedan_macpherson", initial_speed=10.0, road=sys.argv[1])
for i in range(int(sys.argv[2])):
    m.set_inputs(0.1 * i, 0.2, 0.0)
    m.step()
m.step_block(np.tile([0.3, 0.0, 0.1], (3, 1)))
print(json.dumps(m.state.tolist()))
"""


def compiled_trajectory(road):
    m = VehicleModel("sedan_macpherson", initial_speed=10.0, road=road)
    for i in range(STEPS):
        m.set_inputs(0.1 * i, 0.2, 0.0)
        m.step()
    m.step_block(np.tile([0.3, 0.0, 0.1], (3, 1)))
    return m.state.copy()


@pytest.mark.parametrize("road", ROADS)
def test_the_model_run_uncompiled_follows_the_compiled_trajectory_to_rounding(road):
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", _CHILD, road, str(STEPS)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr.strip().splitlines()[-1:]
    uncompiled = np.array(json.loads(out.stdout.strip().splitlines()[-1]))
    compiled = compiled_trajectory(road)
    assert np.all(np.abs(uncompiled - compiled) <= 1e-12 * np.maximum(1.0, np.abs(compiled)))
