"""The truck's per-step pieces, shared by :func:`~truckroad_sim.sim.simulate`,
``simulate_batch`` and the ride-height environment.

What every driver of the MuJoCo truck does between physics calls lives here once:

* :func:`road_heights`: the road height under each tyre contact (the tyre actuators'
  ctrl), linear interpolation on the profile's uniform grid, clamped at its ends;
* :func:`bellows_pressure`: gauge pressure of an air bellows from its force and extension;
* :func:`diverged_rows`: the divergence rule (non-finite values or a suspension
  extension beyond :data:`DIVERGED_EXTENSION`);
* :func:`warning_names`: MuJoCo's warning counters as names;
* :class:`VectorLevelController`: the ECU level controller of
  :class:`truckroad_sim.vehicle.ecu.LevelController` for many trucks at once, for drivers
  whose chunk is shorter than the valve dead time (the environment);
* :func:`truck_model`: a compiled model from parameters, a preset name or a model.

Per-step inputs of the physics are two named groups of ctrl columns of the model
(``TruckModel.tyre_ctrl``: road height per tyre contact [m]; ``TruckModel.valve_ctrl``:
valve charge rate per bellows [1/s]); a driver writes them into its ``(steps, nu)``
control block and nothing else, so new input groups (e.g. longitudinal forces) are new
columns written the same way.
"""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np

from truckroad_sim.vehicle.ecu import dead_steps, filter_alpha, hold_end, steps_of
from truckroad_sim.vehicle.model import TruckModel, build_model
from truckroad_sim.vehicle.params import Bellows, Ecu, Valve, VehicleParams

__all__ = [
    "DIVERGED_EXTENSION",
    "RoadLike",
    "SimulationDivergedError",
    "VectorLevelController",
    "bellows_pressure",
    "contact_heights",
    "diverged_rows",
    "road_heights",
    "truck_model",
    "warning_names",
]

#: Suspension extension beyond which a run is called diverged [m] (travel is ~0.1 m).
DIVERGED_EXTENSION = 1.0


class RoadLike(Protocol):
    """Anything with a road profile: heights [m] of two wheel tracks on a uniform grid."""

    x0: float
    dx: float
    left: np.ndarray
    right: np.ndarray


class SimulationDivergedError(RuntimeError):
    """The physics produced non-finite or absurd values; the message names the case."""


def road_heights(
    road: RoadLike, x_front: np.ndarray, wheelbase: float, out: np.ndarray | None = None
) -> np.ndarray:
    """Road height [m] under FL, FR, RL, RR for front-axle positions ``x_front`` [m].

    Linear interpolation on the profile's uniform grid (``x0 + i dx``), held constant
    beyond its ends; rear wheels at ``x_front - wheelbase``. Both axles follow the
    profile's left and right tracks.

    Parameters
    ----------
    road : RoadLike
        The profile.
    x_front : numpy.ndarray
        Front-axle positions [m], any shape ``s``.
    wheelbase : float
        Front to rear axle [m].
    out : numpy.ndarray, optional
        Array of shape ``s + (4,)`` (may be a strided view, e.g. ctrl columns) to write to.

    Returns
    -------
    numpy.ndarray
        Heights of shape ``s + (4,)`` [m].
    """
    return contact_heights(road, x_front, (0.0, wheelbase), out=out)


