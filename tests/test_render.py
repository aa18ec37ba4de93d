"""Offscreen rendering: frames of the right shape that show the truck over its road."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from test_sim import noise_road
from truckroad_sim.sim import simulate
from truckroad_sim.sim.render import drive_qpos, gl_available, render_drive, save_gif
from truckroad_sim.vehicle import build_model

GL_OK, GL_WHY = gl_available()
needs_gl = pytest.mark.skipif(not GL_OK, reason=f"no offscreen OpenGL (EGL) here: {GL_WHY}")


@pytest.fixture(scope="module")
def drive_and_road():
    road = noise_road(200.0, rms=0.01)
    return simulate(road, 15.0, "laden_40t", duration=1.0), road


def test_qpos_from_drive_reproduces_tendons(drive_and_road) -> None:
    """The seven joints recovered from wheels and extensions reproduce the level sensor."""
    d, _ = drive_and_road
    tm = build_model("laden_40t")
    q = drive_qpos(d, tm.model)
    data = mujoco.MjData(tm.model)
    for i in (0, d.t.size // 2, d.t.size - 1):  # first, middle, last record (any step)
        data.qpos[:] = q[i]
        mujoco.mj_kinematics(tm.model, data)
        mujoco.mj_tendon(tm.model, data)
        lvl = data.ten_length[
            mujoco.mj_name2id(tm.model, mujoco.mjtObj.mjOBJ_TENDON, "level_rear_left")
        ]
        assert lvl == pytest.approx(d.level[i], abs=1e-12)


@needs_gl
def test_render_frames_and_gif(drive_and_road, tmp_path: Path) -> None:
    d, road = drive_and_road
    frames = render_drive(d, road, fps=5.0, width=160, height=120, road_scale=3.0)
    assert frames.shape == (5, 120, 160, 3)
    assert frames.dtype == np.uint8
    for f in frames:
        # Not blank: sky, road and the red cab are all there.
        assert f.std() > 20.0
        red = (f[..., 0] > 150) & (f[..., 1] < 60) & (f[..., 2] < 60)
        assert red.mean() > 0.01
    # The road scrolls: consecutive frames differ.
    assert np.abs(frames[1].astype(int) - frames[0]).mean() > 0.5
    rear = render_drive(d, road, max_frames=1, width=96, height=64, camera="rear_view")
    assert rear.shape == (1, 64, 96, 3) and rear.std() > 10.0
    gif = save_gif(frames, tmp_path / "drive.gif", fps=5.0)
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == 5
        assert im.size == (160, 120)
