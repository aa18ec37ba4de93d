"""Method 1 (thesis 3.1): the road PSD through the inverse suspension response.

``Phi_U(n) = v Phi_Y(f) / |G(i 2 pi f)|^2`` with ``n = f / v``, element-wise on the
Welch lines of the level signal; then ISO 8608 band averages (the road stage's
:func:`~truckroad_sim.road.band_average`, lines straddling a band edge split), a
w = 2 line fit over the configured band giving Gd(n0) and the class, a free-w fit,
and the RMS in one band (thesis 3.1.4) as a second classification.

Guards (each refused band carries a message saying why):

* the suspension gain ``|G|`` is more than ``min_gain_db`` below its peak (the
  inverse model would amplify noise; at low frequency ``|G| ~ (2 pi f)^2 Ms / ks``);
* the signal cannot carry the band at this speed: ``v n`` above ``nyquist_fraction``
  of ``fs / 2`` (thesis 5.1: ``f_min = 2 v n_max``), above a declared ECU low-pass
  cut-off, or near the quantisation noise of a declared resolution;
* the band holds less than ``min_lines`` Welch lines (the record is too short);
* the frequency response is unknown (outside a tabulated range).

And flags on the whole estimate: fewer than ``min_fit_bands`` usable bands (no
class), a free-fit waviness outside ``waviness_range`` (no road is that steep: an
undeclared low-pass such as the ELC's, thesis 5.2, shows up this way), a record
shorter than ``min_distance`` (thesis 4.6 advises 500 m), speed not constant.

Varying speed (accelerations, stops): with ``domain="auto"`` (default) a record whose
speed varies by more than ``max_speed_variation`` is estimated in the distance
domain: the level resampled on distance integrated from the speed, each Welch segment
inverted with the gain averaged over the speeds it was driven at. The time domain
refuses such a record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from truckroad_sim.estimator.guards import (
    lift_off_share,
    nonlinearity,
    quantisation_step,
    rolloff,
)
from truckroad_sim.estimator.model import FrequencyResponse, QuarterCar
from truckroad_sim.estimator.signals import LevelSignal
from truckroad_sim.road import (
    ISO_BAND,
    BandValues,
    LineFit,
    band_average,
    class_from_gd,
    default_segment_length,
    fit_line,
    frequency_bands,
)
from truckroad_sim.road.iso8608 import CLASS_NAMES, Bands, band_variance

__all__ = [
    "THESIS_BAND",
    "THESIS_RMS_BAND",
    "EstimationError",
    "Method1Config",
    "Method1Result",
    "RefusedBand",
    "method1",
    "method1_signal",
]

#: Thesis fit band (eq. 4.1) [cycles/m]: 0.02 .. 1/(2 pi).
THESIS_BAND: tuple[float, float] = (0.02, 1.0 / (2.0 * math.pi))
#: Thesis RMS band (eq. 4.6) [cycles/m]: 2^-3.5 .. 2^-2.5 (the octave centred on 1/8).
THESIS_RMS_BAND: tuple[float, float] = (2.0**-3.5, 2.0**-2.5)

_TOL = 1e-9


class EstimationError(ValueError):
    """The estimate was refused (the message says why)."""


@dataclass(frozen=True)
class Method1Config:
    """Options of Method 1 (defaults: the thesis's final choices).

    Parameters
    ----------
    fit_range : tuple of float
        Band of the line fit [cycles/m]; only bands entirely inside it are used.
        Thesis eq. 4.1: 0.02 .. 1/(2 pi); ISO: 2^-6.5 .. 2^1.5 (:meth:`iso`).
    fit_bands : {"third", "octave"}
        Band set of the fit. Third-octaves by default: only two whole octaves lie in
        the thesis band.
    rms_band : tuple of float
        Band of the RMS classification [cycles/m] (thesis eq. 4.6).
    segment_length : float, optional
        Welch segment length [m] (converted to time with the mean speed); default
        :func:`truckroad_sim.road.default_segment_length` of the record (half the
        record, capped at 16 / lowest frequency).
    overlap : float
        Welch overlap fraction.
    window : str
        Welch window.
    detrend : {"linear", "constant", False}
        Per-segment detrending.
    min_gain_db : float
        Refuse lines where ``|G|`` is more than this far below its peak [dB].
    nyquist_fraction : float
        Usable fraction of the Nyquist frequency (0.8: Matlab ``decimate``'s
        anti-alias filter, thesis 5.1).
    snr_db : float
        Refuse lines whose level PSD is within this of the declared quantisation
        noise ``r^2 / (6 fs)`` [dB].
    min_lines : float
        Minimum number of Welch lines per band.
    min_fit_bands : int
        Minimum number of usable bands for a class.
    min_distance : float
        Shorter records are flagged [m] (thesis 4.6: 500 m).
    waviness_range : tuple of float
        Plausible free-fit waviness; outside it the estimate is flagged (roads: 1.7-3.3).
    max_speed_variation : float
        Above this ``(max - min) / mean`` of the speed, ``domain="auto"`` estimates in
        the distance domain, and the time domain refuses (flags) the estimate.
    domain : {"auto", "time", "distance"}
        ``"time"``: Welch in time at the mean speed (the thesis's method, constant
        speed); ``"distance"``: the level resampled on distance integrated from the
        speed, each Welch segment inverted with its own speeds (accelerations, stops);
        ``"auto"``: distance when the speed varies by more than ``max_speed_variation``.
    min_speed : float
        Refuse below this mean speed [m/s].
    max_rolloff_db : float or None
        Refuse when the estimated road PSD's shape is best explained by a first-order
        low-pass that would bias the w = 2 fit by more than this [dB]
        (:func:`~truckroad_sim.estimator.guards.rolloff`; an undeclared ECU filter or
        rate limit). None disables.
    detect_quantisation : bool
        When no resolution is declared, find a quantisation step in the signal's values
        and guard against its noise floor as if declared.
    max_kurtosis : float or None
        Refuse when the level's excess kurtosis exceeds this (non-linear regime).
    travel : (float, float) or None
        Data-sheet travel [m] to the bump stop and to the rebound stop; refuse when the
        level comes within 10 % of either.
    max_lift_off : float or None
        Refuse when the quarter-car predicts the tyre off the ground more than this share
        of the time on the estimated road (the linear model no longer holds).
    max_segment_speed_variation : float
        Distance domain: refuse when the speed within one Welch segment varies by more
        than this ``(max - min) / mean``.
    on_invalid : {"flag", "raise"}
        What to do with an untrustworthy estimate: flag it (``valid = False``,
        reasons in ``errors``) or raise :class:`EstimationError`.
    """

    fit_range: tuple[float, float] = THESIS_BAND
    fit_bands: Literal["third", "octave"] = "third"
    rms_band: tuple[float, float] = THESIS_RMS_BAND
    segment_length: float | None = None
    overlap: float = 0.5
    window: str = "hann"
    detrend: Literal["linear", "constant", False] = "linear"
    min_gain_db: float = -40.0
    nyquist_fraction: float = 0.8
    snr_db: float = 10.0
    min_lines: float = 1.0
    min_fit_bands: int = 2
    min_distance: float = 500.0
    waviness_range: tuple[float, float] = (1.0, 3.5)
    max_speed_variation: float = 0.1
    domain: Literal["auto", "time", "distance"] = "auto"
    min_speed: float = 1.0
    max_rolloff_db: float | None = 1.45
    detect_quantisation: bool = True
    max_kurtosis: float | None = 2.0
    travel: tuple[float, float] | None = None
    max_lift_off: float | None = 0.005
    max_segment_speed_variation: float = 2.0
    on_invalid: Literal["flag", "raise"] = "flag"

    def __post_init__(self) -> None:
        for name in ("fit_range", "rms_band"):
            lo, hi = getattr(self, name)
            if not (0 < lo < hi):
                raise ValueError(f"{name} must satisfy 0 < lo < hi cycles/m, got {(lo, hi)!r}")
        if self.fit_bands not in ("third", "octave"):
            raise ValueError(f"fit_bands {self.fit_bands!r}: use 'third' or 'octave'")
        if not 0 < self.nyquist_fraction <= 1:
            raise ValueError(f"nyquist_fraction must be in (0, 1], got {self.nyquist_fraction!r}")
        if self.domain not in ("auto", "time", "distance"):
            raise ValueError(f"domain {self.domain!r}: use 'auto', 'time' or 'distance'")
        if self.on_invalid not in ("flag", "raise"):
            raise ValueError(f"on_invalid {self.on_invalid!r}: use 'flag' or 'raise'")
        if self.segment_length is not None and not self.segment_length > 0:
            raise ValueError(f"segment_length must be positive metres, got {self.segment_length!r}")

    @classmethod
    def thesis(cls, **kwargs) -> Method1Config:
        """The thesis's final method: third-octaves over 0.02 .. 1/(2 pi) cycles/m."""
        return cls(**kwargs)

    @classmethod
    def iso(cls, **kwargs) -> Method1Config:
        """The ISO 8608 procedure: octaves over 2^-6.5 .. 2^1.5 cycles/m."""
        return cls(**({"fit_range": ISO_BAND, "fit_bands": "octave"} | kwargs))

    @property
    def n_lo(self) -> float:
        """Lowest frequency any result needs [cycles/m]."""
        return min(self.fit_range[0], self.rms_band[0])


@dataclass(frozen=True)
class RefusedBand:
    """A band left out of the estimate, and why.

    Attributes
    ----------
    centre, lower, upper : float
        The band [cycles/m].
    fraction : int
        1 octave, 3 third-octave, 0 the RMS band.
    reason : str
        Why it was refused.
    """

    centre: float
    lower: float
    upper: float
    fraction: int
    reason: str

    def __str__(self) -> str:
        kind = {1: "octave", 3: "third-octave", 0: "RMS"}[self.fraction]
        return (
            f"{kind} band {self.lower:.4g}-{self.upper:.4g} cycles/m (centre {self.centre:.4g}) "
            f"refused: {self.reason}"
        )


@dataclass(frozen=True)
class Method1Result:
    """A Method 1 estimate.

    Attributes
    ----------
    iso_class : str or None
        Class from the w = 2 line fit (None when refused).
    fit, free_fit : LineFit or None
        The w = 2 fit (its ``gd_n0`` [m^3] decides the class) and the free-w fit.
    rms : float or None
        Road RMS in ``rms_band`` [m].
    rms_class : str or None
        Class from the RMS (the class whose w = 2 limits bracket it).
    octave, third_octave : BandValues
        Band averages of the estimated road PSD [m^3] (NaN where refused).
    refused : tuple of RefusedBand
        Every refused band (fit set, RMS band) with its reason.
    n, psd : ndarray
        Welch lines [cycles/m] and the estimated road PSD [m^3] (NaN where refused).
    f, level_psd, gain : ndarray
        The same lines in time [Hz], the level PSD [m^2/Hz] and ``|G|``.
    speed, fs, distance, segment_length : float
        Mean speed [m/s], sample rate [Hz], record length [m], Welch segment [m].
    fit_range, rms_band : tuple of float
        Bands used [cycles/m].
    fit_bands : {"third", "octave"}
    warnings : tuple of str
        Caveats that do not invalidate the estimate.
    errors : tuple of str
        Reasons the class cannot be trusted (empty when valid).
    """

    iso_class: str | None
    fit: LineFit | None
    free_fit: LineFit | None
    rms: float | None
    rms_class: str | None
    octave: BandValues
    third_octave: BandValues
    refused: tuple[RefusedBand, ...]
    n: NDArray[np.float64] = field(repr=False)
    psd: NDArray[np.float64] = field(repr=False)
    f: NDArray[np.float64] = field(repr=False)
    level_psd: NDArray[np.float64] = field(repr=False)
    gain: NDArray[np.float64] = field(repr=False)
    speed: float
    fs: float
    distance: float
    segment_length: float
    fit_range: tuple[float, float]
    rms_band: tuple[float, float]
    fit_bands: Literal["third", "octave"]
    warnings: tuple[str, ...] = ()
    errors: tuple[str, ...] = ()

    @property
    def valid(self) -> bool:
        """Whether the class can be trusted (no errors)."""
        return not self.errors and self.iso_class is not None

    @property
    def gd_n0(self) -> float:
        """Gd(n0) of the w = 2 fit [m^3] (NaN when refused)."""
        return math.nan if self.fit is None else self.fit.gd_n0

    @property
    def gd_n0_db(self) -> float:
        """Gd(n0) in dB re 1e-6 m^3 (NaN when refused)."""
        return math.nan if self.fit is None else self.fit.gd_n0_db

    @property
    def bands(self) -> BandValues:
        """The band set the fit used."""
        return self.third_octave if self.fit_bands == "third" else self.octave

    def to_dict(self) -> dict:
        """Plain-data summary (JSON-ready), SI units in the keys."""
        return {
            "iso_class": self.iso_class,
            "valid": self.valid,
            "gd_n0_m3": _num(self.gd_n0),
            "gd_n0_db_re_1e-6_m3": _num(self.gd_n0_db),
            "free_fit": None
            if self.free_fit is None
            else {"gd_n0_m3": self.free_fit.gd_n0, "waviness": self.free_fit.waviness},
            "rms_m": self.rms,
            "rms_class": self.rms_class,
            "rms_band_cycles_per_m": list(self.rms_band),
            "fit_range_cycles_per_m": list(self.fit_range),
            "fit_bands": self.fit_bands,
            "band_centres_cycles_per_m": self.bands.centres.tolist(),
            "band_psd_m3": [_num(v) for v in self.bands.psd],
            "speed_m_per_s": self.speed,
            "fs_hz": self.fs,
            "distance_m": self.distance,
            "welch_segment_m": self.segment_length,
            "refused": [str(r) for r in self.refused],
            "warnings": list(self.warnings),
            "errors": list(self.errors),
        }

    def summary(self) -> str:
        """A few lines for the terminal."""
        head = "Method 1 (road PSD via the inverse quarter-car)"
        if self.fit is None:
            lines = [f"{head}: no class"]
        else:
            lines = [
                f"{head}: class {self.iso_class}"
                + ("" if self.valid else " (NOT VALID, see errors)"),
                f"  Gd(n0) = {self.gd_n0 * 1e6:.2f}e-6 m^3 ({self.gd_n0_db:.2f} dB re 1e-6 m^3), "
                f"w = 2 fit over {int(self.fit.used.sum())} {_KIND[self.fit_bands]} bands in "
                f"{self.fit_range[0]:.4g}-{self.fit_range[1]:.4g} cycles/m",
            ]
            if self.free_fit is not None:
                lines.append(
                    f"  free fit: Gd(n0) = {self.free_fit.gd_n0 * 1e6:.2f}e-6 m^3, "
                    f"w = {self.free_fit.waviness:.2f}"
                )
        if self.rms is not None:
            lines.append(
                f"  RMS in {self.rms_band[0]:.4g}-{self.rms_band[1]:.4g} cycles/m: "
                f"{self.rms * 1e3:.3f} mm, class {self.rms_class}"
            )
        lines.append(
            f"  {self.distance:.0f} m at {self.speed:.2f} m/s, fs = {self.fs:g} Hz, "
            f"Welch segment {self.segment_length:.0f} m"
        )
        lines += [f"  refused: {r}" for r in self.refused]
        lines += [f"  warning: {w}" for w in self.warnings]
        lines += [f"  error: {e}" for e in self.errors]
        return "\n".join(lines)


_KIND = {"third": "third-octave", "octave": "octave"}


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


# ---------------------------------------------------------------------- API


def method1(
    level: ArrayLike,
    fs: float,
    speed: float | ArrayLike,
    model: FrequencyResponse | None = None,
    config: Method1Config | None = None,
    *,
    ecu_cutoff: float | None = None,
    resolution: float | None = None,
) -> Method1Result:
    """Estimate the road PSD and ISO 8608 class from a level signal (thesis Method 1).

    Parameters
    ----------
    level : array_like
        Level / suspension deflection [m], uniformly sampled at ``fs``.
    fs : float
        Sample rate [Hz].
    speed : float or array_like
        Vehicle speed [m/s], a constant or one value per sample (its mean is used).
    model : FrequencyResponse, optional
        Road height to level response; default the thesis :class:`QuarterCar`.
    config : Method1Config, optional
        Options (default: the thesis's).
    ecu_cutoff : float, optional
        Declared low-pass cut-off of the signal chain [Hz].
    resolution : float, optional
        Declared quantisation step of the signal [m].

    Returns
    -------
    Method1Result

    Raises
    ------
    EstimationError
        When the record cannot be estimated at all (standstill, too short for one
        Welch segment), or when ``config.on_invalid == "raise"`` and the estimate
        is flagged.
    """
    sig = LevelSignal(level, fs, speed, ecu_cutoff=ecu_cutoff, resolution=resolution)
    return method1_signal(sig, model, config)


def method1_signal(
    signal: LevelSignal,
    model: FrequencyResponse | None = None,
    config: Method1Config | None = None,
) -> Method1Result:
    """:func:`method1` on a :class:`LevelSignal` (its declarations included)."""
    cfg = config or Method1Config()
    model = model or QuarterCar()
    fs = signal.fs
    v = signal.mean_speed
    if not v >= cfg.min_speed:
        raise EstimationError(
            f"mean speed {v:.3g} m/s is below {cfg.min_speed:g} m/s: Method 1 maps time to "
            "space with the speed and cannot estimate a road at (near) standstill"
        )
    distance = signal.length
    warnings: list[str] = []
    errors: list[str] = []
    if signal.resolution is None and cfg.detect_quantisation:
        q = quantisation_step(signal.level)
        if q is not None:
            signal = LevelSignal(
                signal.level,
                signal.fs,
                signal.speed,
                signal.axle_load,
                signal.ecu_cutoff,
                q,
                signal.source,
                dict(signal.meta),
            )
            warnings.append(
                f"the level is quantised in steps of {q * 1e3:.3g} mm (not declared): bands "
                "near its noise floor are refused as if it were"
            )
    spread = (float(np.max(signal.speed)) - float(np.min(signal.speed))) / v
    domain = cfg.domain
    if domain == "auto":
        domain = "distance" if spread > cfg.max_speed_variation else "time"
    if distance < cfg.min_distance:
        warnings.append(
            f"record is {distance:.0f} m long, shorter than {cfg.min_distance:g} m (thesis 4.6: "
            "shorter sections give estimates that follow local road conditions)"
        )
    if domain == "distance":
        n, psd, code, f, pyy, g, seg, v_max, note = _distance_domain(signal, model, cfg)
        v = float(f[1] / n[1])
        warnings += note
        return _finish(
            n,
            psd,
            code,
            f,
            pyy,
            g,
            v,
            v_max,
            fs,
            seg,
            distance,
            cfg,
            signal,
            model,
            warnings,
            errors,
        )
    if spread > cfg.max_speed_variation:
        errors.append(
            f"speed varies by {spread:.0%} of its mean {v:.3g} m/s (max - min), more than "
            f"{cfg.max_speed_variation:.0%}: the time-domain Method 1 assumes constant speed "
            "(use domain='distance' or 'auto')"
        )

    dx = v / fs
    if cfg.segment_length is None:
        # default_segment_length in samples, rounded to an even count so that three
        # 50 %-overlapping segments tile the record as they do the road's own PSD.
        seg = default_segment_length(distance, dx, cfg.n_lo)
        nperseg = min(2 * (signal.n // 4), 2 * (round(seg / dx) // 2))
    else:
        seg = cfg.segment_length
        nperseg = round(seg / v * fs)
    if nperseg < 8 or nperseg > signal.n:
        raise EstimationError(
            f"Welch segment of {seg:g} m ({nperseg} samples at {v:.3g} m/s, {fs:g} Hz) does not "
            f"fit the record of {signal.n} samples ({distance:.0f} m)"
        )
    seg = nperseg * dx
    f, pyy = scipy.signal.welch(
        signal.level,
        fs=fs,
        window=cfg.window,
        nperseg=nperseg,
        noverlap=round(cfg.overlap * nperseg),
        detrend=cfg.detrend,
        scaling="density",
    )
    n = f / v
    with np.errstate(invalid="ignore"):
        g = np.abs(model.response(f))

    # --- per-line guards: a reason code per line, 0 = usable
    code = np.zeros(f.size, dtype=int)
    known = np.isfinite(g)
    peak = float(np.max(g[known & (f > 0)])) if np.any(known & (f > 0)) else 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        rel_db = (
            20.0 * np.log10(np.where(known, g, 1.0) / peak)
            if peak > 0
            else np.full(f.size, -np.inf)
        )
    code[rel_db < cfg.min_gain_db] = _GAIN
    if signal.resolution is not None:
        noise = signal.resolution**2 / (6.0 * fs)
        code[pyy < noise * 10.0 ** (cfg.snr_db / 10.0)] = _NOISE
    code[~known] = _UNKNOWN
    code[f == 0] = _DC
    code[f > cfg.nyquist_fraction * fs / 2.0] = _NYQUIST
    if signal.ecu_cutoff is not None:
        code[f > signal.ecu_cutoff] = _ECU
    ok = code == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        psd = np.where(ok, v * pyy / np.where(ok, g, 1.0) ** 2, np.nan)

    return _finish(
        n, psd, code, f, pyy, g, v, v, fs, seg, distance, cfg, signal, model, warnings, errors
    )


def _finish(
    n: NDArray[np.float64],
    psd: NDArray[np.float64],
    code: NDArray[np.int_],
    f: NDArray[np.float64],
    pyy: NDArray[np.float64],
    g: NDArray[np.float64],
    v: float,
    v_max: float,
    fs: float,
    seg: float,
    distance: float,
    cfg: Method1Config,
    signal: LevelSignal,
    model: FrequencyResponse,
    warnings: list[str],
    errors: list[str],
) -> Method1Result:
    """Bands, fits, RMS class and flags from the per-line road PSD (either domain)."""
    ctx = _Context(v_max, fs, seg, distance, cfg, signal)
    lo_all = min(ISO_BAND[0], cfg.fit_range[0], cfg.rms_band[0])
    hi_all = max(ISO_BAND[1], cfg.fit_range[1], cfg.rms_band[1])
    octave, oct_reasons = _bands(n, psd, code, frequency_bands(1, lo_all, hi_all), ctx)
    third, third_reasons = _bands(n, psd, code, frequency_bands(3, lo_all, hi_all), ctx)
    values, reasons = (third, third_reasons) if cfg.fit_bands == "third" else (octave, oct_reasons)

    b = values.bands
    in_range = (b.lower >= cfg.fit_range[0] * (1 - _TOL)) & (
        b.upper <= cfg.fit_range[1] * (1 + _TOL)
    )
    refused = [
        RefusedBand(
            float(b.centres[i]), float(b.lower[i]), float(b.upper[i]), b.fraction, reasons[i]
        )
        for i in np.flatnonzero(in_range)
        if reasons[i]
    ]
    usable = in_range & np.array([not r for r in reasons])
    fit = free = None
    iso_class = None
    if int(usable.sum()) < cfg.min_fit_bands or int(in_range.sum()) == 0:
        errors.append(
            f"only {int(usable.sum())} of {int(in_range.sum())} {_KIND[cfg.fit_bands]} bands in "
            f"the fit range {cfg.fit_range[0]:.4g}-{cfg.fit_range[1]:.4g} cycles/m are usable "
            f"(need {cfg.min_fit_bands}); no class" + (f": {refused[0].reason}" if refused else "")
        )
    else:
        fit = fit_line(values, usable, 2.0)
        iso_class = class_from_gd(fit.gd_n0).name
        if usable.sum() >= 2:
            free = fit_line(values, usable, None)
        if refused:
            warnings.append(
                f"{len(refused)} of {int(in_range.sum())} bands in the fit range refused; the fit "
                f"uses {int(usable.sum())} bands ({refused[-1].reason})"
            )
        if free is not None and not (
            cfg.waviness_range[0] <= free.waviness <= cfg.waviness_range[1]
        ):
            errors.append(
                f"the estimated road PSD falls with waviness w = {free.waviness:.2f} over the fit "
                f"band, outside the plausible {cfg.waviness_range[0]:g}-{cfg.waviness_range[1]:g} "
                "(roads: 1.7-3.3); the level signal is probably filtered (an undeclared ECU "
                "low-pass?) or the model does not match the vehicle"
            )

    # --- guards from the signal itself
    if fit is not None and cfg.max_rolloff_db is not None:
        ro = rolloff(third, v, cfg.fit_range)
        if ro.fit_bias_db < -cfg.max_rolloff_db:
            errors.append(
                f"the estimated road PSD rolls off against the ISO 8608 shape the class fit "
                f"assumes: a first-order low-pass at {ro.cutoff:.2g} Hz explains it best "
                f"({ro.bands} bands from {cfg.fit_range[0]:.3g} cycles/m up), which would put "
                f"the fit {ro.fit_bias_db:.1f} dB low (limit {cfg.max_rolloff_db:g} dB): an "
                "undeclared ECU low-pass or rate limit? Declare the chain's cut-off"
            )
    if cfg.max_kurtosis is not None or cfg.travel is not None:
        errors += nonlinearity(
            signal.level,
            fs,
            max_kurtosis=math.inf if cfg.max_kurtosis is None else cfg.max_kurtosis,
            travel=cfg.travel,
        )
    if fit is not None and cfg.max_lift_off is not None and isinstance(model, QuarterCar):
        share = lift_off_share(model, fit.gd_n0, v)
        if share > cfg.max_lift_off:
            errors.append(
                f"on the estimated road the model's tyre is off the ground {share:.1%} of the "
                f"time (limit {cfg.max_lift_off:.1%}): the truck is outside the linear regime "
                "the inverse model needs (lift-off)"
            )

    # --- RMS classification (thesis 3.1.4)
    rb = Bands(
        np.array([math.sqrt(cfg.rms_band[0] * cfg.rms_band[1])]),
        np.array([cfg.rms_band[0]]),
        np.array([cfg.rms_band[1]]),
        0,
    )
    rms_vals, rms_reason = _bands(n, psd, code, rb, ctx)
    rms = rms_class = None
    if rms_reason[0]:
        refused.append(RefusedBand(float(rb.centres[0]), *cfg.rms_band, 0, rms_reason[0]))
        warnings.append(f"no RMS classification: {rms_reason[0]}")
    else:
        var = float(rms_vals.variance[0])
        rms = math.sqrt(var)
        unit = float(band_variance(1.0, *cfg.rms_band))
        rms_class = class_from_gd(var / unit).name
        if iso_class is not None:
            gap = abs(CLASS_NAMES.index(rms_class) - CLASS_NAMES.index(iso_class))
            if gap > 1:
                warnings.append(
                    f"line fit (class {iso_class}) and RMS (class {rms_class}) disagree by {gap} "
                    "classes; the thesis expects them to agree"
                )

    result = Method1Result(
        iso_class=iso_class,
        fit=fit,
        free_fit=free,
        rms=rms,
        rms_class=rms_class,
        octave=octave,
        third_octave=third,
        refused=tuple(refused),
        n=n,
        psd=psd,
        f=f,
        level_psd=pyy,
        gain=g,
        speed=v,
        fs=fs,
        distance=distance,
        segment_length=seg,
        fit_range=tuple(cfg.fit_range),
        rms_band=tuple(cfg.rms_band),
        fit_bands=cfg.fit_bands,
        warnings=tuple(warnings),
        errors=tuple(errors),
    )
    if errors and cfg.on_invalid == "raise":
        raise EstimationError("; ".join(errors))
    return result


# ------------------------------------------------------------------ helpers


def _distance_domain(
    signal: LevelSignal, model: FrequencyResponse, cfg: Method1Config
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.int_],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    float,
    float,
    list[str],
]:
    """Per-line road PSD of a varying-speed record, in the distance domain.

    The level is resampled on distance integrated from the speed (standstill samples
    dropped), at the spacing ``v_ref / fs`` of the moving mean speed. Welch segments
    in distance give the level's spatial PSD ``P_k(n)`` [m^2 / (cycles/m)]; over a
    segment the suspension filtered each stretch at its own speed, so its gain is
    the window-weighted mean ``|G|^2_k(n) = sum w^2 |G(v(x) n)|^2 / sum w^2``. The road
    PSD is ``sum_k P_k / sum_k |G|^2_k`` over the segments where the line is usable
    (at constant speed exactly the time-domain estimate). A line is usable when it is
    in at least half the segments; the per-segment guards use the segment's fastest
    speed for the Nyquist and ECU limits.
    """
    fs = signal.fs
    v = np.asarray(signal.speed, dtype=float)
    t = signal.time
    d = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) / fs)])
    keep = np.concatenate([[True], np.diff(d) > 0])
    moving = keep & (v >= cfg.min_speed)
    if np.count_nonzero(moving) < 8:
        raise EstimationError(
            f"only {np.count_nonzero(moving)} samples above {cfg.min_speed:g} m/s: no road to "
            "estimate"
        )
    v_ref = float(np.mean(v[moving]))
    dx = v_ref / fs
    grid = np.arange(0.0, d[keep][-1], dx)
    yx = np.interp(grid, d[keep], signal.level[keep])
    vx = np.interp(np.interp(grid, d[keep], t[keep]), t, v)
    length = float(grid[-1]) if grid.size else 0.0
    if cfg.segment_length is None:
        seg = default_segment_length(length, dx, cfg.n_lo)
        nper = min(2 * (grid.size // 4), 2 * (round(seg / dx) // 2))
    else:
        nper = 2 * (round(cfg.segment_length / dx) // 2)
    if nper < 8 or nper > grid.size:
        raise EstimationError(
            f"Welch segment of {nper} samples ({nper * dx:.0f} m) does not fit the record of "
            f"{length:.0f} m"
        )
    step = max(1, nper - round(cfg.overlap * nper))
    win = scipy.signal.get_window(cfg.window, nper)
    u = float(np.sum(win**2))
    n = np.fft.rfftfreq(nper, dx)
    scale = np.full(n.size, 2.0)
    scale[0] = 1.0
    if nper % 2 == 0:
        scale[-1] = 1.0
    f_peak = np.geomspace(1e-2, fs / 2, 4000)
    with np.errstate(invalid="ignore"):
        gp = np.abs(model.response(f_peak))
    peak2 = float(np.nanmax(gp)) ** 2 if np.any(np.isfinite(gp)) else 0.0
    sub = max(1, nper // 64)
    w2 = win[::sub] ** 2
    p_sum = np.zeros(n.size)
    g_sum = np.zeros(n.size)
    used = np.zeros(n.size)
    votes = np.zeros((n.size, 7))
    segs = 0
    spreads = []
    for i0 in range(0, grid.size - nper + 1, step):
        vs = vx[i0 : i0 + nper]
        if float(np.mean(vs)) < cfg.min_speed:
            continue
        segs += 1
        spreads.append((float(np.max(vs)) - float(np.min(vs))) / float(np.mean(vs)))
        y = (
            scipy.signal.detrend(yx[i0 : i0 + nper], type=cfg.detrend)
            if cfg.detrend
            else yx[i0 : i0 + nper]
        )
        p = scale * np.abs(np.fft.rfft(y * win)) ** 2 * dx / u
        with np.errstate(invalid="ignore"):
            gg = np.abs(model.response(vs[::sub, None] * n[None, :])) ** 2
        g2 = np.sum(w2[:, None] * gg, axis=0) / np.sum(w2)
        code = np.zeros(n.size, dtype=int)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel_db = 10.0 * np.log10(g2 / peak2) if peak2 > 0 else np.full(n.size, -np.inf)
        code[~(rel_db >= cfg.min_gain_db)] = _GAIN
        if signal.resolution is not None:
            noise = float(np.mean(vs)) * signal.resolution**2 / (6.0 * fs)
            code[p < noise * 10.0 ** (cfg.snr_db / 10.0)] = _NOISE
        code[~np.isfinite(g2)] = _UNKNOWN
        code[n == 0] = _DC
        vmax = float(np.max(vs))
        code[
            (n * vmax > cfg.nyquist_fraction * fs / 2.0) | (n > cfg.nyquist_fraction / (2 * dx))
        ] = _NYQUIST
        if signal.ecu_cutoff is not None:
            code[n * vmax > signal.ecu_cutoff] = _ECU
        ok = code == 0
        p_sum += np.where(ok, p, 0.0)
        g_sum += np.where(ok, g2, 0.0)
        used += ok
        votes[np.arange(n.size), code] += 1
    if segs == 0:
        raise EstimationError(f"no Welch segment moves faster than {cfg.min_speed:g} m/s")
    usable = used >= 0.5 * segs
    code = np.zeros(n.size, dtype=int)
    for i in np.flatnonzero(~usable):
        bad = [c for c in _PRIORITY if votes[i, c] > 0]
        code[i] = bad[0] if bad else _GAIN
    with np.errstate(divide="ignore", invalid="ignore"):
        psd = np.where(usable, p_sum / g_sum, np.nan)
        pbar = np.where(used > 0, p_sum / np.maximum(used, 1), np.nan)
        gbar = np.sqrt(np.where(used > 0, g_sum / np.maximum(used, 1), np.nan))
    note = [
        f"distance-domain Method 1: speed {float(np.min(v)):.3g}-{float(np.max(v)):.3g} m/s, "
        f"level resampled on distance at {dx:.3g} m, {segs} Welch segments of "
        f"{nper * dx:.0f} m, gain averaged over each segment's speeds"
    ]
    if spreads and max(spreads) > cfg.max_segment_speed_variation:
        raise EstimationError(
            f"speed varies by {max(spreads):.0%} within one Welch segment (limit "
            f"{cfg.max_segment_speed_variation:.0%}): too much speed variation for the "
            "segment-mean gain; estimate shorter sections"
        )
    if spreads and max(spreads) > 0.5:
        note.append(
            f"speed varies by up to {max(spreads):.0%} within one Welch segment: the "
            "segment-mean gain is a first-order correction there"
        )
    v_max = float(np.max(vx))
    return n, psd, code, n * v_ref, pbar / v_ref, gbar, nper * dx, v_max, note


_DC, _GAIN, _NYQUIST, _ECU, _NOISE, _UNKNOWN = 1, 2, 3, 4, 5, 6


@dataclass(frozen=True)
class _Context:
    v: float
    fs: float
    seg: float
    distance: float
    cfg: Method1Config
    signal: LevelSignal


def _reason(code: int, f_hi: float, ctx: _Context) -> str:
    v, fs, cfg = ctx.v, ctx.fs, ctx.cfg
    if code == _NYQUIST:
        return (
            f"the signal cannot carry it: at {v:.3g} m/s it needs f = v n up to {f_hi:.3g} Hz, "
            f"above {cfg.nyquist_fraction:.0%} of the Nyquist frequency {fs / 2:.3g} Hz "
            f"(fs = {fs:g} Hz; it needs fs >= {2 * f_hi / cfg.nyquist_fraction:.3g} Hz)"
        )
    if code == _ECU:
        return (
            f"the signal cannot carry it: at {v:.3g} m/s it needs f = v n up to {f_hi:.3g} Hz, "
            f"above the declared ECU filter cut-off {ctx.signal.ecu_cutoff:g} Hz"
        )
    if code == _GAIN:
        return (
            f"the suspension gain |G| is more than {-cfg.min_gain_db:g} dB below its peak there "
            "(the inverse model would amplify noise and model error)"
        )
    if code == _NOISE:
        r = ctx.signal.resolution or 0.0
        return (
            f"the level PSD is within {cfg.snr_db:g} dB of the quantisation noise of the "
            f"declared resolution {r * 1e3:g} mm at fs = {fs:g} Hz"
        )
    if code == _UNKNOWN:
        return "the frequency response is unknown there (outside the tabulated range)"
    return "it contains the DC line (Welch segment too short)"


def _bands(
    n: NDArray[np.float64],
    psd: NDArray[np.float64],
    code: NDArray[np.int_],
    bands: Bands,
    ctx: _Context,
) -> tuple[BandValues, list[str]]:
    """Band averages of the usable lines, NaN and a reason where a band is refused."""
    ok = code == 0
    vals = band_average(n, np.where(ok, psd, 0.0), bands)
    cover = band_average(n, ok.astype(float), bands).psd
    dn = n[1] - n[0]
    reasons: list[str] = []
    for i in range(len(bands)):
        lo, hi = float(bands.lower[i]), float(bands.upper[i])
        if hi > n[-1] + 0.5 * dn:
            f_hi = hi * ctx.v
            reasons.append(_reason(_NYQUIST, f_hi, ctx))
        elif vals.lines[i] < ctx.cfg.min_lines:
            reasons.append(
                f"it holds only {vals.lines[i]:.2g} Welch lines (segment {ctx.seg:.0f} m, record "
                f"{ctx.distance:.0f} m): the record is too short for it"
            )
        elif not cover[i] >= 1.0 - 1e-9:
            touched = code[(n + 0.5 * dn > lo) & (n - 0.5 * dn < hi)]
            bad = sorted(set(touched[touched != 0].tolist()), key=_PRIORITY.index)
            reasons.append("; ".join(_reason(c, hi * ctx.v, ctx) for c in bad[:1]))
        else:
            reasons.append("")
    refused = np.array([bool(r) for r in reasons])
    masked = np.where(refused, np.nan, vals.psd)
    return BandValues(bands, masked, vals.lines), reasons


_PRIORITY = [_ECU, _NYQUIST, _UNKNOWN, _GAIN, _NOISE, _DC]