def contact_heights(
    road: RoadLike,
    x_front: np.ndarray,
    offsets: np.ndarray | tuple[float, ...],
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Road height [m] under a left and a right contact at each longitudinal offset.

    The generic road lookup: axle ``j`` sits ``offsets[j]`` [m] behind the front axle and
    has a contact on the profile's left and on its right track; linear interpolation on
    the uniform grid, held constant beyond its ends (:func:`road_heights` is the
    tractor's two axles, a semitrailer adds its axles' offsets).

    Parameters
    ----------
    road : RoadLike
        The profile.
    x_front : numpy.ndarray
        Front-axle positions [m], any shape ``s``.
    offsets : array_like
        Distance of each axle behind the front axle [m], length ``a``.
    out : numpy.ndarray, optional
        Array of shape ``s + (2 a,)`` (may be a strided view) to write to.

    Returns
    -------
    numpy.ndarray
        Heights of shape ``s + (2 a,)`` [m]: left, right of each axle in turn.
    """
    left, right = np.asarray(road.left, float), np.asarray(road.right, float)
    n = left.size
    x_front = np.asarray(x_front, dtype=float)
    if out is None:
        out = np.empty((*x_front.shape, 2 * len(offsets)))
    for j, back in enumerate(offsets):
        u = (x_front - back - road.x0) / road.dx
        i = np.clip(np.floor(u), 0, n - 2).astype(np.int64)
        f = np.clip(u - i, 0.0, 1.0)
        g = 1.0 - f
        out[..., 2 * j] = left[i] * g + left[i + 1] * f
        out[..., 2 * j + 1] = right[i] * g + right[i + 1] * f
    return out


def bellows_pressure(force: np.ndarray, extension: np.ndarray, bellows: Bellows) -> np.ndarray:
    """Gauge pressure [Pa] of a bellows with force [N] and extension [m]: ``F / A(e)``."""
    return force / (bellows.area + bellows.area_slope * extension)


def diverged_rows(sd: np.ndarray, ext_cols: slice | np.ndarray) -> np.ndarray:
    """Rows of sensordata ``sd`` (..., nsensordata) that count as diverged (bool, ``...``).

    A row is diverged when any value is non-finite or a suspension extension (columns
    ``ext_cols``) exceeds :data:`DIVERGED_EXTENSION` in magnitude.
    """
    ext = np.abs(sd[..., ext_cols]).max(axis=-1)
    return ~np.isfinite(sd).all(axis=-1) | ~(ext <= DIVERGED_EXTENSION)


def warning_names(counts: np.ndarray) -> str | None:
    """Names of the MuJoCo warnings with non-zero ``counts`` (mjNWARNING,), or None."""
    hit = np.flatnonzero(counts)
    if not hit.size:
        return None
    return ", ".join(mujoco.mjtWarning(int(i)).name for i in hit)


def truck_model(
    vehicle: VehicleParams | str | TruckModel,
    integrator: str | None = None,
    timestep: float | None = None,
) -> TruckModel:
    """The compiled truck of ``vehicle`` (a model is passed through unchanged).

    Without ``integrator`` the model keeps its own option (the MJCF's RK4 at 2 ms). A
    passed ``TruckModel`` may use any integrator and step; naming an integrator or a
    step that differs from the model's is an error (the model is not recompiled).
    """
    if isinstance(vehicle, TruckModel):
        opt = vehicle.model.opt
        own = mujoco.mjtIntegrator(opt.integrator).name.removeprefix("mjINT_")
        if (integrator is not None and integrator.upper() != own) or (
            timestep is not None and timestep != opt.timestep
        ):
            raise ValueError(
                f"the passed TruckModel runs {own} at {opt.timestep:g} s, not "
                f"{integrator or own} at {timestep or opt.timestep:g} s; pass "
                "integrator/timestep to build_model instead"
            )
        return vehicle
    return build_model(vehicle, timestep=timestep, integrator=integrator)


class VectorLevelController:
    """The ECU level controller of ``vehicle.ecu.LevelController`` for ``n`` trucks.

    Same rule (first-order filtered level, dead band, one pulse at a time, dead time,
    hold-off) on arrays of leading size ``n``, for drivers that step all trucks a fixed
    chunk at a time. The chunk must not be longer than the valve dead time: then every
    pulse decided in a chunk starts in a later chunk and no chunk ever needs re-running.
    ``tests/test_env.py`` checks that it decides the same pulses as ``LevelController``.

    Parameters
    ----------
    n : int
        Number of trucks.
    ecu : Ecu
        Controller parameters (the same for all trucks).
    valve : Valve
        Valve rates and dead time.
    dt : float
        Physics timestep [s].
    """

    def __init__(self, n: int, ecu: Ecu, valve: Valve, dt: float) -> None:
        self.ecu, self.valve, self.dt = ecu, valve, dt
        self.period = steps_of(ecu.period, dt, "ECU period")
        self.dead = dead_steps(valve, dt)
        self.alpha = filter_alpha(ecu, self.period, dt)  # [standing, moving]
        self.target = np.zeros(n)  # commanded level [m]
        self.y = np.zeros(n)  # filtered level [m]
        self.busy = np.zeros(n, dtype=np.int64)  # no decision before this step
        self.p_start = np.zeros(n, dtype=np.int64)  # latest pulse [start, stop) [steps]
        self.p_stop = np.zeros(n, dtype=np.int64)
        self.p_rate = np.zeros(n)  # its charge rate [1/s]
        self.rate_raise = np.zeros(n)  # charge rates of each truck's load [1/s]
        self.rate_lower = np.zeros(n)

    def reset(self, i: int, level0: float, target: float, rates: tuple[float, float]) -> None:
        """Truck ``i`` starts: filter at ``level0`` [m], no pulse, valve rates of its load."""
        self.y[i], self.target[i] = level0, target
        self.busy[i] = self.p_start[i] = self.p_stop[i] = 0
        self.p_rate[i] = 0.0
        self.rate_raise[i], self.rate_lower[i] = rates

    def hold_until(self, ids: np.ndarray, moving: np.ndarray) -> np.ndarray:
        """First step at which trucks ``ids`` may decide a pulse in the mode ``moving``
        (driving or standing, per truck): the hold after the last pulse, with
        ``Ecu.hold_by_mode`` at standstill only the standstill filter's."""
        return hold_end(self.ecu, self.dt, self.busy[ids], self.p_stop[ids], moving)

    def sample(
        self, ids: np.ndarray, level: np.ndarray, steps: np.ndarray, moving: np.ndarray
    ) -> None:
        """Consume raw level samples ``level`` [m] (len(ids), m) taken at ``steps``.

        ``moving`` (len(ids),) selects the driving or the standstill filter and dead band.
        No sample at step 0 (as ``LevelController.samples_in``): the filter starts there.
        """
        ecu, valve = self.ecu, self.valve
        tau = np.where(moving, ecu.tau_drive, ecu.tau_standstill)
        alpha = self.alpha[np.asarray(moving, dtype=np.intp)]
        db = np.where(moving, ecu.deadband_drive, ecu.deadband_standstill)
        hold = np.round(ecu.hold_factor * tau / self.dt).astype(np.int64)
        y, busy, tgt = self.y[ids], self.busy[ids], self.target[ids]
        p_start, p_stop, p_rate = self.p_start[ids], self.p_stop[ids], self.p_rate[ids]
        for j in range(level.shape[1]):
            s = steps[:, j]
            y = np.where(s > 0, alpha * level[:, j] + (1.0 - alpha) * y, y)
            e = y - tgt
            free = (s >= hold_end(ecu, self.dt, busy, p_stop, moving)) & (np.abs(e) > db) & (s > 0)
            if free.any():
                raising = e < 0
                speed = np.where(raising, valve.raise_rate, valve.lower_rate)
                dur = np.minimum(np.abs(e) / speed, ecu.max_pulse)
                n_on = np.maximum(1, np.round(dur / self.dt).astype(np.int64))
                start = s + self.dead
                rate = np.where(raising, self.rate_raise[ids], self.rate_lower[ids])
                p_start = np.where(free, start, p_start)
                p_stop = np.where(free, start + n_on, p_stop)
                p_rate = np.where(free, rate, p_rate)
                busy = np.where(free, start + n_on + hold, busy)
        self.y[ids], self.busy[ids] = y, busy
        self.p_start[ids], self.p_stop[ids], self.p_rate[ids] = p_start, p_stop, p_rate

    def __len__(self) -> int:
        return self.y.size
