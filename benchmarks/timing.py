"""Timing helpers shared by the benchmarks (run as scripts: ``python benchmarks/bench_x.py``):
medians, clocks, bare ``mj_step``, paired rounds and their report, rolled-step counts."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np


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


def clock() -> np.ndarray:
    """(wall, process CPU) time [s]."""
    return np.array([time.perf_counter(), time.process_time()])


def since(t0: np.ndarray) -> np.ndarray:
    """(wall, process CPU) time [s] since ``t0`` (a :func:`clock` reading)."""
    return clock() - t0


def bare_timer(tm, nstep: int) -> Callable[[], np.ndarray]:
    """A timer of bare ``mj_step(m, d, nstep)`` of the TruckModel ``tm`` from its static
    state (constant ctrl): returns (wall, process CPU) [s] per call."""
    m = tm.model

    def run() -> np.ndarray:
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
        t0 = clock()
        mujoco.mj_step(m, d, nstep=nstep)
        return since(t0)

    return run


def paired_rounds(tests: dict, n: int) -> dict[str, list[float]]:
    """Wall times [s] of ``tests`` (timers returning (wall, CPU)) run back to back in each
    of ``n`` rounds, the order rotating so no method always runs first or last."""
    names = list(tests)
    wall: dict[str, list[float]] = {k: [] for k in names}
    for r in range(n):
        for k in names[r % len(names) :] + names[: r % len(names)]:
            wall[k].append(float(tests[k]()[0]))
    return wall


def report(wall: dict, pairs: list[tuple[str, str]], seed: int = 0) -> None:
    """Print ``subject vs other`` speed ratios (time of other / time of subject) per pair:
    median of the per-round ratios, bootstrap 95 % interval (seeded), rounds won, and the
    ratio of the two methods' fastest rounds."""
    rng = np.random.default_rng(seed)
    print(
        f"{'speed ratio (> 1: the first faster)':52s} {'median':>7s} {'95% CI':>15s} "
        f"{'wins':>6s} {'fastest':>8s}"
    )
    for subject, k in pairs:
        t_sub = np.array(wall[subject])
        ratio = np.array(wall[k]) / t_sub  # time of k / time of subject = speed ratio
        boot = np.median(rng.choice(ratio, (2000, ratio.size)), axis=1)
        lo, hi = np.percentile(boot, [2.5, 97.5])
        wins = int((ratio > 1.0).sum())
        print(
            f"{subject + ' vs ' + k:52s} {np.median(ratio):7.3f} [{lo:6.3f}, {hi:6.3f}]"
            f" {wins:3d}/{ratio.size} {min(wall[k]) / t_sub.min():8.3f}"
        )
