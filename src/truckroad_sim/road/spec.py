"""Road specifications: frozen dataclasses that say what road to generate.

A :class:`RoadSpec` is a route of :class:`Segment` s (each with its own
spectrum and length), a sampling interval, the generated frequency band, the
wheel-track geometry and coherence model, the generation method, an optional
non-Gaussian (Laplace) model and a layer of localised :class:`Pothole` and
:class:`Bump` events. All lengths in metres, spatial frequencies in cycles/m,
Gd in m^3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from truckroad_sim.road.iso8608 import ISO_BAND, Spectrum, road_class

__all__ = [
    "Bump",
    "Coherence",
    "Event",
    "Laplace",
    "Pothole",
    "RoadSpec",
    "Segment",
    "event_layer",
]

#: Default lowest generated frequency [cycles/m]: half an octave below the ISO band (128 m).
DEFAULT_N_MIN = 2.0**-7
#: Default highest generated frequency [cycles/m]: the top of the ISO band (0.35 m).
DEFAULT_N_MAX = ISO_BAND[1]


@dataclass(frozen=True)
class Segment:
    """A stretch of road with one stationary spectrum.

    Give either ``iso_class`` (the class-mean Gd(n0)) or ``gd_n0``.

    Parameters
    ----------
    length : float
        Segment length [m].
    iso_class : str, optional
        ISO 8608 class letter A..H.
    gd_n0 : float, optional
        Gd(n0) [m^3] at n0 = 0.1 cycles/m.
    waviness : float
        Exponent w (2 = ISO).
    shape : {"iso", "bent"}
        ``"bent"`` is the non-ISO w = 2 / 1.5 spectrum with its knee at 1/(2 pi) cycles/m.
    """

    length: float
    iso_class: str | None = None
    gd_n0: float | None = None
    waviness: float = 2.0
    shape: Literal["iso", "bent"] = "iso"

    def __post_init__(self) -> None:
        if not (self.length > 0 and math.isfinite(self.length)):
            raise ValueError(
                f"segment length must be a positive number of metres, got {self.length!r}"
            )
        if (self.iso_class is None) == (self.gd_n0 is None):
            raise ValueError(
                "a segment needs exactly one of iso_class (A..H) or gd_n0 (m^3), "
                f"got iso_class={self.iso_class!r}, gd_n0={self.gd_n0!r}"
            )
        if self.iso_class is not None:
            road_class(self.iso_class)  # raises with the allowed letters
        self.spectrum  # validates gd_n0, waviness and shape  # noqa: B018

    @property
    def spectrum(self) -> Spectrum:
        """The segment's target spectrum."""
        gd = road_class(self.iso_class).gd_mean if self.iso_class is not None else self.gd_n0
        return Spectrum(float(gd), self.waviness, self.shape)


@dataclass(frozen=True)
class Coherence:
    """Coherence between the left and right wheel tracks, per spectral line.

    The right track's line is ``Z_R = gamma Z_L + sqrt(1 - gamma^2) Z_ind`` with an
    independent ``Z_ind``, so both tracks keep the target PSD and their
    magnitude-squared coherence is ``gamma(n)^2``.

    Models (``B`` = track width [m], ``n`` in cycles/m):

    * ``"bormann"`` (default; the Ammon/Bormann family that fits measured roads
      best): ``gamma(n) = [1 + (n B^a / p)^wc]^(-q)``. The default parameters
      (a = 0.8, p = 0.2 cycles/m, wc = 2, q = 0.5) are an engineering fit [E]:
      gamma 0.93 at 0.05, 0.71 at 0.125 and 0.24 at 0.5 cycles/m for B = 1.82 m.
    * ``"exponential"``: ``gamma(n) = exp(-alpha n B)``.
    * ``"identical"``: gamma = 1 (both tracks the same).
    * ``"independent"``: gamma = 0.
    """

    model: Literal["bormann", "exponential", "identical", "independent"] = "bormann"
    a: float = 0.8
    p: float = 0.2
    wc: float = 2.0
    q: float = 0.5
    alpha: float = 1.0

    def __post_init__(self) -> None:
        if self.model not in ("bormann", "exponential", "identical", "independent"):
            raise ValueError(
                f"coherence model {self.model!r}: use 'bormann', 'exponential', 'identical' "
                "or 'independent'"
            )
        for name in ("p", "wc", "q", "alpha"):
            if not getattr(self, name) > 0:
                raise ValueError(
                    f"coherence parameter {name} must be positive, got {getattr(self, name)!r}"
                )

    def gamma(self, n: ArrayLike, track_width: float) -> NDArray[np.float64]:
        """Coherence amplitude gamma(n) in [0, 1] at ``n`` [cycles/m] for a track width [m]."""
        n = np.abs(np.asarray(n, dtype=float))
        if self.model == "identical":
            return np.ones_like(n)
        if self.model == "independent":
            return np.zeros_like(n)
        if self.model == "exponential":
            return np.exp(-self.alpha * n * track_width)
        return (1.0 + (n * track_width**self.a / self.p) ** self.wc) ** (-self.q)


