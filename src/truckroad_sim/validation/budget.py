"""The error budget (issue 12): summary table and figure of the ``error_budget`` study.

Each point of the study (its scenario ``name``: ``oracle``, one realism factor, or
``realistic``) is reduced by :func:`~truckroad_sim.validation.metrics.summarise` over
all its rows (classes and seeds pooled): Method 1 bias and spread against the driven
road and against the class mean [dB], class accuracy against the requested and the
driven class, the share of estimates the guards let through, Method 2's rank
correlation with the road, and the compensated Method 2's bias and spread. Each factor's
effect is its point minus the oracle (``d_bias_db``, ``d_spread_db``).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from truckroad_sim.io import atomic_write_text
from truckroad_sim.provenance import provenance
from truckroad_sim.validation.metrics import summarise

__all__ = ["budget_summary", "write_budget"]

COLUMNS = (
    "point",
    "n",
    "valid_share",
    "m1_bias_db",
    "m1_spread_db",
    "d_bias_db",
    "d_spread_db",
    "m1_bias_class_db",
    "m1_spread_class_db",
    "m1_right_requested",
    "m1_right_driven",
    "m2_rank",
    "m2c_bias_db",
    "m2c_spread_db",
)


def budget_summary(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One line per study point, in the study's order, with the effect against the oracle.

    Rows are grouped by their ``scenario`` (the point's name). ``d_bias_db`` and
    ``d_spread_db`` are the point's Method 1 bias and spread against the driven road
    minus the ``oracle`` point's (NaN without an oracle point).
    """
    lines = summarise([r for r in rows if not r.get("failed")], ["scenario"])
    for s in lines:
        s["point"] = s.pop("scenario")
    ref = next((s for s in lines if s["point"] == "oracle"), None)
    for s in lines:
        s["d_bias_db"] = s["m1_bias_db"] - ref["m1_bias_db"] if ref else math.nan
        s["d_spread_db"] = s["m1_spread_db"] - ref["m1_spread_db"] if ref else math.nan
    return [{k: s[k] for k in COLUMNS} for s in lines]


def _fmt(v: Any) -> Any:
    return f"{v:.4g}" if isinstance(v, float) else v


def write_budget(rows: Iterable[Mapping[str, Any]], folder: str | Path, **meta: Any) -> Path:
    """Write ``summary.csv`` (provenance in ``#`` comment lines) and ``error_budget.png``.

    Returns
    -------
    Path
        The CSV file.
    """
    folder = Path(folder)
    lines = budget_summary(list(rows))
    buf = io.StringIO()
    buf.write(f"# {json.dumps(provenance(study='error_budget', **meta), sort_keys=True)}\n")
    buf.write(
        "# Method 1 errors in dB: against the driven road (m1_bias/spread) and against the "
        "requested class mean (m1_*_class); shares in 0..1\n"
    )
    w = csv.DictWriter(buf, fieldnames=list(COLUMNS), lineterminator="\n")
    w.writeheader()
    for s in lines:
        w.writerow({k: _fmt(v) for k, v in s.items()})
    path = atomic_write_text(folder / "summary.csv", buf.getvalue())
    _figure(lines, folder / "error_budget.png")
    return path


def _figure(lines: list[dict[str, Any]], path: Path) -> None:
    import numpy as np

    from truckroad_sim.figures import save_figure

    names = [s["point"] for s in lines]
    y = np.arange(len(names))[::-1]

    def draw(fig: Any) -> None:
        ax1, ax2 = fig.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": [3, 2]})
        b = np.array([s["m1_bias_db"] for s in lines])
        sd = np.array([s["m1_spread_db"] for s in lines])
        bc = np.array([s["m1_bias_class_db"] for s in lines])
        sc = np.array([s["m1_spread_class_db"] for s in lines])
        ax1.errorbar(b, y + 0.15, xerr=sd, fmt="o", label="against the driven road")
        ax1.errorbar(bc, y - 0.15, xerr=sc, fmt="s", label="against the class mean")
        ax1.axvline(0.0, color="0.5", lw=0.8)
        ax1.set_yticks(y, names)
        ax1.set_xlabel("Method 1 error in Gd(n0) [dB] (mean +/- 1 s.d.)")
        ax1.legend(loc="lower left", fontsize=8)
        ax2.barh(y + 0.2, [s["m1_right_requested"] for s in lines], 0.2, label="M1 class right")
        ax2.barh(y, [s["valid_share"] for s in lines], 0.2, label="M1 let through by guards")
        ax2.barh(y - 0.2, [s["m2_rank"] for s in lines], 0.2, label="M2 rank correlation")
        ax2.set_xlim(0, 1)
        ax2.set_xlabel("share / Spearman rho [-]")
        ax2.legend(loc="lower right", fontsize=7)
        fig.suptitle("Error budget: from the exact oracle, one factor at a time, to realistic")

    save_figure(draw, path, size=(10.0, 0.45 * len(names) + 2.0), axes=False)
