"""Plots of the estimator (matplotlib imported inside the functions only)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from truckroad_sim.estimator.along import AlongResult
    from truckroad_sim.estimator.method1 import Method1Result
    from truckroad_sim.estimator.sensitivity import Sensitivity
    from truckroad_sim.road.classify import Classification

__all__ = ["plot_along", "plot_estimate", "plot_sensitivity"]

_LABELS = {"ms": "Ms", "mus": "Mus", "c": "c", "ks": "ks", "kt": "kt", "v": "v"}


def plot_estimate(
    result: Method1Result,
    truth: Classification | None = None,
    ax: Axes | None = None,
    title: str | None = None,
) -> Axes:
    """Estimated road PSD against the ISO classes (thesis figures 4.3 and 4.5).

    Parameters
    ----------
    result : Method1Result
        The estimate.
    truth : Classification, optional
        The true road's classification (``truckroad_sim.road.classify(road)``).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (a new figure otherwise).
    title : str, optional
        Axes title.
    """
    import matplotlib.pyplot as plt

    from truckroad_sim.road.plot import plot_iso_classes

    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 5.0), layout="constrained")
    plot_iso_classes(ax)
    if truth is not None:
        keep = truth.n > 0
        ax.loglog(
            truth.n[keep], truth.psd[keep], color="0.3", lw=0.5, alpha=0.6, label="true road PSD"
        )
        ax.loglog(
            truth.octave.centres,
            truth.octave.psd,
            "o",
            ms=5,
            mfc="none",
            color="0.2",
            label=f"true octave averages (class {truth.iso_class})",
        )
    ok = np.isfinite(result.psd) & (result.n > 0)
    ax.loglog(
        result.n[ok],
        result.psd[ok],
        color="tab:blue",
        lw=0.6,
        alpha=0.7,
        label=f"estimate ({result.speed:.1f} m/s, {result.fs:g} Hz)",
    )
    b = result.bands
    ax.loglog(
        b.centres, b.psd, "s", ms=4, color="tab:orange", label=f"{result.fit_bands}-octave averages"
    )
    for r in result.refused:
        ax.axvspan(r.lower, r.upper, color="tab:red", alpha=0.08, lw=0)
    lo, hi = result.fit_range
    ax.axvspan(lo, hi, color="tab:green", alpha=0.06, lw=0)
    if result.fit is not None:
        nn = np.geomspace(lo, hi, 16)
        ax.loglog(
            nn,
            result.fit(nn),
            color="k",
            lw=1.6,
            label=f"w = 2 fit: class {result.iso_class}, {result.gd_n0_db:.1f} dB"
            + ("" if result.valid else " (NOT VALID)"),
        )
    ax.set_xlim(2.0**-7, 2.0**2)
    ax.set_ylim(1e-9, 1e-1)
    ax.set_xlabel("spatial frequency n [cycles/m]")
    ax.set_ylabel("road PSD Gd(n) [m³/(cycles/m)]")
    ax.set_title(title or "Method 1: estimated road PSD")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=7, loc="lower left")
    return ax


def plot_sensitivity(sens: Sensitivity, ax: Axes | None = None, title: str | None = None) -> Axes:
    """Relative estimate error against angular frequency (thesis figure 6.1).

    Parameters
    ----------
    sens : Sensitivity
        From :func:`truckroad_sim.estimator.sensitivity.sensitivity`.
    ax : matplotlib.axes.Axes, optional
    title : str, optional
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 4.5), layout="constrained")
    for name, values in sens.linear.items():
        ax.semilogx(sens.omega, 100 * np.abs(values), label=_LABELS.get(name, name))
    ax.axvline(2 * np.pi * 1.52, color="0.6", ls=":", lw=0.8)
    ax.axvline(2 * np.pi * 7.12, color="0.6", ls=":", lw=0.8)
    ax.set_xlabel("angular frequency ω [rad/s]")
    ax.set_ylabel(f"|ΔΦ/Φ| [%] for {100 * abs(sens.rel_error):g} % error")
    ax.set_title(title or "Sensitivity of the Method 1 estimate")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=8)
    return ax


def plot_along(along: AlongResult, ax: Axes | None = None, title: str | None = None) -> Axes:
    """Gd(n0) per window along a drive, with the ISO class limits."""
    import matplotlib.pyplot as plt

    from truckroad_sim.road import class_table

    if ax is None:
        _, ax = plt.subplots(figsize=(9.0, 3.5), layout="constrained")
    mid = 0.5 * (along.start + along.stop)
    db = 10 * np.log10(along.gd_n0 / 1e-6)
    ax.plot(mid, db, "o-", ms=3, label="Method 1 Gd(n0)")
    ax.plot(mid[~along.valid], db[~along.valid], "x", color="tab:red", label="flagged")
    for c in class_table():
        ax.axhline(10 * np.log10(c.nominal_upper / 1e-6), color="0.8", lw=0.6)
        ax.text(mid[0], 10 * np.log10(c.gd_mean / 1e-6), c.name, fontsize=8, color="0.4")
    ax.set_xlabel("distance [m] (window centre)")
    ax.set_ylabel("Gd(n0) [dB re 1e-6 m³]")
    ax.set_title(title or "Estimates along the drive")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=7)
    return ax
