"""Run the error-budget studies and write their summary (slow: about 10 min on 2 cores).

Run: ``python benchmarks/error_budget.py [--out DIR] [--workers N] [--limit N]``.

Two studies: ``error_budget`` (the oracle, one realism factor at a time, the realistic
case) and ``error_budget_footprint`` (the oracle and the realistic case with the tandem
tyre footprint). Their rows go to ``DIR`` and ``DIR_footprint`` (default
``error_budget_rows``; resumable: rerunning continues where it stopped, ``--limit`` runs
at most N cases per call); the small summary and the figure go to
``results/error_budget/``.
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
STUDIES = ("error_budget", "error_budget_footprint")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("error_budget_rows"), help="rows folder")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes")
    ap.add_argument("--limit", type=int, default=None, help="run at most N cases per call")
    ap.add_argument(
        "--summary", type=Path, default=ROOT / "results" / "error_budget", help="summary folder"
    )
    a = ap.parse_args()
    rows, total, left = [], 0, a.limit
    for name in STUDIES:
        sweep = load_sweep(scenarios_dir() / "studies" / f"{name}.toml")
        out = a.out if name == "error_budget" else a.out.with_name(a.out.name + "_footprint")
        if left is None or left > 0:
            t0 = time.perf_counter()
            run = run_sweep(sweep, out, resume=True, workers=a.workers, limit=left)
            print(
                f"{name}: {run.ran} cases run, {run.skipped} skipped, {run.failed} failed in "
                f"{time.perf_counter() - t0:.0f} s"
            )
            total += run.ran
            left = None if left is None else left - run.ran
        if out.exists():
            rows += load_results(out).rows()
    print(f"total: {total} cases run")
    path = write_budget(rows, a.summary, cases=len(rows), seeds=20, studies=list(STUDIES))
    print(f"summary: {path}")
    print(path.read_text())


if __name__ == "__main__":
    main()