@dataclass(frozen=True)
class Laplace:
    """Non-Gaussian road after Bogsjo, Johannesson and Rychlik (Laplace moving average).

    The white input of the spectral shaping is scaled by ``sqrt(R)`` over blocks
    of ``block_length``, with ``R ~ Gamma(shape = 1/nu, scale = nu)`` (mean 1,
    variance nu) drawn per block and shared by both tracks. The PSD is unchanged
    (E[R] = 1); the band-passed profile has kurtosis about ``3 (1 + nu)`` when the
    block is long against the band's correlation length.

    Parameters
    ----------
    nu : float
        Variance of the gamma-distributed variance factor (0 = Gaussian). Bogsjo et
        al. report values of order 0.5-2 on measured Swedish roads.
    block_length : float
        Length over which one variance factor holds [m].
    """

    nu: float = 1.0
    block_length: float = 20.0

    def __post_init__(self) -> None:
        if not (self.nu > 0 and math.isfinite(self.nu)):
            raise ValueError(f"Laplace nu must be positive (0 would be Gaussian), got {self.nu!r}")
        if not self.block_length > 0:
            raise ValueError(
                f"Laplace block_length must be positive metres, got {self.block_length!r}"
            )

    @property
    def kurtosis(self) -> float:
        """Kurtosis of a band-passed profile (non-excess; Gaussian = 3)."""
        return 3.0 * (1.0 + self.nu)


