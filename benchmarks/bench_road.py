"""Road generator speed and level, measured (not asserted).

Run: ``python benchmarks/bench_road.py`` (add ``--quick`` for a short run).

1. Our generator: 10 km x 2 tracks at dx = 0.05 m (target <= 50 ms on one core), as a
   ratio against a bare numpy inverse FFT of the same record in the same process (the
   floor any FFT generator pays), medians of repeated runs (the machines are noisy).
2. The PyPI ``roadprofile`` package (GPLv3: installed only for this benchmark, never a
   dependency; ``pip install roadprofile``) on a shorter road, as a speed ratio, and both
   generators' fitted Gd(n0) against the requested class with our ISO classifier.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the target says
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import scipy.fft
from timing import median_time

from truckroad_sim.road import RoadSpec, classify, generate, road_class
from truckroad_sim.road.generate import _fft_length


def bench_ours(repeat: int) -> None:
    spec = RoadSpec.iso("C", 10_000.0, dx=0.05)
    n_fft = _fft_length(spec.n_samples, spec.dx, spec.n_min)
    rng = np.random.default_rng(0)

    def baseline():
        x = rng.standard_normal((2, n_fft // 2 + 1)) + 1j * rng.standard_normal((2, n_fft // 2 + 1))
        return scipy.fft.irfft(x, n=n_fft, axis=1)

    seeds = iter(range(10**6))
    t_ours = median_time(lambda: generate(spec, next(seeds)), repeat, warmup=True)
    t_base = median_time(baseline, repeat, warmup=True)
    verdict = "meets" if t_ours <= 0.050 else "MISSES"
    print(
        f"ours      10 km x 2 tracks, dx 0.05 m ({spec.n_samples} samples, FFT {n_fft}): "
        f"{t_ours * 1e3:7.2f} ms  ({verdict} the 50 ms target)"
    )
    print(
        f"baseline  bare numpy normals + irfft of the same record:        "
        f"{t_base * 1e3:7.2f} ms  -> ours / baseline = {t_ours / t_base:.2f}"
    )


def bench_peer(length: float, seeds: int) -> None:
    try:
        import roadprofile
    except ImportError:
        print("roadprofile not installed (pip install roadprofile, GPLv3, benchmark only): skipped")
        return
    dx, cls = 0.05, "C"
    peer = roadprofile.RoadProfile()
    ours_spec = RoadSpec.iso(cls, length, dx=dx)
    target = road_class(cls).gd_mean

    peer_db, ours_db, peer_t, ours_t = [], [], [], []
    for s in range(seeds):
        np.random.seed(s)  # noqa: NPY002 - the peer only offers the global RNG
        t0 = time.perf_counter()
        prof = peer.get_profile_by_class(cls, L=length, dx=dx)
        peer_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        road = generate(ours_spec, s)
        ours_t.append(time.perf_counter() - t0)
        peer_db.append(10 * np.log10(classify(np.asarray(prof.profile), dx=dx).gd_n0 / target))
        ours_db.append(10 * np.log10(classify(road).gd_n0 / target))
    tp, to = statistics.median(peer_t), statistics.median(ours_t)
    print(f"PyPI roadprofile, class {cls}, {length:.0f} m at dx {dx} m, {seeds} seeds:")
    print(f"  time: peer {tp:.3f} s, ours {to * 1e3:.2f} ms -> peer / ours = {tp / to:.0f}x")
    for name, vals in (("peer", peer_db), ("ours", ours_db)):
        classes = [classify_label(target * 10 ** (v / 10)) for v in vals]
        print(
            f"  {name}: fitted Gd(n0) - class {cls} mean = {np.mean(vals):+.2f} dB "
            f"(spread {np.std(vals):.2f} dB); classified as {''.join(classes)}"
        )


def classify_label(gd: float) -> str:
    from truckroad_sim.road import class_from_gd

    return class_from_gd(gd).name


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, a shorter peer road")
    args = ap.parse_args()
    bench_ours(repeat=5 if args.quick else 21)
    bench_peer(length=200.0 if args.quick else 1000.0, seeds=2 if args.quick else 5)


if __name__ == "__main__":
    main()
