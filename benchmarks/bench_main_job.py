"""Wall time of the README's main job: ``truckroad sweep thesis_quick --report``.

Runs the bundled study into a fresh temporary folder, ``--repeats`` times each: the
sweep alone, then the sweep with its HTML report. Each run is a new process of the
installed command line (``python -m truckroad_sim``), as a user starts it, so the times
include imports. Prints each run's time, the medians and the load average before and
after: the README's timings come from this script.

Run: ``python benchmarks/bench_main_job.py [--repeats 2]`` (in the venv the README
installs).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time


def timed(args: list[str]) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "truckroad_sim", "sweep", "thesis_quick", "-o", tmp, *args]
        t0 = time.perf_counter()
        # its progress bar goes to stderr: kept out of the table, shown if it fails
        done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        t = time.perf_counter() - t0
        if done.returncode != 0:
            sys.exit(f"bench_main_job: {' '.join(cmd)} failed:\n{done.stderr}")
        return t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    print(f"{os.cpu_count()} cores; load average before {os.getloadavg()[0]:.2f}")
    for label, extra in (("sweep alone", []), ("sweep and report", ["--report"])):
        times = [timed(extra) for _ in range(args.repeats)]
        runs = ", ".join(f"{t:.1f}" for t in times)
        print(f"{label:18s} median {statistics.median(times):6.1f} s  (runs: {runs} s)")
    print(f"load average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
