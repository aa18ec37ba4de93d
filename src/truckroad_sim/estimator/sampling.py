"""Time-stamped samples of a fixed-rate sender back on a uniform grid, and gaps in them.

A level sensor read by an ECU and broadcast on a bus (or polled by a logger) arrives as
time-stamped samples: the sender's fixed period plus a few milliseconds of arbitration
and logger jitter, with frames lost or marked "not available". Interpolating those stamps
linearly onto a grid at a rate even slightly off the sender's (e.g. the median interval)
low-passes the signal; :func:`on_schedule` instead puts each sample in its slot of the
fitted schedule, so the estimator sees the values the sender sampled, and fills empty
slots by interpolation in index. :func:`gaps` and :func:`longest_common_stretch` find
the stretches where several series all have samples.

numpy only: no CAN or MuJoCo modules (the estimator must run on any logger's export).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from truckroad_sim.arrays import readonly

__all__ = ["MAX_SLOT_RESIDUAL", "Schedule", "gaps", "longest_common_stretch", "on_schedule"]

#: Largest timing residual of a sample from its slot on the fitted schedule, as a share
#: of the period, for the samples to count as a fixed-rate schedule (bus arbitration and
#: logger stamps jitter by a few ms at 100 ms).
MAX_SLOT_RESIDUAL = 0.25


@dataclass(frozen=True, eq=False)
class Schedule:
    """Samples on a uniform grid (result of :func:`on_schedule`).

    Attributes
    ----------
    t : ndarray
        Grid times [s].
    values : ndarray
        Values on the grid (the samples themselves in their slots; see ``regular``).
    fs : float
        Grid rate [Hz]: the fitted rate of the sender, or the median rate if irregular.
    missing : int
        Slots without a sample, filled by linear interpolation in index.
    longest_missing : int
        Most consecutive empty slots.
    regular : bool
        True: the stamps fit a fixed period (each within :data:`MAX_SLOT_RESIDUAL` of
        its slot). False: they do not, and the samples were linearly interpolated onto a
        grid at their median rate (which attenuates the signal towards half that rate).
    """

    t: NDArray[np.float64]
    values: NDArray[np.float64]
    fs: float
    missing: int
    longest_missing: int
    regular: bool


def on_schedule(
    t: ArrayLike, values: ArrayLike, *, max_residual: float = MAX_SLOT_RESIDUAL
) -> Schedule:
    """Put samples stamped ``t`` [s] back on their sender's fixed-rate schedule.

    Each sample's slot is its rounded step count from the first; the period [s] is the
    least-squares slope of the stamps over the slots (refined three times, so the slots
    of long records stay right). Empty slots are filled by linear interpolation in
    index. Stamps that fit no fixed period (two samples in one slot, or a residual above
    ``max_residual`` periods) are linearly interpolated onto a grid at their median rate
    instead (``regular`` False).

    Parameters
    ----------
    t : array_like, shape (N,)
        Increasing time stamps [s], N >= 2.
    values : array_like, shape (N,)
        Sample values (any unit; returned in the same).
    max_residual : float
        Largest stamp residual from its slot, in periods.

    Returns
    -------
    Schedule

    Raises
    ------
    ValueError
        If the stamps are not increasing or most of them share a stamp.

    Examples
    --------
    >>> import numpy as np
    >>> k = np.array([0, 1, 2, 4, 5])  # slot 3 lost
    >>> s = on_schedule(0.1 * k + np.array([0, 2, -1, 1, 0]) * 1e-3, 10.0 * k)
    >>> round(s.fs, 1), s.missing, s.values.tolist()
    (10.0, 1, [0.0, 10.0, 20.0, 30.0, 40.0, 50.0])
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(values, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size < 2:
        raise ValueError(f"give 1-D stamps and values of the same length >= 2, got {t.shape}")
    dt = np.diff(t)
    if np.any(dt < 0) or not np.all(np.isfinite(t)):
        raise ValueError("time stamps must be finite and non-decreasing")
    period = float(np.median(dt))
    if not period > 0:
        raise ValueError("most samples share their time stamp with another (median interval 0 s)")
    slots = None
    t0 = float(t[0])
    for _ in range(3):
        steps = np.rint(dt / period).astype(np.int64)
        if np.any(steps < 1):
            break
        k = np.concatenate([[0], np.cumsum(steps)])
        period, t0 = (float(c) for c in np.polyfit(k.astype(float), t, 1))
        slots = k
    if slots is not None and np.max(np.abs(t - (t0 + period * slots))) > max_residual * period:
        slots = None
    if slots is None:
        fs = 1.0 / float(np.median(dt))
        grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * fs)) + 1) / fs
        return Schedule(readonly(grid), readonly(np.interp(grid, t, y)), fs, 0, 0, False)
    full = np.arange(slots[-1] + 1)
    run = int(np.max(np.diff(slots))) - 1
    return Schedule(
        readonly(t0 + period * full),
        readonly(np.interp(full, slots, y)),
        1.0 / period,
        int(full.size - slots.size),
        run,
        True,
    )


def gaps(t: ArrayLike, limit: float) -> list[tuple[float, float]]:
    """``(start, stop)`` [s] of the intervals between stamps ``t`` longer than ``limit`` [s]."""
    t = np.asarray(t, dtype=float)
    k = np.flatnonzero(np.diff(t) > limit)
    return [(float(t[i]), float(t[i + 1])) for i in k]


def longest_common_stretch(
    series: Sequence[ArrayLike], max_gap: float
) -> tuple[float, float, list[tuple[int, float, float]]]:
    """The longest time span where every series has samples at most ``max_gap`` [s]
    (plus its own median interval) apart.

    Parameters
    ----------
    series : sequence of array_like
        Increasing time stamps [s] of each series.
    max_gap : float
        Longest tolerated stretch without a sample [s], beyond the series' own period.

    Returns
    -------
    start, stop : float
        The stretch [s].
    found : list of (int, float, float)
        Every gap inside the series' common span: (series index, start [s], stop [s]).

    Raises
    ------
    ValueError
        If the series do not overlap in time.
    """
    ts = [np.asarray(t, dtype=float) for t in series]
    lo, hi = max(float(t[0]) for t in ts), min(float(t[-1]) for t in ts)
    if hi <= lo:
        raise ValueError("the series do not overlap in time")
    found = [
        (i, a, b)
        for i, t in enumerate(ts)
        for a, b in gaps(t, max_gap + float(np.median(np.diff(t))))
        if b > lo and a < hi
    ]
    merged: list[list[float]] = []  # gaps of different series may overlap
    for _, a, b in sorted(found, key=lambda g: (g[1], g[2])):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    starts = [lo] + [b for _, b in merged]
    stops = [a for a, _ in merged] + [hi]
    start, stop = max(zip(starts, stops, strict=True), key=lambda ab: ab[1] - ab[0])
    return start, stop, found
