"""Shared test settings: a non-interactive matplotlib backend, the repository root, roads."""

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def repo_root() -> Path:
    """The repository checkout (notebooks/, benchmarks/, scenarios/)."""
    return ROOT


class HoleRoad:
    """Flat road with a sharp-edged hole in the left track at 20 m (grid 10 mm)."""

    def __init__(self, length: float, depth: float, n: int = 6001, dx: float = 0.01) -> None:
        self.x0, self.dx = 0.0, dx
        x = np.arange(n) * dx
        inside = (x >= 20.0 - 1e-9) & (x < 20.0 + length - 1e-9)
        self.left = np.where(inside, -depth, 0.0)
        self.right = np.zeros(n)
        # linear interpolation between grid points widens the hole by one interval
        self.span = (np.count_nonzero(inside) + 1) * dx


@pytest.fixture(scope="session")
def hole_road() -> type[HoleRoad]:
    """:class:`HoleRoad`, to build with ``hole_road(length, depth)`` [m]."""
    return HoleRoad
