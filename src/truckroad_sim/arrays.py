"""Small array helpers shared by the numpy-only stages."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["readonly"]


def readonly(a: ArrayLike) -> NDArray[np.float64]:
    """A contiguous float64 copy-if-needed of ``a`` that cannot be written to.

    Result dataclasses are frozen; their arrays are made read-only too, so a caller
    cannot change a result (or a cached road) behind its back.
    """
    out = np.ascontiguousarray(a, dtype=np.float64)
    out.setflags(write=False)
    return out
