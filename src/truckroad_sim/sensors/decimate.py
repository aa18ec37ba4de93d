"""Decimation equivalent to Matlab's ``decimate`` (the thesis's 500 Hz -> 10 Hz step).

Matlab's default: an order-8 Chebyshev type I low-pass with 0.05 dB passband ripple
and its edge at 0.8 (fs_out / 2), run forward and backward (zero phase), then every
q-th sample. Matlab advises splitting factors above 13 into stages; so does this
function (factor 50 = 10 x 5).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

__all__ = ["decimate", "decimation_stages"]

MAX_STAGE = 13


def decimation_stages(q: int) -> list[int]:
    """Split an integer factor into stages of at most 13, largest first.

    Raises
    ------
    ValueError
        If ``q`` has a prime factor above 13 (it cannot be staged).
    """
    if q < 1:
        raise ValueError(f"decimation factor must be >= 1, got {q!r}")
    factors, n = [], q
    for p in (2, 3, 5, 7, 11, 13):
        while n % p == 0:
            factors.append(p)
            n //= p
    if n != 1:
        raise ValueError(
            f"factor {q} has a prime factor {n} > 13; choose rates with a smoother ratio"
        )
    stages: list[int] = []
    for f in sorted(factors, reverse=True):  # greedy: pack factors into stages <= 13
        for i, s in enumerate(stages):
            if s * f <= MAX_STAGE:
                stages[i] = s * f
                break
        else:
            stages.append(f)
    return sorted(stages, reverse=True) or [1]


def decimate(x: ArrayLike, fs: float, fs_out: float) -> NDArray[np.float64]:
    """Decimate ``x`` from ``fs`` to ``fs_out`` [Hz] as Matlab ``decimate`` does.

    Parameters
    ----------
    x : array_like
        Uniformly sampled signal.
    fs, fs_out : float
        Input and output rates [Hz]; ``fs / fs_out`` must be an integer.

    Returns
    -------
    ndarray
        The decimated signal (``ceil(len(x) / q)`` samples), zero phase.
    """
    q_float = fs / fs_out
    q = round(q_float)
    if q < 1 or not math.isclose(q, q_float, rel_tol=1e-9):
        raise ValueError(f"fs / fs_out = {q_float:g} must be a positive integer")
    y = np.asarray(x, dtype=float)
    for stage in decimation_stages(q):
        if stage > 1:
            y = scipy.signal.decimate(y, stage, n=8, ftype="iir", zero_phase=True)
    return y
