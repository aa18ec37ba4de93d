"""Guards from the signal itself: what the estimator can detect without being told.

The chain's declarations (ECU cut-off, resolution) are often unknown (thesis 5.2: the
ECU's filter was not documented). These checks look at the record and the estimate:

* :func:`rolloff`: an undeclared low-pass or rate limit. The road PSD estimated over
  the usable third-octaves from the bottom of the fit band up to the highest usable
  band is compared with the ISO 8608 shape the class fit assumes (waviness w = 2):
  a first-order low-pass at ``fc`` multiplies it by ``1 / (1 + (v n / fc)^2)``. The
  cut-off that best explains the shape (least squares in dB, bands weighted by their
  Welch lines) gives the bias such a filter puts on the w = 2 fit; a bias beyond the
  configured limit refuses the estimate. A road of another waviness looks like a
  tilt, which the search absorbs only partly; the test of a 1 Hz low-pass and the ECU
  cut-off study calibrate the limit.
* :func:`quantisation_step`: the amplitude step of a quantised signal, found from the
  values themselves (all on one grid), so the noise guard works undeclared.
* :func:`nonlinearity`: the linear model's validity: excess kurtosis of the level
  (bump-stop hits and lift-off make the tails heavy), level extremes against the
  data-sheet travel, and the share of time the model predicts the tyre off the
  ground for the estimated road (Gaussian dynamic tyre force against the static load).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal
import scipy.special
import scipy.stats
from numpy.typing import ArrayLike, NDArray

from truckroad_sim.constants import GRAVITY
from truckroad_sim.estimator.model import QuarterCar
from truckroad_sim.road import ISO_BAND, N0, BandValues

__all__ = ["Rolloff", "lift_off_share", "nonlinearity", "quantisation_step", "rolloff"]

_FC_GRID = np.geomspace(0.05, 50.0, 141)


@dataclass(frozen=True)
class Rolloff:
    """The first-order low-pass that best explains the estimated road PSD's shape.

    Attributes
    ----------
    cutoff : float
        Cut-off [Hz] (inf: no roll-off explains the shape better than none).
    fit_bias_db : float
        The bias [dB] such a filter puts on the w = 2 fit over the fit band (<= 0).
    bands : int
        Bands used.
    """

    cutoff: float
    fit_bias_db: float
    bands: int


def rolloff(
    bands: BandValues, speed: float, fit_range: tuple[float, float], waviness: float = 2.0
) -> Rolloff:
    """Detect a roll-off of the estimated road PSD against the w = 2 shape.

    Parameters
    ----------
    bands : BandValues
        Band averages of the estimated road PSD [m^3] (NaN where refused); ``lines``
        weight the bands.
    speed : float
        Mean speed [m/s] (band centre ``n`` is at ``f = v n`` Hz).
    fit_range : tuple of float
        The class fit's band [cycles/m]; bands from its lower edge up are used.
    waviness : float
        The road shape assumed (the class fit's w).

    Returns
    -------
    Rolloff
    """
    c = np.asarray(bands.centres, dtype=float)
    p = np.asarray(bands.psd, dtype=float)
    w = np.asarray(bands.lines, dtype=float)
    lo = np.asarray(bands.bands.lower, dtype=float)
    hi = np.asarray(bands.bands.upper, dtype=float)
    ok = np.isfinite(p) & (p > 0) & (lo >= fit_range[0] * (1 - 1e-9)) & (w > 0)
    if np.count_nonzero(ok) < 3:
        return Rolloff(math.inf, 0.0, int(np.count_nonzero(ok)))
    x = np.log10(c[ok] / N0)
    y = 10 * np.log10(p[ok]) + 10 * waviness * x
    f = c[ok] * speed
    wt = w[ok] / np.sum(w[ok])
    in_fit = hi[ok] <= fit_range[1] * (1 + 1e-9)  # the bands the class fit uses
    best_sse, best_fc = float(np.sum(wt * (y - np.sum(wt * y)) ** 2)), math.inf
    for fc in _FC_GRID:
        yy = y + 10 * np.log10(1 + (f / fc) ** 2)
        sse = float(np.sum(wt * (yy - np.sum(wt * yy)) ** 2))
        if sse < best_sse:
            best_sse, best_fc = sse, float(fc)
    bias = -float(np.mean(10 * np.log10(1 + (f[in_fit] / best_fc) ** 2))) if in_fit.any() else 0.0
    return Rolloff(best_fc, bias, int(np.count_nonzero(ok)))


def quantisation_step(level: ArrayLike, min_share: float = 0.999) -> float | None:
    """Amplitude step [m] of a quantised signal, or None when it is not quantised.

    The smallest gap between distinct values is the candidate step; the signal is
    quantised when at least ``min_share`` of its samples lie on that grid (to 1 % of
    the step) and it has fewer distinct values than half its samples.
    """
    y = np.asarray(level, dtype=float)
    # a quick look at the first samples settles most unquantised signals (long records)
    if y.size > 40000 and np.unique(y[:20000]).size > 10000:
        return None
    u = np.unique(y)
    if u.size < 3 or u.size > y.size / 2:
        return None
    gaps = np.diff(u)
    q = float(np.min(gaps[gaps > 1e-15 * max(1.0, float(np.max(np.abs(u))))]))
    k = (y - u[0]) / q
    on_grid = np.abs(k - np.round(k)) < 0.01
    return q if float(np.mean(on_grid)) >= min_share else None


def lift_off_share(model: QuarterCar, gd_n0: float, speed: float) -> float:
    """Share of time the linear model predicts the tyre off the ground on a w = 2 road.

    The dynamic tyre force ``kt (u - x_us)`` of the quarter-car driven by a road of
    ``Gd(n) = gd_n0 (n / n0)^-2`` over the ISO band at ``speed`` [m/s] is Gaussian with
    standard deviation ``sigma``; the tyre lifts when it is below minus the static load
    ``(Ms + Mus) g``: ``P = erfc(F / (sigma sqrt 2)) / 2``.
    """
    if not (gd_n0 > 0 and speed > 0):
        return 0.0
    A, B, _, _ = model.state_space()
    n = np.geomspace(ISO_BAND[0], ISO_BAND[1], 2000)
    f = n * speed
    s = 2j * np.pi * f
    x = np.linalg.solve(s[:, None, None] * np.eye(4) - A, np.broadcast_to(B, (f.size, 4, 1)))
    h = model.kt * (1.0 - x[:, 2, 0])  # tyre force per unit road height [N/m]
    phi_n = gd_n0 * (n / N0) ** -2.0  # [m^3], per cycles/m
    var = float(np.trapezoid(np.abs(h) ** 2 * phi_n, n))
    static = (model.ms + model.mus) * GRAVITY
    return float(0.5 * scipy.special.erfc(static / math.sqrt(2.0 * var))) if var > 0 else 0.0


def nonlinearity(
    level: NDArray[np.float64],
    fs: float,
    *,
    max_kurtosis: float,
    travel: tuple[float, float] | None,
    travel_margin: float = 0.9,
) -> list[str]:
    """Reasons the record left the linear regime, from the level signal alone.

    Parameters
    ----------
    level : ndarray
        Level [m] (positive in rebound, 0 at the design height).
    fs : float
        Sample rate [Hz].
    max_kurtosis : float
        Largest plausible excess kurtosis of the level after removing the slow level
        changes (a Gaussian road through a linear suspension gives 0).
    travel : (float, float) or None
        Data-sheet travel [m] from the design height to the bump stop (compression)
        and to the rebound stop.
    travel_margin : float
        Flag extremes beyond this share of the travel.
    """
    y = np.asarray(level, dtype=float)
    reasons = []
    # slow level control and load changes are not ride: high-pass at 0.2 Hz first
    if y.size > 64 and fs > 1.0:
        sos = scipy.signal.butter(2, 0.2, "highpass", fs=fs, output="sos")
        yr = scipy.signal.sosfiltfilt(sos, y - np.mean(y))
    else:
        yr = y - np.mean(y)
    k = float(scipy.stats.kurtosis(yr, fisher=True)) if np.std(yr) > 0 else 0.0
    if k > max_kurtosis:
        reasons.append(
            f"the level's excess kurtosis is {k:.2f} (above {max_kurtosis:g}; a Gaussian road "
            "through a linear suspension gives 0): bump-stop hits, tyre lift-off or road events "
            "make the record non-linear"
        )
    if travel is not None:
        bump, rebound = travel
        lo, hi = float(np.min(y)), float(np.max(y))
        if lo < -travel_margin * bump:
            reasons.append(
                f"the level reaches {lo * 1e3:.0f} mm, beyond {travel_margin:.0%} of the "
                f"{bump * 1e3:.0f} mm travel to the bump stop: the suspension is not linear there"
            )
        if hi > travel_margin * rebound:
            reasons.append(
                f"the level reaches +{hi * 1e3:.0f} mm, beyond {travel_margin:.0%} of the "
                f"{rebound * 1e3:.0f} mm travel to the rebound stop (the wheel hangs: lift-off)"
            )
    return reasons
