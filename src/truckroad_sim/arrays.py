"""Small array helpers shared by the numpy-only stages."""

from __future__ import annotations

import ctypes
import functools
import mmap
import sys
from collections.abc import Callable
from typing import Any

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
        f = ctypes.CDLL(None).madvise
    except (OSError, AttributeError):
        return None
    f.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    f.restype = ctypes.c_int
    return f


def small_pages(a: NDArray[Any]) -> NDArray[Any]:
    """Advise the kernel to back ``a``, a new array not written yet, by normal pages.

    Why: where numpy's huge-page advice is on (Linux, kernel 4.6 or later, unless
    ``NUMPY_MADVISE_HUGEPAGE=0``), numpy asks for transparent huge pages for every array
    of 4 MiB or more. On the project's VMs the first write to such fresh memory costs
    about 6 times as much as with normal pages (a 31 MB block: 75 ms against 12 ms,
    medians of 20 blocks, ``benchmarks/bench_pages.py``). The simulator's Drive
    sensordata block and its control blocks are fresh memory for every drive; with
    them on normal pages, ``simulate()``'s calling thread spent 95 ms of CPU time per
    4 km drive instead of 142 ms when every drive's memory was fresh (the drives kept),
    and 89 ms instead of 92 ms when the allocator handed the last drive's memory back.

    Parameters
    ----------
    a : numpy.ndarray
        A C-contiguous array that owns its memory, just allocated (``np.empty``; after
        ``np.zeros`` the advice only helps where ``calloc`` left the pages untouched).

    Returns
    -------
    numpy.ndarray
        ``a`` itself, with its values and layout unchanged.

    Notes
    -----
    Advice only. Nothing happens where the call is not available (not Linux) or is
    refused, for arrays below numpy's huge-page size, and for arrays that are not
    C-contiguous or do not own their memory (the advised range would not be theirs).
    The advice covers the pages wholly inside the array. It stays on those pages
    after the array is freed; where the allocator reuses heap memory for later
    arrays, they get normal pages too.
    """
    f = _madvise() if a.nbytes >= _HUGE_FROM else None
    if f is not None and a.flags.c_contiguous and a.flags.owndata:
        page = mmap.PAGESIZE
        start = a.ctypes.data
        lo = -(-start // page) * page  # the pages wholly inside the array
        hi = (start + a.nbytes) // page * page
        if hi > lo:
            f(lo, hi - lo, _MADV_NOHUGEPAGE)
    return a
