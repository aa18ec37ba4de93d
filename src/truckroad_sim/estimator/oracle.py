"""Open-loop oracle: a road driven through the linear quarter-car, no MuJoCo.

The road profile is sampled at ``x = v t`` (linear interpolation) on an internal time
grid at least as fine as the road's own spacing, the state space is discretised
exactly for a piecewise-linear input (first-order hold), and the deflection is
brought to the output rate ``fs`` through a zero-phase anti-alias low-pass (order-8
Chebyshev type I at 0.8 fs/2 as Matlab ``decimate``'s default, thesis 5.1, but scaled to
unit gain at DC). It starts in
equilibrium on the first road height, so there is no start-up transient beyond the
road's own.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike

from truckroad_sim.estimator.model import QuarterCar
from truckroad_sim.estimator.signals import LevelSignal
from truckroad_sim.road import RoadSpec, generate
from truckroad_sim.road.profile import RoadProfile

__all__ = ["drive_open_loop", "simulate_level"]


def simulate_level(
    road: RoadProfile | ArrayLike,
    speed: float | tuple[ArrayLike, ArrayLike],
    fs: float,
    model: QuarterCar | None = None,
    *,
    dx: float | None = None,
    track: Literal["left", "right"] = "left",
    antialias: bool = True,
) -> LevelSignal:
    """Drive a road through the quarter-car at a constant speed or a speed profile.

    Parameters
    ----------
    road : RoadProfile or array_like
        The road, or heights [m] at spacing ``dx``.
    speed : float or (array_like, array_like)
        Constant speed [m/s], or a piecewise-linear profile ``(times [s], speeds [m/s])``
        (accelerations, stops); the drive ends where the road or the profile ends.
    fs : float
        Output sample rate [Hz].
    model : QuarterCar, optional
        The suspension (default the thesis's).
    dx : float, optional
        Spacing [m] of an array road.
    track : {"left", "right"}
        Which track of a :class:`RoadProfile`.
    antialias : bool
        Low-pass before decimating to ``fs`` (otherwise plain point sampling).

    Returns
    -------
    LevelSignal
        Deflection ``y = x_us - x_s`` [m] at ``fs``, with the speed per sample.
    """
    model = model or QuarterCar()
    if isinstance(road, RoadProfile):
        z, dx = road.track(track), road.dx
    else:
        if dx is None:
            raise ValueError("simulate_level(array) needs dx, the road spacing in metres")
        z = np.asarray(road, dtype=float)
    length = (z.size - 1) * dx
    if isinstance(speed, tuple):
        tk, vk = (np.asarray(a, dtype=float) for a in speed)
        if tk.ndim != 1 or tk.shape != vk.shape or tk.size < 2 or np.any(np.diff(tk) <= 0):
            raise ValueError("a speed profile is (times [s], speeds [m/s]), increasing times")
        if np.any(vk < 0) or not np.max(vk) > 0:
            raise ValueError("profile speeds must be >= 0 m/s and not all zero")
        v_top = float(np.max(vk))
    else:
        if not speed > 0:
            raise ValueError(f"speed must be positive m/s, got {speed!r}")
        v_top = float(speed)
    q = max(1, math.ceil(v_top / dx / fs))
    fs_int = q * fs
    if isinstance(speed, tuple):
        t_fine = np.arange(math.floor(tk[-1] * fs_int) + 1) / fs_int
        v_fine = np.interp(t_fine, tk, vk)
        # distance of a piecewise-linear speed: the trapezoid rule is exact on the knots
        # grid and second-order between them
        x = np.concatenate([[0.0], np.cumsum(0.5 * (v_fine[1:] + v_fine[:-1]) / fs_int)])
        inside = x <= length
        n_out = (np.count_nonzero(inside) // q) * q
        t, x, v_out = t_fine[:n_out], x[:n_out], v_fine[:n_out]
    else:
        duration = length / speed
        t = np.arange(math.floor(duration * fs_int / q) * q) / fs_int
        x = speed * t
        v_out = None
    u = np.interp(x, dx * np.arange(z.size), z) - z[0]
    A, B, C, D = model.state_space()
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, D), 1.0 / fs_int, method="foh")
    # cont2discrete's FOH has a direct feed-through; (Ad, Bd, Cd, Dd) is exact for
    # piecewise-linear u from a zero state.
    num, den = scipy.signal.ss2tf(Ad, Bd, Cd, Dd)
    y = scipy.signal.lfilter(num[0], den, u)
    if q > 1:
        if antialias:
            sos = scipy.signal.cheby1(8, 0.05, 0.8 / q, output="sos")
            # unit DC gain (an even-order Chebyshev sits at -0.05 dB there; twice over
            # with filtfilt that alone would bias the level PSD by -0.1 dB)
            sos[0, :3] /= np.abs(scipy.signal.sosfreqz(sos, worN=[0.0])[1][0])
            y = scipy.signal.sosfiltfilt(sos, y)
        y = y[::q]
    v_sig = float(speed) if v_out is None else v_out[::q]
    return LevelSignal(y, fs, v_sig, axle_load=2.0 * model.ms, source="open-loop oracle")


def drive_open_loop(
    iso_class: str,
    length: float,
    speed: float,
    fs: float,
    seed: int,
    model: QuarterCar | None = None,
    **spec_kwargs,
) -> tuple[RoadProfile, LevelSignal]:
    """Generate a class-mean road and drive it open loop (convenience for tests, notebooks).

    Returns
    -------
    road : RoadProfile
        The generated road (its ground truth is ``truckroad_sim.road.classify(road)``).
    signal : LevelSignal
        The left-track deflection at ``fs``.
    """
    road = generate(RoadSpec.iso(iso_class, length, **spec_kwargs), seed)
    return road, simulate_level(road, speed, fs, model)
