"""rgb_array frames of a truck of the core (``mujoco.Renderer``, headless with MUJOCO_GL=egl).

The GL context is made on the first frame, never at import or construction, so an env
can be created before a fork and pickled.
"""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np

__all__ = ["FrameRenderer", "render_frame"]


class FrameRenderer:
    """A lazily created ``mujoco.Renderer`` per model, with a side-on tracking camera.

    Parameters
    ----------
    width, height : int
        Frame size [px].
    """

    def __init__(self, width: int = 480, height: int = 320) -> None:
        self.width, self.height = width, height
        self._renderers: dict[int, mujoco.Renderer] = {}
        self._data: dict[int, mujoco.MjData] = {}
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = 11.0
        self.camera.azimuth = 120.0
        self.camera.elevation = -12.0
        self.camera.lookat[:] = (1.2, 0.0, 0.9)

    def frame(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """An (height, width, 3) uint8 image of ``data``."""
        key = id(model)
        r = self._renderers.get(key)
        if r is None:
            # The truck MJCF has no lights of its own: brighten the headlight of a
            # copy, so the shared physics model stays untouched.
            vis = copy.copy(model)
            vis.vis.headlight.ambient[:] = 0.45
            vis.vis.headlight.diffuse[:] = 0.7
            vis.vis.headlight.active = 1
            # the MJCF's offscreen buffer (640 x 480) would refuse larger frames: the env
            # checked width and height at construction, so make the buffer fit them
            g = vis.vis.global_
            g.offwidth, g.offheight = max(g.offwidth, self.width), max(g.offheight, self.height)
            try:
                r = mujoco.Renderer(vis, self.height, self.width)
            except mujoco.FatalError as exc:
                raise RuntimeError(
                    "no OpenGL context for rgb_array rendering: on a headless machine set "
                    "MUJOCO_GL=egl before mujoco is first imported"
                ) from exc
            self._renderers[key] = r
        r.update_scene(data, camera=self.camera)
        return np.array(r.render(), copy=True)

    def close(self) -> None:
        """Free the GL contexts."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


def render_frame(renderer: FrameRenderer, core: Any, i: int) -> np.ndarray:
    """Frame of truck ``i`` of a :class:`~truckroad_sim.env.core.TruckCore`."""
    tm = core.models[i]
    data = core.batch.get_data(i)
    mujoco.mj_forward(tm.model, data)
    return renderer.frame(tm.model, data)
