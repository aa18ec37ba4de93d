"""truckroad_sim.arrays: small_pages keeps an array as it is and advises normal pages."""

from __future__ import annotations

import os

import numpy as np
import pytest

from truckroad_sim.arrays import small_pages


def _vm_flags(address: int) -> list[str]:
    """VmFlags of the mapping of this process that contains ``address`` (Linux)."""
    flags: list[str] = []
    inside = False
    with open("/proc/self/smaps") as f:
        for line in f:
            head = line.split()[0]
            if "-" in head and not head.endswith(":"):
                lo, hi = (int(v, 16) for v in head.split("-"))
                inside = lo <= address < hi
            elif inside and head == "VmFlags:":
                flags = line.split()[1:]
                break
    return flags


def test_small_pages_returns_the_same_array() -> None:
    a = np.arange(1 << 20, dtype=float)  # 8 MiB, above numpy's huge-page size
    b = small_pages(a)
    assert b is a
    np.testing.assert_array_equal(b, np.arange(1 << 20, dtype=float))
    small = np.ones(10)
    assert small_pages(small) is small


@pytest.mark.skipif(
    not os.path.isdir("/sys/kernel/mm/transparent_hugepage"),
    reason="a Linux kernel with transparent huge pages (madvise refuses the advice without)",
)
def test_a_large_block_is_advised_off_huge_pages() -> None:
    a = small_pages(np.empty(1 << 21))  # 16 MiB, not written yet
    inner = a.ctypes.data + a.nbytes // 2
    assert "nh" in _vm_flags(inner)  # MADV_NOHUGEPAGE recorded on its mapping
    a.fill(1.0)
    assert float(a.sum()) == float(1 << 21)
