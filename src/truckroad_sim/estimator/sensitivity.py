"""Sensitivity of the Method 1 estimate to model and speed errors (thesis chapter 6).

``Phi_U(n) = v g(f) Phi_Y(f)`` with ``g = |G(i 2 pi f)|^-2``. For a relative error
``e`` in parameter ``p`` the relative error of the estimate is, to first order,
``e * S_p(f)`` with the logarithmic sensitivity

    S_p = d log g / d log p = -2 p Re( (dG/dp) / G ),

computed here from the exact derivative of ``G(s)`` (not the thesis's garbled
eq. 6.4), or by the complex step on ``h(p) = G(i w; p) G(-i w; p) = |G|^2`` (analytic
in ``p``). The exact (non-linearised) change ``g(p (1 + e)) / g(p) - 1`` is also
given.

Speed: the factor ``v`` passes on linearly (``e``, the thesis's statement). But the
speed also maps ``f`` to ``n = f / v``; for a road ``Gd ~ n^-w`` the total error of
the estimate at a given ``n`` is ``(1 + e)^(1 - w) - 1`` (about -9 % for +10 % and
w = 2): the two effects nearly cancel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from truckroad_sim.estimator.model import PARAMETERS, QuarterCar

__all__ = ["Sensitivity", "inverse_gain", "log_sensitivity", "sensitivity"]


def inverse_gain(
    omega: ArrayLike,
    ms: complex,
    mus: complex,
    ks: complex,
    kt: complex,
    c: complex,
    formula: Literal["exact", "thesis-printed"] = "exact",
) -> NDArray:
    """``g = |G(i omega)|^-2`` in real arithmetic (so the complex step applies).

    ``formula="thesis-printed"`` evaluates the thesis's printed eq. 6.4, which is
    dimensionally inconsistent (``Ms ks Mus``, ``ks^2 Mus`` terms; poles near 1.40 Hz
    and 87 Hz instead of 1.52 and 7.12 Hz). It is provided only to show that it, and
    not the model of section 3.1.1, reproduces the numbers quoted in chapter 6.
    """
    w2 = np.asarray(omega, dtype=float) ** 2
    if formula == "exact":
        re = ms * mus * w2**2 - (ms * ks + ms * kt + mus * ks) * w2 + ks * kt
        im_w = -c * (ms + mus) * w2 + c * kt  # Im(den) / omega
    elif formula == "thesis-printed":
        re = (
            ms * mus * w2**2
            - (ms * ks * mus + ms * kt + ks * mus) * w2
            + (ks**2 * mus + ks * kt - ks**2)
        )
        im_w = -c * (ms + mus) * w2 + c * (ks * mus + kt - ks)
    else:
        raise ValueError(f"formula {formula!r}: use 'exact' or 'thesis-printed'")
    return (re**2 + w2 * im_w**2) / (ms * kt * w2) ** 2


def log_sensitivity(
    model: QuarterCar,
    f: ArrayLike,
    name: str,
    method: Literal["analytic", "complex-step"] = "analytic",
    formula: Literal["exact", "thesis-printed"] = "exact",
) -> NDArray[np.float64]:
    """``S_p(f) = d log g / d log p`` for ``g = |G(i 2 pi f)|^-2``.

    Parameters
    ----------
    model : QuarterCar
        The nominal model.
    f : array_like
        Frequencies [Hz].
    name : {"ms", "mus", "c", "ks", "kt"}
        The parameter.
    method : {"analytic", "complex-step"}
        Exact quotient-rule derivative of ``G``, or the complex step on the real form
        of ``g`` (step 1e-30 relative; exact to rounding). ``formula="thesis-printed"``
        always uses the complex step.
    formula : {"exact", "thesis-printed"}
        The transfer function (see :func:`inverse_gain`).
    """
    if name not in PARAMETERS:
        raise ValueError(f"unknown parameter {name!r}: use one of {', '.join(PARAMETERS)}")
    if method not in ("analytic", "complex-step"):
        raise ValueError(f"method {method!r}: use 'analytic' or 'complex-step'")
    f = np.asarray(f, dtype=float)
    p = getattr(model, name)
    if method == "analytic" and formula == "exact":
        return -2.0 * p * np.real(model.response_derivative(f, name) / model.response(f))
    h = 1e-30 * p
    params: dict[str, complex] = {k: getattr(model, k) for k in PARAMETERS}
    params[name] = p + 1j * h
    g = inverse_gain(2 * np.pi * f, **params, formula=formula)
    return p * np.imag(g) / h / np.real(g)


@dataclass(frozen=True)
class Sensitivity:
    """Relative errors of the Method 1 estimate for a relative parameter error.

    Attributes
    ----------
    f : ndarray
        Frequencies [Hz] (``omega = 2 pi f`` [rad/s]).
    rel_error : float
        The relative parameter error ``e`` (0.1 for the thesis's 10 %).
    linear : dict of str to ndarray
        First-order relative error ``e S_p(f)`` for each parameter, and ``"v"`` (= e).
    exact : dict of str to ndarray
        ``g(p (1 + e)) / g(p) - 1``, and for ``"v"`` the factor alone (= e).
    speed_mapped : float
        Speed error including the frequency mapping, for a w = 2 road: ``(1 + e)^-1 - 1``.
    """

    f: NDArray[np.float64] = field(repr=False)
    rel_error: float
    linear: dict[str, NDArray[np.float64]] = field(repr=False)
    exact: dict[str, NDArray[np.float64]] = field(repr=False)
    speed_mapped: float

    @property
    def omega(self) -> NDArray[np.float64]:
        """Angular frequencies [rad/s]."""
        return 2.0 * np.pi * self.f

    def at(self, omega: float, which: Literal["linear", "exact"] = "linear") -> dict[str, float]:
        """Relative errors at angular frequency ``omega`` [rad/s] (log-interpolated)."""
        table = self.linear if which == "linear" else self.exact
        lw = np.log(self.omega)
        return {k: float(np.interp(np.log(omega), lw, v)) for k, v in table.items()}


def sensitivity(
    model: QuarterCar | None = None,
    f: ArrayLike | None = None,
    rel_error: float = 0.1,
    formula: Literal["exact", "thesis-printed"] = "exact",
) -> Sensitivity:
    """Thesis figure 6.1: relative estimate error for ``rel_error`` in each parameter.

    Parameters
    ----------
    model : QuarterCar, optional
        Nominal model (default: thesis table 3.1).
    f : array_like, optional
        Frequencies [Hz]; default 400 log-spaced from 0.01 rad/s to 1000 rad/s.
    rel_error : float
        Relative parameter error (thesis: 0.1).
    formula : {"exact", "thesis-printed"}
        The transfer function (see :func:`inverse_gain`); the printed one only to
        compare with the thesis's figure.
    """
    model = model or QuarterCar()
    f = np.geomspace(0.01, 1000.0, 400) / (2 * np.pi) if f is None else np.asarray(f, float)
    omega = 2 * np.pi * f
    nominal = {k: getattr(model, k) for k in PARAMETERS}
    g0 = inverse_gain(omega, **nominal, formula=formula)
    linear: dict[str, NDArray[np.float64]] = {}
    exact: dict[str, NDArray[np.float64]] = {}
    for name in PARAMETERS:
        linear[name] = rel_error * log_sensitivity(model, f, name, formula=formula)
        g1 = inverse_gain(
            omega, **(nominal | {name: nominal[name] * (1.0 + rel_error)}), formula=formula
        )
        exact[name] = g1 / g0 - 1.0
    linear["v"] = np.full(f.shape, rel_error)
    exact["v"] = np.full(f.shape, rel_error)
    return Sensitivity(f, rel_error, linear, exact, (1.0 + rel_error) ** -1.0 - 1.0)
