"""``truckroad reproduce STUDY`` and ``truckroad findings``: committed study summaries.

``reproduce`` reruns a bundled study and compares it with its committed summary
(``results/<study>/summary.csv``) within stated tolerances, or with ``--write`` makes
that summary; ``findings`` regenerates the README's findings table from the summaries.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import tempfile
from pathlib import Path

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``reproduce`` and ``findings`` commands."""
    p = sub.add_parser(
        "reproduce",
        help="rerun a bundled study and diff it against its committed summary in results/",
        description="Run a bundled study (or take an existing run with --from), reduce it "
        "to the committed summary's columns and compare case by case: classes, flags and "
        "verdicts exactly, numbers within the tolerances printed at the end. Exit status 1 "
        "when they disagree. With --write, (re)write results/STUDY/summary.csv and "
        "summary.json instead.",
    )
    p.add_argument("study", help="bundled study name (see scenarios/studies/)")
    p.add_argument(
        "--results",
        type=Path,
        default=Path("results"),
        help="folder of the committed summaries (default: ./results)",
    )
    p.add_argument(
        "--from",
        dest="run",
        type=Path,
        help="compare an existing sweep output folder instead of running the study",
    )
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        help="where to run the study (default: a temporary folder, removed afterwards); a run "
        "interrupted there continues where it stopped when the command is repeated",
    )
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    p.add_argument(
        "--write",
        action="store_true",
        help="write the summary to RESULTS/STUDY instead of comparing with it",
    )
    p.set_defaults(func=_reproduce)

    f = sub.add_parser(
        "findings",
        help="the README's 'What the studies found' table, judged from results/",
        description="Judge the thesis claims afresh on the committed study summaries and "
        "print the findings table, or write it between the markers of a README "
        "(--readme), or check that the README holds exactly that table (--check).",
    )
    f.add_argument(
        "--results",
        type=Path,
        default=Path("results"),
        help="folder of the committed summaries (default: ./results)",
    )
    f.add_argument("--readme", type=Path, help="README file to update between its markers")
    f.add_argument(
        "--check",
        action="store_true",
        help="with --readme: do not write, exit 1 if the README's table differs",
    )
    f.add_argument(
        "--rejudge",
        action="store_true",
        help="rewrite the verdicts in every results/STUDY/summary.json with the current "
        "judges (after a change of a judge; rows are not rerun)",
    )
    f.set_defaults(func=_findings)


def _command(args: argparse.Namespace) -> str:
    return "truckroad " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""


def _study_file(name: str) -> Path:
    from truckroad_sim.resources import scenarios_dir

    studies = scenarios_dir() / "studies"
    path = Path(name)
    if path.suffix == ".toml" and path.is_file():
        return path
    bundled = studies / f"{path.stem}.toml"
    if bundled.is_file():
        return bundled
    names = ", ".join(sorted(p.stem for p in studies.glob("*.toml")))
    raise FileNotFoundError(f"{name}: not a bundled study; bundled: {names}")


def _reproduce(args: argparse.Namespace) -> int:
    from truckroad_sim.validation.claims import judge_all
    from truckroad_sim.validation.results import load_results, read_manifest
    from truckroad_sim.validation.runner import run_sweep
    from truckroad_sim.validation.summary import (
        TOLERANCES,
        compare,
        read_provenance,
        read_summary,
        study_digest,
        summary_table,
        write_summary,
    )
    from truckroad_sim.validation.sweep import load_sweep

    study_file = _study_file(args.study)
    sweep = load_sweep(study_file)
    dest = args.results / sweep.name
    if not args.write:  # fail before a long run if there is nothing to compare with
        reference = read_summary(dest)
        prov = read_provenance(dest)
    with tempfile.TemporaryDirectory(prefix=f"reproduce-{sweep.name}-") as tmp:
        run_dir = args.run or args.output or Path(tmp) / sweep.name
        if args.run is None:
            print(f"reproduce {sweep.name}: {sweep.n_cases} cases -> {run_dir}")
            try:
                # Into -o, an interrupted run continues: resume is keyed on content, so
                # rows of another version of the study are refused, never mixed in.
                run = run_sweep(sweep, run_dir, workers=args.workers, resume=bool(args.output))
            except KeyboardInterrupt as exc:
                exc.add_note(
                    f"the finished cases are kept in {run_dir / 'parts'}; the same command "
                    "continues"
                    if args.output
                    else "the temporary run is removed; give -o FOLDER to keep finished cases"
                )
                raise
            print(f"ran {run.ran} cases ({run.failed} failed) in {run.wall:.1f} s")
        table, manifest = load_results(run_dir), read_manifest(run_dir)
        if manifest.get("sweep") != sweep.name:
            raise ValueError(
                f"{run_dir}: a run of study {manifest.get('sweep')!r}, not {sweep.name!r}"
            )
        if args.write:
            csv_path, json_path = write_summary(table, manifest, dest, _command(args), study_file)
            print(f"wrote {csv_path} and {json_path}")
            return 0
        new = summary_table(table)
    problems = []
    if prov.get("study_sha256") and prov["study_sha256"] != study_digest(study_file):
        problems.append(
            f"{study_file} changed since the summary was written (sha256 differs); "
            "rewrite it with --write"
        )
    problems += compare(reference, new)
    claims = list(prov.get("claims") or [])
    for old, cur in zip(judge_all(reference, claims), judge_all(new, claims), strict=True):
        if old.status != cur.status:
            problems.append(f"{old.claim}: verdict {old.status!r} committed vs {cur.status!r} now")
        print(f"{cur.claim} {cur.status}: {cur.text}")
    tol = ", ".join(f"{k} {v}" for k, v in TOLERANCES.items())
    if problems:
        print(f"{sweep.name}: DISAGREES with {dest}/summary.csv:", file=sys.stderr)
        for line in problems:
            print(f"  {line}", file=sys.stderr)
        print(f"tolerances: {tol}", file=sys.stderr)
        return 1
    print(
        f"{sweep.name}: agrees with {dest}/summary.csv ({len(new)} cases, committed at "
        f"{str(prov.get('commit'))[:10]} on {prov.get('date_utc')}; tolerances: {tol})"
    )
    return 0


def _findings(args: argparse.Namespace) -> int:
    from truckroad_sim.validation.summary import (
        current_findings,
        findings_markdown,
        replace_findings,
    )

    if args.rejudge:
        from truckroad_sim.validation.summary import rejudge

        for path in rejudge(args.results):
            print(f"rejudged {path}")
    block = findings_markdown(args.results)
    if args.readme is None:
        if args.check:
            raise ValueError("--check needs --readme FILE to compare with")
        print(block)
        return 0
    text = args.readme.read_text()
    if args.check:
        if current_findings(text, str(args.readme)) == block:
            print(f"{args.readme}: findings table is up to date")
            return 0
        print(
            f"{args.readme}: the findings table differs from {args.results}; regenerate it "
            f"with `truckroad findings --readme {args.readme}`",
            file=sys.stderr,
        )
        return 1
    from truckroad_sim.io import atomic_write_text

    atomic_write_text(args.readme, replace_findings(text, block, str(args.readme)))
    print(f"wrote the findings table into {args.readme}")
    return 0
