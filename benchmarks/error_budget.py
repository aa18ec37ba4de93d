"""Run the error-budget study and write its summary (slow: about 20-30 min on 2 cores).

Run: ``python benchmarks/error_budget.py [--out DIR] [--workers N] [--limit N]``.

The rows go to ``DIR`` (default ``error_budget_rows/``; resumable: rerunning continues
where it stopped); the small summary and the figure go to ``results/error_budget/``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from truckroad_sim.resources import scenarios_dir
from truckroad_sim.validation.budget import write_budget
from truckroad_sim.validation.results import load_results
from truckroad_sim.validation.runner import run_sweep
from truckroad_sim.validation.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("error_budget_rows"), help="rows folder")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes")
    ap.add_argument("--limit", type=int, default=None, help="run at most N cases (smoke run)")
    ap.add_argument(
        "--summary", type=Path, default=ROOT / "results" / "error_budget", help="summary folder"
    )
    a = ap.parse_args()
    sweep = load_sweep(scenarios_dir() / "studies" / "error_budget.toml")
    t0 = time.perf_counter()
    run = run_sweep(sweep, a.out, resume=True, workers=a.workers, limit=a.limit)
    wall = time.perf_counter() - t0
    print(f"{run.ran} cases run, {run.skipped} skipped, {run.failed} failed in {wall:.0f} s")
    rows = load_results(a.out).rows()
    path = write_budget(rows, a.summary, cases=len(rows), seeds=len(sweep.seed_indices))
    print(f"summary: {path}")
    print(path.read_text())


if __name__ == "__main__":
    main()
