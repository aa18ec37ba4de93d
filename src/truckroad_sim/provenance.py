"""Provenance of outputs: which versions made a result, and when.

One place for every stage (roads, drives, logs, sweep rows). Versions come from the
installed distributions' metadata, so recording them imports no engine (the numpy-only
stages stay numpy-only).
"""

from __future__ import annotations

import functools
import platform
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from typing import Any

__all__ = ["STACK", "provenance", "versions"]

#: Distributions whose versions are recorded (those not installed are left out).
STACK = (
    "truckroad_sim",
    "numpy",
    "scipy",
    "mujoco",
    "python-can",
    "cantools",
    "pyopencrg",
    "gymnasium",
)


def versions() -> dict[str, str]:
    """Python and the installed versions of :data:`STACK`."""
    return dict(_versions())


@functools.cache
def _versions() -> dict[str, str]:
    # Read once per process: scanning the distributions' metadata costs ~0.1 s, as much
    # as simulating 10 s of driving, and installed versions do not change under a run.
    out = {"python": platform.python_version()}
    for dist in STACK:
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:  # a source checkout that was never installed, or absent
            continue
    return out


def provenance(**extra: Any) -> dict[str, Any]:
    """:func:`versions`, a UTC time stamp and ``extra`` (scenario, seed, ...)."""
    return versions() | {"created_utc": datetime.now(UTC).isoformat(timespec="seconds")} | extra
