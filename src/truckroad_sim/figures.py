"""Saving matplotlib figures: headless, atomically, by suffix (matplotlib imported on use)."""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["figure_bytes", "save_figure"]


def figure_bytes(fig: Any, fmt: str = "png", dpi: int = 120) -> bytes:
    """The encoded image of a figure (for writing atomically or inlining in HTML)."""
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    return buf.getvalue()


def save_figure(
    draw: Callable[[Any], Any],
    path: str | Path,
    size: tuple[float, float] = (7.0, 5.0),
    *,
    dpi: int = 120,
    axes: bool = True,
) -> Path:
    """Draw on a fresh figure and write it atomically; the suffix sets the format.

    Parameters
    ----------
    draw : callable
        Called with one Axes (``axes=True``) or with the Figure (``axes=False``).
    path : str or Path
        Image file (.png, .pdf, .svg, ...).
    size : tuple of float
        Figure size [inch].
    dpi : int
        Resolution of raster formats.
    axes : bool
        Whether ``draw`` gets an Axes or the whole Figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from truckroad_sim.io import atomic_write_bytes

    p = Path(path)
    fig = plt.figure(figsize=size, layout="constrained")
    try:
        draw(fig.add_subplot() if axes else fig)
        return atomic_write_bytes(p, figure_bytes(fig, p.suffix.lstrip(".") or "png", dpi))
    finally:
        plt.close(fig)
