"""Method 2 (thesis 3.2, 4.8): band-pass RMS of the level signal, and its compensated form.

:func:`method2` is the thesis's ride index: a 4th-order Butterworth band-pass
(Matlab ``butter(4, [0.5 5] / (fs/2))``, i.e. 8 poles), applied forward-backward
(zero phase), then ``RMS = sqrt(mean(y^2))`` [m]. It is not compensated for speed or
load; it ranks roads, it does not classify them.

:func:`method2_compensated` is the further-work variant of thesis chapter 7, never
evaluated there: ``T G(s)^-1 y`` with a band-pass ``T`` whose cut-offs follow the
speed (a fixed spatial band ``[n_lo, n_hi]`` cycles/m becomes ``v [n_lo, n_hi]`` Hz)
and the inverse quarter-car for the current load. ``G`` has a double zero at
``s = 0`` and relative degree 2, so ``T / G`` is proper (realisable) for a band-pass
of order >= 2: the band-pass's zeros at the origin cancel those of ``G``. The output
estimates the road height band-passed in space, so its RMS [m] is independent of
speed and load, and for a w = 2 road it maps to an equivalent Gd(n0) and class.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike

from truckroad_sim.estimator.method1 import THESIS_BAND, EstimationError
from truckroad_sim.estimator.model import FrequencyResponse, QuarterCar
from truckroad_sim.road import N0, class_from_gd

__all__ = [
    "CompensatedResult",
    "Method2Result",
    "method2",
    "method2_compensated",
    "method2_compensated_varying",
]


@dataclass(frozen=True)
class Method2Result:
    """The band-pass RMS ride index.

    Attributes
    ----------
    rms : float
        RMS of the band-passed level signal [m].
    band : tuple of float
        Band-pass cut-offs actually used [Hz].
    order : int
        Butterworth prototype order (the band-pass has twice as many poles).
    fs : float
        Sample rate [Hz].
    n_samples : int
        Samples in the RMS.
    warnings : tuple of str
    """

    rms: float
    band: tuple[float, float]
    order: int
    fs: float
    n_samples: int
    warnings: tuple[str, ...] = ()

    def summary(self) -> str:
        """One line for the terminal."""
        w = "".join(f"\n  warning: {x}" for x in self.warnings)
        return (
            f"Method 2 (band-pass RMS index, {self.band[0]:g}-{self.band[1]:g} Hz, order "
            f"{self.order}, zero phase): {self.rms * 1e3:.3f} mm{w}"
        )


def method2(
    level: ArrayLike,
    fs: float,
    band: tuple[float, float] = (0.5, 5.0),
    order: int = 4,
    *,
    ecu_cutoff: float | None = None,
) -> Method2Result:
    """The thesis's band-pass RMS index of a level signal.

    Parameters
    ----------
    level : array_like
        Level signal [m] at ``fs``.
    fs : float
        Sample rate [Hz].
    band : tuple of float
        Cut-offs [Hz] (thesis: 0.5 and 5 Hz).
    order : int
        Butterworth prototype order (thesis: 4).
    ecu_cutoff : float, optional
        Declared low-pass cut-off of the signal chain [Hz] (only flagged: the index
        still ranks roads, thesis table 4.5, but is not comparable across chains).

    Returns
    -------
    Method2Result
        When the upper cut-off is not below the Nyquist frequency (the thesis's 5 Hz at
        10 Hz sampling), it is lowered to 0.9 of Nyquist and a warning says so.
    """
    y = np.asarray(level, dtype=float)
    lo, hi = float(band[0]), float(band[1])
    if not (0 < lo < hi):
        raise ValueError(f"band must satisfy 0 < lo < hi Hz, got {band!r}")
    if y.ndim != 1 or not np.all(np.isfinite(y)):
        raise ValueError("level must be a finite 1-D signal")
    warnings = []
    nyq = fs / 2.0
    if hi >= nyq:
        new_hi = 0.9 * nyq
        if new_hi <= lo:
            raise EstimationError(
                f"fs = {fs:g} Hz cannot carry the band {lo:g}-{hi:g} Hz (Nyquist {nyq:g} Hz)"
            )
        warnings.append(
            f"upper cut-off {hi:g} Hz is not below the Nyquist frequency {nyq:g} Hz (fs = "
            f"{fs:g} Hz); lowered to {new_hi:.3g} Hz: the index is not comparable with one at a "
            "higher sample rate"
        )
        hi = new_hi
    if ecu_cutoff is not None and ecu_cutoff < hi:
        warnings.append(
            f"the declared ECU cut-off {ecu_cutoff:g} Hz lies inside the band {lo:g}-{hi:.3g} Hz: "
            "the index still ranks roads (thesis 4.8) but is scaled differently"
        )
    sos = scipy.signal.butter(order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    pad = min(y.size - 1, 3 * round(fs / lo))
    if y.size < 3 * fs / lo:
        warnings.append(
            f"record of {y.size / fs:.3g} s is shorter than 3 periods of the lower cut-off "
            f"{lo:g} Hz"
        )
    yf = scipy.signal.sosfiltfilt(sos, y, padlen=pad)
    rms = float(np.sqrt(np.mean(yf**2)))
    return Method2Result(rms, (lo, hi), order, float(fs), int(y.size), tuple(warnings))


@dataclass(frozen=True)
class CompensatedResult:
    """Speed- and load-compensated band-pass RMS (thesis chapter 7).

    Attributes
    ----------
    rms : float
        RMS of the reconstructed, band-passed road [m].
    band_n : tuple of float
        Spatial band [cycles/m].
    band_f : tuple of float
        The same band in time at the mean speed [Hz].
    gd_n0 : float
        Equivalent Gd(n0) [m^3] of a w = 2 road with this RMS through this filter.
    iso_class : str
        Class of ``gd_n0``.
    speed, fs : float
        Mean speed [m/s], sample rate [Hz].
    realisable : bool
        Whether the causal IIR form was used (else FFT, zero phase).
    warnings : tuple of str
    """

    rms: float
    band_n: tuple[float, float]
    band_f: tuple[float, float]
    gd_n0: float
    iso_class: str
    speed: float
    fs: float
    realisable: bool
    warnings: tuple[str, ...] = ()

    @property
    def gd_n0_db(self) -> float:
        """Gd(n0) in dB re 1e-6 m^3."""
        return 10.0 * math.log10(self.gd_n0 / 1e-6)

    def summary(self) -> str:
        """A line for the terminal."""
        w = "".join(f"\n  warning: {x}" for x in self.warnings)
        return (
            f"Method 2 compensated (T G^-1 y, {self.band_n[0]:.4g}-{self.band_n[1]:.4g} cycles/m "
            f"= {self.band_f[0]:.3g}-{self.band_f[1]:.3g} Hz): road RMS {self.rms * 1e3:.3f} mm, "
            f"equivalent Gd(n0) = {self.gd_n0 * 1e6:.1f}e-6 m^3, class {self.iso_class}{w}"
        )


def method2_compensated(
    level: ArrayLike,
    fs: float,
    speed: float | ArrayLike,
    model: FrequencyResponse | None = None,
    band_n: tuple[float, float] = THESIS_BAND,
    order: int = 4,
    *,
    realisable: bool = True,
    settle: float = 3.0,
    ecu_cutoff: float | None = None,
    nyquist_fraction: float = 0.8,
) -> CompensatedResult:
    """Speed- and load-compensated Method 2: RMS of ``T G(s)^-1 y``.

    Parameters
    ----------
    level : array_like
        Level signal [m] at ``fs``.
    fs : float
        Sample rate [Hz].
    speed : float or array_like
        Speed [m/s] (its mean sets the cut-offs).
    model : FrequencyResponse, optional
        Suspension model; default the thesis :class:`QuarterCar`. The realisable form
        needs a :class:`QuarterCar` (poles and zeros); any response works with
        ``realisable=False``.
    band_n : tuple of float
        Spatial band [cycles/m] (default the thesis fit band).
    order : int
        Butterworth prototype order of ``T`` (>= 2 for ``T/G`` to be proper).
    realisable : bool
        True: causal IIR ``T/G`` (bilinear transform, band edges pre-warped), what an ECU
        could run sample by sample. False: zero-phase FFT filter with the exact responses.
    settle : float
        Periods of the lower cut-off discarded at the start (causal form) [-].
    ecu_cutoff : float, optional
        Declared low-pass of the chain [Hz]: refused if the band reaches above it.
    nyquist_fraction : float
        Refuse if the band's upper edge exceeds this fraction of Nyquist.

    Returns
    -------
    CompensatedResult
        ``gd_n0`` is calibrated with the filter's actual response for a w = 2 road
        (so a matched model gives an unbiased equivalent Gd(n0)).
    """
    y = np.asarray(level, dtype=float)
    v = float(np.mean(speed))
    if not v > 0:
        raise EstimationError(f"mean speed {v:g} m/s: the compensated index needs motion")
    model = model or QuarterCar()
    f_lo, f_hi = v * band_n[0], v * band_n[1]
    if f_hi > nyquist_fraction * fs / 2:
        raise EstimationError(
            f"the signal cannot carry the band: {band_n[0]:.4g}-{band_n[1]:.4g} cycles/m at "
            f"{v:.3g} m/s is {f_lo:.3g}-{f_hi:.3g} Hz, above {nyquist_fraction:.0%} of the "
            f"Nyquist frequency {fs / 2:g} Hz"
        )
    if ecu_cutoff is not None and f_hi > ecu_cutoff:
        raise EstimationError(
            f"the signal cannot carry the band: it reaches {f_hi:.3g} Hz at {v:.3g} m/s, above "
            f"the declared ECU cut-off {ecu_cutoff:g} Hz"
        )
    if order < 2:
        raise ValueError("order must be >= 2 for T G^-1 to be realisable")
    warnings: list[str] = []
    if realisable:
        if not isinstance(model, QuarterCar):
            raise ValueError("realisable=True needs a QuarterCar; use realisable=False for data")
        _z_t, p_t, k_t = scipy.signal.butter(
            order, [_prewarp(f_lo, fs), _prewarp(f_hi, fs)], "bandpass", analog=True, output="zpk"
        )
        _, p_g, k_g = model.zpk()
        # T has `order` zeros at s = 0; two of them cancel G's double zero.
        z = np.concatenate([np.zeros(order - 2), p_g])
        zd, pd, kd = scipy.signal.bilinear_zpk(z, p_t, k_t / k_g, fs)
        sos = scipy.signal.zpk2sos(zd, pd, kd)
        out = scipy.signal.sosfilt(sos, y)
        skip = min(y.size // 2, round(settle * fs / f_lo))
        out = out[skip:]
        w, h = scipy.signal.sosfreqz(sos, worN=8192, fs=fs)
        f_grid, h2 = w[1:], np.abs(h[1:]) ** 2
    else:
        f_fft = np.fft.rfftfreq(y.size, 1.0 / fs)
        t_mag = _butter_mag(f_fft, f_lo, f_hi, order)
        with np.errstate(divide="ignore", invalid="ignore"):
            g = model.response(f_fft)
            filt = np.where(t_mag > 0, t_mag / g, 0.0)
        filt[~np.isfinite(filt)] = 0.0
        out = np.fft.irfft(np.fft.rfft(y - y.mean()) * filt, n=y.size)
        f_grid = np.geomspace(f_lo / 50, min(f_hi * 50, fs / 2), 8192)
        h2 = _butter_mag(f_grid, f_lo, f_hi, order) ** 2 / np.abs(model.response(f_grid)) ** 2
    rms = float(np.sqrt(np.mean(out**2)))
    # Expected output variance for a w = 2 road of Gd(n0) = 1: the road PSD in time is
    # Phi_U(f) = Gd(f / v) / v, through |H G|^2 (the model's own G: matched by design).
    g_grid = np.abs(model.response(f_grid)) ** 2
    unit = float(np.trapezoid(h2 * g_grid * (f_grid / v / N0) ** -2.0 / v, f_grid))
    gd = rms**2 / unit
    return CompensatedResult(
        rms,
        (float(band_n[0]), float(band_n[1])),
        (f_lo, f_hi),
        gd,
        class_from_gd(gd).name,
        v,
        float(fs),
        realisable,
        tuple(warnings),
    )


def method2_compensated_varying(
    level: ArrayLike,
    fs: float,
    speed: ArrayLike,
    model: FrequencyResponse | None = None,
    band_n: tuple[float, float] = THESIS_BAND,
    order: int = 4,
    *,
    block: float = 400.0,
    min_speed: float = 2.0,
    ecu_cutoff: float | None = None,
    nyquist_fraction: float = 0.8,
) -> CompensatedResult:
    """Compensated Method 2 on a drive whose speed varies (accelerations, stops).

    The record is cut into blocks of ``block`` metres of distance integrated from the
    speed; each block with a mean speed of at least ``min_speed`` is filtered with
    :func:`method2_compensated` (zero-phase form, ``realisable=False``) at its own mean
    speed, and the equivalent Gd(n0) is the distance-weighted mean of the blocks' (the
    road RMS likewise, in the mean square). A constant-speed record gives the same
    road band as one :func:`method2_compensated` call, up to block-edge effects.

    Parameters
    ----------
    level, fs, model, band_n, order, ecu_cutoff, nyquist_fraction
        As in :func:`method2_compensated`.
    speed : array_like
        Speed per sample [m/s].
    block : float
        Block length [m] (default 400 m: eight periods of the thesis band's lowest
        spatial frequency 0.02 cycles/m).
    min_speed : float
        Blocks slower than this [m/s] are left out (standstill carries no road).

    Raises
    ------
    EstimationError
        When no block can be estimated (the message gives the first block's reason).
    """
    y = np.asarray(level, dtype=float)
    v = np.broadcast_to(np.asarray(speed, dtype=float), y.shape)
    d = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) / fs)])
    edges = np.searchsorted(d, np.arange(0.0, d[-1] + block, block))
    gds, rms2, weights, reasons = [], [], [], []
    for i0, i1 in itertools.pairwise(edges):
        if i1 - i0 < 16 or float(np.mean(v[i0:i1])) < min_speed:
            continue
        try:
            r = method2_compensated(
                y[i0:i1],
                fs,
                v[i0:i1],
                model,
                band_n,
                order,
                realisable=False,
                ecu_cutoff=ecu_cutoff,
                nyquist_fraction=nyquist_fraction,
            )
        except EstimationError as exc:
            reasons.append(str(exc))
            continue
        w = float(d[i1 - 1] - d[i0])
        gds.append(r.gd_n0)
        rms2.append(r.rms**2)
        weights.append(w)
    if not weights:
        raise EstimationError(
            "no block of the drive could be compensated"
            + (f": {reasons[0]}" if reasons else f" (all slower than {min_speed:g} m/s)")
        )
    w = np.asarray(weights)
    gd = float(np.sum(w * np.asarray(gds)) / np.sum(w))
    vm = float(np.mean(v[v >= min_speed])) if np.any(v >= min_speed) else float(np.mean(v))
    warnings = [
        f"speed-varying drive: {len(weights)} blocks of {block:g} m, each compensated at its "
        "own mean speed"
    ]
    if reasons:
        warnings.append(f"{len(reasons)} blocks left out: {reasons[0]}")
    return CompensatedResult(
        math.sqrt(float(np.sum(w * np.asarray(rms2)) / np.sum(w))),
        (float(band_n[0]), float(band_n[1])),
        (vm * band_n[0], vm * band_n[1]),
        gd,
        class_from_gd(gd).name,
        vm,
        float(fs),
        False,
        tuple(warnings),
    )


def _prewarp(f: float, fs: float) -> float:
    """Analog frequency [rad/s] that the bilinear transform maps onto ``f`` [Hz]."""
    return 2.0 * fs * math.tan(math.pi * f / fs)


def _butter_mag(f: ArrayLike, f_lo: float, f_hi: float, order: int) -> np.ndarray:
    """Magnitude of the analog Butterworth band-pass at ``f`` [Hz]."""
    b, a = scipy.signal.butter(
        order, [2 * math.pi * f_lo, 2 * math.pi * f_hi], "bandpass", analog=True
    )
    return np.abs(scipy.signal.freqs(b, a, worN=2 * math.pi * np.asarray(f, dtype=float))[1])
