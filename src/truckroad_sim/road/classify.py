"""Ground-truth ISO 8608 classification of a road profile.

Procedure (ISO 8608 annex, with the project's choices stated):

1. Welch PSD of the height [m^3 per cycle/m], Hann window, 50 % overlap, linear
   detrend per segment; segment length chosen so the lowest octave holds enough
   lines (:func:`default_segment_length`).
2. Band averages over octave and third-octave bands: ``G_band = (1/B) sum G_i o_i``
   where ``o_i`` is the overlap of Welch line ``i``'s cell with the band (lines
   straddling an edge are split), computed exactly from the cumulative sum.
3. Fits over the bands inside the fit range (default the ISO band 2^-6.5 .. 2^1.5;
   a range beyond it extends the band sets to it): w = 2 fixed,
   ``log Gd(n0) = mean_k log(G_k (n_k/n0)^2)``; and free w, least squares in log-log.
   The class is the one whose limits contain the w = 2 Gd(n0): w is assumed (2) for
   the class, as ISO 8608 does, and fitted for the free line. On a road of waviness
   w != 2 the w = 2 level differs from its Gd(n0) by ``10 (2 - w) log10(n_g / n0)`` dB,
   n_g the geometric mean of the used band centres (2^-2.5 = 0.177 cycles/m for the
   eight ISO octaves: +1.24 dB for w = 1.5, -1.24 dB for w = 2.5); the free fit gives
   w and Gd(n0) themselves.
4. RMS per octave band ``sqrt(B G_band)`` [m].

Bands with less than one Welch line of resolution, or above the record's
Nyquist frequency, are left out of the fit with a warning saying why. A Gd(n0) more
than 12 dB above class H's mean (no road is that rough) is flagged as a likely unit
mistake (heights in mm instead of m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from truckroad_sim.road.iso8608 import (
    ISO_BAND,
    N0,
    Bands,
    class_from_gd,
    class_table,
    frequency_bands,
)
from truckroad_sim.road.profile import RoadProfile

__all__ = [
    "BandValues",
    "Classification",
    "LineFit",
    "band_average",
    "classify",
    "default_segment_length",
    "fit_line",
    "welch_psd",
]


#: Above 16 times class H's mean Gd(n0) (12 dB) no road is that rough; a class A road
#: measured in mm instead of m lands 61x above it (60 dB above its true level).
_IMPLAUSIBLE_GD: float = 16.0 * class_table()[-1].gd_mean
_H_MEAN_DB: float = 10.0 * math.log10(class_table()[-1].gd_mean / 1e-6)


def default_segment_length(length: float, dx: float, n_lo: float = ISO_BAND[0]) -> float:
    """Welch segment length [m] used by :func:`classify` by default.

    Half the record (three 50 %-overlapping segments tile it exactly), capped at
    ``16 / n_lo`` (1448 m for the ISO band: about 23 lines in the lowest octave).
    Measured on 40 seeds of 1 km class C roads at dx = 0.05 m, half the record gave
    the smallest bias (< 0.15 dB per octave) and spread (0.27 dB in the fitted
    Gd(n0)) of the choices 250 m, 409.6 m, 500 m, 819.2 m and the whole record.
    """
    n_rec = max(4, math.floor(length / dx))
    cap = math.ceil(16.0 / (n_lo * dx))
    return max(4, min(n_rec // 2, cap)) * dx


def welch_psd(
    z: ArrayLike,
    dx: float,
    segment_length: float | None = None,
    *,
    overlap: float = 0.5,
    window: str = "hann",
    detrend: Literal["linear", "constant", False] = "linear",
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One-sided Welch PSD of a spatial signal.

    Parameters
    ----------
    z : array_like
        Heights [m] (or any signal) sampled every ``dx``.
    dx : float
        Sampling interval [m].
    segment_length : float, optional
        Welch segment length [m]; default :func:`default_segment_length`.
    overlap : float
        Fraction of overlap between segments (0 .. <1).
    window : str
        Window name for :func:`scipy.signal.get_window`.
    detrend : {"linear", "constant", False}
        Per-segment detrending.

    Returns
    -------
    n : ndarray
        Spatial frequencies [cycles/m], spacing ``1 / segment_length``.
    psd : ndarray
        One-sided PSD [unit^2 per cycle/m, m^3 for heights]; integrates to the variance.
    """
    z = np.asarray(z, dtype=float)
    if z.ndim != 1 or z.size < 4:
        raise ValueError(f"need a 1-D signal of at least 4 samples, got shape {z.shape}")
    if not (dx > 0 and math.isfinite(dx)):
        raise ValueError(f"dx must be positive metres, got {dx!r}")
    bad = ~np.isfinite(z)
    if bad.any():
        raise ValueError(
            f"heights contain {int(bad.sum())} NaN or inf value(s), first at sample "
            f"{int(np.argmax(bad))} (x = {np.argmax(bad) * dx:g} m from the start); fill or cut "
            "them before classifying"
        )
    if segment_length is None:
        segment_length = default_segment_length(z.size * dx, dx)
    if not (isinstance(segment_length, int | float) and math.isfinite(segment_length)):
        raise ValueError(f"Welch segment_length must be a number of metres, got {segment_length!r}")
    nperseg = round(segment_length / dx)
    if nperseg < 4 or nperseg > z.size:
        raise ValueError(
            f"Welch segment of {segment_length:g} m ({nperseg} samples) does not fit a record of "
            f"{z.size} samples ({z.size * dx:g} m); use a segment between {4 * dx:g} and "
            f"{z.size * dx:g} m"
        )
    if not 0 <= overlap < 1:
        raise ValueError(f"overlap must be in [0, 1), got {overlap!r}")
    n, psd = scipy.signal.welch(
        z,
        fs=1.0 / dx,
        window=window,
        nperseg=nperseg,
        noverlap=round(overlap * nperseg),
        detrend=detrend,
        scaling="density",
        return_onesided=True,
    )
    return n, psd


