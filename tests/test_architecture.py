"""The layout rule: the road stage (like the estimator) imports no engine."""

import json
import subprocess
import sys

import pytest

FORBIDDEN = ("mujoco", "gymnasium", "can", "cantools", "torch", "matplotlib")


@pytest.mark.parametrize(
    "module",
    [
        "truckroad_sim",
        "truckroad_sim.road",
        "truckroad_sim.scenario",
        "truckroad_sim.sensors",
        "truckroad_sim.estimator",
    ],
)
def test_module_imports_no_engine(module):
    # A fresh interpreter, so modules imported by other tests do not count.
    code = (
        f"import sys, json; import {module}; "
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = set(json.loads(out.stdout))
    assert not loaded & set(FORBIDDEN), sorted(loaded & set(FORBIDDEN))
