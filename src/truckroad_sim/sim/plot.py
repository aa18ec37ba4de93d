"""Plots of a :class:`Drive`'s main signals (matplotlib; units on every axis)."""

from __future__ import annotations

from typing import Any

import numpy as np

from truckroad_sim.sim.drive import Drive

__all__ = ["plot_drive"]

_CORNER_LABELS = ("front left", "front right", "rear left", "rear right")
#: Plot at most this many points per line (every k-th record; the NPZ has them all).
_MAX_POINTS = 60_000


def plot_drive(drive: Drive, fig: Any = None, title: str | None = None) -> Any:
    """Five stacked panels over time: level, deflection, tyre forces, bellows, acceleration.

    Parameters
    ----------
    drive : Drive
        The drive to show.
    fig : matplotlib.figure.Figure, optional
        Figure to draw on (default: a new 10 x 12 in figure).
    title : str, optional
        Figure title (default: the case name and vehicle).

    Returns
    -------
    matplotlib.figure.Figure

    Notes
    -----
    Panels: (1) level sensor, ECU command and filtered level [mm]; (2) suspension
    deflection per corner (+ rebound) [mm]; (3) tyre forces [kN] with lift-off instants
    marked on the time axis; (4) bellows gauge pressure [bar]; (5) vertical chassis and
    seat acceleration [m/s^2]. Long drives are thinned to at most 60 000 points per line.
    """
    import matplotlib.pyplot as plt

    if fig is None:
        fig = plt.figure(figsize=(10.0, 12.0), layout="constrained")
    axes = fig.subplots(5, 1, sharex=True)
    step = max(1, drive.t.size // _MAX_POINTS)
    t = drive.t[::step]
    s = slice(None, None, step)

    ax = axes[0]
    ax.plot(t, 1e3 * drive.level[s], lw=0.6, label="level sensor (rear left)")
    ax.plot(t, 1e3 * drive.level_filtered[s], lw=1.2, label="ECU filtered")
    ax.plot(t, 1e3 * drive.level_command[s], "k--", lw=1.0, label="command")
    ax.set_ylabel("level [mm]")
    ax.legend(loc="upper right", fontsize=8, ncol=3)

    ax = axes[1]
    for i, name in enumerate(_CORNER_LABELS):
        ax.plot(t, 1e3 * drive.extension[s, i], lw=0.5, label=name)
    ax.set_ylabel("deflection (+ rebound) [mm]")
    ax.legend(loc="upper right", fontsize=8, ncol=4)

    ax = axes[2]
    for i, name in enumerate(_CORNER_LABELS):
        ax.plot(t, 1e-3 * drive.tyre_force[s, i], lw=0.5, label=name)
    lifted = drive.lift_off.any(axis=1)
    n_lift = int(lifted.sum())
    if n_lift:
        ax.plot(
            drive.t[lifted],
            np.zeros(n_lift),
            "rv",
            ms=4,
            label=f"lift-off ({n_lift * drive.dt:.3f} s in total)",
        )
    ax.set_ylabel("tyre force [kN]")
    ax.legend(loc="upper right", fontsize=8, ncol=5)

    ax = axes[3]
    ax.plot(t, 1e-5 * drive.bellows_pressure[s, 0], lw=0.6, label="rear left")
    ax.plot(t, 1e-5 * drive.bellows_pressure[s, 1], lw=0.6, label="rear right")
    ax.set_ylabel("bellows gauge pressure [bar]")
    ax.legend(loc="upper right", fontsize=8, ncol=2)

    ax = axes[4]
    ax.plot(t, drive.acc_chassis[s, 2], lw=0.5, label="chassis CoM, vertical")
    ax.plot(t, drive.acc_seat[s, 2], lw=0.5, label="driver's seat, vertical")
    ax.set_ylabel("acceleration [m/s$^2$]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", fontsize=8, ncol=2)

    for ax in axes:
        ax.grid(True, alpha=0.3)
    if title is None:
        v = drive.meta.get("vehicle", {}).get("name", "?")
        title = f"{drive.meta.get('case', 'drive')} ({v})"
    fig.suptitle(title)
    return fig
