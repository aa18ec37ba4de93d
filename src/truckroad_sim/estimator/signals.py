"""The estimator's input: a uniformly sampled level signal with speed (and load).

Everything the estimator consumes is a :class:`LevelSignal`. Adapters build one from
plain arrays, from a Drive-like object (attributes ``t`` or ``time`` [s], ``speed``
[m/s] and a level/deflection signal [m]) or from a mapping of time series such as a
decoded CAN log (each channel with its own timestamps, resampled onto one grid).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from truckroad_sim.arrays import readonly
from truckroad_sim.constants import MAX_SPEED

__all__ = ["LevelSignal", "UnitsWarning"]

#: Attribute names tried, in order, for the level signal of a Drive-like object.
LEVEL_NAMES: tuple[str, ...] = ("level_rl", "level", "deflection", "y")
#: Names tried for the time axis.
TIME_NAMES: tuple[str, ...] = ("time", "t")


#: Above this peak-to-peak level [m] a :class:`UnitsWarning` asks whether it is mm: the
#: rear axle's travel between bump and rebound stops is about 0.2 m.
MAX_LEVEL_SPAN = 1.0


class UnitsWarning(UserWarning):
    """A value no truck produces in SI units: probably mm, km/h or tonnes."""


@dataclass(frozen=True, eq=False)
class LevelSignal:
    """A level (suspension deflection) signal with its sample rate and the vehicle speed.

    Parameters
    ----------
    level : array_like, shape (N,)
        Level or deflection signal [m], uniformly sampled.
    fs : float
        Sample rate [Hz].
    speed : float or array_like, shape (N,)
        Vehicle speed [m/s], a constant or one value per sample.
    axle_load : float, optional
        Axle load [kg] (for the sprung mass of the model), when known.
    ecu_cutoff : float, optional
        Declared low-pass cut-off [Hz] of the chain that produced the signal (ECU
        filtering); the estimator refuses frequencies above it.
    resolution : float, optional
        Declared amplitude resolution [m] (quantisation step); the estimator refuses
        frequencies where the level PSD is near the quantisation noise.
    source : str
        Free-text provenance.

    Examples
    --------
    >>> import numpy as np
    >>> from truckroad_sim.estimator import LevelSignal
    >>> t = np.arange(200) / 10.0
    >>> sig = LevelSignal(1e-3 * np.sin(2 * np.pi * 1.5 * t), fs=10.0, speed=20.0)
    >>> sig.n, sig.duration
    (200, 20.0)
    >>> float(sig.speed[-1])  # a constant speed becomes one value per sample
    20.0

    Bad input is refused with the reason:

    >>> LevelSignal(np.zeros(100), fs=-10.0, speed=20.0)
    Traceback (most recent call last):
    ...
    ValueError: sample rate fs must be a positive number of Hz, got -10.0
    """

    level: NDArray[np.float64]
    fs: float
    speed: NDArray[np.float64] | float
    axle_load: float | None = None
    ecu_cutoff: float | None = None
    resolution: float | None = None
    source: str = "arrays"
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        y = np.asarray(self.level, dtype=float)
        if y.ndim != 1 or y.size < 8:
            raise ValueError(f"level must be a 1-D signal of at least 8 samples, got {y.shape}")
        if not np.all(np.isfinite(y)):
            bad = int(np.count_nonzero(~np.isfinite(y)))
            raise ValueError(f"level signal has {bad} NaN/inf samples; drop or fill them first")
        if not (self.fs > 0 and math.isfinite(self.fs)):
            raise ValueError(f"sample rate fs must be a positive number of Hz, got {self.fs!r}")
        v = np.asarray(self.speed, dtype=float)
        if v.ndim == 0:
            v = np.full(y.size, float(v))
        if v.shape != y.shape:
            raise ValueError(
                f"speed must be a scalar or one value per level sample ({y.size}), got {v.shape}"
            )
        if not np.all(np.isfinite(v)):
            raise ValueError("speed contains NaN/inf")
        if v.min() < 0:
            raise ValueError(f"speed {float(v.min()):g} m/s is negative: give speeds >= 0 m/s")
        # Unit mistakes give numbers no truck produces: say so (a level in mm comes out as
        # a class H road, km/h as a 3.6 times longer one). Warnings, not errors: synthetic
        # signals of any size are legitimate input of the linear estimator.
        hints = []
        if v.max() > MAX_SPEED:
            hints.append(f"speed up to {float(v.max()):g} m/s: is it km/h? (80 km/h = 22.2 m/s)")
        span = float(y.max() - y.min())
        if span > MAX_LEVEL_SPAN:
            hints.append(
                f"level signal spans {span:g} m, where a truck's suspension level moves "
                "within about +-0.1 m: is it in mm? give metres"
            )
        load = self.axle_load
        if load is not None and math.isfinite(load) and 0 < load < 100:
            hints.append(f"axle_load {load:g} kg: is it tonnes? (11.5 t = 11500 kg)")
        for h in hints:
            warnings.warn(f"{self.source}: {h}", UnitsWarning, stacklevel=3)
        for name in ("ecu_cutoff", "resolution", "axle_load"):
            val = getattr(self, name)
            if val is not None and not (val > 0 and math.isfinite(val)):
                raise ValueError(f"{name} must be positive (SI units) or None, got {val!r}")
        object.__setattr__(self, "level", readonly(y))
        object.__setattr__(self, "speed", readonly(v))
        object.__setattr__(self, "fs", float(self.fs))

    # ------------------------------------------------------------- properties

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.level.size)

    @property
    def duration(self) -> float:
        """Record duration ``N / fs`` [s]."""
        return self.n / self.fs

    @property
    def time(self) -> NDArray[np.float64]:
        """Sample times from 0 [s]."""
        return np.arange(self.n) / self.fs

    @property
    def distance(self) -> NDArray[np.float64]:
        """Distance travelled at each sample [m] (rectangle rule, from 0)."""
        return np.concatenate([[0.0], np.cumsum(self.speed[:-1]) / self.fs])

    @property
    def length(self) -> float:
        """Distance covered by the record [m]."""
        return float(np.sum(self.speed) / self.fs)

    @property
    def mean_speed(self) -> float:
        """Distance over duration [m/s]."""
        return self.length / self.duration

    def slice(self, i0: int, i1: int) -> LevelSignal:
        """Samples ``i0 .. i1 - 1``, same declarations."""
        return LevelSignal(
            self.level[i0:i1],
            self.fs,
            self.speed[i0:i1],
            self.axle_load,
            self.ecu_cutoff,
            self.resolution,
            self.source,
            dict(self.meta),
        )

    # --------------------------------------------------------------- adapters

    @classmethod
    def from_drive(
        cls,
        drive: Any,
        *,
        level: str | None = None,
        axle_load: float | None = None,
        ecu_cutoff: float | None = None,
        resolution: float | None = None,
    ) -> LevelSignal:
        """Adapt a Drive-like object.

        Parameters
        ----------
        drive : object
            Needs a time axis ``time`` or ``t`` [s] (uniform), ``speed`` [m/s] and a level
            signal [m]: the attribute named by ``level``, else the first of ``level_rl``,
            ``level``, ``deflection``, ``y``. A 2-D level array is rejected (name a 1-D one).
        level : str, optional
            Attribute name of the level signal.
        axle_load, ecu_cutoff, resolution : float, optional
            As in :class:`LevelSignal`; ``axle_load`` defaults to ``drive.axle_load`` or
            ``drive.meta["axle_load"]`` when present.
        """
        t = _first_attr(drive, TIME_NAMES, "time axis")
        name = level or next((n for n in LEVEL_NAMES if _has(drive, n)), None)
        if name is None:
            raise ValueError(
                f"{type(drive).__name__} has no level signal: looked for {', '.join(LEVEL_NAMES)}; "
                "pass level='attribute name'"
            )
        y = np.asarray(_get(drive, name), dtype=float)
        if y.ndim != 1:
            raise ValueError(
                f"{name} has shape {y.shape}; pass the name of a 1-D level signal (or slice the "
                "corner you want into a dict and use from_mapping)"
            )
        fs = _uniform_rate(np.asarray(t, dtype=float))
        meta = getattr(drive, "meta", {}) or {}
        if axle_load is None:
            axle_load = getattr(drive, "axle_load", None) or meta.get("axle_load")
        return cls(
            y,
            fs,
            np.asarray(_get(drive, "speed"), dtype=float),
            axle_load=None if axle_load is None else float(axle_load),
            ecu_cutoff=ecu_cutoff,
            resolution=resolution,
            source=f"{type(drive).__name__}.{name}",
        )

    @classmethod
    def from_mapping(
        cls,
        data: Mapping[str, Any],
        *,
        level: str = "level",
        speed: str = "speed",
        time: str | None = "time",
        fs: float | None = None,
        axle_load: str | float | None = None,
        ecu_cutoff: float | None = None,
        resolution: float | None = None,
    ) -> LevelSignal:
        """Adapt a mapping of time series (for example a decoded CAN log).

        Each channel is either an array on the common time axis ``data[time]``, or a
        pair ``(timestamps, values)`` of its own. Channels on their own timestamps
        (CAN messages arrive at their own rates) are resampled onto a uniform grid at
        ``fs`` (default: the level channel's median rate) by linear interpolation.

        Parameters
        ----------
        data : mapping
            The channels.
        level, speed : str
            Keys of the level [m] and speed [m/s] channels.
        time : str or None
            Key of the common time axis [s] (None when every channel has its own).
        fs : float, optional
            Output sample rate [Hz].
        axle_load : str or float, optional
            Key of an axle-load channel [kg] (its mean is used), or a value [kg].
        ecu_cutoff, resolution : float, optional
            As in :class:`LevelSignal`.
        """
        missing = [k for k in (level, speed) if k not in data]
        if missing:
            raise ValueError(
                f"mapping has no channel {', '.join(map(repr, missing))}; it has "
                f"{', '.join(map(repr, data))}"
            )
        common = None if time is None or time not in data else np.asarray(data[time], float)

        def channel(key: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            value = data[key]
            if isinstance(value, tuple) and len(value) == 2:
                return np.asarray(value[0], float), np.asarray(value[1], float)
            if common is None:
                raise ValueError(
                    f"channel {key!r} has no timestamps: give data[{time!r}] or a "
                    "(timestamps, values) pair"
                )
            arr = np.asarray(value, float)
            if arr.shape != common.shape:
                raise ValueError(f"channel {key!r} has {arr.shape} values for {common.shape} times")
            return common, arr

        t_y, y = channel(level)
        t_v, v = channel(speed)
        if fs is None:
            fs = 1.0 / float(np.median(np.diff(t_y)))
        t0, t1 = max(t_y[0], t_v[0]), min(t_y[-1], t_v[-1])
        if t1 <= t0:
            raise ValueError("the level and speed channels do not overlap in time")
        grid = t0 + np.arange(math.floor((t1 - t0) * fs) + 1) / fs
        load: float | None
        load = float(np.mean(channel(axle_load)[1])) if isinstance(axle_load, str) else axle_load
        return cls(
            np.interp(grid, t_y, y),
            fs,
            np.interp(grid, t_v, v),
            axle_load=load,
            ecu_cutoff=ecu_cutoff,
            resolution=resolution,
            source=f"mapping[{level!r}]",
        )


def _has(obj: Any, name: str) -> bool:
    if isinstance(obj, Mapping):
        return name in obj
    return hasattr(obj, name)


def _get(obj: Any, name: str) -> Any:
    return obj[name] if isinstance(obj, Mapping) else getattr(obj, name)


def _first_attr(obj: Any, names: tuple[str, ...], what: str) -> Any:
    for n in names:
        if _has(obj, n):
            return _get(obj, n)
    raise ValueError(f"{type(obj).__name__} has no {what}: looked for {', '.join(names)}")


def _uniform_rate(t: NDArray[np.float64]) -> float:
    if t.ndim != 1 or t.size < 2:
        raise ValueError("the time axis needs at least 2 samples")
    dt = np.diff(t)
    step = float(np.median(dt))
    if not step > 0 or np.max(np.abs(dt - step)) > 1e-6 * step + 1e-9:
        raise ValueError(
            "the time axis is not uniform (jitter above 1e-6 of the step); resample it first "
            "or use LevelSignal.from_mapping with (timestamps, values) pairs"
        )
    return 1.0 / step
