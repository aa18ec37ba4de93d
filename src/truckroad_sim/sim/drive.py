"""The :class:`Drive` record of one simulated drive, with NPZ save/load and provenance."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.io import atomic_write_bytes

__all__ = ["ARRAY_FIELDS", "Drive"]


@dataclass(frozen=True, eq=False)
class Drive:
    """Full-rate ground truth of one drive. Corner order FL, FR, RL, RR; sides L, R.

    Attributes
    ----------
    t : (n,) [s]
        Time of each record (end of the physics step).
    speed : (n,) [m/s]
    x : (n,) [m]
        Road coordinate of the front axle; the rear axle is at ``x - wheelbase``.
    road : (n, 4) [m]
        Road height under each wheel (with a tyre footprint, ``VehicleParams.tyre_footprint``,
        the effective enveloped profile the tyre follows).
    extension : (n, 4) [m]
        Suspension deflection per corner at the spring/bellows position, positive in
        rebound (the thesis's ``y = x_us - x_s`` is ``-extension``); 0 = design height.
    level : (n,) [m]
        Analog level sensor, rear-left frame-to-axle, relative to normal level 1 (the
        thesis's sensor). This is the actual level.
    level_command : (n,) [m]
        Level the ECU is holding (commanded, including speed-dependent lowering).
    level_filtered : (n,) [m]
        The ECU's filtered level, held between ECU samples.
    valve : (n,) [1/s]
        Valve flow as charge rate d(charge)/dt applied to the bellows.
    charge : (n, 2) [-]
        Bellows charge ``C / (p_atm V0^n)``: absolute pressure at design height in atm.
    bellows_pressure : (n, 2) [Pa]
        Gauge pressure.
    bellows_force, bellows_extension : (n, 2) [N], [m]
    spring_force : (n, 4) [N]
        Spring force at the wheel (front leaf; rear = lever ratio x bellows force).
    damper_force, damper_velocity : (n, 4) [N], [m/s]
        Force along the extension (negative in rebound) and extension rate.
    tyre_force : (n, 4) [N]
        Vertical tyre force, >= 0.
    bumpstop_force : (n, 4) [N]
        Bump stop (> 0) or rebound stop (< 0) force.
    lift_off : (n, 4) bool
        Tyre force exactly 0.
    wheel : (n, 4) [m]
        Wheel-centre height change from static.
    acc_chassis, angacc_chassis, acc_seat : (n, 3) [m/s^2], [rad/s^2], [m/s^2]
        Linear and angular acceleration of the sprung mass at its CoM and linear acceleration
        at the driver's seat, world frame, gravity excluded.
    acc_axle : (n, 2) [m/s^2]
        Vertical acceleration of the front and rear axle.
    meta : dict
        Case name, scenario, seed, vehicle parameters, simulator options, valve pulses
        and provenance (package versions); with ``VehicleParams.air`` on, ``"air"``: air
        supplied, exhausted and compressed [kg], compressor energy [MJ] and reservoir
        pressures [Pa gauge] of the drive (``vehicle.air.AirSystem.report``).
    """

    t: np.ndarray
    speed: np.ndarray
    x: np.ndarray
    road: np.ndarray
    extension: np.ndarray
    level: np.ndarray
    level_command: np.ndarray
    level_filtered: np.ndarray
    valve: np.ndarray
    charge: np.ndarray
    bellows_pressure: np.ndarray
    bellows_force: np.ndarray
    bellows_extension: np.ndarray
    spring_force: np.ndarray
    damper_force: np.ndarray
    damper_velocity: np.ndarray
    tyre_force: np.ndarray
    bumpstop_force: np.ndarray
    lift_off: np.ndarray
    wheel: np.ndarray
    acc_chassis: np.ndarray
    angacc_chassis: np.ndarray
    acc_seat: np.ndarray
    acc_axle: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """Record interval [s]."""
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else float("nan")

    def arrays(self) -> dict[str, np.ndarray]:
        """All array fields by name."""
        return {k: getattr(self, k) for k in ARRAY_FIELDS}

    def equals(self, other: Drive) -> bool:
        """Bit-identical arrays (NaN-aware) and equal metadata apart from provenance."""
        for k in ARRAY_FIELDS:
            a, b = getattr(self, k), getattr(other, k)
            if a.shape != b.shape or a.dtype != b.dtype or not np.array_equal(a, b, equal_nan=True):
                return False
        strip = lambda m: {k: v for k, v in m.items() if k != "provenance"}  # noqa: E731
        return strip(self.meta) == strip(other.meta)

    def save(self, path: str | Path) -> Path:
        """Write a compressed NPZ atomically; metadata goes in as JSON under ``meta``.

        ``.npz`` is appended if ``path`` has another suffix (as ``numpy.savez`` does).
        The file appears complete or not at all (temporary file and rename).
        """
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz")
        buf = io.BytesIO()
        np.savez_compressed(
            buf, meta=np.array(json.dumps(self.meta, default=_json_default)), **self.arrays()
        )
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> Drive:
        """Read a Drive written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in ARRAY_FIELDS}
        return cls(**arrays, meta=meta)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


ARRAY_FIELDS = tuple(f.name for f in fields(Drive) if f.name != "meta")
