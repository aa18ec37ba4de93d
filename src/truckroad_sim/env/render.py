"""rgb_array frames of a truck of the core (MuJoCo's offscreen renderer, headless via EGL).

The GL context is made on the first frame, never at import or construction, so an env
can be created before a fork and pickled. Its backend is chosen then, as for
``sim.render`` (``MUJOCO_GL``, EGL when unset), not when mujoco was first imported:
``mujoco.Renderer`` takes the backend fixed at that import, so a process that imported
mujoco before this package (a test run, a notebook) had no headless context.
"""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np

__all__ = ["FrameRenderer", "render_frame"]


class _Offscreen:
    """One model's GL context, MuJoCo render context and scene (``height`` x ``width``)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int) -> None:
        from truckroad_sim.sim.render import gl_context

        self.width, self.height = width, height
        self.ctx = gl_context(width, height)
        self.ctx.make_current()
        self.con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.con)
        self.scn = mujoco.MjvScene(model, maxgeom=1000)
        self.opt = mujoco.MjvOption()
        self.rect = mujoco.MjrRect(0, 0, width, height)

    def render(self, model: mujoco.MjModel, data: mujoco.MjData, cam: mujoco.MjvCamera):
        self.ctx.make_current()
        mujoco.mjv_updateScene(
            model, data, self.opt, None, cam, mujoco.mjtCatBit.mjCAT_ALL, self.scn
        )
        mujoco.mjr_render(self.rect, self.scn, self.con)
        rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(rgb, None, self.rect, self.con)
        return np.flipud(rgb).copy()

    def close(self) -> None:
        if self.con is not None:
            self.ctx.make_current()
            self.con.free()
            self.con = None
            self.ctx.free()


class FrameRenderer:
    """A lazily created offscreen renderer per model, with a side-on tracking camera.

    Parameters
    ----------
    width, height : int
        Frame size [px].
    """

    def __init__(self, width: int = 480, height: int = 320) -> None:
        self.width, self.height = width, height
        self._renderers: dict[int, tuple[_Offscreen, mujoco.MjModel]] = {}
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = 11.0
        self.camera.azimuth = 120.0
        self.camera.elevation = -12.0
        self.camera.lookat[:] = (1.2, 0.0, 0.9)

    def frame(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """An (height, width, 3) uint8 image of ``data``."""
        key = id(model)
        entry = self._renderers.get(key)
        if entry is None:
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
                entry = (_Offscreen(vis, self.width, self.height), vis)
            except Exception as exc:  # any backend failure: no GL here
                raise RuntimeError(
                    f"no OpenGL context for rgb_array rendering ({type(exc).__name__}: "
                    f"{exc}); on a headless machine EGL (MUJOCO_GL=egl, the default) or "
                    "OSMesa (MUJOCO_GL=osmesa) is needed"
                ) from exc
            self._renderers[key] = entry
        r, vis = entry
        return r.render(vis, data, self.camera)

    def close(self) -> None:
        """Free the GL contexts."""
        for r, _ in self._renderers.values():
            r.close()
        self._renderers.clear()


def render_frame(renderer: FrameRenderer, core: Any, i: int) -> np.ndarray:
    """Frame of truck ``i`` of a :class:`~truckroad_sim.env.core.TruckCore`."""
    tm = core.models[i]
    data = core.batch.get_data(i)
    mujoco.mj_forward(tm.model, data)
    return renderer.frame(tm.model, data)
