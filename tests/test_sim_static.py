"""Static equilibrium on an uneven road: the start state of every drive."""

import mujoco
import numpy as np
import pytest

from truckroad_sim.sim import static_state_on_road
from truckroad_sim.vehicle.model import build_model


@pytest.mark.parametrize("preset", ["thesis", "unladen", "laden_40t"])
@pytest.mark.parametrize(
    "heights",
    [
        (-0.0213, -0.0228, -0.0146, -0.0286),  # a class C start that once sent the Newton
        (0.04, -0.03, -0.05, 0.035),  # iteration to 1e9 m; and a twisted class D start
    ],
)
def test_static_state_on_uneven_road_is_an_equilibrium(preset, heights):
    tm = build_model(preset)
    m = tm.model
    state = static_state_on_road(tm, np.array(heights))
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    d.ctrl[tm.tyre_ctrl] = heights
    mujoco.mj_forward(m, d)
    assert np.all(np.isfinite(d.qpos))
    # residual accelerations of a settled truck: below 1e-6 m/s^2 (rad/s^2)
    assert np.abs(d.qacc).max() < 1e-6
    # the chassis follows the mean road height to within the suspension travel
    assert abs(d.qpos[0] - np.mean(heights)) < 0.1
