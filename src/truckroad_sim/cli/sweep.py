"""``truckroad sweep FILE``, ``truckroad studies`` and ``truckroad report RESULTS``."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

__all__ = ["register"]

# Throughput of one core, measured on the development machine (2 shared cores, the bundled
# studies' 1.5 km drives): about 100 simulated seconds per wall-clock second, plus some
# 0.05 s of signal chain and estimator per case. Only for the rough expected duration of
# `truckroad studies`; benchmarks/bench_sweep.py measures it on your machine.
_SIM_SECONDS_PER_WALL_SECOND = 100.0
_SECONDS_PER_CASE = 0.05


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``sweep``, ``studies`` and ``report`` commands."""
    s = sub.add_parser(
        "sweep",
        help="run a parameter sweep (closed loop: road, truck, ECU, estimator)",
        description="Expand a sweep file into cases and run them on a local process pool "
        "or a Dask cluster; one Parquet row per case, written as each case finishes. "
        "The size of the sweep and the output folder are checked before anything runs; "
        "a resumed sweep refuses rows of a changed study unless --force.",
    )
    s.add_argument(
        "file",
        type=Path,
        help="sweep file (TOML), or the name of a bundled study (see `truckroad studies`)",
    )
    s.add_argument(
        "-o",
        "--output",
        type=Path,
        help="results folder (default: out/<study name>); must be a writable folder",
    )
    s.add_argument(
        "--scenario",
        type=Path,
        metavar="PATH",
        help="use this scenario file as the study's base instead of its 'scenario' key "
        "(any path; the study file itself may only name scenarios beside it or bundled ones)",
    )
    s.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask cluster: its scheduler address, e.g. tcp://10.0.0.5:8786 "
        "(default: a local process pool)",
    )
    s.add_argument(
        "--worker-timeout",
        type=float,
        default=60.0,
        metavar="SECONDS",
        help="with --scheduler: give up after this long without any worker (default: 60)",
    )
    s.add_argument(
        "--workers",
        type=int,
        help="local worker processes (default: all cores; 1 runs in this process)",
    )
    s.add_argument(
        "--max-attempts",
        type=int,
        default=3,
        metavar="N",
        help="local pool: start a case at most N times when its worker dies, then record "
        "it as failed (default: 3)",
    )
    s.add_argument(
        "--resume",
        action="store_true",
        help="continue in an existing results folder: skip the cases that already finished",
    )
    s.add_argument(
        "--retry-failed", action="store_true", help="with --resume: run failed cases again"
    )
    s.add_argument(
        "--force",
        action="store_true",
        help="with --resume: when the study or the code changed since the rows were "
        "written, set the stale rows aside (RESULTS/stale/) and recompute instead of refusing",
    )
    s.add_argument(
        "--limit", type=int, metavar="N", help="run at most N of the pending cases (smoke runs)"
    )
    s.add_argument(
        "--max-cases",
        type=int,
        metavar="N",
        help="refuse sweeps of more than N cases (default: 100000, or $TRUCKROAD_MAX_CASES)",
    )
    s.add_argument(
        "--max-memory",
        type=float,
        metavar="GB",
        help="memory limit in GB (1e9 bytes): refuse cases estimated to need more, and more "
        "local workers than fit (default: $TRUCKROAD_MAX_MEMORY_GB or half the machine's)",
    )
    s.add_argument(
        "--report", action="store_true", help="write the HTML report when the sweep is done"
    )
    s.set_defaults(func=_sweep)

    st = sub.add_parser(
        "studies",
        help="list the bundled studies: what each answers, its size and expected duration",
        description="The bundled studies (scenarios/studies/*.toml): name, the question it "
        "answers, the thesis claims it tests, cases and simulated drive time, and a rough "
        "expected duration on one core. Run one with `truckroad sweep NAME`.",
    )
    st.add_argument(
        "--workers",
        type=int,
        default=1,
        help="show the expected duration on this many cores (default: 1)",
    )
    st.set_defaults(func=_studies)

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
    """A study file given on the command line, or a bundled study by name."""
    from truckroad_sim.resources import scenarios_dir

    if path.is_file():
        return path  # an explicit path: the user's choice, wherever it is
    studies = scenarios_dir() / "studies"
    names = sorted(p.stem for p in studies.glob("*.toml"))
    text = str(path)
    if os.sep not in text and "/" not in text and ".." not in text:
        bundled = studies / (text if text.endswith(".toml") else f"{text}.toml")
        if bundled.is_file():
            return bundled
    raise FileNotFoundError(
        f"{path}: no such sweep file, nor a bundled study; bundled: " + ", ".join(names)
    )


