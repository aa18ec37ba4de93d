"""Memory estimates and the limit they are checked against, before anything is allocated.

A road of 2e7 m at 5 cm, a drive of a day at 1 kHz or a sweep of 1e8 seeds would run
for a long time and then die in a ``MemoryError`` (or take the machine with it). Every
stage that allocates in proportion to its input estimates the bytes first and calls
:func:`check_memory`, which refuses with the estimate, the limit and how to raise it.

The limit is ``TRUCKROAD_MAX_MEMORY_GB`` (gigabytes, 1e9 bytes) when set, else half of
the machine's physical memory (8 GB when that cannot be read). The estimates are
measured peaks (``tracemalloc``) of this package's own code rounded up, not bounds:
they are meant to catch inputs that are off by orders of magnitude, and the limit leaves
room for the rest of the process.
"""

from __future__ import annotations

import os

__all__ = [
    "DRIVE_COLUMNS",
    "MEMORY_ENV",
    "STEP_COLUMNS",
    "ResourceLimitError",
    "check_memory",
    "drive_bytes",
    "format_bytes",
    "max_memory_bytes",
    "npz_bytes_limit",
    "road_bytes",
]

#: Environment variable holding the memory limit in GB (1e9 bytes).
MEMORY_ENV = "TRUCKROAD_MAX_MEMORY_GB"

#: Peak bytes per road sample of :func:`truckroad_sim.road.generate` (measured 67-84 B:
#: heights, event layer, total, positions and the FFT record of a segment).
ROAD_BYTES_PER_SAMPLE = 100
#: Bytes per recorded Drive row of the solo tractor (24 channels, 62 columns =
#: :data:`DRIVE_COLUMNS`, 468 B) with the simulator's sensor buffer and one copy while
#: saving (measured 540 B in memory); a model with more columns scales it.
DRIVE_BYTES_PER_RECORD = 1100
#: Columns of a solo tractor's Drive row (``sim.run.record_columns``).
DRIVE_COLUMNS = 62
#: Bytes per physics step of the simulator's chunk buffers of the solo tractor (two state
#: blocks, sensor data and two control blocks of one chunk, :data:`STEP_COLUMNS` float64
#: numbers, 2064 B if every page were written; measured about 1000-1500 B, as the zeroed
#: control blocks are touched only where a column is written); a larger model scales it.
DRIVE_BYTES_PER_CHUNK_STEP = 1500
#: float64 numbers per chunk step of the solo tractor: 2 x state 41 + sensordata 48 +
#: 2 x nu 64 (``sim.run.step_columns``).
STEP_COLUMNS = 258


class ResourceLimitError(ValueError):
    """An input would need more memory than the configured limit."""


def max_memory_bytes() -> int:
    """The memory limit [bytes]: ``TRUCKROAD_MAX_MEMORY_GB`` or half the physical memory.

    Raises
    ------
    ResourceLimitError
        If the environment variable is set but not a positive number.
    """
    raw = os.environ.get(MEMORY_ENV, "").strip()
    if raw:
        try:
            gb = float(raw)
        except ValueError:
            gb = float("nan")
        if not gb > 0 or gb == float("inf"):
            raise ResourceLimitError(
                f"{MEMORY_ENV}={raw!r}: give the memory limit as a positive number of GB"
            )
        return int(gb * 1e9)
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = 16_000_000_000
    return int(total // 2)


def format_bytes(n: float) -> str:
    """``n`` bytes as a short decimal string (``"6.3 GB"``)."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if abs(n) >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} B"


def check_memory(estimate: float, what: str, hint: str = "") -> None:
    """Refuse ``what`` if its ``estimate`` [bytes] exceeds :func:`max_memory_bytes`.

    Parameters
    ----------
    estimate : float
        Estimated peak memory [bytes].
    what : str
        What would be allocated, for the message (e.g. ``"a 2e+07 m road at dx 0.05 m"``).
    hint : str
        How to make the input smaller, appended to the message.

    Raises
    ------
    ResourceLimitError
        With the estimate, the limit and how to raise the limit.
    """
    limit = max_memory_bytes()
    if estimate > limit:
        tail = f"; {hint}" if hint else ""
        raise ResourceLimitError(
            f"{what} needs about {format_bytes(estimate)} of memory, more than the limit of "
            f"{format_bytes(limit)} (set {MEMORY_ENV} to change it){tail}"
        )


def road_bytes(n_samples: int) -> int:
    """Estimated peak memory of generating a road of ``n_samples`` samples [bytes]."""
    return int(ROAD_BYTES_PER_SAMPLE * max(int(n_samples), 0))


def drive_bytes(
    n_steps: int,
    record_every: int = 1,
    chunk_steps: int = 20_000,
    record_columns: int = DRIVE_COLUMNS,
    step_columns: int = STEP_COLUMNS,
) -> int:
    """Estimated peak memory of simulating and saving one drive [bytes].

    Parameters
    ----------
    n_steps : int
        Physics steps (duration / timestep).
    record_every : int
        Decimation of the recorded Drive.
    chunk_steps : int
        Steps per rollout chunk (``simulate``: 20 s, ``simulate_batch``: 10 s, at the model's
        step, RK4 2 ms by default).
    record_columns : int
        Columns of a recorded row (``sim.run.record_columns``: 62 for the solo tractor,
        74 with a tri-axle semitrailer's tyre forces and wheel heights).
    step_columns : int
        float64 numbers per chunk step (``sim.run.step_columns`` of the compiled model).
    """
    n_steps = max(int(n_steps), 0)
    n_records = -(-n_steps // max(int(record_every), 1))
    per_record = DRIVE_BYTES_PER_RECORD * record_columns / DRIVE_COLUMNS
    per_step = DRIVE_BYTES_PER_CHUNK_STEP * step_columns / STEP_COLUMNS
    return int(per_record * n_records + per_step * min(n_steps, chunk_steps))


def npz_bytes_limit() -> int:
    """Largest total uncompressed size of the arrays read from one ``.npz`` [bytes]."""
    return max_memory_bytes()
