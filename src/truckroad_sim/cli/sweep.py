"""``truckroad sweep FILE`` and ``truckroad report RESULTS``."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` and ``report`` commands."""
    s = sub.add_parser(
        "sweep",
        help="run a parameter sweep (closed loop: road, truck, ECU, estimator)",
        description="Expand a sweep file into cases and run them on a local process pool "
        "or a Dask cluster; one Parquet row per case, written as each case finishes.",
    )
    s.add_argument("file", type=Path, help="sweep file (TOML), or a bundled study name")
    s.add_argument("-o", "--output", type=Path, help="results folder (default: out/<sweep name>)")
    s.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://10.0.0.5:8786")
    s.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    s.add_argument("--resume", action="store_true", help="skip cases that already finished")
    s.add_argument("--retry-failed", action="store_true", help="with --resume: rerun failures")
    s.add_argument("--limit", type=int, help="run at most this many pending cases")
    s.add_argument("--report", action="store_true", help="write the report when done")
    s.set_defaults(func=_sweep)

    r = sub.add_parser(
        "report",
        help="plots, tables and an HTML report of sweep results",
        description="Confusion matrices, errors against the swept parameters, "
        "Method 2 against class, the thesis claims, as PNGs and one "
        "self-contained HTML file.",
    )
    r.add_argument("results", type=Path, help="results folder of a sweep")
    r.add_argument("-o", "--output", type=Path, help="report folder (default: RESULTS/report)")
    r.set_defaults(func=_report)


def _resolve(path: Path) -> Path:
    from truckroad_sim.resources import scenarios_dir

    if path.is_file():
        return path
    bundled = scenarios_dir() / "studies" / (path.name if path.suffix else f"{path.name}.toml")
    if bundled.is_file():
        return bundled
    names = sorted(p.stem for p in (scenarios_dir() / "studies").glob("*.toml"))
    raise FileNotFoundError(
        f"{path}: no such sweep file, nor a bundled study; bundled: " + ", ".join(names)
    )


def _sweep(args: argparse.Namespace) -> int:
    from truckroad_sim.validation.runner import run_sweep
    from truckroad_sim.validation.sweep import load_sweep

    sweep = load_sweep(_resolve(args.file))
    out = args.output or Path("out") / sweep.name
    where = args.scheduler or f"{args.workers or 'all'} local workers"
    print(f"sweep {sweep.name}: {sweep.n_cases} cases -> {out} ({where})")
    run = run_sweep(
        sweep,
        out,
        resume=args.resume,
        retry_failed=args.retry_failed,
        scheduler=args.scheduler,
        workers=args.workers,
        limit=args.limit,
    )
    print(
        f"ran {run.ran} cases ({run.failed} failed), skipped {run.skipped} finished, "
        f"{run.wall:.1f} s; results in {out}/results.parquet"
    )
    if args.report:
        from truckroad_sim.validation.report import write_report

        html = write_report(out)
        print(f"report: {html}")
    return 1 if run.failed else 0


def _report(args: argparse.Namespace) -> int:
    from truckroad_sim.validation.report import write_report

    html = write_report(args.results, args.output)
    print(f"wrote {html}")
    return 0
