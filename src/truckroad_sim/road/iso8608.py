"""ISO 8608 road classes, spectra and frequency bands, as data.

Conventions (ISO 8608:1995/2016):

* one-sided displacement PSD ``Gd(n) = Gd(n0) (n / n0) ** -w`` with the spatial
  frequency ``n`` in cycles/m, ``Gd`` in m^3, ``n0 = 0.1`` cycles/m, ``w = 2``;
* class geometric means ``Gd(n0) = 16 * 4**k * 1e-6`` m^3 for ``k = 0..7``
  (classes A..H), class limits at half and double the mean (+/- 3.01 dB);
* classification band 2^-6.5 .. 2^1.5 cycles/m (about 0.011 .. 2.83), the outer
  edges of the eight octave bands with centres 1/64 .. 2 cycles/m.

The angular form used by some tools, ``Gd(Omega) = Gd(n) / (2 pi)`` with
``Omega0 = 1`` rad/m, is available through :func:`angular_gd`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CLASS_NAMES",
    "ISO_BAND",
    "N0",
    "RoadClass",
    "Spectrum",
    "angular_gd",
    "band_variance",
    "class_from_gd",
    "class_table",
    "frequency_bands",
    "road_class",
]

#: Reference spatial frequency [cycles/m].
N0: float = 0.1
#: Knee of the "bent" spectrum (Wong): Omega = 1 rad/m, i.e. n = 1/(2 pi) cycles/m.
N_BENT: float = 1.0 / (2.0 * math.pi)
#: The ISO 8608 classification band [cycles/m]: outer edges of the octaves 1/64 .. 2.
ISO_BAND: tuple[float, float] = (2.0**-6.5, 2.0**1.5)
#: Class letters in order of roughness.
CLASS_NAMES: tuple[str, ...] = ("A", "B", "C", "D", "E", "F", "G", "H")


@dataclass(frozen=True)
class RoadClass:
    """One ISO 8608 class.

    Attributes
    ----------
    name : str
        Class letter ``"A"`` .. ``"H"``.
    index : int
        ``k`` in ``Gd(n0) = 16 * 4**k * 1e-6``; 0 for A.
    gd_mean : float
        Geometric mean of the class, Gd(n0) [m^3].
    gd_lower, gd_upper : float
        Class limits [m^3]: half and double the mean. A has no lower limit in the
        standard (0 here) and H no upper one (inf here); ``gd_lower`` is
        inclusive and ``gd_upper`` exclusive.
    """

    name: str
    index: int
    gd_mean: float
    gd_lower: float
    gd_upper: float

    @property
    def nominal_lower(self) -> float:
        """Half the class mean [m^3], also for class A (the band drawn in plots)."""
        return 0.5 * self.gd_mean

    @property
    def nominal_upper(self) -> float:
        """Double the class mean [m^3], also for class H (the band drawn in plots)."""
        return 2.0 * self.gd_mean


def _build_table() -> tuple[RoadClass, ...]:
    rows = []
    for k, name in enumerate(CLASS_NAMES):
        mean = 16.0 * 4.0**k * 1e-6
        lower = 0.0 if k == 0 else 0.5 * mean
        upper = math.inf if k == len(CLASS_NAMES) - 1 else 2.0 * mean
        rows.append(RoadClass(name, k, mean, lower, upper))
    return tuple(rows)


_TABLE: tuple[RoadClass, ...] = _build_table()
_BY_NAME = {c.name: c for c in _TABLE}


def class_table() -> tuple[RoadClass, ...]:
    """The eight ISO 8608 classes A..H, smoothest first."""
    return _TABLE


def road_class(name: str) -> RoadClass:
    """Look up a class by its letter (case-insensitive).

    Raises
    ------
    ValueError
        For anything but A..H, naming the allowed letters.
    """
    if not isinstance(name, str) or name.strip().upper() not in _BY_NAME:
        raise ValueError(
            f"unknown ISO 8608 road class {name!r}: use one of {', '.join(CLASS_NAMES)}, "
            "or give Gd(n0) in m^3 directly"
        )
    return _BY_NAME[name.strip().upper()]


def class_from_gd(gd_n0: float) -> RoadClass:
    """The class whose limits contain ``Gd(n0)`` [m^3] (lower limit inclusive).

    Raises
    ------
    ValueError
        If ``gd_n0`` is not a positive finite number.
    """
    g = float(gd_n0)
    if not (g > 0.0 and math.isfinite(g)):
        raise ValueError(f"Gd(n0) must be a positive finite number in m^3, got {gd_n0!r}")
    for c in _TABLE:
        if c.gd_lower <= g < c.gd_upper:
            return c
    raise AssertionError("unreachable: the class limits cover (0, inf)")


def angular_gd(gd_n: ArrayLike) -> NDArray[np.float64]:
    """Convert a PSD in m^3 per (cycle/m) to m^3 per (rad/m): divide by 2 pi."""
    return np.asarray(gd_n, dtype=float) / (2.0 * math.pi)


@dataclass(frozen=True)
class Spectrum:
    """A target road displacement spectrum.

    Parameters
    ----------
    gd_n0 : float
        Gd(n0) at n0 = 0.1 cycles/m [m^3].
    waviness : float
        Exponent ``w`` of ``Gd(n) = Gd(n0) (n/n0)^-w`` (ISO: 2). Ignored by the
        ``"bent"`` shape, which has fixed exponents.
    shape : {"iso", "bent"}
        ``"iso"``: one straight line in log-log (ISO 8608). ``"bent"``: *not ISO*,
        the bent spectrum after Wong, w = 2 below n = 1/(2 pi) cycles/m and w = 1.5
        above, continuous at the knee.
    """

    gd_n0: float
    waviness: float = 2.0
    shape: Literal["iso", "bent"] = "iso"

    def __post_init__(self) -> None:
        if not (
            isinstance(self.gd_n0, int | float) and self.gd_n0 > 0 and math.isfinite(self.gd_n0)
        ):
            raise ValueError(
                f"gd_n0 must be a positive number in m^3 (class C is 256e-6), got {self.gd_n0!r}"
            )
        if not (0.5 <= self.waviness <= 5.0):
            raise ValueError(
                f"waviness w = {self.waviness!r} is outside 0.5..5 (ISO 8608 uses 2, measured "
                "roads 1.7-3.3)"
            )
        if self.shape not in ("iso", "bent"):
            raise ValueError(f"spectrum shape {self.shape!r}: use 'iso' or 'bent'")

    @classmethod
    def from_class(
        cls, name: str, waviness: float = 2.0, shape: Literal["iso", "bent"] = "iso"
    ) -> Spectrum:
        """The class-mean spectrum of ISO class ``name`` (A..H)."""
        return cls(road_class(name).gd_mean, waviness, shape)

    @property
    def label(self) -> str:
        """Short human-readable description (units included)."""
        c = class_from_gd(self.gd_n0)
        exact = math.isclose(self.gd_n0, c.gd_mean, rel_tol=1e-12)
        head = f"class {c.name}" if exact else f"Gd(n0)={self.gd_n0 * 1e6:.4g}e-6 m^3 (in {c.name})"
        if self.shape == "bent":
            return head + ", bent w=2/1.5 (not ISO)"
        return head if self.waviness == 2.0 else head + f", w={self.waviness:g}"

    def psd(self, n: ArrayLike) -> NDArray[np.float64]:
        """One-sided PSD Gd(n) [m^3] at spatial frequencies ``n`` [cycles/m] (> 0)."""
        n = np.asarray(n, dtype=float)
        if self.shape == "bent":
            g_knee = self.gd_n0 * (N_BENT / N0) ** -2.0
            return np.where(
                n <= N_BENT, self.gd_n0 * (n / N0) ** -2.0, g_knee * (n / N_BENT) ** -1.5
            )
        return self.gd_n0 * (n / N0) ** -self.waviness

    def cumulative(self, n: ArrayLike) -> NDArray[np.float64]:
        """Antiderivative F(n) of :meth:`psd` [m^2], defined up to a constant per branch.

        ``F(b) - F(a)`` is the variance of the road between ``a`` and ``b``
        cycles/m (both on the same side of the knee for the bent shape; use
        :meth:`band_power`, which handles the knee).
        """
        n = np.asarray(n, dtype=float)
        return _power_law_antiderivative(n, self.gd_n0, N0, self.waviness)

    def band_power(self, n_lo: ArrayLike, n_hi: ArrayLike) -> NDArray[np.float64]:
        """Exact variance [m^2] between ``n_lo`` and ``n_hi`` cycles/m (element-wise)."""
        lo = np.asarray(n_lo, dtype=float)
        hi = np.asarray(n_hi, dtype=float)
        if self.shape == "iso":
            return _power_law_antiderivative(hi, self.gd_n0, N0, self.waviness) - (
                _power_law_antiderivative(lo, self.gd_n0, N0, self.waviness)
            )
        g_knee = self.gd_n0 * (N_BENT / N0) ** -2.0
        lo_a, hi_a = np.minimum(lo, N_BENT), np.minimum(hi, N_BENT)
        lo_b, hi_b = np.maximum(lo, N_BENT), np.maximum(hi, N_BENT)
        below = _power_law_antiderivative(hi_a, self.gd_n0, N0, 2.0) - (
            _power_law_antiderivative(lo_a, self.gd_n0, N0, 2.0)
        )
        above = _power_law_antiderivative(hi_b, g_knee, N_BENT, 1.5) - (
            _power_law_antiderivative(lo_b, g_knee, N_BENT, 1.5)
        )
        return below + above


def _power_law_antiderivative(
    n: NDArray[np.float64], g0: float, n_ref: float, w: float
) -> NDArray[np.float64]:
    # integral of g0 (n/n_ref)^-w dn; the w = 1 case is logarithmic.
    with np.errstate(divide="ignore"):
        if abs(w - 1.0) < 1e-12:
            return g0 * n_ref * np.log(n)
        return g0 * n_ref**w * n ** (1.0 - w) / (1.0 - w)


def band_variance(gd_n0: float, n_lo: ArrayLike, n_hi: ArrayLike, waviness: float = 2.0):
    """Variance [m^2] of a road with ``Gd(n0)`` [m^3] and waviness ``w`` in a band.

    For w = 2 this is ``Gd(n0) n0^2 (1/n_lo - 1/n_hi)``.
    """
    return Spectrum(gd_n0, waviness).band_power(n_lo, n_hi)


@dataclass(frozen=True)
class Bands:
    """A set of contiguous frequency bands.

    Attributes
    ----------
    centres, lower, upper : ndarray
        Band centres and edges [cycles/m]; centres are base-2 (2^(k/b)).
    fraction : int
        1 for octave bands, 3 for third-octave bands.
    """

    centres: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    fraction: int

    @property
    def width(self) -> NDArray[np.float64]:
        """Bandwidths ``upper - lower`` [cycles/m]."""
        return self.upper - self.lower

    def __len__(self) -> int:
        return int(self.centres.size)


def frequency_bands(
    fraction: Literal[1, 3] = 1, n_lo: float = ISO_BAND[0], n_hi: float = ISO_BAND[1]
) -> Bands:
    """Base-2 octave (``fraction=1``) or third-octave (``3``) bands [cycles/m].

    Only bands lying entirely inside ``[n_lo, n_hi]`` are returned (with a
    relative tolerance of 1e-9, so the ISO edges 2^-6.5 and 2^1.5 are inclusive).
    The default range gives the 8 ISO octaves (centres 1/64 .. 2) or the 24
    third-octaves (centres 2^(k/3), k = -19 .. 4).
    """
    if fraction not in (1, 3):
        raise ValueError(f"band fraction must be 1 (octave) or 3 (third-octave), got {fraction!r}")
    if not (0 < n_lo < n_hi):
        raise ValueError(f"need 0 < n_lo < n_hi, got n_lo={n_lo!r}, n_hi={n_hi!r} cycles/m")
    b = float(fraction)
    k_lo = math.ceil(b * math.log2(n_lo) + 0.5 - 1e-9)
    k_hi = math.floor(b * math.log2(n_hi) - 0.5 + 1e-9)
    k = np.arange(k_lo, k_hi + 1, dtype=float)
    centres = 2.0 ** (k / b)
    half = 2.0 ** (0.5 / b)
    return Bands(centres, centres / half, centres * half, int(fraction))