@dataclass(frozen=True)
class BandValues:
    """PSD band averages.

    Attributes
    ----------
    bands : Bands
        The bands [cycles/m].
    psd : ndarray
        Band-averaged PSD [m^3] (NaN where the band lies outside the PSD's range).
    lines : ndarray
        Resolution of each band: bandwidth divided by the PSD line spacing.
    """

    bands: Bands
    psd: NDArray[np.float64]
    lines: NDArray[np.float64]

    @property
    def centres(self) -> NDArray[np.float64]:
        """Band centres [cycles/m]."""
        return self.bands.centres

    @property
    def variance(self) -> NDArray[np.float64]:
        """Variance in each band [m^2]."""
        return self.psd * self.bands.width

    @property
    def rms(self) -> NDArray[np.float64]:
        """RMS in each band [m]."""
        return np.sqrt(self.variance)


def band_average(n: ArrayLike, psd: ArrayLike, bands: Bands) -> BandValues:
    """Average a constant-bandwidth PSD over bands, splitting straddling lines.

    Each line ``i`` is taken to represent the cell ``[n_i - dn/2, n_i + dn/2]``
    (the DC line only its upper half). The integral of this piecewise-constant PSD
    is evaluated exactly at the band edges.

    Parameters
    ----------
    n : array_like
        Equally spaced frequencies [cycles/m], starting at 0 (as from :func:`welch_psd`).
    psd : array_like
        PSD at ``n`` [m^3].
    bands : Bands
        Bands to average over.

    Returns
    -------
    BandValues
    """
    n = np.asarray(n, dtype=float)
    psd = np.asarray(psd, dtype=float)
    dn = n[1] - n[0]
    edges = np.concatenate([[max(0.0, n[0] - 0.5 * dn)], n + 0.5 * dn])
    edges[1:-1] = 0.5 * (n[:-1] + n[1:])
    cum = np.concatenate([[0.0], np.cumsum(psd * np.diff(edges))])
    lo, hi = bands.lower, bands.upper
    inside = (lo >= edges[0]) & (hi <= edges[-1])
    power = np.interp(hi, edges, cum) - np.interp(lo, edges, cum)
    values = np.where(inside, power / bands.width, np.nan)
    return BandValues(bands, values, bands.width / dn)


