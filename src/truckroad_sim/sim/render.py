"""Offscreen rendering of a :class:`Drive`: the truck over its road, as frames or a GIF.

The physics never moves the truck in x (the road is its tyre input), so the picture is
made the same way: the truck stays put and the road scrolls under it. The scene is
``models/scene_road.xml`` with the drive's vehicle parameters, plus a heightfield
(visual only, no collision) whose elevation is rewritten and re-uploaded every frame
from the road profile under the truck. Its rows sit on both sides of each wheel track
(left rows hold the left track, right rows the right), so the surface under every wheel
is that track's profile, sampled every ``min(road.dx, 5 cm)`` along x.
The heightfield geom also slides back by the distance driven modulo one texture tile,
so the asphalt texture moves with the road.

The truck's joint positions are recovered from the Drive itself: wheel heights and
suspension extensions are linear in the seven joint coordinates (fixed tendons), so a
least-squares solve of those eight channels gives ``qpos`` exactly.

Rendering is offscreen through EGL (Mesa llvmpipe on CPU-only machines, about 10 frames
per second at 320 x 240): ``MUJOCO_GL=egl`` or unset uses EGL, ``osmesa`` uses OSMesa.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from truckroad_sim.io import atomic_write_bytes
from truckroad_sim.resources import models_dir
from truckroad_sim.sim.drive import Drive
from truckroad_sim.sim.simulate import RoadLike
from truckroad_sim.vehicle.model import CORNERS, derive, index_truck_model, load_spec
from truckroad_sim.vehicle.params import VehicleParams, preset

__all__ = [
    "DriveRenderer",
    "drive_qpos",
    "gif_delays",
    "gl_available",
    "gl_context",
    "render_drive",
    "save_gif",
]

#: Along-road extent of the drawn road relative to the rear axle [m].
ROAD_WINDOW = (-9.0, 14.0)
#: Half width of the drawn road [m].
ROAD_HALF_WIDTH = 1.6
#: Length of one asphalt texture tile along x [m] (the heightfield slides modulo this).
TILE = 2.0


def gl_context(width: int, height: int) -> Any:
    """An offscreen OpenGL context of ``width`` x ``height`` [px], its backend chosen now
    from ``MUJOCO_GL`` (EGL when unset; ``osmesa``; else MuJoCo's default), not when
    mujoco was first imported.

    Mesa's software rasteriser (llvmpipe, what EGL and OSMesa give on CPU-only
    machines) starts worker threads with its first context, and threads do not survive
    ``fork``: a forked child that renders after its parent did waits for them forever.
    gymnasium's ``AsyncVectorEnv`` forks by default on Linux, so an env rendered in the
    parent hung every worker's ``render()``. Unless the user set ``LP_NUM_THREADS``,
    llvmpipe is asked to rasterise in the calling thread: at these frame sizes the cost
    is within the timing noise (about 15 ms per 480 x 320 frame either way), and GPU
    drivers ignore the variable. It is read when the first context is made, so it is set
    here, before that.
    """
    os.environ.setdefault("LP_NUM_THREADS", "0")
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if backend in ("", "egl"):
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.gl_context import GLContext
    return GLContext(width, height)


def gl_available() -> tuple[bool, str]:
    """Whether an offscreen OpenGL context can be made here, and why not if it cannot."""
    try:
        ctx = gl_context(8, 8)
        ctx.make_current()
        ctx.free()
    except Exception as exc:  # any backend failure means: no rendering here
        return False, f"{type(exc).__name__}: {exc}"
    return True, ""


def _vehicle_of(drive: Drive, vehicle: VehicleParams | str | None) -> VehicleParams:
    if vehicle is None:
        v = drive.meta.get("vehicle")
        if not v:
            raise ValueError("the Drive has no vehicle parameters in its metadata: pass vehicle")
        return VehicleParams.from_dict(v)
    return preset(vehicle) if isinstance(vehicle, str) else vehicle


def drive_qpos(drive: Drive, model: mujoco.MjModel) -> np.ndarray:
    """Joint positions (n, nq) [m, rad] reproducing the Drive's wheels and extensions.

    ``wheel`` and ``extension`` are tendon lengths of fixed tendons, linear in ``qpos``;
    eight channels determine the seven joints (least squares, exact up to rounding).
    """
    names = [f"tyre_{c}" for c in CORNERS] + [f"damper_{c}" for c in CORNERS]
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, n) for n in names]
    # Fixed tendons: length = sum of coef x joint coordinate over the tendon's wraps.
    jac = np.zeros((len(ids), model.nq))
    for r, t in enumerate(ids):
        for w in range(model.tendon_adr[t], model.tendon_adr[t] + model.tendon_num[t]):
            jac[r, model.jnt_qposadr[model.wrap_objid[w]]] += model.wrap_prm[w]
    y = np.concatenate([drive.wheel, drive.extension], axis=1)
    q, *_ = np.linalg.lstsq(jac, y.T, rcond=None)
    return q.T


class DriveRenderer:
    """Offscreen renderer of the truck over a scrolling road.

    Parameters
    ----------
    road : RoadLike
        The road profile the Drive ran on.
    vehicle : VehicleParams or str
        The truck (parameters or preset name).
    width, height : int
        Image size [pixels].
    camera : str
        Camera of ``scene_road.xml``: ``side_view`` or ``rear_view``.
    road_scale : float
        Vertical exaggeration of the drawn road *and* of the truck's motion about its
        static pose (1 = true scale; a class A road is millimetres).
    """

    def __init__(
        self,
        road: RoadLike,
        vehicle: VehicleParams | str,
        *,
        width: int = 480,
        height: int = 270,
        camera: str = "side_view",
        road_scale: float = 1.0,
    ) -> None:
        p = preset(vehicle) if isinstance(vehicle, str) else vehicle
        self.road, self.params, self.road_scale = road, p, float(road_scale)
        spec = load_spec(p, str(models_dir() / "scene_road.xml"))
        dv = derive(p)
        spec.visual.global_.offwidth = max(width, spec.visual.global_.offwidth)
        spec.visual.global_.offheight = max(height, spec.visual.global_.offheight)
        lo, hi = ROAD_WINDOW
        dxg = min(float(road.dx), 0.05)
        ncol = int(np.ceil((hi - lo) / dxg)) + 1
        self._half_len = (ncol - 1) * dxg / 2
        # Rows at +-w and +-w/3: the outer pairs hold one track each, so the surface is
        # exactly that track's profile wherever a wheel of that side can be.
        self._ys = np.linspace(-ROAD_HALF_WIDTH, ROAD_HALF_WIDTH, 4)
        left, right = np.asarray(road.left, float), np.asarray(road.right, float)
        z_lo = float(min(left.min(), right.min())) * self.road_scale
        z_hi = float(max(left.max(), right.max())) * self.road_scale
        self._z_lo, self._z_range = z_lo - 1e-3, max(z_hi - z_lo, 1e-3) + 2e-3
        hf = spec.add_hfield(
            name="road_hfield",
            nrow=4,
            ncol=ncol,
            size=[self._half_len, ROAD_HALF_WIDTH, self._z_range, 0.05],
        )
        hf.userdata = np.zeros(4 * ncol).tolist()  # rewritten every frame
        # The plane stays as distant ground, just below the lowest road point.
        # Wide enough that the side camera (12 m away) sees ground, not the plane's edge.
        ground = spec.geom("road_surface")
        ground.pos = [0.0, 0.0, self._z_lo - 0.02]
        ground.size = [100.0, 40.0, 0.1]
        spec.worldbody.add_geom(
            name="road_visual",
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname="road_hfield",
            pos=[0.0, 0.0, self._z_lo],
            material="asphalt",
            contype=0,
            conaffinity=0,
        )
        self.tm = index_truck_model(spec.compile(), p, dv)
        m = self.tm.model
        self.model = m
        self.data = mujoco.MjData(m)
        self._hf = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_HFIELD, "road_hfield")
        self._geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "road_visual")
        self._center = 0.5 * (lo + hi)
        self._cols = np.linspace(-self._half_len, self._half_len, ncol)
        self._q_static = dv.qpos_static.copy()
        self.width, self.height = width, height
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self._cam.fixedcamid < 0:
            raise ValueError(f"no camera {camera!r} in scene_road.xml (side_view, rear_view)")
        self._opt = mujoco.MjvOption()
        self._ctx = gl_context(width, height)
        self._ctx.make_current()
        self._con = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._scn = mujoco.MjvScene(m, maxgeom=200)
        self._rect = mujoco.MjrRect(0, 0, width, height)

    def frame(self, qpos: np.ndarray, x_front: float) -> np.ndarray:
        """One RGB image (height, width, 3) uint8: pose ``qpos``, front axle at ``x_front`` [m]."""
        m, d, road = self.model, self.data, self.road
        s = self.road_scale
        d.qpos[:] = self._q_static + s * (np.asarray(qpos) - self._q_static)
        mujoco.mj_forward(m, d)  # also places the cameras (mj_camlight)
        # World x of the rear axle is 0 and of the front axle the wheelbase.
        shift = x_front % TILE
        cx = self._center - shift
        m.geom_pos[self._geom, 0] = cx
        xw = cx + self._cols
        xr = x_front + xw - self.params.geometry.wheelbase
        xs = road.x0 + road.dx * np.arange(len(road.left))
        hl = np.interp(xr, xs, road.left) * s
        hr = np.interp(xr, xs, road.right) * s
        rows = np.stack([hr, hr, hl, hl])  # row 0 at y = -w (right side)
        adr, n = m.hfield_adr[self._hf], m.hfield_nrow[self._hf] * m.hfield_ncol[self._hf]
        # Heightfield data written at runtime is not normalised by MuJoCo: do it here.
        m.hfield_data[adr : adr + n] = ((rows - self._z_lo) / self._z_range).ravel()
        self._ctx.make_current()
        mujoco.mjr_uploadHField(m, self._con, self._hf)
        mujoco.mjv_updateScene(
            m, d, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scn
        )
        mujoco.mjr_render(self._rect, self._scn, self._con)
        rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(rgb, None, self._rect, self._con)
        return np.flipud(rgb)

    def close(self) -> None:
        """Free the OpenGL resources (idempotent)."""
        if getattr(self, "_con", None) is not None:
            self._ctx.make_current()
            self._con.free()
            self._con = None
            self._ctx.free()

    def __enter__(self) -> DriveRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def render_drive(
    drive: Drive,
    road: RoadLike,
    *,
    vehicle: VehicleParams | str | None = None,
    fps: float = 15.0,
    t_start: float = 0.0,
    t_stop: float | None = None,
    max_frames: int | None = None,
    width: int = 480,
    height: int = 270,
    camera: str = "side_view",
    road_scale: float = 1.0,
    progress: Callable[[int, int], None] | None = None,
) -> np.ndarray:
    """Render a Drive as frames (nframes, height, width, 3) uint8.

    Parameters
    ----------
    drive : Drive
        The simulated drive.
    road : RoadLike
        The road it ran on.
    vehicle : VehicleParams or str, optional
        Default: the parameters recorded in ``drive.meta``.
    fps : float
        Frames per second of simulated time [1/s].
    t_start, t_stop : float
        Time span to render [s] (default: the whole drive).
    max_frames : int, optional
        Cap on the number of frames.
    width, height : int
        Image size [pixels].
    camera : str
        ``side_view`` or ``rear_view``.
    road_scale : float
        Vertical exaggeration of road and motion (1 = true scale).
    progress : callable, optional
        ``progress(frame, nframes)`` after each frame.
    """
    p = _vehicle_of(drive, vehicle)
    t_end = float(drive.t[-1]) if t_stop is None else min(float(t_stop), float(drive.t[-1]))
    times = np.arange(float(t_start), t_end + 1e-12, 1.0 / fps)
    if max_frames is not None:
        times = times[:max_frames]
    if times.size == 0:
        raise ValueError("no frames in the requested time span")
    idx = np.clip(np.searchsorted(drive.t, times), 0, drive.t.size - 1)
    with DriveRenderer(
        road, p, width=width, height=height, camera=camera, road_scale=road_scale
    ) as r:
        q = drive_qpos(drive, r.model)[idx]
        frames = np.empty((times.size, height, width, 3), dtype=np.uint8)
        for i, j in enumerate(idx):
            frames[i] = r.frame(q[i], float(drive.x[j]))
            if progress is not None:
                progress(i + 1, times.size)
    return frames


def gif_delays(n_frames: int, fps: float) -> list[int]:
    """Per-frame GIF delays [ms], whole hundredths of a second, exact on average.

    A GIF stores each frame's delay in 1/100 s, so 15 fps (66.7 ms) cannot be one
    delay: frame ``k`` is shown from ``round(100 k / fps)`` to ``round(100 (k+1) / fps)``
    hundredths, i.e. 70, 60, 70, 70, 60, ... ms for 15 fps. No frame is more than
    5 ms off its true time and the total is exact to 5 ms.
    """
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    ticks = np.round(100.0 * np.arange(n_frames + 1) / fps).astype(int)
    delays = 10 * np.diff(ticks)
    if n_frames and delays.min() < 10:
        raise ValueError(f"fps {fps:g} is faster than a GIF can show (100 frames per second)")
    return delays.tolist()


def save_gif(frames: np.ndarray, path: str | Path, fps: float = 15.0) -> Path:
    """Write frames (n, h, w, 3) uint8 as a looping GIF at ``fps``, atomically (Pillow).

    The delays come from :func:`gif_delays`, so the GIF plays at ``fps`` on average.
    """
    from PIL import Image

    if len(frames) == 0:
        raise ValueError("no frames to write")
    images = [Image.fromarray(f) for f in frames]
    buf = io.BytesIO()
    images[0].save(
        buf,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=gif_delays(len(images), fps),
        loop=0,
        optimize=False,
    )
    return atomic_write_bytes(path, buf.getvalue())
