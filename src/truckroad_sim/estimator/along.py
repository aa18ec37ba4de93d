"""Segment-wise estimation along a drive, and the one-call :func:`estimate`.

The drive is cut every ``step`` metres of travelled distance; each estimate combines
as many consecutive segments as needed to reach ``window`` metres (thesis 4.6: at
least about 500 m), so estimates overlap when ``window > step``. Each window is
estimated with its own mean speed (Method 1 assumes constant speed within it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from truckroad_sim.estimator.method1 import (
    EstimationError,
    Method1Config,
    Method1Result,
    method1_signal,
)
from truckroad_sim.estimator.method2 import Method2Result, method2
from truckroad_sim.estimator.model import FrequencyResponse, QuarterCar
from truckroad_sim.estimator.signals import LevelSignal
from truckroad_sim.estimator.smoothing import rts_smooth

__all__ = ["AlongResult", "Estimate", "estimate", "estimate_along", "model_for"]


def model_for(signal: LevelSignal, model: FrequencyResponse | None) -> FrequencyResponse:
    """The model to use: ``model`` if given, else the quarter-car for the signal's axle load.

    The axle load on the bus (VW) includes the axle itself, so the sprung mass per side is
    half the load minus the unsprung mass (6382 kg -> 2591 kg for the thesis truck as
    simulated here). The thesis took half the load without subtracting (section 3.1.1);
    pass ``QuarterCar.from_axle_load(load)`` explicitly for that convention.
    """
    if model is not None:
        return model
    if signal.axle_load is not None:
        return QuarterCar.from_axle_load(signal.axle_load, subtract_unsprung=True)
    return QuarterCar()


@dataclass(frozen=True)
class Estimate:
    """Method 1 and Method 2 on one record.

    Attributes
    ----------
    method1 : Method1Result or None
        None when refused outright (``method1_error`` says why).
    method2 : Method2Result
    method1_error : str
    smoothed : bool
        Whether the RTS smoother was applied first.
    """

    method1: Method1Result | None
    method2: Method2Result
    method1_error: str = ""
    smoothed: bool = False

    def summary(self) -> str:
        """Text for the terminal."""
        head = self.method1.summary() if self.method1 else f"Method 1 refused: {self.method1_error}"
        return head + "\n" + self.method2.summary()


def estimate(
    signal: LevelSignal,
    model: FrequencyResponse | None = None,
    config: Method1Config | None = None,
    *,
    smooth: bool = False,
    band: tuple[float, float] = (0.5, 5.0),
) -> Estimate:
    """Run Method 1 and Method 2 on a :class:`LevelSignal`.

    Parameters
    ----------
    signal : LevelSignal
        The record.
    model : FrequencyResponse, optional
        Default: :func:`model_for` (the quarter-car for the signal's axle load).
    config : Method1Config, optional
        Method 1 options.
    smooth : bool
        Apply the thesis's Kalman + RTS smoother first (not recommended by the thesis).
    band : tuple of float
        Method 2 band [Hz].

    Returns
    -------
    Estimate
        Method 1 (class, Gd(n0) [m^3], validity and why) and Method 2 (RMS [m]).

    Examples
    --------
    A 1 km class C road driven at 20 m/s through the thesis's quarter-car (the
    open-loop oracle, no MuJoCo), the deflection sampled at 100 Hz:

    >>> from truckroad_sim.estimator import QuarterCar, estimate
    >>> from truckroad_sim.estimator.oracle import simulate_level
    >>> from truckroad_sim.road import RoadSpec, generate
    >>> road = generate(RoadSpec.iso("C", 1000.0), seed=1)
    >>> signal = simulate_level(road, speed=20.0, fs=100.0)
    >>> est = estimate(signal, QuarterCar())
    >>> est.method1.iso_class, est.method1.valid
    ('C', True)
    >>> f"Method 2 index {est.method2.rms * 1e3:.1f} mm"
    'Method 2 index 6.2 mm'
    """
    if smooth:
        signal = LevelSignal(
            rts_smooth(signal.level),
            signal.fs,
            signal.speed,
            signal.axle_load,
            signal.ecu_cutoff,
            signal.resolution,
            signal.source + " (RTS-smoothed)",
        )
    m = model_for(signal, model)
    try:
        r1, err = method1_signal(signal, m, config), ""
    except EstimationError as exc:
        r1, err = None, str(exc)
    r2 = method2(signal.level, signal.fs, band, ecu_cutoff=signal.ecu_cutoff)
    return Estimate(r1, r2, err, smooth)


@dataclass(frozen=True)
class AlongResult:
    """Estimates along a drive, one per window.

    Attributes
    ----------
    start, stop : ndarray
        Window limits [m] of travelled distance.
    iso_class : tuple of (str or None)
        Method 1 class per window.
    gd_n0 : ndarray
        Method 1 Gd(n0) [m^3] (NaN where refused).
    valid : ndarray of bool
    index : ndarray
        Method 2 RMS index [m].
    speed : ndarray
        Mean speed per window [m/s].
    results : tuple of (Method1Result or None)
    messages : tuple of str
        Refusal reason, or the first error/warning, per window ('' when clean).
    """

    start: NDArray[np.float64]
    stop: NDArray[np.float64]
    iso_class: tuple[str | None, ...]
    gd_n0: NDArray[np.float64]
    valid: NDArray[np.bool_]
    index: NDArray[np.float64]
    speed: NDArray[np.float64]
    results: tuple[Method1Result | None, ...] = field(repr=False)
    messages: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.start.size)


def estimate_along(
    signal: LevelSignal,
    step: float = 100.0,
    window: float = 500.0,
    model: FrequencyResponse | None = None,
    config: Method1Config | None = None,
    *,
    band: tuple[float, float] = (0.5, 5.0),
) -> AlongResult:
    """Estimate every ``step`` metres over windows of consecutive segments.

    Parameters
    ----------
    signal : LevelSignal
        The drive.
    step : float
        Distance between estimates [m] (segment length).
    window : float
        Distance each estimate covers [m]: ``ceil(window / step)`` consecutive
        segments are combined (default 500 m, thesis 4.6).
    model, config : optional
        As in :func:`estimate`.
    band : tuple of float
        Method 2 band [Hz].

    Returns
    -------
    AlongResult
        Windows that cannot be estimated are kept, with the reason in ``messages``.
    """
    if not (step > 0 and window > 0):
        raise ValueError(f"step and window must be positive metres, got {step!r}, {window!r}")
    m = model_for(signal, model)
    cfg = config or Method1Config()
    k = max(1, math.ceil(window / step - 1e-9))
    s = signal.distance
    n_seg = math.floor(signal.length / step + 1e-9)
    if n_seg < k:
        raise EstimationError(
            f"the drive covers {signal.length:.0f} m, less than one window of {k} x {step:g} m"
        )
    edges = np.searchsorted(s, step * np.arange(n_seg + 1))
    starts, stops, classes, gds, valid, index, speeds, results, msgs = ([] for _ in range(9))
    for j in range(k, n_seg + 1):
        i0, i1 = int(edges[j - k]), int(edges[j])
        part = signal.slice(i0, i1)
        try:
            r = method1_signal(part, m, cfg)
            msg = (r.errors or r.warnings or ("",))[0]
        except EstimationError as exc:
            r, msg = None, str(exc)
        r2 = method2(part.level, part.fs, band)
        starts.append(step * (j - k))
        stops.append(step * j)
        classes.append(None if r is None else r.iso_class)
        gds.append(math.nan if r is None else r.gd_n0)
        valid.append(r is not None and r.valid)
        index.append(r2.rms)
        speeds.append(part.mean_speed)
        results.append(r)
        msgs.append(msg)
    return AlongResult(
        np.array(starts),
        np.array(stops),
        tuple(classes),
        np.array(gds),
        np.array(valid, dtype=bool),
        np.array(index),
        np.array(speeds),
        tuple(results),
        tuple(msgs),
    )
