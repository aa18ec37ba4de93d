"""Timing helper shared by the benchmarks (run as scripts: ``python benchmarks/bench_x.py``)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_time(fn: Callable[[], object], repeat: int, warmup: bool = False) -> float:
    """Median wall time [s] of ``repeat`` calls of ``fn`` (after one untimed call if ``warmup``)."""
    if warmup:
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def steps_rolled(model: list, data: list, state0, nstep: int) -> int:
    """Steps a ``Rollout.rollout([model], [data], state0, ...)`` call of ``nstep`` steps
    actually rolled: ``simulate()`` may stop a rollout early, and the rollout leaves the
    time it reached in its MjData (the state's first entry is the start time)."""
    dt = model[0].opt.timestep
    return min(int(nstep), round((data[0].time - state0[0, 0]) / dt))