@dataclass(frozen=True)
class LineFit:
    """A fitted ISO line ``Gd(n) = gd_n0 (n / n0)^-waviness``.

    Attributes
    ----------
    gd_n0 : float
        Gd(n0) [m^3] at n0 = 0.1 cycles/m.
    waviness : float
        Exponent w (fixed at 2 for the ISO fit).
    free : bool
        Whether w was fitted.
    used : ndarray of bool
        Which bands entered the fit.
    """

    gd_n0: float
    waviness: float
    free: bool
    used: NDArray[np.bool_]

    def __call__(self, n: ArrayLike) -> NDArray[np.float64]:
        """The fitted PSD [m^3] at ``n`` [cycles/m]."""
        return self.gd_n0 * (np.asarray(n, dtype=float) / N0) ** -self.waviness

    @property
    def gd_n0_db(self) -> float:
        """Gd(n0) in dB re 1e-6 m^3."""
        return 10.0 * math.log10(self.gd_n0 / 1e-6)


def fit_line(
    values: BandValues, used: ArrayLike | None = None, waviness: float | None = 2.0
) -> LineFit:
    """Fit the ISO line to band values.

    Parameters
    ----------
    values : BandValues
        Band-averaged PSD.
    used : array_like of bool, optional
        Bands to use (default: all finite, positive ones).
    waviness : float or None
        Fixed exponent (ISO: 2), or None to fit it (least squares in log-log).

    Returns
    -------
    LineFit
    """
    g = values.psd
    ok = np.isfinite(g) & (g > 0)
    used = ok if used is None else (np.asarray(used, dtype=bool) & ok)
    if not np.any(used) or (waviness is None and used.sum() < 2):
        raise ValueError(
            "no usable frequency band to fit (the record is too short or the band lies outside "
            "its frequency range); use a longer record or a narrower fit band"
        )
    logn = np.log(values.centres[used] / N0)
    logg = np.log(g[used])
    if waviness is not None:
        return LineFit(float(np.exp(np.mean(logg + waviness * logn))), float(waviness), False, used)
    slope, intercept = np.polyfit(logn, logg, 1)
    return LineFit(float(np.exp(intercept)), float(-slope), True, used)


@dataclass(frozen=True)
class Classification:
    """ISO 8608 classification of one track.

    Attributes
    ----------
    iso_class : str
        Class letter from the w = 2 fit.
    fit : LineFit
        The w = 2 fit (its ``gd_n0`` [m^3] decides the class).
    free_fit : LineFit
        The free-w fit.
    octave, third_octave : BandValues
        Band averages [m^3]; ``octave.rms`` is the RMS per octave band [m].
    n, psd : ndarray
        The Welch PSD [cycles/m, m^3].
    fit_range : tuple of float
        Frequency range of the fit [cycles/m].
    fit_bands : {"octave", "third"}
        Which band set the fits used.
    segment_length : float
        Welch segment length [m].
    length : float
        Record length [m].
    warnings : tuple of str
        Why bands were left out, and other caveats.
    """

    iso_class: str
    fit: LineFit
    free_fit: LineFit
    octave: BandValues
    third_octave: BandValues
    n: NDArray[np.float64] = field(repr=False)
    psd: NDArray[np.float64] = field(repr=False)
    fit_range: tuple[float, float]
    fit_bands: Literal["octave", "third"]
    segment_length: float
    length: float
    warnings: tuple[str, ...] = ()

    @property
    def gd_n0(self) -> float:
        """Gd(n0) of the w = 2 fit [m^3]."""
        return self.fit.gd_n0

    def to_dict(self) -> dict:
        """Plain-data summary (for JSON): class, fits, octave PSD and RMS with units."""
        return {
            "iso_class": self.iso_class,
            "gd_n0_m3": self.fit.gd_n0,
            "gd_n0_db_re_1e-6_m3": self.fit.gd_n0_db,
            "free_fit": {"gd_n0_m3": self.free_fit.gd_n0, "waviness": self.free_fit.waviness},
            "octave_centres_cycles_per_m": self.octave.centres.tolist(),
            "octave_psd_m3": _nan_to_none(self.octave.psd),
            "octave_rms_m": _nan_to_none(self.octave.rms),
            "fit_range_cycles_per_m": list(self.fit_range),
            "fit_bands": self.fit_bands,
            "welch_segment_m": self.segment_length,
            "length_m": self.length,
            "warnings": list(self.warnings),
        }

    def summary(self) -> str:
        """A short table for the terminal."""
        f, ff = self.fit, self.free_fit
        lines = [
            f"ISO 8608 class {self.iso_class}: Gd(n0) = {f.gd_n0 * 1e6:.2f}e-6 m^3 "
            f"({f.gd_n0_db:.2f} dB re 1e-6 m^3), w = 2 fit over {self.fit_bands} bands "
            f"{self.fit_range[0]:.4g}-{self.fit_range[1]:.4g} cycles/m",
            f"free fit: Gd(n0) = {ff.gd_n0 * 1e6:.2f}e-6 m^3, w = {ff.waviness:.2f}",
            f"record {self.length:.1f} m, Welch segment {self.segment_length:.1f} m",
            "octave centre [cycles/m]   PSD [m^3]     RMS [mm]",
        ]
        for c, g, r in zip(self.octave.centres, self.octave.psd, self.octave.rms, strict=True):
            lines.append(f"  {c:10.4f}              {g:10.3e}   {r * 1e3:8.3f}")
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def _nan_to_none(a: NDArray[np.float64]) -> list[float | None]:
    return [None if not np.isfinite(v) else float(v) for v in a]


