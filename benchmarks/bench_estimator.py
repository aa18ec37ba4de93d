"""Estimator speed, measured (not asserted).

Run: ``python benchmarks/bench_estimator.py`` (add ``--quick`` for 10 minutes of data).

One hour of level signal at 500 Hz (1.8 million samples, 72 km at 20 m/s) through
Method 1 (Welch PSD, inverse model, band averages, line fit and every guard), Method 2
(band-pass RMS) and ``estimate_along`` (500 m windows every 250 m). The baseline, run in
the same process on the same record, is a bare ``scipy.signal.welch`` with Method 1's
own segment length and overlap: the floor any Welch-based estimator pays. The target of
the estimator issue was one hour of data in under a second for Method 1; the machines
are shared and noisy, so the ratio to the baseline is the number to compare across runs.
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.signal
from timing import median_time

from truckroad_sim.estimator import (
    LevelSignal,
    Method1Config,
    QuarterCar,
    estimate_along,
    method1,
    method2,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 minutes of data, fewer repeats")
    args = ap.parse_args()
    seconds = 600.0 if args.quick else 3600.0
    repeat = 3 if args.quick else 5
    fs, v = 500.0, 20.0  # Hz, m/s
    rng = np.random.default_rng(0)
    # A slowly wandering level (content does not change the work done) [m].
    y = scipy.signal.lfilter([1.0], [1.0, -0.999], rng.normal(size=int(seconds * fs))) * 1e-5
    model, cfg = QuarterCar(), Method1Config()
    r1 = method1(y, fs, v, model, cfg)
    nperseg = round(r1.segment_length / v * fs)

    def baseline() -> None:
        scipy.signal.welch(y, fs, nperseg=nperseg, noverlap=round(cfg.overlap * nperseg))

    t_base = median_time(baseline, repeat)
    t_m1 = median_time(lambda: method1(y, fs, v, model, cfg), repeat)
    t_m2 = median_time(lambda: method2(y, fs), repeat)
    sig = LevelSignal(y, fs, v)
    t_along = median_time(lambda: estimate_along(sig, step=250.0, window=500.0), 1)
    hours = seconds / 3600.0
    print(
        f"record: {y.size} samples at {fs:g} Hz ({seconds / 60:.0f} min, "
        f"{seconds * v / 1e3:.0f} km at {v:g} m/s); Welch segment {r1.segment_length:.0f} m "
        f"({nperseg} samples); medians of {repeat} runs"
    )
    print(f"baseline scipy.signal.welch   {t_base:.3f} s ({t_base / hours:.3f} s per hour)")
    print(
        f"Method 1                      {t_m1:.3f} s ({t_m1 / hours:.3f} s per hour; "
        f"target < 1 s per hour)  / baseline = {t_m1 / t_base:.2f}"
    )
    print(
        f"Method 2                      {t_m2:.3f} s ({t_m2 / hours:.3f} s per hour)  "
        f"/ baseline = {t_m2 / t_base:.2f}"
    )
    print(
        f"estimate_along (500 m / 250 m) {t_along:.3f} s ({t_along / hours:.3f} s per hour, "
        f"one run)  / baseline = {t_along / t_base:.2f}"
    )


if __name__ == "__main__":
    main()