def _limits(args: argparse.Namespace):
    from truckroad_sim.validation.sweep import SizeLimits

    memory = None
    if args.max_memory is not None:
        if not (args.max_memory > 0 and math.isfinite(args.max_memory)):
            raise ValueError(
                f"--max-memory: must be a positive number of GB, got {args.max_memory}"
            )
        memory = int(args.max_memory * 1e9)
    return SizeLimits.from_env(max_cases=args.max_cases, max_memory=memory)


def _sweep(args: argparse.Namespace) -> int:
    from truckroad_sim.io import ensure_output_dir
    from truckroad_sim.validation.runner import NoWorkersError, run_sweep
    from truckroad_sim.validation.sweep import load_sweep

    for name in ("workers", "max_attempts", "limit"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise ValueError(f"--{name.replace('_', '-')}: must be >= 1, got {value}")
    if not (args.worker_timeout > 0 and math.isfinite(args.worker_timeout)):
        raise ValueError(f"--worker-timeout: must be positive seconds, got {args.worker_timeout}")
    if (args.force or args.retry_failed) and not args.resume:
        raise ValueError("--force and --retry-failed only apply with --resume")
    limits = _limits(args)
    sweep = load_sweep(_resolve(args.file), base_scenario=args.scenario, limits=limits)
    out = args.output or Path("out") / sweep.name
    ensure_output_dir(out, "output folder")  # before any simulation
    where = args.scheduler or f"{args.workers or 'all'} local workers"
    print(f"sweep {sweep.name}: {sweep.n_cases} cases -> {out} ({where})")
    try:
        run = run_sweep(
            sweep,
            out,
            resume=args.resume,
            retry_failed=args.retry_failed,
            force=args.force,
            scheduler=args.scheduler,
            workers=args.workers,
            limit=args.limit,
            max_attempts=args.max_attempts,
            worker_timeout=args.worker_timeout,
            max_memory=limits.max_memory,
        )
    except (FileExistsError, NoWorkersError) as exc:
        print(f"truckroad: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        exc.add_note(
            f"the finished cases are kept in {out / 'parts'}; continue with the same "
            "command and --resume"
        )
        raise
    aside = f", set aside {run.set_aside} stale rows" if run.set_aside else ""
    aside += _implausible(out)
    print(
        f"ran {run.ran} cases ({run.failed} failed), skipped {run.skipped} finished{aside}, "
        f"{run.wall:.1f} s; results in {out}/results.parquet"
    )
    if run.pending:
        print(f"{run.pending} cases still pending (--limit); continue with --resume")
    if run.failed_total:
        print(
            f"{run.failed_total} failed rows in {out} (see their 'error' column); rerun with "
            "--resume --retry-failed"
        )
    if args.report:
        from truckroad_sim.validation.report import write_report

        html = write_report(out)
        print(f"report: {html}")
    return 1 if run.failed_total else 0


def _studies(args: argparse.Namespace) -> int:
    from truckroad_sim.resources import scenarios_dir
    from truckroad_sim.validation.sweep import expected_work, load_sweep

    if args.workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {args.workers}")
    for path in sorted((scenarios_dir() / "studies").glob("*.toml")):
        sweep = load_sweep(path)
        drives, sim_seconds = expected_work(sweep)
        wall = (sim_seconds / _SIM_SECONDS_PER_WALL_SECOND + _SECONDS_PER_CASE * sweep.n_cases) / (
            args.workers
        )
        claims = ", ".join(sweep.claims) or "-"
        print(f"{sweep.name}  [{claims}]")
        print(f"    {sweep.description or '(no description)'}")
        print(
            f"    {sweep.n_cases} cases, {drives} drives, {sim_seconds / 3600:.2f} h simulated; "
            f"expected duration about {_duration(wall)} on {args.workers} core(s)"
        )
    print(
        "Durations are rough (about 100x real time per core, measured on the development "
        "machine); benchmarks/bench_sweep.py measures yours. Run one: truckroad sweep NAME"
    )
    return 0


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{max(1, round(seconds))} s"
    if seconds < 5400:
        return f"{round(seconds / 60)} min"
    return f"{seconds / 3600:.1f} h"


def _report(args: argparse.Namespace) -> int:
    from truckroad_sim.validation.report import write_report

    html = write_report(args.results, args.output)
    print(f"wrote {html}")
    return 0


def _implausible(out: Path) -> str:
    """ ", N implausible drives" for the closing line (rows with ``drive_ok`` False)."""
    from truckroad_sim.validation.results import load_results

    try:
        table = load_results(out)
        ok = table["drive_ok"]
    except (FileNotFoundError, KeyError):  # nothing written yet, or rows of an older version
        return ""
    n = sum(1 for v in ok if v is not None and not bool(v))  # failed rows hold None
    return f", {n} implausible drives (see their 'drive_flags' column)" if n else ""
