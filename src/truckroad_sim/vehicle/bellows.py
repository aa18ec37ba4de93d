"""Polytropic air bellows: exact force law and its ReLU-piece fit for MuJoCo.

Coordinates: ``e`` is the bellows extension from its design height [m], positive when
the bellows lengthens (rebound). With effective area ``A(e) = A0 + a1 e`` and volume
``V(e) = V0 + A0 e + a1 e**2 / 2`` (the integral of the area), the polytropic law
``p V**n = C`` gives the bellows force

``F(e) = (p - p_atm) A(e) = C f(e) - p_atm A(e)``, with ``f(e) = A(e) / V(e)**n``.

The charge ``C`` is carried in MuJoCo as an actuator activation ``act = C / C_ref`` with
``C_ref = p_atm V0**n``: ``act`` is the absolute pressure, in atmospheres, that the air
in the bellows would have at design height. ``f`` is represented as

``f(e) ~ c0 + c1 e + sum_i s_i max(0, k_i - e)``, ``s_i >= 0``,

i.e. one unclipped affine-gain actuator plus one clipped affine-gain actuator per
knot ``k_i``, all sharing ``act`` (see ``models/README.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares, lsq_linear, minimize

__all__ = ["BellowsFit", "exact_f", "exact_force", "fit_bellows", "volume_for_rate"]


def _area(e: np.ndarray | float, area: float, area_slope: float) -> np.ndarray:
    return area + area_slope * np.asarray(e, dtype=float)


def _volume(e: np.ndarray | float, area: float, area_slope: float, volume: float) -> np.ndarray:
    e = np.asarray(e, dtype=float)
    return volume + area * e + 0.5 * area_slope * e**2


def exact_f(
    e: np.ndarray | float, area: float, area_slope: float, volume: float, n: float
) -> np.ndarray:
    """Shape function ``f(e) = A(e) / V(e)**n`` [m^2 / m^(3 n)].

    Parameters
    ----------
    e : array_like
        Bellows extension from design height [m].
    area, area_slope : float
        Effective area at design height [m^2] and its slope dA/de [m^2/m].
    volume : float
        Volume at design height [m^3].
    n : float
        Polytropic exponent [-].
    """
    return _area(e, area, area_slope) / _volume(e, area, area_slope, volume) ** n


def exact_force(
    e: np.ndarray | float,
    charge: float,
    area: float,
    area_slope: float,
    volume: float,
    n: float,
    p_atm: float,
) -> np.ndarray:
    """Exact polytropic bellows force [N], positive pushing the bellows apart.

    Parameters
    ----------
    e : array_like
        Bellows extension from design height [m].
    charge : float
        Charge as ``act = C / (p_atm V0**n)`` [-] (absolute pressure at design height in
        units of ``p_atm``).
    area, area_slope, volume, n, p_atm : float
        Effective area [m^2], its slope [m^2/m], design volume [m^3], polytropic exponent
        [-] and atmospheric pressure [Pa].
    """
    c = charge * p_atm * volume**n
    return c * exact_f(e, area, area_slope, volume, n) - p_atm * _area(e, area, area_slope)


def volume_for_rate(
    rate: float, force: float, area: float, area_slope: float, n: float, p_atm: float
) -> float:
    """Design volume [m^3] that gives a bellows rate ``rate`` [N/m] at force ``force`` [N].

    Linearising ``F(e)`` at ``e = 0``: ``K = -dF/de = n p_abs A0**2 / V0 - p_gauge a1``,
    hence ``V0 = n p_abs A0**2 / (K + p_gauge a1)``.
    """
    p_gauge = force / area
    p_abs = p_gauge + p_atm
    return n * p_abs * area**2 / (rate + p_gauge * area_slope)


@dataclass(frozen=True)
class BellowsFit:
    """ReLU-piece representation of ``C_ref f(e)``, the bellows force per unit charge.

    ``C_ref f(e) ~ affine_gain[0] + affine_gain[1] e
    + sum_i piece_gain[i] max(0, knots[i] - e)``; the bellows force is that times
    ``act`` minus ``p_atm A(e)``.

    Attributes
    ----------
    knots : tuple of float
        Knot positions ``k_i`` [m] (bellows extension).
    piece_gain : tuple of float
        ``C_ref * s_i`` [N/m per unit act]; the piece force is
        ``act * piece_gain[i] * max(0, knots[i] - e)``.
    affine_gain : tuple of float
        ``(C_ref * c0 [N], C_ref * c1 [N/m])`` per unit act.
    fit_range : tuple of float
        Extension range the fit was made over [m].
    """

    knots: tuple[float, ...]
    piece_gain: tuple[float, ...]
    affine_gain: tuple[float, float]
    fit_range: tuple[float, float]

    def force_per_act(self, e: np.ndarray | float) -> np.ndarray:
        """Fitted ``C_ref f(e)`` [N per unit act] at extension ``e`` [m]."""
        e = np.asarray(e, dtype=float)
        out = self.affine_gain[0] + self.affine_gain[1] * e
        for k, g in zip(self.knots, self.piece_gain, strict=True):
            out = out + g * np.maximum(0.0, k - e)
        return out


def _basis(e: np.ndarray, knots: np.ndarray) -> np.ndarray:
    return np.column_stack([np.ones_like(e), e, np.maximum(0.0, knots[None, :] - e[:, None])])


def _solve(
    e: np.ndarray, target: np.ndarray, w: np.ndarray, knots: np.ndarray, anchor_weight: float
) -> tuple[np.ndarray, float, np.ndarray]:
    # Rows at e = 0 (value and slope, heavily weighted) pin the static force and the
    # linearised rate at design height, so the static keyframe and the thesis modes
    # do not inherit the fit error.
    a = _basis(e, knots) * w[:, None]
    b = target * w
    d = 1e-7
    e0 = np.array([-d, 0.0, d])
    b0 = _basis(e0, knots)
    row_val = b0[1]
    row_slope = (b0[2] - b0[0]) / (2 * d)
    f0 = np.interp(0.0, e, target)
    # target is normalised, so f0 ~ 1 and the slope is O(1/m): scale rows alike.
    i0 = np.searchsorted(e, 0.0)
    slope0 = (target[i0 + 1] - target[i0 - 1]) / (e[i0 + 1] - e[i0 - 1])
    a = np.vstack([a, anchor_weight * row_val, anchor_weight * 0.1 * row_slope])
    b = np.concatenate([b, [anchor_weight * f0, anchor_weight * 0.1 * slope0]])
    lb = np.concatenate([[-np.inf, -np.inf], np.zeros(knots.size)])
    res = lsq_linear(a, b, bounds=(lb, np.full(knots.size + 2, np.inf)), method="bvls")
    resid = a[:-2] @ res.x - b[:-2]
    return res.x, float(resid @ resid), resid


def fit_bellows(
    area: float,
    area_slope: float,
    volume: float,
    n: float,
    p_atm: float,
    n_pieces: int = 12,
    fit_range: tuple[float, float] = (-0.15, 0.16),
    n_samples: int = 311,
) -> BellowsFit:
    """Fit ``C_ref f(e)`` with ``n_pieces`` free-knot ReLU pieces.

    The fit minimises the relative error of ``f`` (non-negative least squares on the
    piece slopes, knots moved by a variable-projection least-squares on top), with the value
    and slope at
    ``e = 0`` pinned. The grid must contain 0 (design height).

    Parameters
    ----------
    area, area_slope, volume, n, p_atm : float
        Bellows hardware: effective area [m^2], dA/de [m^2/m], design volume [m^3],
        polytropic exponent [-], atmospheric pressure [Pa].
    n_pieces : int
        Number of clipped pieces (each one MuJoCo actuator per bellows).
    fit_range : tuple of float
        Bellows extension range [m]; should cover bump stop to rebound limit times the
        lever ratio.
    n_samples : int
        Number of fit points (odd, so that 0 is on a symmetric grid).

    Returns
    -------
    BellowsFit
    """
    lo, hi = fit_range
    if not lo < 0.0 < hi:
        raise ValueError(f"fit_range {fit_range} must contain the design height 0")
    e = np.union1d(np.linspace(lo, hi, n_samples), [0.0])
    f = exact_f(e, area, area_slope, volume, n)
    f_ref = float(exact_f(0.0, area, area_slope, volume, n))
    target = f / f_ref
    w = 1.0 / target  # relative error
    anchor = 1e3

    # Initial knots equidistribute sqrt(f''), the optimal density for piecewise-linear
    # interpolation; the optimiser then moves them.
    f2 = np.abs(np.gradient(np.gradient(target, e), e))
    cdf = np.cumsum(np.sqrt(f2))
    cdf = (cdf - cdf[0]) / (cdf[-1] - cdf[0])
    q = (np.arange(n_pieces) + 0.5) / n_pieces
    k0 = np.interp(q, cdf, e)

    def to_knots(z: np.ndarray) -> np.ndarray:
        # Logistic map keeps every knot inside the fit range without bounds.
        return np.sort(lo + (hi - lo) / (1.0 + np.exp(-z)))

    z0 = np.log((k0 - lo) / (hi - k0))
    # Nelder-Mead escapes the poor local minima of the knot problem; least squares
    # then polishes (together about 2 s, cached per hardware in vehicle.model).
    opt = minimize(
        lambda z: _solve(e, target, w, to_knots(z), anchor)[1],
        z0,
        method="Nelder-Mead",
        options={"maxiter": 4000, "xatol": 1e-7, "fatol": 1e-16},
    )
    opt = least_squares(
        lambda z: _solve(e, target, w, to_knots(z), anchor)[2], opt.x, diff_step=1e-5
    )
    knots = to_knots(opt.x)
    # A knot at or beyond the last sample makes its piece max(0, k - e) = k - e on the
    # whole grid, collinear with the affine part: the solver then returns a huge gain
    # (1e13 seen for V0 = 10.8 L) cancelled by a huge affine term, which loses the value
    # and slope at e = 0 to rounding (1.8 % off the design-height rate). A knot at or
    # below the first sample gives a zero column. Such pieces carry nothing the others
    # cannot: solve without them and give them zero gain.
    active = (knots > e[0]) & (knots < e[-1])
    coef = np.zeros(knots.size + 2)
    sub, _, _ = _solve(e, target, w, knots[active], anchor)
    coef[:2] = sub[:2]
    coef[2:][active] = sub[2:]
    c_ref = p_atm * volume**n
    scale = c_ref * f_ref
    return BellowsFit(
        knots=tuple(float(k) for k in knots),
        piece_gain=tuple(float(scale * s) for s in coef[2:]),
        affine_gain=(float(scale * coef[0]), float(scale * coef[1])),
        fit_range=(float(lo), float(hi)),
    )
