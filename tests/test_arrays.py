"""truckroad_sim.arrays: small_pages keeps an array as it is and advises normal pages."""

from __future__ import annotations

import os

import numpy as np
import pytest

from oracles import vm_flags
from truckroad_sim.arrays import small_pages


def test_small_pages_returns_the_same_array() -> None:
    a = np.arange(1 << 20, dtype=float)  # 8 MiB, above numpy's huge-page size
    b = small_pages(a)
    assert b is a
    np.testing.assert_array_equal(b, np.arange(1 << 20, dtype=float))
    small = np.ones(10)
    assert small_pages(small) is small


_THP = pytest.mark.skipif(
    not os.path.isdir("/sys/kernel/mm/transparent_hugepage"),
    reason="a Linux kernel with transparent huge pages (madvise refuses the advice without)",
)
# 64 MiB: above glibc's largest mmap threshold (32 MiB), so each block is a new mapping
# whose flags only this test's call can have set.
_BIG = 1 << 23


@_THP
def test_a_large_block_is_advised_off_huge_pages() -> None:
    a = small_pages(np.empty(_BIG))  # not written yet
    assert "nh" in vm_flags(a.ctypes.data + a.nbytes // 2)  # MADV_NOHUGEPAGE recorded
    a.fill(1.0)
    assert float(a.sum()) == float(_BIG)


@_THP
def test_a_view_is_not_advised() -> None:
    """A strided view does not own the memory the advice would cover: left alone."""
    base = np.empty(_BIG)
    view = base[::2]
    assert small_pages(view) is view
    assert "nh" not in vm_flags(base.ctypes.data + base.nbytes // 4)
