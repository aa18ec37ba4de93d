"""Static equilibrium of the truck on a road: the start state of every drive and episode.

Damped Newton on ``qacc(qpos) = 0`` with a finite-difference Jacobian; where the kinks of
the piecewise-linear force laws defeat it, the truck first settles on its own dampers
(dynamic relaxation, road held) and Newton polishes the settled state.
"""

from __future__ import annotations

import mujoco
import numpy as np

from truckroad_sim.vehicle.model import TruckModel

__all__ = ["level_of_state", "static_state_on_road"]


def static_state_on_road(
    tm: TruckModel, heights: np.ndarray, charge_scale: float = 1.0, iterations: int = 30
) -> np.ndarray:
    """Full-physics state of the static equilibrium on road heights ``heights`` [m].

    Newton iteration on ``qacc(qpos) = 0`` with finite-difference Jacobian, starting
    from the ``static`` keyframe, with the bellows charge scaled by ``charge_scale``.
    On a level road at the static charge the keyframe itself is returned (no iteration).

    Parameters
    ----------
    tm : TruckModel
        The compiled truck.
    heights : numpy.ndarray
        Road height [m] under FL, FR, RL, RR, then (with a trailer, optional) under its
        tyres (``TruckModel.trailer_tyre_ctrl`` order).
    charge_scale : float
        Bellows charge relative to the static charge of this load.
    iterations : int
        Newton iterations per attempt.

    Returns
    -------
    numpy.ndarray
        The ``mjSTATE_FULLPHYSICS`` state vector.
    """
    m = tm.model
    cols = tm.road_ctrl if len(heights) == tm.road_ctrl.size else tm.tyre_ctrl
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
    d.ctrl[cols] = heights
    d.act[:] *= charge_scale
    # Damped Newton from the keyframe; where the kinks of the piecewise-linear force laws
    # defeat it (a full Newton step once jumped to 1e9 m on a class C start), settle the
    # truck with its own dampers first (dynamic relaxation, road held) and polish the
    # settled state with Newton again.
    # With a semitrailer the keyframe is the small-angle statics; the hinge at the kingpin
    # rotated by the chassis's static pitch leaves a residual, so Newton always polishes.
    uneven = np.any(heights != 0.0) or charge_scale != 1.0 or tm.derived.trailer is not None
    if uneven and not _newton(m, d, iterations):
        mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
        d.ctrl[cols] = heights
        d.act[:] *= charge_scale
        mujoco.mj_step(m, d, nstep=max(1, round(4.0 / m.opt.timestep)))
        d.qvel[:] = 0.0
        d.time = 0.0
        _newton(m, d, iterations)
    mujoco.mj_forward(m, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, out, spec)
    return out


def level_of_state(tm: TruckModel, state: np.ndarray, sensor: str = "level_rear_left") -> float:
    """Level sensor reading [m] (default the rear-left one) of a full-physics ``state``."""
    d = mujoco.MjData(tm.model)
    mujoco.mj_setState(tm.model, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(tm.model, d)
    return float(d.sensordata[tm.sensor[sensor]][0])


def _newton(m: mujoco.MjModel, d: mujoco.MjData, iterations: int, tol: float = 1e-10) -> bool:
    """Damped Newton on ``qacc(qpos) = 0`` (finite-difference Jacobian); True if converged."""
    eps = 1e-6
    for _ in range(iterations):
        mujoco.mj_forward(m, d)
        r0 = d.qacc.copy()
        norm0 = float(np.abs(r0).max())
        if not np.isfinite(norm0):
            return False
        if norm0 < tol:
            return True
        jac = np.empty((m.nv, m.nv))
        q0 = d.qpos.copy()
        for i in range(m.nv):
            d.qpos[:] = q0
            d.qpos[i] += eps
            mujoco.mj_forward(m, d)
            jac[:, i] = (d.qacc - r0) / eps
        # the force laws are piecewise linear (tyre lift-off, bellows pieces, stops): a
        # full step can jump to a far kink, so halve it until the residual drops
        step = np.linalg.lstsq(jac, r0, rcond=None)[0]
        for _ in range(30):
            d.qpos[:] = q0 - step
            mujoco.mj_forward(m, d)
            if np.all(np.isfinite(d.qacc)) and float(np.abs(d.qacc).max()) < norm0:
                break
            step *= 0.5
        else:
            d.qpos[:] = q0
            return False
    mujoco.mj_forward(m, d)
    return bool(np.abs(d.qacc).max() < tol)
