"""Small array helpers shared by the numpy-only stages."""

from __future__ import annotations

import ctypes
import functools
import mmap
import sys
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["readonly", "small_pages"]

#: numpy advises the kernel to back arrays of at least this many bytes with transparent
#: huge pages (its ``NUMPY_MADVISE_HUGEPAGE`` default on Linux).
_HUGE_FROM = 1 << 22
_MADV_NOHUGEPAGE = 15  # <sys/mman.h> on Linux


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


@functools.cache
def _madvise() -> Callable[[int, int, int], int] | None:
    """libc's ``madvise(2)``, or None where there is no Linux libc to call."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        f = ctypes.CDLL(None, use_errno=True).madvise
    except (OSError, AttributeError):
        return None
    f.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    f.restype = ctypes.c_int
    return f


def small_pages(a: np.ndarray) -> np.ndarray:
    """``a``, a new array not written yet, with its memory to be backed by normal pages.

    Why: numpy asks Linux for transparent huge pages for every array of 4 MiB or more.
    On the project's VMs the first write to such fresh memory costs about 6 times as
    much as with normal pages (a 31 MB block: 75 ms against 12 ms, medians of 20,
    ``benchmarks/bench_pages.py``). The simulator's large blocks (a Drive's per-step
    sensordata, the chunks' controls and states) are fresh memory for every drive a
    caller keeps; with them on normal pages ``simulate()``'s calling thread spends a
    third less CPU time per such drive, time that parallel sweeps take from the physics.

    Advice only: the values, the layout and the array are unchanged; where the call is
    not available (not Linux) or refused, nothing happens. Arrays below numpy's
    huge-page size are returned as they are.
    """
    f = _madvise() if a.nbytes >= _HUGE_FROM else None
    if f is not None:
        page = mmap.PAGESIZE
        start = a.ctypes.data
        lo = -(-start // page) * page  # the pages wholly inside the array
        hi = (start + a.nbytes) // page * page
        if hi > lo:
            f(lo, hi - lo, _MADV_NOHUGEPAGE)
    return a
