"""Study summaries that live in the repository, and the README findings made from them.

A bundled study's full results (Parquet rows with every warning, timing and the whole
scenario) stay in its output folder. What is committed, under
``results/<study>/``, is small:

``summary.csv``
    One row per case with the columns the claim judges and the reports need
    (:data:`COLUMNS`): inputs, the truth, Method 1 and Method 2, the error against the
    driven road and against the class mean. Floats are written with Python's shortest
    round-trip representation, so judging the CSV gives the same verdicts as judging
    the Parquet table it came from.
``summary.json``
    Provenance: study, study-file digest, seeds, package versions, the git commit of the
    code that ran, date, command, and the verdicts at the time.

:func:`findings_markdown` turns the committed summaries into the README's "What the
studies found" table by judging them afresh; :func:`compare` checks a new run against a
committed summary with the tolerances of :data:`TOLERANCES`.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import subprocess
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.io import atomic_write_json, atomic_write_text, file_sha256
from truckroad_sim.validation.claims import CLAIMS, judge_all
from truckroad_sim.validation.results import Table

__all__ = [
    "COLUMNS",
    "MARK_BEGIN",
    "MARK_END",
    "TOLERANCES",
    "compare",
    "findings_markdown",
    "read_provenance",
    "read_summary",
    "rejudge",
    "replace_findings",
    "summary_rows",
    "summary_table",
    "write_summary",
]

#: Summary columns and their kind: how they are parsed and compared (see TOLERANCES).
COLUMNS: dict[str, str] = {
    "case_id": "text",  # a hash that includes the code's commit: provenance, not compared
    "index": "int",
    "seed_index": "int",
    "seed": "int",
    "overrides": "exact",
    "speed": "input",
    "preset": "exact",
    "level_chain": "exact",
    "can_log": "bool",
    "fs": "input",
    "resolution": "input",
    "ecu_cutoff": "input",
    "distance": "input",
    "procedure": "exact",
    "model": "exact",
    "model_errors": "exact",
    "damper_rear_rebound": "input",
    "damper_rear_compression": "input",
    "requested_class": "exact",
    "class_gd_n0": "input",
    "true_class": "exact",
    "true_gd_n0": "relative",
    "true_gd_n0_band": "relative",
    "true_class_band": "exact",
    "m1_class": "exact",
    "m1_gd_n0": "relative",
    "m1_error_db": "db",
    "m1_error_class_db": "db",
    "m1_waviness": "waviness",
    "m1_rms": "relative",
    "m1_rms_class": "exact",
    "m1_valid": "bool",
    "m1_band_error_db": "bands",
    "m2_rms": "relative",
    "m2c_gd_n0": "relative",
    "m2c_class": "exact",
    "lift_off_share": "share",
    "failed": "bool",
    "error": "text",
}

#: Tolerances of :func:`compare`. The same seed gives bit-identical rows on one machine;
#: these allow for other BLAS, MuJoCo or compiler builds while staying far inside what
#: any claim turns on (a class is 6 dB wide; the smallest effect judged, T8's shift, is
#: 0.2 dB). Classes, flags and verdicts must agree exactly.
TOLERANCES: dict[str, dict[str, float]] = {
    "db": {"atol": 0.05},  # dB
    "bands": {"atol": 0.05},  # dB, every third-octave band
    "relative": {"rtol": 0.0115},  # 0.05 dB on a power quantity (10^0.005 - 1)
    "waviness": {"atol": 0.02},  # exponent w
    "share": {"atol": 0.005},  # tyre lift-off share of the time
    "input": {"rtol": 1e-6},  # the case's own inputs (speed: the mean of the drive)
}

MARK_BEGIN = (
    "<!-- findings:begin (generated from results/ by `truckroad findings --readme README.md`;"
    " do not edit) -->"
)
MARK_END = "<!-- findings:end -->"


def _vehicle(scenario_json: str | None) -> dict[str, Any]:
    if not scenario_json:
        return {}
    return json.loads(scenario_json).get("vehicle", {})


def summary_rows(table: Table) -> list[dict[str, Any]]:
    """The :data:`COLUMNS` of every row of a sweep's results (sorted by case index).

    The rear damper's rebound and compression coefficients [N s/m] come out of the
    row's scenario (None when the preset's own damper is used).
    """
    rows = []
    for r in sorted(table.rows(), key=lambda r: r.get("index", 0)):
        v = _vehicle(r.get("scenario_json"))
        r = r | {
            "damper_rear_rebound": v.get("damper_rear_rebound"),
            "damper_rear_compression": v.get("damper_rear_compression"),
        }
        rows.append({k: r.get(k) for k in COLUMNS})
    return rows


def _cell(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, bool | np.bool_):
        return "True" if v else "False"
    if isinstance(v, float | np.floating):
        return repr(float(v))
    return str(v)


def _csv_text(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(COLUMNS))
    for r in rows:
        w.writerow([_cell(r.get(k)) for k in COLUMNS])
    return buf.getvalue()


def _parse(kind: str, text: str, where: str) -> Any:
    if kind in ("exact", "text", "bands"):
        return text
    if text == "":
        return None
    try:
        if kind == "int":
            return int(text)
        if kind == "bool":
            if text not in ("True", "False"):
                raise ValueError(text)
            return text == "True"
        return float(text)
    except ValueError:
        raise ValueError(
            f"{where}: {text!r} is not a valid {kind} value; regenerate the summary with "
            "`truckroad reproduce STUDY --write`"
        ) from None


def _read_csv(fh, where: str) -> Table:
    import pyarrow as pa

    reader = csv.DictReader(fh)
    unknown = [c for c in reader.fieldnames or [] if c not in COLUMNS]
    if unknown:
        raise ValueError(
            f"{where}: unknown column(s) {', '.join(unknown)}; known: {', '.join(COLUMNS)}"
        )
    rows = []
    for i, raw in enumerate(reader, start=2):
        rows.append(
            {
                k: _parse(COLUMNS[k], v, f"{where}:{i}: column {k!r}")
                for k, v in raw.items()
                if k in COLUMNS
            }
        )
    if not rows:
        raise ValueError(f"{where}: the summary has no rows")
    return Table(pa.Table.from_pylist(rows))


def read_summary(folder: str | Path) -> Table:
    """A committed ``summary.csv`` as a :class:`Table` (the judges' input).

    Raises
    ------
    FileNotFoundError
        If the folder has no ``summary.csv``.
    ValueError
        If the file has a column not in :data:`COLUMNS` or a value that does not parse.
    """
    path = Path(folder) / "summary.csv"
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: no study summary; write one with `truckroad reproduce STUDY --write`"
        )
    with path.open(newline="") as fh:
        return _read_csv(fh, str(path))


def summary_table(table: Table) -> Table:
    """A sweep's results reduced to the summary, exactly as :func:`read_summary` would
    read it back once written (the same CSV text, parsed the same way)."""
    return _read_csv(io.StringIO(_csv_text(summary_rows(table))), "summary")


def read_provenance(folder: str | Path) -> dict[str, Any]:
    """The ``summary.json`` sidecar of a committed summary."""
    path = Path(folder) / "summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no study provenance")
    return json.loads(path.read_text())


def study_digest(path: str | Path) -> str:
    """SHA-256 of a study file's bytes (a changed study invalidates its summary)."""
    return file_sha256(path)


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", *args],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
            cwd=Path(__file__).parent,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def code_commit() -> dict[str, Any]:
    """The git commit of the running source tree and whether ``src/`` had local changes
    (None for an installed package outside a checkout)."""
    head = _git("rev-parse", "HEAD")
    if head is None:
        return {"commit": None, "src_modified": None}
    status = _git("status", "--porcelain", "--", ".")
    return {"commit": head, "src_modified": bool(status)}


def write_summary(
    table: Table,
    manifest: dict[str, Any],
    folder: str | Path,
    command: str,
    study_file: str | Path | None = None,
) -> tuple[Path, Path]:
    """Write ``summary.csv`` and ``summary.json`` for one study's results.

    Parameters
    ----------
    table : Table
        The study's full results (:func:`~truckroad_sim.validation.results.load_results`).
    manifest : dict
        Its ``sweep.json``.
    folder : str or Path
        Destination, ``results/<study>``.
    command : str
        The command that made it (recorded).
    study_file : str or Path, optional
        The study TOML (its digest is recorded).
    """
    folder = Path(folder)
    rows = summary_rows(table)
    csv_path = atomic_write_text(folder / "summary.csv", _csv_text(rows))
    claims = list(manifest.get("claims") or [])
    summary = read_summary(folder)
    verdicts = judge_all(summary, claims) if claims else []
    first = table.rows()[0] if len(table) else {}
    info = {
        "study": manifest.get("sweep"),
        "description": manifest.get("description"),
        "study_file": Path(study_file).name if study_file else None,
        "study_sha256": study_digest(study_file) if study_file else None,
        "seed": manifest.get("seed"),
        "seeds": manifest.get("seeds"),
        "cases": len(rows),
        "failed": int(sum(bool(r["failed"]) for r in rows)),
        "claims": claims,
        "verdicts": [{"claim": v.claim, "status": v.status, "text": v.text} for v in verdicts],
        "versions": json.loads(first["versions"]) if first.get("versions") else {},
        **code_commit(),
        "date_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": command,
        "cores": os.cpu_count(),
        "tolerances": TOLERANCES,
    }
    json_path = atomic_write_json(folder / "summary.json", info)
    return csv_path, json_path


def rejudge(root: str | Path = "results") -> list[Path]:
    """Judge every committed summary afresh and rewrite the verdicts in its sidecar.

    For a change of a claim judge, which changes no row: the sidecar then records the
    commit of the judges (``verdicts_commit``) beside the commit of the run.
    """
    written = []
    for folder in sorted(p for p in Path(root).iterdir() if _is_case_summary(p)):
        info = read_provenance(folder)
        verdicts = judge_all(read_summary(folder), list(info.get("claims") or []))
        info["verdicts"] = [
            {"claim": v.claim, "status": v.status, "text": v.text} for v in verdicts
        ]
        info["verdicts_commit"] = code_commit()["commit"]
        written.append(atomic_write_json(folder / "summary.json", info))
    return written


def _close(kind: str, a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is None and b is None
    tol = TOLERANCES[kind]
    a, b = float(a), float(b)
    return abs(a - b) <= tol.get("atol", 0.0) + tol.get("rtol", 0.0) * abs(a)


def compare(reference: Table, new: Table, limit: int = 50) -> list[str]:
    """Disagreements of a new run with a committed summary (empty: they agree).

    Cases are matched by their index in the study and their seed index (the case id
    hashes the code's commit too, so it changes with every commit); missing or extra
    cases, different overrides, a different class, flag or text column, or a number
    outside :data:`TOLERANCES` are each reported once, naming the case, the column and
    both values (at most ``limit`` messages). The ``case_id`` and the free-text ``error``
    are not compared.
    """

    def key(r: dict[str, Any]) -> str:
        return f"#{r.get('index')} (seed index {r.get('seed_index')})"

    ref = {key(r): r for r in reference.rows()}
    cur = {key(r): r for r in new.rows()}
    out = [f"case {c}: in the committed summary, not in the new run" for c in ref if c not in cur]
    out += [f"case {c}: in the new run, not in the committed summary" for c in cur if c not in ref]
    for cid in (c for c in ref if c in cur):
        a, b = ref[cid], cur[cid]
        for col, kind in COLUMNS.items():
            if (col not in a and col not in b) or kind == "text":
                continue
            x, y = a.get(col), b.get(col)
            if kind == "bands":
                bx, by = json.loads(x or "{}"), json.loads(y or "{}")
                if set(bx) != set(by):
                    out.append(f"case {cid}: {col}: bands {sorted(bx)} vs {sorted(by)}")
                    continue
                bad = [k for k in bx if not _close("db", bx[k], by[k])]
                if bad:
                    k = bad[0]
                    out.append(
                        f"case {cid}: {col}: {len(bad)} band(s) off by more than "
                        f"{TOLERANCES['bands']['atol']} dB, e.g. {k} cycles/m: "
                        f"{bx[k]} vs {by[k]}"
                    )
            elif kind in TOLERANCES:
                if not _close(kind, x, y):
                    out.append(
                        f"case {cid}: {col}: {x!r} committed vs {y!r} now "
                        f"({kind}, {TOLERANCES[kind]})"
                    )
            elif x != y:
                out.append(f"case {cid}: {col}: {x!r} committed vs {y!r} now (must be equal)")
    return out[:limit] + ([f"... and {len(out) - limit} more"] if len(out) > limit else [])


def _is_case_summary(folder: Path) -> bool:
    """A per-case summary of this module (its sidecar records the tolerances); other
    summaries, such as the error budget's per-factor table, live beside them."""
    sidecar = folder / "summary.json"
    if not ((folder / "summary.csv").is_file() and sidecar.is_file()):
        return False
    try:
        return "tolerances" in json.loads(sidecar.read_text())
    except ValueError:
        return False


def _studies(root: Path) -> list[tuple[str, Table, dict[str, Any]]]:
    found = []
    for folder in sorted(p for p in root.iterdir() if _is_case_summary(p)):
        found.append((folder.name, read_summary(folder), read_provenance(folder)))
    if not found:
        raise FileNotFoundError(f"{root}: no study summaries (results/<study>/summary.csv)")
    return found


def _cell_md(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _uncovered(name: str, table: Table) -> str:
    """One line per varied setting of a study without claims: mean error per group."""
    overrides = [json.loads(o) for o in table["overrides"]]
    keys = sorted(
        k
        for k in {k for o in overrides for k in o}
        if not k.startswith("road.") and len({json.dumps(o.get(k)) for o in overrides}) > 1
    )
    err = np.array([math.nan if v is None else v for v in table["m1_error_db"]], float)
    groups: dict[str, list[float]] = {}
    for o, e in zip(overrides, err, strict=True):
        label = ", ".join(f"{o.get(k)}" for k in keys) or "all"
        groups.setdefault(label, []).append(e)
    parts = [
        f"{label}: {np.nanmean(v):+.1f} dB ({np.nanmin(v):+.1f} to {np.nanmax(v):+.1f})"
        for label, v in groups.items()
    ]
    short = " x ".join(k.split(".")[-1] for k in keys)
    return f"Method 1 error against the driven road by {short}: " + "; ".join(parts)


def findings_markdown(root: str | Path = "results") -> str:
    """The README's findings block, judged afresh from the committed summaries.

    One table row per claim and study that tests it (claims in order T1-T8), the verdict
    and the judge's numbers; then one line per study without claims; then where the
    numbers come from (versions, commits, dates).
    """
    studies = _studies(Path(root))
    lines = [
        "| claim | study | verdict | numbers |",
        "|---|---|---|---|",
    ]
    for claim in CLAIMS:
        first = True
        for name, table, prov in studies:
            if claim in prov.get("claims", []):
                (v,) = judge_all(table, [claim])
                label = f"{claim} {_cell_md(CLAIMS[claim])}" if first else claim
                lines.append(f"| {label} | `{name}` | {v.status} | {_cell_md(v.text)} |")
                first = False
    extra = [
        f"* `{name}` ({prov.get('description', '')}): {_uncovered(name, table)}."
        for name, table, prov in studies
        if not prov.get("claims")
    ]
    if extra:
        lines += ["", "Studies that test no single claim:", "", *extra]
    commits = sorted({str(p.get("commit") or "unknown")[:10] for _, _, p in studies})
    dates = sorted({str(p.get("date_utc", ""))[:10] for _, _, p in studies})
    pkg = sorted({p.get("versions", {}).get("truckroad_sim", "?") for _, _, p in studies})
    mj = sorted({p.get("versions", {}).get("mujoco", "?") for _, _, p in studies})
    n = sum(len(t) for _, t, _ in studies)
    lines += [
        "",
        f"Judged from `results/*/summary.csv`: {len(studies)} studies, {n} cases; "
        f"truckroad_sim {', '.join(pkg)}, MuJoCo {', '.join(mj)}, code at commit "
        f"{', '.join(commits)}, run {' to '.join(dict.fromkeys([dates[0], dates[-1]]))}.",
    ]
    return "\n".join(lines)


def replace_findings(text: str, block: str, source: str = "README.md") -> str:
    """``text`` with the part between :data:`MARK_BEGIN` and :data:`MARK_END` replaced.

    Raises
    ------
    ValueError
        If the markers are missing or out of order.
    """
    i, j = text.find(MARK_BEGIN), text.find(MARK_END)
    if i < 0 or j < i:
        raise ValueError(
            f"{source}: no findings markers; put the lines {MARK_BEGIN!r} and {MARK_END!r} "
            "around the findings table"
        )
    return text[: i + len(MARK_BEGIN)] + "\n" + block + "\n" + text[j:]


def current_findings(text: str, source: str = "README.md") -> str:
    """The block between the findings markers of ``text``."""
    i, j = text.find(MARK_BEGIN), text.find(MARK_END)
    if i < 0 or j < i:
        raise ValueError(f"{source}: no findings markers {MARK_BEGIN!r} ... {MARK_END!r}")
    return text[i + len(MARK_BEGIN) : j].strip("\n")
