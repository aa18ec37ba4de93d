"""Plots of road spectra and profiles (matplotlib, imported on use)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from truckroad_sim.road.iso8608 import ISO_BAND, N0, class_table

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from truckroad_sim.road.classify import Classification
    from truckroad_sim.road.profile import RoadProfile

__all__ = ["plot_iso_classes", "plot_profile", "plot_psd"]


def plot_iso_classes(ax: Axes, n_range: tuple[float, float] = (2.0**-7, 2.0**2)) -> None:
    """Shade and label the ISO 8608 class bands A..H (limits at half and double the mean).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Log-log axes with n [cycles/m] and Gd [m^3].
    n_range : tuple of float
        Frequency range to draw [cycles/m].
    """
    n = np.geomspace(*n_range, 64)
    shades = np.linspace(0.93, 0.80, len(class_table()))
    for c, grey in zip(class_table(), shades, strict=True):
        lo = c.nominal_lower * (n / N0) ** -2
        hi = c.nominal_upper * (n / N0) ** -2
        ax.fill_between(n, lo, hi, color=str(grey), lw=0, zorder=0)
        ax.plot(n, c.gd_mean * (n / N0) ** -2, color="0.6", lw=0.6, ls=":", zorder=1)
        x_lab = n_range[1] / 1.6
        ax.text(
            x_lab,
            c.gd_mean * (x_lab / N0) ** -2,
            c.name,
            fontsize=8,
            color="0.35",
            ha="center",
            va="center",
            zorder=2,
        )
    for edge in ISO_BAND:
        ax.axvline(edge, color="0.5", lw=0.6, ls="--", zorder=1)


def plot_psd(result: Classification, ax: Axes | None = None, title: str | None = None) -> Axes:
    """Road PSD in log-log with the ISO classes, band averages and fitted lines.

    Parameters
    ----------
    result : Classification
        Output of :func:`truckroad_sim.road.classify`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (a new figure otherwise).
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 5.0), layout="constrained")
    plot_iso_classes(ax)
    keep = result.n > 0
    ax.loglog(
        result.n[keep],
        result.psd[keep],
        color="tab:blue",
        lw=0.6,
        alpha=0.6,
        label=f"Welch PSD ({result.segment_length:.0f} m segments)",
    )
    ax.loglog(
        result.third_octave.centres,
        result.third_octave.psd,
        "s",
        ms=3.5,
        color="tab:orange",
        label="third-octave averages",
    )
    ax.loglog(
        result.octave.centres,
        result.octave.psd,
        "o",
        ms=5,
        mfc="none",
        color="tab:red",
        label="octave averages",
    )
    n_fit = np.geomspace(*result.fit_range, 32)
    ax.loglog(
        n_fit,
        result.fit(n_fit),
        color="k",
        lw=1.6,
        label=f"w = 2 fit: Gd(n0) = {result.gd_n0 * 1e6:.1f}e-6 m³, class {result.iso_class}",
    )
    ff = result.free_fit
    ax.loglog(
        n_fit,
        ff(n_fit),
        color="k",
        lw=1.0,
        ls="--",
        label=f"free fit: Gd(n0) = {ff.gd_n0 * 1e6:.1f}e-6 m³, w = {ff.waviness:.2f}",
    )
    ax.set_xlim(2.0**-7, 2.0**2)
    finite = result.psd[keep][result.psd[keep] > 0]
    if finite.size:
        ax.set_ylim(max(finite.min() / 3, 1e-10), finite.max() * 3)
    ax.set_xlabel("spatial frequency n [cycles/m]")
    ax.set_ylabel("displacement PSD Gd(n) [m³/(cycles/m)]")
    ax.set_title(title or f"ISO 8608: class {result.iso_class}, {result.length:.0f} m")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=7, loc="lower left")
    return ax


def plot_profile(profile: RoadProfile, ax: Axes | None = None, title: str | None = None) -> Axes:
    """Left and right track heights against distance, segment changes and events marked.

    Parameters
    ----------
    profile : RoadProfile
        The road.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (a new figure otherwise).
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(10.0, 3.5), layout="constrained")
    x = profile.x
    step = max(1, profile.n // 20000)  # enough points for the eye, small files
    ax.plot(x[::step], 1e3 * profile.left[::step], lw=0.6, label="left track")
    ax.plot(x[::step], 1e3 * profile.right[::step], lw=0.6, alpha=0.8, label="right track")
    if profile.spec is not None:
        bounds = profile.spec.boundaries
        for i, seg in enumerate(profile.spec.segments):
            if i:
                ax.axvline(bounds[i], color="0.4", lw=0.8, ls="--")
            ax.text(
                0.5 * (bounds[i] + bounds[i + 1]),
                1.0,
                seg.spectrum.label,
                fontsize=8,
                ha="center",
                va="bottom",
                transform=ax.get_xaxis_transform(),
            )
        for ev in profile.spec.events:
            ax.axvspan(ev.position, ev.position + ev.length, color="tab:red", alpha=0.3, lw=0)
    ax.set_xlabel("distance x [m]")
    ax.set_ylabel("height [mm]")
    seed = "" if profile.seed is None else f", seed {profile.seed}"
    ax.set_title(
        title or f"road profile, {profile.length:.0f} m, dx = {profile.dx:g} m{seed}", pad=14
    )
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=7, loc="lower right")
    return ax
