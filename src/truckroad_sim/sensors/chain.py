"""The measurement chain from a physical quantity to what the ECU broadcasts.

Stages, in the physical order (each optional)::

    lever kinematics -> analog anti-alias filter -> ADC sampling at adc_rate
    -> sensor noise -> ADC quantisation y = round(x / r) r
    -> ECU low-pass (none, first or second order; slow while driving, faster at standstill)
    -> output re-quantisation -> sample-and-hold at the broadcast period
    -> latency -> timing jitter -> dropped frames

Everything is numpy/scipy, vectorised, and driven by one ``numpy.random.Generator``.
Presets: ``analog`` (the thesis's 500 Hz logger behind a 300 Hz anti-alias filter),
``spec`` (10 Hz, 0.1 mm, no filter: the J1939 specification) and
``thesis_observed`` (20 Hz polled, about 1 mm steps, about 0.2 Hz low-pass: what the
thesis found the ECU actually sends, section 5.2). The same chain serves the bellows
pressure with pressure presets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PRESETS",
    "Broadcast",
    "LeverKinematics",
    "LowPass",
    "SampledSignal",
    "SignalChain",
    "chain_preset",
    "quantise",
]


def quantise(x: ArrayLike, resolution: float) -> NDArray[np.float64]:
    """ADC quantisation ``round(x / r) r`` (``r = 0`` passes ``x`` through).

    Rounds half to even (numpy's rule), so ``|q(x) - x| <= r/2``, ``q`` is monotone and
    idempotent.
    """
    x = np.asarray(x, dtype=float)
    if resolution < 0:
        raise ValueError(f"resolution must be >= 0, got {resolution!r}")
    if resolution == 0:
        return x.copy()
    return np.round(x / resolution) * resolution


@dataclass(frozen=True)
class LeverKinematics:
    """Crank-lever angle sensor read back linearly in angle.

    The sensor measures the lever angle ``theta = arcsin(z / L)`` of a crank of length
    ``L`` driven by a rod from the axle; an ECU calibrated linearly in angle reports
    ``L theta``, which reads high by about ``z^3 / (6 L^2)`` at large deflections.

    Parameters
    ----------
    crank_length : float
        Lever length L [m] (about 0.15 m on truck level sensors [E]).
    """

    crank_length: float = 0.15

    def __post_init__(self) -> None:
        if not self.crank_length > 0:
            raise ValueError(f"crank_length must be positive metres, got {self.crank_length!r}")

    def __call__(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Reported level [m] for a true deflection ``z`` [m] (clipped at +/- L)."""
        length = self.crank_length
        return length * np.arcsin(np.clip(z / length, -1.0, 1.0))


@dataclass(frozen=True)
class LowPass:
    """A Butterworth low-pass (bilinear, pre-warped: exactly -3 dB at the cut-off).

    Parameters
    ----------
    order : {1, 2}
        Filter order.
    cutoff : float
        Cut-off frequency [Hz] (while driving, for an ECU filter).
    cutoff_standstill : float, optional
        Faster cut-off used while the vehicle is below ``standstill_speed``; the
        ECU's fast standstill filter. None = the same as ``cutoff``.
    standstill_speed : float
        Speed below which the standstill cut-off applies [m/s].
    """

    order: Literal[1, 2] = 1
    cutoff: float = 0.2
    cutoff_standstill: float | None = None
    standstill_speed: float = 0.5

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise ValueError(f"low-pass order must be 1 or 2, got {self.order!r}")
        for name in ("cutoff", "cutoff_standstill"):
            v = getattr(self, name)
            if v is not None and not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a positive frequency in Hz, got {v!r}")

    def sos(self, fs: float, standstill: bool = False) -> NDArray[np.float64]:
        """Second-order sections at the sample rate ``fs`` [Hz]."""
        fc = self.cutoff_standstill if (standstill and self.cutoff_standstill) else self.cutoff
        if fc >= 0.5 * fs:
            raise ValueError(
                f"low-pass cut-off {fc:g} Hz is not below the Nyquist frequency {0.5 * fs:g} Hz "
                f"of its {fs:g} Hz input; lower the cut-off or raise the rate"
            )
        return scipy.signal.butter(self.order, fc, btype="low", fs=fs, output="sos")

    def apply(
        self, x: NDArray[np.float64], fs: float, speed: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """Filter ``x`` sampled at ``fs`` [Hz], switching cut-off with ``speed`` [m/s].

        The filter starts in steady state at ``x[0]`` (a long-running ECU, not one
        switched on at t = 0). At a driving/standstill switch the new filter is started
        in steady state at the current output, a small transient by design.
        """
        if x.size == 0:
            return x.copy()
        if speed is None or self.cutoff_standstill is None:
            runs = [(0, x.size, False)]
        else:
            still = np.asarray(speed) < self.standstill_speed
            edges = np.flatnonzero(np.diff(still.astype(np.int8))) + 1
            starts = np.concatenate([[0], edges])
            stops = np.concatenate([edges, [x.size]])
            runs = [(int(a), int(b), bool(still[a])) for a, b in zip(starts, stops, strict=True)]
        out = np.empty_like(x)
        level = x[0]
        for a, b, still_run in runs:
            sos = self.sos(fs, still_run)
            zi = scipy.signal.sosfilt_zi(sos) * level
            out[a:b], _ = scipy.signal.sosfilt(sos, x[a:b], zi=zi)
            level = out[b - 1]
        return out


@dataclass(frozen=True)
class Broadcast:
    """Sample-and-hold onto the bus.

    Parameters
    ----------
    period : float
        Nominal broadcast period [s] (0.1 s = J1939 default; 0.05 s = the thesis's
        20 Hz polling).
    latency : float
        Age of the value when it is sent [s]: the frame at time t carries the held ECU
        value of time ``t - latency``.
    jitter : float
        Maximum timing jitter [s]; each frame is offset uniformly in
        ``[-jitter, +jitter]`` (must be under half the period, so order is kept).
    drop_probability : float
        Probability that a frame is lost.
    phase : float, optional
        Time of the first frame after the start [s]; None draws a fixed random phase
        in ``[0, period)`` from the generator (as a real ECU's start-up would).
    on_request : bool
        The ECU sends the message only when asked: a logger requests it (J1939 Request,
        PGN 59904) every ``period`` and the ECU answers at once, as the thesis's
        logging script polled the level at 20 Hz. False: the ECU broadcasts on its own.
    """

    period: float = 0.1
    latency: float = 0.0
    jitter: float = 0.0
    drop_probability: float = 0.0
    phase: float | None = None
    on_request: bool = False

    def __post_init__(self) -> None:
        if not (self.period > 0 and math.isfinite(self.period)):
            raise ValueError(f"broadcast period must be positive seconds, got {self.period!r}")
        if self.latency < 0:
            raise ValueError(f"latency must be >= 0 s, got {self.latency!r}")
        if not 0 <= self.jitter < 0.5 * self.period:
            raise ValueError(
                f"jitter {self.jitter!r} s must be in [0, period/2 = {0.5 * self.period:g} s) "
                "so frames keep their order"
            )
        if not 0 <= self.drop_probability < 1:
            raise ValueError(f"drop_probability must be in [0, 1), got {self.drop_probability!r}")
        if self.phase is not None and not 0 <= self.phase < self.period:
            raise ValueError(f"phase must be in [0, period), got {self.phase!r}")

    def schedule(
        self, t_start: float, t_end: float, rng: np.random.Generator
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Frame times between ``t_start`` and ``t_end`` [s].

        Returns
        -------
        nominal : ndarray
            Scheduled times ``t_start + latency + phase + k period`` [s].
        stamps : ndarray
            The same with jitter [s] (what a logger records).
        sent : ndarray of bool
            False for dropped frames.
        """
        phase = float(rng.uniform(0.0, self.period)) if self.phase is None else self.phase
        first = t_start + self.latency + phase
        k = np.arange(max(0, math.floor((t_end - first) / self.period + 1e-9) + 1))
        nominal = first + k * self.period
        stamps = nominal + (rng.uniform(-self.jitter, self.jitter, k.size) if self.jitter else 0.0)
        if self.drop_probability:
            sent = rng.random(k.size) >= self.drop_probability
        else:
            sent = np.ones(k.size, dtype=bool)
        return nominal, stamps, sent

    def sample(self, sig: SampledSignal, rng: np.random.Generator) -> SampledSignal:
        """Sample-and-hold ``sig`` onto this schedule (latency, jitter, drops applied)."""
        nominal, stamps, sent = self.schedule(float(sig.t[0]), float(sig.t[-1]), rng)
        values = sig.held(nominal - self.latency)
        return SampledSignal(
            stamps[sent], values[sent], nominal[sent], sig.name, sig.unit, self.period
        )


@dataclass(frozen=True)
class SignalChain:
    """A configurable measurement chain (see the module docstring for the order).

    Parameters
    ----------
    name : str
        Label stored with the output.
    adc_rate : float
        Rate at which the ECU (or logger) samples the sensor [Hz].
    lever : LeverKinematics, optional
        Lever kinematics of an angle sensor.
    anti_alias : LowPass, optional
        Analog filter before the ADC, applied at the input rate.
    noise_std : float
        Standard deviation of white sensor noise per ADC sample [signal unit].
    resolution : float
        ADC quantisation step r [signal unit]; 0 = none.
    ecu_filter : LowPass, optional
        The ECU's internal low-pass at ``adc_rate``.
    output_resolution : float
        Re-quantisation of the filtered value [signal unit]; 0 = none.
    broadcast : Broadcast, optional
        Sample-and-hold onto the bus; None outputs every ADC sample.
    """

    name: str = "custom"
    adc_rate: float = 100.0
    lever: LeverKinematics | None = None
    anti_alias: LowPass | None = None
    noise_std: float = 0.0
    resolution: float = 0.0
    ecu_filter: LowPass | None = None
    output_resolution: float = 0.0
    broadcast: Broadcast | None = field(default_factory=Broadcast)

    def __post_init__(self) -> None:
        if not (self.adc_rate > 0 and math.isfinite(self.adc_rate)):
            raise ValueError(f"adc_rate must be a positive rate in Hz, got {self.adc_rate!r}")
        for name in ("noise_std", "resolution", "output_resolution"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def output_rate(self) -> float:
        """Nominal output rate [Hz]."""
        return 1.0 / self.broadcast.period if self.broadcast else self.adc_rate

    def with_(self, **changes) -> SignalChain:
        """A copy with some fields replaced (for sweeps)."""
        return replace(self, **changes)

    def internal(
        self,
        t: ArrayLike,
        x: ArrayLike,
        rng: np.random.Generator,
        speed: ArrayLike | None = None,
        *,
        unit: str = "m",
    ) -> SampledSignal:
        """The ECU-internal signal: every stage up to the broadcast, at ``adc_rate``.

        Parameters
        ----------
        t : array_like
            Input times [s], uniformly spaced (the simulation's record times).
        x : array_like
            The physical quantity at ``t`` (level [m], pressure [Pa], ...).
        rng : numpy.random.Generator
            Source of noise, phase, jitter and drops.
        speed : array_like, optional
            Vehicle speed at ``t`` [m/s], for the ECU filter's standstill switch.
        unit : str
            Unit of ``x``, stored with the output.

        Returns
        -------
        SampledSignal
            The signal at ``adc_rate`` (what a message schedule samples from).
        """
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        if t.ndim != 1 or t.shape != x.shape or t.size < 2:
            raise ValueError(f"t and x must be 1-D of equal length >= 2, got {t.shape}, {x.shape}")
        dt = np.diff(t)
        fs_in = 1.0 / float(np.mean(dt))
        if np.max(np.abs(dt - dt.mean())) > 1e-6 * dt.mean():
            raise ValueError("the chain needs uniformly sampled input times")
        if self.adc_rate > fs_in * (1 + 1e-9):
            raise ValueError(
                f"adc_rate {self.adc_rate:g} Hz exceeds the input rate {fs_in:g} Hz; "
                "simulate with a smaller time step or lower adc_rate"
            )
        y = self.lever(x) if self.lever else x
        if self.anti_alias is not None:
            y = self.anti_alias.apply(y, fs_in)
        # ADC: sample-and-hold of the analog signal at adc_rate (nearest earlier input sample).
        t_adc = t[0] + np.arange(0.0, t[-1] - t[0] + 0.5 / fs_in, 1.0 / self.adc_rate)
        idx = np.minimum(np.floor((t_adc - t[0]) * fs_in + 1e-6).astype(np.int64), t.size - 1)
        y = y[idx]
        v = None if speed is None else np.asarray(speed, dtype=float)[idx]
        if self.noise_std > 0:
            y = y + self.noise_std * rng.standard_normal(y.size)
        y = quantise(y, self.resolution)
        if self.ecu_filter is not None:
            y = self.ecu_filter.apply(y, self.adc_rate, v)
        y = quantise(y, self.output_resolution)
        return SampledSignal(t_adc, y, t_adc, self.name, unit, 1.0 / self.adc_rate)

    def apply(
        self,
        t: ArrayLike,
        x: ArrayLike,
        rng: np.random.Generator,
        speed: ArrayLike | None = None,
        *,
        unit: str = "m",
    ) -> SampledSignal:
        """Run the whole chain: :meth:`internal`, then the broadcast stage if any.

        Parameters are those of :meth:`internal`.

        Returns
        -------
        SampledSignal
            Frames as broadcast (time stamps with jitter, dropped frames removed), or the
            ECU-internal signal when the chain has no broadcast stage.
        """
        sig = self.internal(t, x, rng, speed, unit=unit)
        return sig if self.broadcast is None else self.broadcast.sample(sig, rng)


@dataclass(frozen=True, eq=False)
class SampledSignal:
    """A signal as the ECU emits it.

    Attributes
    ----------
    t : ndarray
        Time stamps of the samples/frames [s] (with jitter; strictly increasing).
    value : ndarray
        Values [``unit``].
    t_nominal : ndarray
        Nominal schedule times of the same frames [s] (without jitter).
    name : str
        Chain name.
    unit : str
        Unit of ``value``.
    period : float
        Nominal sample period [s].
    """

    t: NDArray[np.float64]
    value: NDArray[np.float64]
    t_nominal: NDArray[np.float64]
    name: str
    unit: str
    period: float

    @property
    def fs(self) -> float:
        """Nominal sample rate [Hz]."""
        return 1.0 / self.period

    def held(self, t: ArrayLike) -> NDArray[np.float64]:
        """Zero-order-hold value at times ``t`` [s] (NaN before the first sample)."""
        t = np.asarray(t, dtype=float)
        # a hair of tolerance so a request exactly on a sample time gets that sample
        i = np.searchsorted(self.t, t + 1e-6 * self.period, side="right") - 1
        out = np.where(i >= 0, self.value[np.clip(i, 0, None)], np.nan)
        return out

    def uniform(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The samples on their nominal uniform grid, dropped frames held over.

        Returns
        -------
        t, value : ndarray
            Uniform times [s] at the nominal period and the held values, for spectral
            analysis at ``fs``.
        """
        if self.t_nominal.size == 0:
            return self.t_nominal.copy(), self.value.copy()
        n = round((self.t_nominal[-1] - self.t_nominal[0]) / self.period) + 1
        grid = self.t_nominal[0] + self.period * np.arange(n)
        i = np.searchsorted(self.t_nominal, grid + 1e-9 * self.period, side="right") - 1
        return grid, self.value[i]


#: Level-signal presets [m]; see :func:`chain_preset`.
PRESETS: dict[str, dict[str, SignalChain]] = {
    "level": {
        "analog": SignalChain(
            name="analog", adc_rate=500.0, anti_alias=LowPass(2, 300.0), broadcast=None
        ),
        "spec": SignalChain(name="spec", adc_rate=100.0, resolution=1e-4, broadcast=Broadcast(0.1)),
        "thesis_observed": SignalChain(
            name="thesis_observed",
            adc_rate=100.0,
            resolution=1e-4,
            ecu_filter=LowPass(1, 0.2, cutoff_standstill=2.0),
            output_resolution=1e-3,
            broadcast=Broadcast(0.05, on_request=True),
        ),
    },
    "pressure": {
        "analog": SignalChain(
            name="analog", adc_rate=500.0, anti_alias=LowPass(2, 300.0), broadcast=None
        ),
        "spec": SignalChain(
            name="spec", adc_rate=100.0, resolution=100.0, broadcast=Broadcast(0.1)
        ),
        "thesis_observed": SignalChain(
            name="thesis_observed",
            adc_rate=100.0,
            resolution=100.0,
            ecu_filter=LowPass(1, 0.2, cutoff_standstill=2.0),
            output_resolution=1000.0,
            broadcast=Broadcast(0.05, on_request=True),
        ),
    },
}


def chain_preset(name: str, quantity: Literal["level", "pressure"] = "level") -> SignalChain:
    """A named preset chain.

    ``level`` presets are in metres: ``analog`` (500 Hz logger behind a 300 Hz
    second-order anti-alias filter, which needs an input rate above 600 Hz, no
    quantisation), ``spec`` (100 Hz
    ADC, 0.1 mm, no filter, 10 Hz broadcast), ``thesis_observed`` (0.2 Hz first-order
    ECU filter while driving, 2 Hz at standstill, 1 mm output steps, 20 Hz polled).
    ``pressure`` presets are in pascal (0.1 kPa spec resolution, 1 kPa observed steps).

    Raises
    ------
    ValueError
        For an unknown name, listing the presets.
    """
    table = PRESETS.get(quantity)
    if table is None:
        raise ValueError(f"quantity {quantity!r}: use 'level' or 'pressure'")
    if name not in table:
        raise ValueError(f"unknown signal-chain preset {name!r}; use one of {', '.join(table)}")
    return table[name]