@dataclass(frozen=True)
class Pothole:
    """A sharp-edged hole (thesis figure 4.1), added on top of the base road.

    Parameters
    ----------
    position : float
        Start of the hole along the road [m].
    length : float
        Length of the hole [m].
    depth : float
        Depth [m] (positive).
    track : {"left", "right", "both"}
        Which wheel track the hole is in.
    edge : float
        Length of a linear ramp at each edge [m]; 0 = a sharp step.
    """

    position: float
    length: float
    depth: float
    track: Literal["left", "right", "both"] = "left"
    edge: float = 0.0
    kind: Literal["pothole"] = "pothole"

    def __post_init__(self) -> None:
        _check_event(self, self.depth, "depth")

    def shape(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Height of the event layer at ``x`` [m] (non-positive)."""
        return -self.depth * _plateau(x, self.position, self.length, self.edge)


@dataclass(frozen=True)
class Bump:
    """A bump (speed bump, frost heave), added on top of the base road.

    Parameters
    ----------
    position : float
        Start of the bump along the road [m].
    length : float
        Length of the bump [m].
    height : float
        Height [m] (positive).
    track : {"left", "right", "both"}
        Which wheel track the bump is in.
    profile : {"cosine", "trapezoid"}
        ``"cosine"``: (1 - cos) / 2 over the length; ``"trapezoid"``: ramps of
        ``edge`` at both ends.
    edge : float
        Ramp length of the trapezoid [m].
    """

    position: float
    length: float
    height: float
    track: Literal["left", "right", "both"] = "both"
    profile: Literal["cosine", "trapezoid"] = "cosine"
    edge: float = 0.5
    kind: Literal["bump"] = "bump"

    def __post_init__(self) -> None:
        _check_event(self, self.height, "height")

    def shape(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Height of the event layer at ``x`` [m] (non-negative)."""
        if self.profile == "cosine":
            u = np.clip((x - self.position) / self.length, 0.0, 1.0)
            return self.height * 0.5 * (1.0 - np.cos(2.0 * np.pi * u))
        return self.height * _plateau(x, self.position, self.length, self.edge)


Event = Pothole | Bump


def event_layer(events: tuple[Pothole | Bump, ...], n: int, dx: float, x0: float = 0.0):
    """The event layer [m], shape (2, n) (rows left, right), on the grid ``x0 + i dx``."""
    out = np.zeros((2, n))
    for ev in events:
        j0 = max(0, math.floor((ev.position - x0) / dx))
        j1 = min(n, math.ceil((ev.position + ev.length - x0) / dx) + 1)
        if j1 <= j0:
            continue
        layer = ev.shape(x0 + dx * np.arange(j0, j1))
        if ev.track in ("left", "both"):
            out[0, j0:j1] += layer
        if ev.track in ("right", "both"):
            out[1, j0:j1] += layer
    return out


#: Largest pothole depth or bump height [m]: deeper is no road event but a unit mistake
#: (mm for m), and beyond the wheel travel the vehicle model is made for.
EVENT_SIZE_MAX = 0.5


def _check_event(ev: Pothole | Bump, size: float, what: str) -> None:
    name = type(ev).__name__.lower()
    if not (math.isfinite(ev.position) and ev.position >= 0):
        raise ValueError(f"{name} position must be >= 0 m, got {ev.position!r}")
    if not ev.length > 0:
        raise ValueError(f"{name} length must be positive metres, got {ev.length!r}")
    if not (size > 0 and math.isfinite(size)):
        raise ValueError(f"{name} {what} must be a positive number of metres, got {size!r}")
    if size > EVENT_SIZE_MAX:
        raise ValueError(
            f"{name} {what} {size!r} m is above {EVENT_SIZE_MAX:g} m: give metres "
            "(a 50 mm pothole is depth = 0.05)"
        )
    if ev.edge < 0 or 2 * ev.edge > ev.length:
        raise ValueError(
            f"{name} edge ramp {ev.edge!r} m must be between 0 and half the length "
            f"({ev.length / 2:g} m)"
        )


def _plateau(
    x: NDArray[np.float64], start: float, length: float, edge: float
) -> NDArray[np.float64]:
    # 1 on [start + edge, start + length - edge], linear ramps of `edge`, 0 outside;
    # edge = 0 gives the sharp-edged step of the thesis's hole.
    if edge == 0.0:
        return ((x >= start) & (x < start + length)).astype(float)
    up = np.clip((x - start) / edge, 0.0, 1.0)
    down = np.clip((start + length - x) / edge, 0.0, 1.0)
    return np.minimum(up, down)


@dataclass(frozen=True)
class RoadSpec:
    """Everything that defines a generated road (the seed excepted).

    Parameters
    ----------
    segments : tuple of Segment
        The route, in driving order. Heights are continuous at every change: the
        two neighbouring realisations are crossfaded power-complementarily (cos/sin
        weights) over ``transition`` metres centred on the change.
    dx : float
        Sampling interval [m]. Its Nyquist frequency 1/(2 dx) must exceed ``n_max``.
    n_min, n_max : float
        Generated band [cycles/m]; no content outside it (the shaping-filter method
        has a first-order corner at ``n_min`` and content up to Nyquist instead).
    track_width : float
        Distance between the left and right wheel tracks [m] (1.82 m: rear dual
        centres of the project truck).
    coherence : Coherence
        Left/right coherence model.
    method : {"random", "deterministic", "shaping"}
        ``"random"`` (default): exact stationary Gaussian realisation, inverse FFT
        with Rayleigh amplitudes (complex Gaussian lines). ``"deterministic"``: line
        amplitudes fixed at sqrt(PSD), random phases only (a "too perfect" spectrum;
        coherence approximate). ``"shaping"``: first-order shaping filter (AR(1),
        streamable), exactly w = 2 only well above its corner ``n_min``; needs w = 2.
    laplace : Laplace, optional
        Non-Gaussian variance modulation; Gaussian when omitted.
    events : tuple of Pothole or Bump
        Localised events, a separate layer added to the base road.
    transition : float
        Crossfade length at segment changes [m].

    Examples
    --------
    One class, one length (the common case):

    >>> from truckroad_sim.road import RoadSpec, Segment
    >>> spec = RoadSpec.iso("C", 1000.0)
    >>> spec.n_samples, spec.dx
    (20000, 0.05)

    A route of two classes, crossfaded over 20 m at the change:

    >>> route = RoadSpec((Segment(500.0, "B"), Segment(500.0, gd_n0=1e-3)))
    >>> [s.spectrum.gd_n0 for s in route.segments]
    [6.4e-05, 0.001]
    """

    segments: tuple[Segment, ...]
    dx: float = 0.05
    n_min: float = DEFAULT_N_MIN
    n_max: float = DEFAULT_N_MAX
    track_width: float = 1.82
    coherence: Coherence = field(default_factory=Coherence)
    method: Literal["random", "deterministic", "shaping"] = "random"
    laplace: Laplace | None = None
    events: tuple[Pothole | Bump, ...] = ()
    transition: float = 20.0

    def __post_init__(self) -> None:
        if not isinstance(self.segments, tuple) or len(self.segments) == 0:
            raise ValueError(
                "a road needs at least one segment: give segments=(Segment(length, iso_class='C'),)"
            )
        if not (self.dx > 0 and math.isfinite(self.dx)):
            raise ValueError(f"dx must be a positive number of metres, got {self.dx!r}")
        if not (0 < self.n_min < self.n_max):
            raise ValueError(
                f"need 0 < n_min < n_max, got n_min={self.n_min!r}, n_max={self.n_max!r} cycles/m"
            )
        nyquist = 0.5 / self.dx
        if self.n_max >= nyquist:
            raise ValueError(
                f"dx = {self.dx:g} m is too coarse for n_max = {self.n_max:g} cycles/m: its "
                f"Nyquist frequency is {nyquist:g} cycles/m; use dx < {0.5 / self.n_max:.4g} m "
                f"(0.05 m is usual) or lower n_max"
            )
        if self.track_width <= 0:
            raise ValueError(f"track_width must be positive metres, got {self.track_width!r}")
        if len(self.segments) > 1 and not self.transition >= 2 * self.dx:
            raise ValueError(
                f"transition = {self.transition!r} m: a route of several segments needs a "
                f"crossfade of at least 2 dx = {2 * self.dx:g} m (splicing independent "
                "segments would put steps in the road); 20 m is the default"
            )
        if self.method not in ("random", "deterministic", "shaping"):
            raise ValueError(f"method {self.method!r}: use 'random', 'deterministic' or 'shaping'")
        min_len = 20 * self.dx
        for i, s in enumerate(self.segments):
            if s.length < min_len:
                raise ValueError(
                    f"segment {i} is {s.length:g} m long, under 20 samples at dx = {self.dx:g} m; "
                    f"make it at least {min_len:g} m"
                )
            inner = (i > 0) + (i < len(self.segments) - 1)
            if inner and s.length < inner * self.transition / 2 + self.dx:
                raise ValueError(
                    f"segment {i} ({s.length:g} m) is shorter than its crossfade transitions "
                    f"({self.transition:g} m each, half inside the segment); lengthen it or "
                    "reduce transition"
                )
            if self.method == "shaping" and (s.waviness != 2.0 or s.shape != "iso"):
                raise ValueError(
                    f"segment {i}: the shaping-filter method only produces w = 2 ISO spectra; "
                    "use method='random' for other waviness or the bent shape"
                )
        total = self.length
        for i, ev in enumerate(self.events):
            if ev.position + ev.length > total:
                raise ValueError(
                    f"event {i} ({ev.kind} at {ev.position:g} m, {ev.length:g} m long) ends past "
                    f"the end of the road ({total:g} m)"
                )

    @property
    def length(self) -> float:
        """Total route length [m]."""
        return float(sum(s.length for s in self.segments))

    @property
    def n_samples(self) -> int:
        """Number of samples of the generated profile."""
        return round(self.length / self.dx)

    @property
    def boundaries(self) -> NDArray[np.float64]:
        """Segment start positions and the route end [m], length ``len(segments) + 1``."""
        return np.concatenate([[0.0], np.cumsum([s.length for s in self.segments])])

    @classmethod
    def iso(cls, iso_class: str, length: float, **kwargs) -> RoadSpec:
        """A single-segment road of class-mean roughness ``iso_class`` and ``length`` [m]."""
        return cls(segments=(Segment(length, iso_class=iso_class),), **kwargs)
