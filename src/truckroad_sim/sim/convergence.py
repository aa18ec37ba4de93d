"""Integrator and timestep convergence: RMS error of suspension deflection vs a reference.

Every mode drives the same road at the same speed; records are compared on the
coarsest common time grid (all timesteps here divide 2 ms). The ECU is off, so the
comparison measures the integration error alone (a valve pulse decided one ECU sample
earlier or later in one mode would otherwise dominate the difference).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from truckroad_sim.sim.drive import Drive
from truckroad_sim.sim.simulate import RoadLike, simulate
from truckroad_sim.vehicle.params import VehicleParams

__all__ = ["DEFAULT_MODES", "ModeError", "convergence_errors"]

#: (integrator, timestep [s]) pairs of the study.
DEFAULT_MODES: tuple[tuple[str, float], ...] = (
    ("implicitfast", 0.002),
    ("implicitfast", 0.001),
    ("implicitfast", 0.0005),
    ("RK4", 0.002),
    ("RK4", 0.001),
)


@dataclass(frozen=True)
class ModeError:
    """Error of one mode against the reference.

    Attributes
    ----------
    integrator : str
    timestep : float
        [s]
    rms_error : float
        Worst corner's RMS deflection error relative to the reference's RMS deflection
        (about its mean) at that corner [-].
    rms_error_tyre : float
        The same for the tyre force [-].
    max_error : float
        Largest absolute deflection error [m].
    lift_off_fraction : float
        Share of records with a lifted wheel in this mode [-].
    """

    integrator: str
    timestep: float
    rms_error: float
    rms_error_tyre: float
    max_error: float
    lift_off_fraction: float


def _grid(d: Drive, grid: float) -> slice:
    k = round(grid / (d.t[1] - d.t[0]))
    return slice(0, None, k)


def convergence_errors(
    road: RoadLike,
    speed: float,
    vehicle: VehicleParams | str,
    duration: float,
    *,
    modes: Sequence[tuple[str, float]] = DEFAULT_MODES,
    reference: tuple[str, float] = ("RK4", 0.00025),
    grid: float = 0.002,
) -> tuple[list[ModeError], Drive]:
    """Errors of ``modes`` against ``reference`` on one drive.

    Parameters
    ----------
    road : RoadLike
        The road.
    speed : float
        Constant speed [m/s].
    vehicle : VehicleParams or str
        The truck.
    duration : float
        Simulated time [s].
    modes : sequence of (integrator, timestep [s])
        Modes to assess; each timestep must divide ``grid``.
    reference : (integrator, timestep [s])
        The reference solution (default RK4 at 0.25 ms, well below every mode).
    grid : float
        Comparison grid [s].

    Returns
    -------
    errors : list of ModeError
    reference_drive : Drive
    """

    def run(integ: str, dt: float) -> Drive:
        return simulate(
            road, speed, vehicle, duration=duration, integrator=integ, timestep=dt, ecu=False
        )

    ref = run(*reference)
    rs = _grid(ref, grid)
    e_ref, f_ref = ref.extension[rs], ref.tyre_force[rs]
    scale_e = e_ref.std(axis=0)
    scale_f = f_ref.std(axis=0)
    out = []
    for integ, dt in modes:
        d = run(integ, dt)
        s = _grid(d, grid)
        e, f = d.extension[s], d.tyre_force[s]
        n = min(len(e), len(e_ref))
        de = e[:n] - e_ref[:n]
        df = f[:n] - f_ref[:n]
        out.append(
            ModeError(
                integ,
                dt,
                float((np.sqrt((de**2).mean(axis=0)) / scale_e).max()),
                float((np.sqrt((df**2).mean(axis=0)) / scale_f).max()),
                float(np.abs(de).max()),
                float(d.lift_off.any(axis=1).mean()),
            )
        )
    return out, ref