def classify(
    road: RoadProfile | ArrayLike,
    dx: float | None = None,
    *,
    track: Literal["left", "right", "mean"] = "left",
    layer: Literal["total", "base"] = "total",
    fit_range: tuple[float, float] = ISO_BAND,
    fit_bands: Literal["octave", "third"] = "octave",
    segment_length: float | None = None,
) -> Classification:
    """Classify a road profile per ISO 8608.

    Parameters
    ----------
    road : RoadProfile or array_like
        A profile, or heights [m] (then ``dx`` is required).
    dx : float, optional
        Sampling interval [m] for an array input.
    track : {"left", "right", "mean"}
        Which wheel track; ``"mean"`` averages the two tracks' PSDs.
    layer : {"total", "base"}
        ``"total"``: what the tyres drive over (events included); ``"base"``: the
        stationary road without the event layer.
    fit_range : tuple of float
        Fit range [cycles/m]; only bands entirely inside it are used.
    fit_bands : {"octave", "third"}
        Band set of the fits.
    segment_length : float, optional
        Welch segment length [m]; default :func:`default_segment_length`.

    Returns
    -------
    Classification

    Examples
    --------
    A generated 1 km class C road (class mean Gd(n0) = 256e-6 m^3) classifies as C:

    >>> import math
    >>> from truckroad_sim.road import RoadSpec, classify, generate
    >>> res = classify(generate(RoadSpec.iso("C", 1000.0), seed=1))
    >>> res.iso_class
    'C'
    >>> f"{10 * math.log10(res.gd_n0 / 256e-6):+.1f} dB from the class mean"
    '+0.0 dB from the class mean'

    Heights as an array need their spacing:

    >>> road = generate(RoadSpec.iso("B", 500.0), seed=2)
    >>> classify(road.left, dx=0.05).iso_class
    'B'
    """
    for name, value, allowed in (
        ("track", track, ("left", "right", "mean")),
        ("layer", layer, ("total", "base")),
        ("fit_bands", fit_bands, ("octave", "third")),
    ):
        if value not in allowed:
            raise ValueError(f"{name} {value!r}: use {' or '.join(map(repr, allowed))}")
    lo_fit, hi_fit = (float(f) for f in fit_range)
    if not (0 < lo_fit < hi_fit < math.inf):
        raise ValueError(
            f"fit_range {tuple(fit_range)!r}: need 0 < lo < hi < inf cycles/m (the ISO band is "
            f"{ISO_BAND[0]:.4g} .. {ISO_BAND[1]:.4g})"
        )
    if isinstance(road, RoadProfile):
        dx = road.dx
        base = layer == "base"
        if track == "mean":
            signals = [road.track("left", base), road.track("right", base)]
        else:
            signals = [road.track(track, base)]
    else:
        if dx is None:
            raise ValueError("classify(array) needs dx, the sampling interval in metres")
        signals = [np.asarray(road, dtype=float)]
    length = signals[0].size * dx
    if segment_length is None:
        segment_length = default_segment_length(length, dx, min(fit_range[0], ISO_BAND[0]))
    psds = [welch_psd(s, dx, segment_length) for s in signals]
    n = psds[0][0]
    psd = np.mean([p for _, p in psds], axis=0)

    # The ISO bands, extended to a fit range reaching beyond them (as the estimator's
    # Method 1 does, so a truth and an estimate over the same fit_range use the same bands).
    lo_all, hi_all = min(ISO_BAND[0], lo_fit), max(ISO_BAND[1], hi_fit)
    octave = band_average(n, psd, frequency_bands(1, lo_all, hi_all))
    third = band_average(n, psd, frequency_bands(3, lo_all, hi_all))
    chosen = octave if fit_bands == "octave" else third
    in_range = (chosen.bands.lower >= lo_fit * (1 - 1e-9)) & (
        chosen.bands.upper <= hi_fit * (1 + 1e-9)
    )
    if not in_range.any():
        raise ValueError(
            f"fit_range {lo_fit:.4g} .. {hi_fit:.4g} cycles/m holds no whole {fit_bands} band; "
            "widen it (an octave spans a factor 2, a third-octave 2^(1/3))"
        )
    warnings = []
    lines_needed = 1.0
    # bandwidth / centre of the band set: 2^(1/2b) - 2^(-1/2b)
    width_factor = 2 ** (0.5 / chosen.bands.fraction) - 2 ** (-0.5 / chosen.bands.fraction)
    resolved = chosen.lines >= lines_needed
    finite = np.isfinite(chosen.psd)
    for c, lines, fin, rng_ok in zip(chosen.centres, chosen.lines, finite, in_range, strict=True):
        if not rng_ok:
            continue
        if not fin:
            warnings.append(
                f"band centred {c:.4g} cycles/m lies above the Nyquist frequency "
                f"{0.5 / dx:.4g} cycles/m of dx = {dx:g} m; left out of the fit"
            )
        elif lines < 1.0:
            warnings.append(
                f"band centred {c:.4g} cycles/m holds {lines:.2f} Welch lines with a "
                f"{segment_length:g} m segment; left out of the fit (it needs Welch segments "
                f"of at least {lines_needed / (c * width_factor):.0f} m, i.e. a record of "
                f"{2 * lines_needed / (c * width_factor):.0f} m with the default segments)"
            )
    used = in_range & resolved & finite
    if length < 500.0:
        warnings.append(
            f"record of {length:.0f} m is under 500 m: the thesis (section 4.6) found shorter "
            "sections give unstable estimates"
        )
    if used.any() and not np.any(chosen.psd[used] > 0):
        raise ValueError(
            "the profile is flat in the fit bands (zero PSD): it has no roughness to classify "
            "(Gd(n0) = 0 lies below every ISO class)"
        )
    fit = fit_line(chosen, used, 2.0)
    if fit.gd_n0 > _IMPLAUSIBLE_GD:
        warnings.append(
            f"Gd(n0) = {fit.gd_n0:.3g} m^3 is {fit.gd_n0_db - _H_MEAN_DB:.0f} dB above the mean "
            f"of class H, rougher than any road: are the heights in mm instead of m? (in m it "
            f"would be class {class_from_gd(fit.gd_n0 * 1e-6).name})"
        )
    free = fit_line(chosen, used, None) if used.sum() >= 2 else fit
    used_lo = float(chosen.bands.lower[used].min())
    used_hi = float(chosen.bands.upper[used].max())
    return Classification(
        class_from_gd(fit.gd_n0).name,
        fit,
        free,
        octave,
        third,
        n,
        psd,
        (used_lo, used_hi),
        fit_bands,
        float(segment_length),
        float(length),
        tuple(warnings),
    )
