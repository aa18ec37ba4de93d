"""Fresh memory on huge pages or normal pages: a block's first write and ``simulate()``.

numpy advises Linux to back every array of 4 MiB or more with transparent huge pages.
``truckroad_sim.arrays.small_pages`` withdraws that advice for the simulator's large
blocks that are written row by row (a Drive's per-step sensordata, the chunks' controls
and states). This benchmark shows why, on the machine it runs on:

1. the first write of a fresh block of a 4 km drive's sensordata (31 MB), with numpy's
   advice and with ``small_pages``, each block kept so every one is fresh memory
   (``--rounds`` blocks of each: 20 rounds hold over 1 GB until this part ends);
2. ``simulate()`` of a 4 km drive with and without ``small_pages``, against bare
   ``mj_step(nstep)``, in paired rounds (order rotating). By default every Drive is kept,
   as a sweep or a notebook that holds its drives does, so each drive writes fresh
   memory (20 rounds keep 40 Drives, over 1 GB); ``--drop`` frees each Drive before
   the next, so the allocator may hand the last drive's memory back (what
   ``bench_drive.py --paired`` measures). The two differ in the Drive's sensordata
   block and the control blocks. The chunk state buffers, which ``simulate()`` reuses
   from call to call, are made once in the warm-up (with ``small_pages``) and shared.

It also prints the CPU time of ``simulate()``'s calling thread, which does the ECU, the
records and the first write of the Drive's pages while the rollout runs on the other
core.

Run: ``python benchmarks/bench_pages.py [--rounds 12] [--drop]``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import time
from unittest.mock import patch

import numpy as np
from bench_drive import make_road
from timing import bare_timer, clock, paired_rounds, report, since

import truckroad_sim.arrays as arrays
from truckroad_sim.arrays import small_pages
from truckroad_sim.sim.truck import truck_model

sim_mod = importlib.import_module("truckroad_sim.sim.simulate")


def first_writes(rounds: int, nbytes: int) -> None:
    """Median time of the first write of a fresh block, numpy's advice vs small_pages."""
    kept = []
    t: dict[str, list[float]] = {"numpy (huge pages)": [], "small_pages": []}
    for r in range(rounds):
        for name in list(t) if r % 2 == 0 else list(t)[::-1]:
            a = np.empty(nbytes // 8)
            if name == "small_pages":
                small_pages(a)
            t0 = time.perf_counter()
            a.fill(0.0)
            t[name].append(time.perf_counter() - t0)
            kept.append(a)  # the next block is fresh memory, not this one's
    print(f"first write of a fresh {nbytes / 1e6:.0f} MB block ({rounds} blocks each):")
    for name, v in t.items():
        print(f"  {name:20s} median {1e3 * np.median(v):7.1f} ms  (min {1e3 * min(v):6.1f})")
    del kept


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--km", type=float, default=4.0)
    ap.add_argument("--drop", action="store_true", help="free each Drive before the next")
    args = ap.parse_args()

    v = 25.0
    tm = truck_model("unladen", None, None)
    road = make_road(args.km * 1000.0 + 10.0)
    duration = args.km * 1000.0 / v
    n = round(duration / tm.model.opt.timestep)
    first_writes(args.rounds, n * tm.model.nsensordata * 8)

    kept: list = []
    cpu: dict[str, list[float]] = {"huge pages": [], "small pages": []}

    def sim(name: str):
        # numpy's advice back: small_pages() leaves every block as numpy made it
        huge_from = arrays._HUGE_FROM if name == "small pages" else 1 << 62

        def run() -> np.ndarray:
            with patch.object(arrays, "_HUGE_FROM", huge_from):
                c0 = time.thread_time()
                t0 = clock()
                d = sim_mod.simulate(road, v, tm, duration=duration)
                out = since(t0)
                cpu[name].append(time.thread_time() - c0)
            if not args.drop:
                kept.append(d)
            return out

        return run

    tests = {
        "simulate(), small pages": sim("small pages"),
        "simulate(), huge pages": sim("huge pages"),
        "bare mj_step(nstep)": bare_timer(tm, n),
    }
    for f in tests.values():
        f()  # warm up: imports, caches, the scratch buffers
    for c in cpu.values():
        c.clear()
    kept.clear()
    print(
        f"\n{args.km:g} km at {v} m/s = {n} steps; {args.rounds} paired rounds; Drives "
        f"{'freed' if args.drop else 'kept'}; load average {os.getloadavg()[0]:.2f}"
    )
    wall = paired_rounds(tests, args.rounds)
    report(
        wall,
        [
            ("simulate(), small pages", "simulate(), huge pages"),
            ("simulate(), small pages", "bare mj_step(nstep)"),
            ("simulate(), huge pages", "bare mj_step(nstep)"),
        ],
    )
    for name, c in cpu.items():
        print(f"calling thread's CPU per drive, {name}: median {1e3 * np.median(c):.0f} ms")


if __name__ == "__main__":
    main()
