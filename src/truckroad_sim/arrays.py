"""Small array helpers shared by the numpy-only stages."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["readonly"]


def readonly(a: ArrayLike) -> NDArray[np.float64]:
    """A contiguous float64 array with the values of ``a`` that cannot be written to.

    Result dataclasses are frozen; their arrays are made read-only too, so a caller
    cannot change a result (or a cached road) behind its back. ``a`` itself is never
    modified (its write flag included): a writable array of the caller's is copied, an
    array that is already read-only is shared through a read-only view.
    """
    out = np.ascontiguousarray(a, dtype=np.float64)
    if isinstance(a, np.ndarray) and np.may_share_memory(out, a):
        # Writable input: copy, or the caller could still change the result through it.
        # Read-only input: its owner froze it; a view shares it without copying.
        out = out.copy() if a.flags.writeable else out.view()
    out.setflags(write=False)
    return out
