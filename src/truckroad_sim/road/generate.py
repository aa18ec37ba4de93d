"""Road profile generation: seeded, exact, fast.

Three methods (``RoadSpec.method``):

``"random"`` (default)
    An exact stationary Gaussian realisation of the line spectrum: inverse FFT of
    independent complex Gaussian lines (Rayleigh amplitudes, uniform phases). Line
    ``k`` carries the exact integral of the target PSD over its cell
    ``[n_k - dn/2, n_k + dn/2]`` clipped to the generated band, so the expected
    variance equals the integral of the PSD over the band. The FFT record is padded
    to at least 8 lines per ``n_min`` and cropped to the road: no wrap-around.
``"deterministic"``
    Line amplitudes fixed at ``sqrt(2 P_k)``, random phases only. Spectra come out
    "too perfect" (seed-to-seed spread of the fitted level about a third of the
    random method's); use it for tests, not to judge estimators.
``"shaping"``
    A first-order shaping filter (AR(1), exact discretisation of
    ``dz/dx = -a z + w``, ``a = 2 pi n_min``): O(N), streamable
    (:class:`ShapingFilterStream`), Kalman-ready. Its PSD is
    ``2 q / ((2 pi n)^2 + a^2)`` with ``q = 2 pi^2 Gd(n0) n0^2``: exactly w = 2 well
    above the corner, -3 dB at ``n_min``, and (being sampled) slightly above the
    target near Nyquist. Not band-limited at ``n_max``.

Left and right tracks: per spectral line ``Z_R = gamma Z_L + sqrt(1 - gamma^2) Z_ind``
(see :class:`~truckroad_sim.road.spec.Coherence`). Routes: each segment is
realised independently and neighbours are crossfaded power-complementarily over
``RoadSpec.transition``, so heights are continuous and each segment keeps its class.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft
import scipy.signal
from numpy.typing import NDArray

from truckroad_sim.limits import check_memory, road_bytes
from truckroad_sim.provenance import provenance
from truckroad_sim.road.iso8608 import N0, Spectrum
from truckroad_sim.road.profile import RoadProfile
from truckroad_sim.road.spec import Laplace, RoadSpec, event_layer

__all__ = ["ShapingFilterStream", "generate", "line_spectrum", "make_rng"]

SeedLike = int | np.random.Generator | None


def make_rng(seed: SeedLike) -> tuple[np.random.Generator, int | None]:
    """A Generator and the integer seed it came from (None if not recoverable).

    ``None`` draws fresh OS entropy and returns it, so every run records a seed
    that reproduces it.
    """
    if isinstance(seed, np.random.Generator):
        return seed, None
    if seed is None:
        entropy = np.random.SeedSequence().entropy
        return np.random.default_rng(entropy), int(entropy)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(
            f"seed must be a non-negative integer or a numpy.random.Generator, got {seed!r}"
        )
    return np.random.default_rng(int(seed)), int(seed)


def _children(rng: np.random.Generator, n: int) -> list[np.random.Generator]:
    # One child per segment, so a segment's realisation depends only on the seed and its
    # index; Generators without a SeedSequence fall back to seeds drawn from the parent.
    try:
        return rng.spawn(n)
    except TypeError:
        return [np.random.default_rng(s) for s in rng.integers(0, 2**63, size=n)]


def line_spectrum(
    spectrum: Spectrum, n_fft: int, dx: float, n_min: float, n_max: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Spectral lines of an FFT record and the exact variance each carries.

    Parameters
    ----------
    spectrum : Spectrum
        Target PSD.
    n_fft : int
        Record length [samples].
    dx : float
        Sampling interval [m].
    n_min, n_max : float
        Generated band [cycles/m].

    Returns
    -------
    n : ndarray
        Line frequencies ``k / (n_fft dx)``, ``k = 1 .. n_fft//2`` (excluding an
        even record's Nyquist line) [cycles/m].
    power : ndarray
        Variance of each line [m^2]: the integral of the PSD over the line's cell
        clipped to ``[n_min, n_max]`` (0 outside the band).
    """
    dn = 1.0 / (n_fft * dx)
    k = np.arange(1, (n_fft - 1) // 2 + 1)
    n = k * dn
    lo = np.clip(n - 0.5 * dn, n_min, n_max)
    hi = np.clip(n + 0.5 * dn, n_min, n_max)
    inside = hi > lo
    power = np.zeros_like(n)
    power[inside] = spectrum.band_power(lo[inside], hi[inside])
    return n, power


def _fft_length(n_samples: int, dx: float, n_min: float) -> int:
    # At least 8 lines per n_min of spacing so the lowest octave is resolved even on
    # short roads; the record is cropped afterwards, so nothing wraps around.
    need = max(n_samples, math.ceil(8.0 / (n_min * dx)))
    return scipy.fft.next_fast_len(need, real=True)


def _variance_factor(
    laplace: Laplace | None, n: int, dx: float, rng: np.random.Generator
) -> NDArray[np.float64] | None:
    if laplace is None:
        return None
    block = max(1, round(laplace.block_length / dx))
    n_blocks = -(-n // block)
    r = rng.gamma(shape=1.0 / laplace.nu, scale=laplace.nu, size=n_blocks)
    return np.repeat(np.sqrt(r), block)[:n]


def _unit_lines(
    method: str,
    n_fft: int,
    n_lines: int,
    laplace: Laplace | None,
    dx: float,
    rng: np.random.Generator,
) -> NDArray[np.complex128]:
    """Complex line weights with E|W|^2 = 1, shape (2, n_lines): row 0 left, row 1 independent."""
    if method == "deterministic":
        return np.exp(2j * np.pi * rng.random((2, n_lines)))
    if laplace is None:
        w = rng.standard_normal((2, 2, n_lines))
        return (w[:, 0] + 1j * w[:, 1]) * math.sqrt(0.5)
    # Laplace: white noise scaled by sqrt(R) per block (shared by both tracks), then
    # the same spectral shaping; rfft of unit white noise has E|X_k|^2 = n_fft.
    e = rng.standard_normal((2, n_fft)) * _variance_factor(laplace, n_fft, dx, rng)
    return scipy.fft.rfft(e, axis=1)[:, 1 : n_lines + 1] / math.sqrt(n_fft)


def _mix(
    w: NDArray[np.complex128], gamma: NDArray[np.float64], method: str
) -> NDArray[np.complex128]:
    right = gamma * w[0] + np.sqrt(1.0 - gamma**2) * w[1]
    if method == "deterministic":
        # keep |W| = 1 on the right track too; coherence is then only approximate
        right = right / np.maximum(np.abs(right), 1e-300)
    return np.stack([w[0], right])


def _realise_fft(
    spectrum: Spectrum, n_samples: int, spec: RoadSpec, rng: np.random.Generator
) -> NDArray[np.float64]:
    n_fft = _fft_length(n_samples, spec.dx, spec.n_min)
    n, power = line_spectrum(spectrum, n_fft, spec.dx, spec.n_min, spec.n_max)
    w = _unit_lines(spec.method, n_fft, n.size, spec.laplace, spec.dx, rng)
    w = _mix(w, spec.coherence.gamma(n, spec.track_width), spec.method)
    # irfft(X)_j = (2/N) Re sum X_k e^{...}; X_k = N sqrt(P_k / 2) W_k gives line
    # amplitude sqrt(2 P_k)|W_k|, i.e. variance P_k per line.
    spectrum_x = np.zeros((2, n_fft // 2 + 1), dtype=np.complex128)
    spectrum_x[:, 1 : n.size + 1] = (n_fft * np.sqrt(0.5 * power)) * w
    return scipy.fft.irfft(spectrum_x, n=n_fft, axis=1)[:, :n_samples]


def _shaping_coefficients(
    spectrum: Spectrum, dx: float, corner: float
) -> tuple[float, float, float]:
    """AR(1) pole, input gain and stationary variance of the first-order shaping filter."""
    a = 2.0 * math.pi * corner
    q = 2.0 * math.pi**2 * spectrum.gd_n0 * N0**2  # one-sided 2q/(2 pi n)^2 = Gd(n0) n0^2/n^2
    phi = math.exp(-a * dx)
    var = q / (2.0 * a)
    return phi, math.sqrt(var * (1.0 - phi**2)), var


def _check_shaping(spectrum: Spectrum) -> None:
    if spectrum.waviness != 2.0 or spectrum.shape != "iso":
        raise ValueError(
            "the shaping-filter method only produces w = 2 ISO spectra; use method='random'"
        )


class ShapingFilterStream:
    """Streamed single-track road from the first-order shaping filter.

    Call :meth:`take` repeatedly; consecutive chunks join into one stationary
    profile (the filter state carries over), so arbitrarily long roads can be
    produced in bounded memory.

    Parameters
    ----------
    spectrum : Spectrum
        Target spectrum (w = 2, ISO shape).
    dx : float
        Sampling interval [m].
    rng : numpy.random.Generator
        The random source (consumed chunk by chunk).
    corner : float
        Corner frequency of the filter [cycles/m]; the PSD is -3 dB there.
    laplace : Laplace, optional
        Non-Gaussian variance blocks along the stream.
    """

    def __init__(
        self,
        spectrum: Spectrum,
        dx: float,
        rng: np.random.Generator,
        corner: float = 2.0**-7,
        laplace: Laplace | None = None,
    ) -> None:
        _check_shaping(spectrum)
        if not (0 < corner < 0.5 / dx):
            raise ValueError(f"corner {corner!r} cycles/m must lie in (0, Nyquist={0.5 / dx:g})")
        self.spectrum, self.dx, self.corner, self.laplace = spectrum, float(dx), corner, laplace
        # separate streams for the white noise and the variance factors, so that any
        # chunking draws the same numbers as one long take
        self._rng, self._rng_r = _children(rng, 2)
        self._phi, self._gain, var = _shaping_coefficients(spectrum, dx, corner)
        self._state = rng.standard_normal() * math.sqrt(var)  # start stationary
        self._block = max(1, round(laplace.block_length / dx)) if laplace else 0
        self._pos = 0
        self._r = 1.0

    @property
    def variance(self) -> float:
        """Stationary variance of the stream [m^2]."""
        return _shaping_coefficients(self.spectrum, self.dx, self.corner)[2]

    def take(self, n: int) -> NDArray[np.float64]:
        """The next ``n`` heights [m]."""
        e = self._rng.standard_normal(n)
        if self.laplace is not None:
            # A new variance factor at every block start inside this chunk (in order, so
            # chunked and whole streams draw the same numbers); the block in progress
            # keeps its factor.
            pos = self._pos + np.arange(n)
            starts = pos[pos % self._block == 0]
            r_new = self._rng_r.gamma(1.0 / self.laplace.nu, self.laplace.nu, size=starts.size)
            k = np.searchsorted(starts, pos, side="right") - 1
            scale = np.where(k >= 0, r_new[np.maximum(k, 0)] if starts.size else 0.0, self._r)
            if starts.size:
                self._r = float(r_new[-1])
            self._pos += n
            e *= np.sqrt(scale)
        y, _ = scipy.signal.lfilter(
            [self._gain], [1.0, -self._phi], e, zi=[self._phi * self._state]
        )
        if n:
            self._state = float(y[-1])
        return y


def _realise_shaping(
    spectrum: Spectrum, n_samples: int, spec: RoadSpec, rng: np.random.Generator
) -> NDArray[np.float64]:
    _check_shaping(spectrum)
    phi, gain, _ = _shaping_coefficients(spectrum, spec.dx, spec.n_min)
    # Lead-in of five filter time constants from rest, discarded: both tracks then start
    # stationary and mutually coherent.
    lead = math.ceil(5.0 / (2.0 * math.pi * spec.n_min * spec.dx))
    n = n_samples + lead
    e = rng.standard_normal((2, n))
    if spec.laplace is not None:
        e *= _variance_factor(spec.laplace, n, spec.dx, rng)
    if spec.coherence.model != "independent":
        freq = scipy.fft.rfftfreq(n, spec.dx)
        gamma = spec.coherence.gamma(freq, spec.track_width)
        f = scipy.fft.rfft(e, axis=1)
        e[1] = scipy.fft.irfft(gamma * f[0] + np.sqrt(1.0 - gamma**2) * f[1], n=n)
    y = scipy.signal.lfilter([gain], [1.0, -phi], e, axis=1)
    return y[:, lead:]


def _weights(x: NDArray[np.float64], start: float | None, stop: float | None, t: float):
    # Power-complementary (cos^2 + sin^2 = 1) crossfade centred on each change.
    w = np.ones_like(x)
    if start is not None:
        th = np.clip((x - (start - t / 2)) / t, 0.0, 1.0) * (np.pi / 2)
        w *= np.sin(th)
    if stop is not None:
        th = np.clip((x - (stop - t / 2)) / t, 0.0, 1.0) * (np.pi / 2)
        w *= np.cos(th)
    return w


def generate(spec: RoadSpec, seed: SeedLike = None) -> RoadProfile:
    """Generate a two-track road profile.

    Parameters
    ----------
    spec : RoadSpec
        What to generate.
    seed : int, numpy.random.Generator or None
        An integer seed (recorded in the result), a Generator to draw from (the one
        generator passed down the pipeline), or None for fresh OS entropy (recorded).

    Returns
    -------
    RoadProfile
        Heights [m] at ``x = i dx``, ``i = 0 .. spec.n_samples - 1``, with the event
        layer, the spec and the seed.

    Examples
    --------
    >>> from truckroad_sim.road import RoadSpec, generate, classify
    >>> road = generate(RoadSpec.iso("C", 1000.0), seed=1)
    >>> classify(road).iso_class
    'C'
    """
    n_total = spec.n_samples
    # Before anything is allocated (a 2e7 m road at 5 cm would take tens of GB).
    check_memory(
        road_bytes(max(n_total, _fft_length(1, spec.dx, spec.n_min))),
        f"a {spec.length:g} m road at dx = {spec.dx:g} m ({n_total} samples)",
        "shorten the road or coarsen dx",
    )
    rng, seed_int = make_rng(seed)
    x = spec.dx * np.arange(n_total)
    heights = np.zeros((2, n_total))
    bounds = spec.boundaries
    last = len(spec.segments) - 1
    t = spec.transition
    realise = _realise_shaping if spec.method == "shaping" else _realise_fft
    for i, (segment, child) in enumerate(
        zip(spec.segments, _children(rng, len(spec.segments)), strict=True)
    ):
        start = bounds[i] if i > 0 else None
        stop = bounds[i + 1] if i < last else None
        lo = bounds[i] - (t / 2 if start is not None else 0.0)
        hi = bounds[i + 1] + (t / 2 if stop is not None else 0.0)
        j0 = max(0, math.floor(lo / spec.dx))
        j1 = min(n_total, math.ceil(hi / spec.dx) + 1)
        z = realise(segment.spectrum, j1 - j0, spec, child)
        if start is None and stop is None:
            heights[:, j0:j1] = z
        else:
            heights[:, j0:j1] += z * _weights(x[j0:j1], start, stop, t)
    events = event_layer(spec.events, n_total, spec.dx)
    meta = provenance(generator=spec.method)
    if seed_int is None:
        seq = getattr(rng.bit_generator, "seed_seq", None)
        if isinstance(seq, np.random.SeedSequence):
            meta["seed_entropy"] = str(seq.entropy)
            meta["spawn_key"] = list(seq.spawn_key)
    total = heights + events
    # Frozen here, so RoadProfile shares these rows instead of copying them.
    total.setflags(write=False)
    events.setflags(write=False)
    return RoadProfile(spec.dx, total[0], total[1], events[0], events[1], spec, seed_int, 0.0, meta)
