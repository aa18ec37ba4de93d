"""Kalman filter + Rauch-Tung-Striebel smoother of thesis 5.4 (optional preprocessing).

Signal model (eq. 5.3-5.7): the first derivative is constant but noisy,
``x(t+1) = [[2, -1], [1, 0]] x(t) + [1, 0]^T w``, ``x = [y(t), y(t-1)]``, both
components measured, ``z(t) = x(t) + e`` with ``Q = 1`` and ``R = 150 I``. Only the
ratio ``R / Q`` matters (the gains are scale-free), so the defaults apply to a signal
in any unit. The thesis found the smoothing lost too much (agreement with the analog
PSD only up to about 0.1 Hz) and did not recommend it; it is here to reproduce that.

The model is time invariant, so the filter and smoother run with their steady-state
gains (from the discrete algebraic Riccati equation) as linear filters
(:func:`scipy.signal.lfilter`), fast for hours of data. The steady-state form differs
from the exact time-varying one only during the first few tens of samples.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import ArrayLike, NDArray

__all__ = ["rts_smooth", "steady_state_gains"]

F = np.array([[2.0, -1.0], [1.0, 0.0]])


def steady_state_gains(q: float = 1.0, r: float = 150.0) -> tuple[NDArray, NDArray, NDArray]:
    """Steady-state Kalman gain ``K``, smoother gain ``J`` and predicted covariance ``P``.

    Parameters
    ----------
    q : float
        Process-noise variance (on the first state).
    r : float
        Measurement-noise variance of each component.
    """
    if not (q > 0 and r > 0):
        raise ValueError(f"q and r must be positive variances, got q={q!r}, r={r!r}")
    Q = np.array([[q, 0.0], [0.0, 0.0]])
    R = r * np.eye(2)
    H = np.eye(2)
    P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)  # predicted (a priori) covariance
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    Pf = (np.eye(2) - K @ H) @ P  # filtered covariance
    J = Pf @ F.T @ np.linalg.inv(P)
    return K, J, P


def _lti(a: NDArray, b: NDArray, u: NDArray) -> NDArray:
    """``x(t) = a x(t-1) + b u(t)`` from x(-1) = 0 for 2 states, 2 inputs (via lfilter)."""
    out = np.zeros((u.shape[0], 2))
    for i in range(2):
        for j in range(2):
            if b[:, j].any():
                e = np.zeros((1, 2))
                e[0, i] = 1.0
                # x(t) = a x(t-1) + b u(t): transfer function b-column through (I - a z^-1)^-1
                num, den = scipy.signal.ss2tf(a, (a @ b[:, [j]]), e, e @ b[:, [j]])
                out[:, i] += scipy.signal.lfilter(num[0], den, u[:, j])
    return out


def rts_smooth(y: ArrayLike, q: float = 1.0, r: float = 150.0) -> NDArray[np.float64]:
    """Smooth a signal with the thesis's Kalman filter followed by the RTS smoother.

    Parameters
    ----------
    y : array_like
        Samples (any unit; ``q`` and ``r`` are in its squared unit, only ``r/q`` matters).
    q, r : float
        Process and measurement noise variances (thesis: 1 and 150).

    Returns
    -------
    ndarray
        The smoothed signal, same length.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or y.size < 3:
        raise ValueError("rts_smooth needs a 1-D signal of at least 3 samples")
    K, J, _ = steady_state_gains(q, r)
    y0 = y[0]
    z = np.column_stack([y - y0, np.concatenate([[0.0], y[:-1] - y0])])  # [y(t), y(t-1)]
    # filtered: x(t|t) = (I - K) F x(t-1|t-1) + K z(t)
    xf = _lti((np.eye(2) - K) @ F, K, z)
    # smoothed, backwards: xs(t) = J xs(t+1) + (I - J F) xf(t), xs(N-1) = xf(N-1)
    # reversed time tau = N-1-t; the first input is the initial value xs(N-1) = xf(N-1).
    u = xf[::-1] @ (np.eye(2) - J @ F).T
    u[0] = xf[-1]
    xs = _lti(J, np.eye(2), u)[::-1]
    return xs[:, 0] + y0
