"""Honest metrics of study rows: against the driven road and against the class mean.

The error against the driven road's own spectrum (``m1_error_db``: the same bands of
the road under the wheel) measures the estimator. The error against the requested
class's mean Gd(n0) (``m1_error_class_db``) is what a user of the estimate sees: it
adds the road's own deviation from its class, which is what the thesis's distance
claim is about. Both go into every row and every summary, with class correctness
against the requested class as well as against the class of the road driven.

:func:`class_metrics` adds the per-row columns; :func:`summarise` reduces rows to one
line per group (bias and spread in dB against both references, class accuracy, the
share of valid estimates, Method 2's rank correlation with the road and the
compensated Method 2's error).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["class_metrics", "summarise"]


def _f(x: Any) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return math.nan
    return v


def class_metrics(row: Mapping[str, Any]) -> dict[str, Any]:
    """Per-row class-mean columns from a row's Gd(n0) estimates and its class target.

    Reads ``m1_class``, ``requested_class`` (one class, else no verdict), ``true_class``,
    ``m2c_gd_n0`` and ``class_gd_n0`` [m^3]. Returns ``m1_right_requested``,
    ``m1_right_driven`` (bool, False when no class), ``m2c_error_class_db`` [dB] and
    ``road_vs_class_db``: the driven road's own Gd(n0) (estimator bands) against its
    class mean [dB].
    """
    req = str(row.get("requested_class", "") or "")
    m1 = str(row.get("m1_class", "") or "")
    class_gd = _f(row.get("class_gd_n0"))
    m2c = _f(row.get("m2c_gd_n0"))
    band = _f(row.get("true_gd_n0_band"))
    ok = math.isfinite(class_gd) and class_gd > 0
    return {
        "m1_right_requested": bool(m1) and "," not in req and m1 == req,
        "m1_right_driven": bool(m1) and m1 == str(row.get("true_class", "")),
        "m2c_error_class_db": 10 * math.log10(m2c / class_gd)
        if ok and math.isfinite(m2c) and m2c > 0
        else math.nan,
        "road_vs_class_db": 10 * math.log10(band / class_gd)
        if ok and math.isfinite(band) and band > 0
        else math.nan,
    }


def _spread(x: np.ndarray) -> float:
    return float(np.std(x, ddof=1)) if x.size > 1 else math.nan


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    if np.count_nonzero(ok) < 3 or np.unique(a[ok]).size < 2 or np.unique(b[ok]).size < 2:
        return math.nan
    from scipy.stats import spearmanr

    return float(spearmanr(a[ok], b[ok]).statistic)


def summarise(
    rows: Iterable[Mapping[str, Any]], by: Sequence[str], *, valid_only: bool = False
) -> list[dict[str, Any]]:
    """One summary per group of rows.

    Parameters
    ----------
    rows : iterable of mappings
        Study rows (as :func:`~truckroad_sim.validation.case.run_case` writes them).
    by : sequence of str
        Columns whose values define the groups (in first-seen order).
    valid_only : bool
        Use only rows with ``m1_valid`` for the Method 1 statistics.

    Returns
    -------
    list of dict
        Per group: the ``by`` values, ``n`` rows, ``valid_share``; Method 1
        ``m1_bias_db`` / ``m1_spread_db`` (mean and sample standard deviation of
        ``m1_error_db``: against the driven road), ``m1_bias_class_db`` /
        ``m1_spread_class_db`` (against the class mean), ``m1_rms_class_db``,
        ``m1_right_requested`` and ``m1_right_driven`` (shares of rows); Method 2
        ``m2_rank`` (Spearman correlation of ``m2_rms`` with the driven road's
        ``true_gd_n0``) and ``m2c_bias_db`` / ``m2c_spread_db`` (compensated Method 2
        against the driven road). NaN where a group has no usable values.
    """
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in by), []).append(r)
    out = []
    for key, rs in groups.items():
        valid = np.array([bool(r.get("m1_valid")) for r in rs])
        use = valid if valid_only else np.ones(len(rs), bool)
        col = lambda name, rs=rs: np.array([_f(r.get(name)) for r in rs])  # noqa: E731
        e_road, e_class = col("m1_error_db")[use], col("m1_error_class_db")[use]
        e_road, e_class = e_road[np.isfinite(e_road)], e_class[np.isfinite(e_class)]
        extra = [class_metrics(r) for r in rs]
        right_req = np.array([x["m1_right_requested"] for x in extra])[use]
        right_drv = np.array([x["m1_right_driven"] for x in extra])[use]
        m2c = col("m2c_error_db")
        m2c = m2c[np.isfinite(m2c)]
        out.append(
            dict(zip(by, key, strict=True))
            | {
                "n": len(rs),
                "valid_share": float(np.mean(valid)),
                "m1_bias_db": float(np.mean(e_road)) if e_road.size else math.nan,
                "m1_spread_db": _spread(e_road),
                "m1_bias_class_db": float(np.mean(e_class)) if e_class.size else math.nan,
                "m1_spread_class_db": _spread(e_class),
                "m1_rms_class_db": float(np.sqrt(np.mean(e_class**2)))
                if e_class.size
                else math.nan,
                "m1_right_requested": float(np.mean(right_req)) if right_req.size else math.nan,
                "m1_right_driven": float(np.mean(right_drv)) if right_drv.size else math.nan,
                "m2_rank": _spearman(col("m2_rms"), col("true_gd_n0")),
                "m2c_bias_db": float(np.mean(m2c)) if m2c.size else math.nan,
                "m2c_spread_db": _spread(m2c),
            }
        )
    return out
