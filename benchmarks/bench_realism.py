"""Benchmark: cost of the issue-11 realism switches on a drive, vs the same drive with them off.

A 2 km ISO-style random road at 20 m/s with a speed profile that brakes and accelerates
(100 s, 100 k physics steps at 1 ms), the unladen tractor. Rows, each timed in the same
process (medians of round-robin repeats): all switches off (baseline), the tandem tyre
footprint, the footprint with tyre damping, the air system, the longitudinal load
transfer, and everything on. Ratios to the baseline are the trustworthy part; the
effective-profile filtering (once per drive) is timed on its own too.

Run: ``PYTHONPATH=src python benchmarks/bench_realism.py [--repeats 3] [--km 2]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from types import SimpleNamespace

import numpy as np

from truckroad_sim.sim import simulate
from truckroad_sim.vehicle import Tyre, build_model, preset
from truckroad_sim.vehicle.air import AirSupply
from truckroad_sim.vehicle.longitudinal import Longitudinal
from truckroad_sim.vehicle.tyre import HEAVY_TRUCK_TYRE_DAMPING, TyreFootprint, effective_profile


def make_road(length_m: float, seed: int = 1) -> SimpleNamespace:
    rng = np.random.default_rng(seed)
    dx = 0.05
    n = int(length_m / dx) + 1
    # Brownian-like profile (slope spectrum flat, the ISO 8608 w = 2 shape), 5 mm per sqrt(m)
    left = np.cumsum(rng.normal(size=n)) * 5e-3 * np.sqrt(dx)
    right = left + np.cumsum(rng.normal(size=n)) * 2e-3 * np.sqrt(dx)
    return SimpleNamespace(x0=0.0, dx=dx, left=left - left.mean(), right=right - right.mean())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--km", type=float, default=2.0)
    args = ap.parse_args()
    road = make_road(args.km * 1000.0)
    duration = (args.km * 1000.0 - 20.0) / 20.0
    t = np.array([0.0, 20.0, 25.0, 35.0, 40.0, duration])
    v = np.array([20.0, 20.0, 12.0, 12.0, 20.0, 20.0])
    # the profile's mean speed is below 20 m/s, so the drive stays on the road
    base = preset("unladen")
    c = HEAVY_TRUCK_TYRE_DAMPING
    damped = {
        "tyre_front": Tyre(stiffness=900e3, damping=c["front"]),
        "tyre_rear": Tyre(stiffness=1700e3, damping=c["rear"]),
    }
    fp = TyreFootprint(model="tandem")
    variants = {
        "all off": base,
        "tandem footprint": base.with_(tyre_footprint=fp),
        "footprint + tyre damping": base.with_(tyre_footprint=fp, **damped),
        "air supply": base.with_(air=AirSupply(enabled=True)),
        "longitudinal": base.with_(longitudinal=Longitudinal(enabled=True)),
        "all on": base.with_(
            tyre_footprint=fp,
            air=AirSupply(enabled=True),
            longitudinal=Longitudinal(enabled=True),
            **damped,
        ),
    }
    models = {k: build_model(p) for k, p in variants.items()}
    times: dict[str, list[float]] = {k: [] for k in variants}
    n_steps = round(duration / 0.001)
    for _ in range(args.repeats):
        for k, tm in models.items():
            t0 = time.process_time()
            simulate(road, (t, v), tm, duration=duration, charge_scale=0.95)
            times[k].append(time.process_time() - t0)
    t0 = time.process_time()
    for h in (road.left, road.right):
        effective_profile(h, road.dx, 0.506, fp)
    t_prof = time.process_time() - t0
    ref = statistics.median(times["all off"])
    print(f"{args.km} km, {n_steps} steps, unladen; CPU s per drive (median of {args.repeats})")
    for k, ts in times.items():
        med = statistics.median(ts)
        print(f"  {k:28s} {med:7.3f} s  {n_steps / med / 1e3:7.1f} k steps/s  x{med / ref:5.2f}")
    print(f"  effective profile, 2 tracks of {road.left.size} samples: {t_prof * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
