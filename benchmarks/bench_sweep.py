"""Sweep throughput, measured (not asserted).

Run: ``python benchmarks/bench_sweep.py [--quick]``.

A 64-case closed-loop sweep (ISO classes A-D x 4 speeds x 4 seeds, 1 km roads, the
thesis truck, analog and spec chains alternating) run on 1 and 2 local workers: cases
per minute, simulated kilometres per wall-clock second, and the scaling from 1 to 2
workers (same process, same machine: the ratio is the trustworthy part). Then the
cost of a fault: the 2-worker sweep again with one worker SIGKILLed after the first
finished case (the pool replaces it and reruns its case): extra wall time against the
undisturbed 2-worker run, and a check that every case finished exactly once. With
``--pool``, the runner's own pool against ``concurrent.futures.ProcessPoolExecutor``
(what the runner used before it survived dead workers) on the same tasks.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import signal
import tempfile
import threading
import time
from pathlib import Path

from truckroad_sim.validation.runner import run_sweep
from truckroad_sim.validation.sweep import load_sweep

SWEEP = """
name = "bench64"
scenario = "iso_c_1km"
seeds = {seeds}
seed = 1
[grid]
"road.segments.0.length" = [{length}]
"road.segments.0.iso_class" = ["A", "B", "C", "D"]
"drive.speed" = [12.0, 18.0, 24.0, 30.0]
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="16 cases of 400 m")
    ap.add_argument("--pool", action="store_true", help="also time ProcessPoolExecutor")
    args = ap.parse_args()
    seeds, length = (1, 400.0) if args.quick else (4, 1000.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(SWEEP.format(seeds=seeds, length=length))
        sweep = load_sweep(path)
        results = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            run = run_sweep(sweep, Path(tmp) / f"w{workers}", workers=workers, progress=False)
            wall = time.perf_counter() - t0
            km = sum(r["sim_km"] for r in run.table.rows() if not r["drive_reused"])
            results[workers] = wall
            print(
                f"{workers} worker(s): {sweep.n_cases} cases in {wall:.1f} s = "
                f"{60 * sweep.n_cases / wall:.1f} cases/min, {km / wall:.2f} simulated km per "
                f"wall-clock second ({run.failed} failed)"
            )
        print(f"scaling 1 -> 2 workers: {results[1] / results[2]:.2f}x (ideal 2.00x)")

        out = Path(tmp) / "killed"
        killed: list[int] = []

        def kill_one() -> None:  # the pool's workers are this process's children
            while not list(out.glob("parts/*.parquet")):
                time.sleep(0.01)
            victims = multiprocessing.active_children()
            if victims:
                os.kill(victims[0].pid, signal.SIGKILL)
                killed.append(victims[0].pid)

        thread = threading.Thread(target=kill_one, daemon=True)
        thread.start()
        t0 = time.perf_counter()
        run = run_sweep(sweep, out, workers=2, progress=False)
        wall = time.perf_counter() - t0
        thread.join(timeout=5)
        ids = [r["case_id"] for r in run.table.rows()]
        intact = len(ids) == len(set(ids)) == sweep.n_cases and run.failed_total == 0
        print(
            f"2 workers, one SIGKILLed after the first case ({len(killed)} killed): {wall:.1f} s, "
            f"{wall - results[2]:+.1f} s against undisturbed; all {sweep.n_cases} cases once: "
            f"{intact}"
        )
        if args.pool:
            wall = _executor(sweep, 2)
            print(
                f"ProcessPoolExecutor, 2 workers: {wall:.1f} s; own pool / executor = "
                f"{results[2] / wall:.2f} (the own pool also writes the result files)"
            )


def _executor(sweep, workers: int) -> float:
    """The same tasks on ``concurrent.futures.ProcessPoolExecutor`` (no result files)."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from truckroad_sim.validation.case import run_group
    from truckroad_sim.validation.runner import _groups, _main_hidden, _safe

    ctx = multiprocessing.get_context("spawn")
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool, _main_hidden():
        futures = [pool.submit(_safe, run_group, g) for g in _groups(sweep.cases())]
        n = sum(len(f.result()) for f in as_completed(futures))
    assert n == sweep.n_cases
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
