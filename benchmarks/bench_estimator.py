"""Estimator throughput, measured (not asserted).

Run: ``python benchmarks/bench_estimator.py``.

Method 1 (with every guard) on one hour of a 500 Hz level signal, best of three, and the
share of that time the guards from the signal itself take.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.signal

from truckroad_sim.estimator import Method1Config, QuarterCar, method1


def _best(fn, n: int = 3) -> float:
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    fs, v = 500.0, 20.0
    rng = np.random.default_rng(0)
    y = scipy.signal.lfilter([1.0], [1.0, -0.999], rng.normal(size=int(3600 * fs))) * 1e-5
    full = _best(lambda: method1(y, fs, v, QuarterCar()))
    bare = Method1Config(
        max_rolloff_db=None, detect_quantisation=False, max_kurtosis=None, max_lift_off=None
    )
    plain = _best(lambda: method1(y, fs, v, QuarterCar(), bare))
    print(f"Method 1, 1 h at 500 Hz: {full:.2f} s with the guards, {plain:.2f} s without")
    print(f"guards from the signal itself: {full / plain:.2f}x the unguarded time")


if __name__ == "__main__":
    main()
