"""Sweep results as Parquet: one file per finished case, written atomically.

``RESULTS/parts/<case_id>.parquet`` holds one row each, so an interrupted sweep loses
nothing that finished and ``--resume`` skips exactly the cases whose file exists;
``RESULTS/results.parquet`` is the consolidated table, rewritten (atomically) at the end
of every run; ``RESULTS/sweep.json`` records the sweep and its provenance.
Rows set aside because the study changed (a forced resume) go to
``RESULTS/stale/<UTC time>/`` (kept, never deleted).
"""

from __future__ import annotations

import io
import json
import math
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.io import (
    atomic_write_bytes,
    atomic_write_json,
    clean_stale_temporaries,
    ensure_output_dir,
)

__all__ = ["ResultStore", "Table", "load_results"]


class Table:
    """A small column table (pyarrow underneath) with numpy access.

    Attributes
    ----------
    arrow : pyarrow.Table
    """

    def __init__(self, arrow) -> None:
        self.arrow = arrow

    def __len__(self) -> int:
        return self.arrow.num_rows

    @property
    def columns(self) -> list[str]:
        """Column names."""
        return list(self.arrow.column_names)

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.arrow.column_names:
            raise KeyError(f"no column {name!r}; columns: {', '.join(self.arrow.column_names)}")
        col = self.arrow.column(name)
        try:
            return col.to_numpy(zero_copy_only=False)
        except Exception:
            return np.array(col.to_pylist(), dtype=object)

    def rows(self) -> list[dict[str, Any]]:
        """All rows as dicts."""
        return self.arrow.to_pylist()

    def where(self, mask: np.ndarray) -> Table:
        """Rows where ``mask`` is true."""
        import pyarrow as pa

        return Table(self.arrow.filter(pa.array(np.asarray(mask, dtype=bool))))

    def sort_by(self, name: str) -> Table:
        """Rows sorted by a column."""
        return Table(self.arrow.sort_by(name))


def _to_arrow(rows: list[dict[str, Any]]):
    import pyarrow as pa

    clean = []
    for r in rows:
        clean.append(
            {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
        )
    return pa.Table.from_pylist(clean)


class ResultStore:
    """The results folder of a sweep (see the module docstring).

    Parameters
    ----------
    root : str or Path
        Folder; created when missing.
    """

    def __init__(self, root: str | Path) -> None:
        self.root = ensure_output_dir(root, "output folder")
        self.parts = ensure_output_dir(self.root / "parts", "results folder")

    def _files(self) -> list[Path]:
        """The finished rows' files; hidden ones are temporaries of unfinished writes
        (pathlib's glob, unlike a shell's, matches them)."""
        return sorted(p for p in self.parts.glob("*.parquet") if not p.name.startswith("."))

    def clean(self) -> int:
        """Remove temporaries left by killed writes (of processes no longer alive)."""
        names = {q.name[1:].split(".parquet.", 1)[0] for q in self.parts.glob(".*.parquet.*")}
        return sum(len(clean_stale_temporaries(self.parts / f"{n}.parquet")) for n in names)

    def done(self) -> set[str]:
        """Case ids that have a result file."""
        return {p.stem for p in self._files()}

    def write(self, row: dict[str, Any]) -> Path:
        """Write one case's row atomically."""
        import pyarrow.parquet as pq

        buf = io.BytesIO()
        pq.write_table(_to_arrow([row]), buf)
        return atomic_write_bytes(self.parts / f"{row['case_id']}.parquet", buf.getvalue())

    def set_aside(self, case_ids: set[str]) -> Path | None:
        """Move these cases' rows to ``stale/<UTC time>/`` (out of the table, kept)."""
        if not case_ids:
            return None
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S.%fZ")
        dest = self.root / "stale" / stamp
        dest.mkdir(parents=True, exist_ok=True)
        for cid in sorted(case_ids):
            src = self.parts / f"{cid}.parquet"
            if src.exists():
                os.replace(src, dest / src.name)
        old = self.root / "sweep.json"
        if old.is_file():
            os.replace(old, dest / "sweep.json")
        return dest

    def manifest(self) -> dict[str, Any] | None:
        """The recorded ``sweep.json`` (None if there is none or it is unreadable)."""
        try:
            return json.loads((self.root / "sweep.json").read_text())
        except (OSError, ValueError):
            return None

    def write_manifest(self, info: dict[str, Any]) -> Path:
        """Record the sweep (name, source, grid, seeds, provenance) beside the results."""
        return atomic_write_json(self.root / "sweep.json", info)

    def consolidate(self) -> Path | None:
        """Write ``results.parquet`` from all parts (sorted by case index); None if empty."""
        import pyarrow.parquet as pq

        table = self.table()
        if table is None:
            return None
        buf = io.BytesIO()
        pq.write_table(table.arrow, buf)
        return atomic_write_bytes(self.root / "results.parquet", buf.getvalue())

    def table(self) -> Table | None:
        """All finished rows, sorted by case index (None if nothing finished)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        files = self._files()
        if not files:
            return None
        tables = [pq.read_table(f) for f in files]
        merged = pa.concat_tables(tables, promote_options="permissive")
        return Table(merged).sort_by("index")


def load_results(path: str | Path) -> Table:
    """Load a results folder (or a ``results.parquet`` file) as a :class:`Table`.

    Raises
    ------
    FileNotFoundError
        If there are no results there.
    """
    import pyarrow.parquet as pq

    p = Path(path)
    if p.is_file():
        return Table(pq.read_table(p))
    if (p / "parts").is_dir():
        table = ResultStore(p).table()
        if table is not None:
            return table
    raise FileNotFoundError(f"{p}: no sweep results (expected results.parquet or parts/*.parquet)")


def read_manifest(path: str | Path) -> dict[str, Any]:
    """The ``sweep.json`` of a results folder."""
    f = Path(path) / "sweep.json"
    if not f.is_file():
        raise FileNotFoundError(f"{f}: no sweep manifest")
    return json.loads(f.read_text())
