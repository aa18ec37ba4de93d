"""Run a sweep: a local process pool (default) or a Dask cluster, resumable, with progress.

Cases run in worker processes; the parent writes each finished row atomically as it
arrives, so a crash or a kill loses only the cases in flight, and ``resume=True``
skips every case that already has a result. A failed case is recorded as a row with
``failed = True`` and the error message (the sweep goes on); rerun with ``resume`` and
``retry_failed`` to try failures again.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from truckroad_sim.config import to_dict
from truckroad_sim.validation.case import run_group, simulation_key
from truckroad_sim.validation.results import ResultStore, Table
from truckroad_sim.validation.sweep import Case, Sweep

__all__ = ["Progress", "SweepRun", "run_sweep"]


class Progress:
    """A one-line progress bar with rate and ETA on a text stream (stderr by default)."""

    def __init__(self, total: int, stream: TextIO | None = None, label: str = "sweep") -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        self.t0 = time.perf_counter()
        self._last = 0.0

    def update(self, failed: bool = False, force: bool = False) -> None:
        """Count one finished case and redraw at most twice a second."""
        self.done += 1
        self.failed += int(failed)
        now = time.perf_counter()
        if not force and now - self._last < 0.5 and self.done < self.total:
            return
        self._last = now
        elapsed = now - self.t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        width = 28
        filled = int(width * self.done / max(self.total, 1))
        bar = "#" * filled + "-" * (width - filled)
        eta_s = "--:--" if eta == float("inf") else f"{int(eta // 60):02d}:{int(eta % 60):02d}"
        fail = f", {self.failed} failed" if self.failed else ""
        end = "\n" if self.done >= self.total else "\r"
        self.stream.write(
            f"{self.label} [{bar}] {self.done}/{self.total} "
            f"{60 * rate:.1f} cases/min, ETA {eta_s}{fail}{end}"
        )
        self.stream.flush()


@dataclass(frozen=True)
class SweepRun:
    """What a run did.

    Attributes
    ----------
    table : Table or None
        All finished rows (this run's and earlier ones').
    ran, skipped, failed : int
        Cases run now, skipped as already finished, and failed now.
    wall : float
        Wall-clock time of this run [s].
    """

    table: Table | None
    ran: int
    skipped: int
    failed: int
    wall: float


def _failed_row(case: Case, exc: BaseException) -> dict[str, Any]:
    return {
        "case_id": case.case_id,
        "sweep": case.sweep,
        "index": case.index,
        "seed_index": case.seed_index,
        "seed": case.seed,
        "overrides": json.dumps(case.overrides, sort_keys=True),
        "failed": True,
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": traceback.format_exc(limit=8),
    }


def _safe(fn: Callable[[list[Case]], list[dict[str, Any]]], cases: list[Case]) -> list[dict]:
    """Run a group of cases; a failure becomes rows that say what went wrong.

    The group is retried case by case when it fails as a whole, so one bad evaluation
    does not take the others (sharing its drive) with it.
    """
    try:
        rows = fn(cases)
    except Exception as exc:  # one failure must not stop the sweep
        if len(cases) == 1:
            return [_failed_row(cases[0], exc)]
        return [row for c in cases for row in _safe(fn, [c])]
    for row in rows:
        row.setdefault("failed", False)
        row.setdefault("error", "")
    return rows


def _local(tasks: list[list[Case]], fn, workers: int) -> Iterable[list[dict[str, Any]]]:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if workers <= 1:
        for group in tasks:
            yield _safe(fn, group)
        return
    # spawn, not fork: MuJoCo and BLAS thread pools do not survive a fork reliably
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        with _main_hidden():
            futures = [pool.submit(_safe, fn, group) for group in tasks]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        except BaseException:
            for f in futures:
                f.cancel()
            raise


@contextlib.contextmanager
def _main_hidden():
    """Start spawned workers without re-running the calling script.

    A spawned worker imports the parent's ``__main__`` file to find its functions; for a
    script or a notebook run as one (no ``if __name__ == "__main__"`` guard) that reruns
    the whole script in every worker. The task functions live in this package, so the
    workers do not need ``__main__``: hide its file while the workers start (they all
    start in the submit loop).
    """
    main = sys.modules.get("__main__")
    saved = {k: getattr(main, k) for k in ("__file__", "__spec__") if hasattr(main, k)}
    try:
        if "__file__" in saved:
            delattr(main, "__file__")
        if "__spec__" in saved:
            main.__spec__ = None  # spawn reads it; None means "not imported from a module"
        yield
    finally:
        for k, v in saved.items():
            setattr(main, k, v)


def _dask(tasks: list[list[Case]], fn, scheduler: str) -> Iterable[list[dict[str, Any]]]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:
        raise ImportError(
            "running on a Dask cluster needs dask.distributed: pip install 'truckroad_sim[cluster]'"
        ) from exc
    with Client(scheduler, timeout="30s") as client:
        futures = client.map(_safe, [fn] * len(tasks), tasks, pure=False)
        for fut in as_completed(futures):
            yield fut.result()


def _groups(cases: list[Case], max_group: int = 8) -> list[list[Case]]:
    """Cases sharing a drive, together (at most ``max_group`` per task, for balance)."""
    by_key: dict[str, list[Case]] = {}
    for c in cases:
        by_key.setdefault(simulation_key(c), []).append(c)
    return [g[i : i + max_group] for g in by_key.values() for i in range(0, len(g), max_group)]


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    *,
    resume: bool = False,
    retry_failed: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
    group_fn: Callable[[list[Case]], list[dict[str, Any]]] = run_group,
    progress: bool | TextIO = True,
    limit: int | None = None,
) -> SweepRun:
    """Run every case of ``sweep`` and store the rows under ``out``.

    Parameters
    ----------
    sweep : Sweep
        The expanded sweep.
    out : str or Path
        Results folder (see :mod:`truckroad_sim.validation.results`).
    resume : bool
        Skip cases that already have a result; without it an existing results folder
        with finished cases is an error (nothing is overwritten silently).
    retry_failed : bool
        With ``resume``, run failed cases again.
    scheduler : str, optional
        Dask scheduler address (``tcp://host:8786``); local process pool when None.
    workers : int, optional
        Local worker processes (default: all cores).
    group_fn : callable
        Runs a list of cases that share one drive and returns their rows (default
        :func:`~truckroad_sim.validation.case.run_group`); must be importable
        (picklable) for the pool.
    progress : bool or text stream
        Progress bar on stderr (or the given stream); False for none.
    limit : int, optional
        Run at most this many of the pending cases (for smoke runs).

    Returns
    -------
    SweepRun
    """
    store = ResultStore(out)
    cases = sweep.cases()
    done = store.done()
    if done and not resume:
        raise FileExistsError(
            f"{store.root} already holds {len(done)} finished cases; pass resume=True "
            "(--resume) to continue, or choose another output folder"
        )
    if retry_failed and done:
        table = store.table()
        failed = {r["case_id"] for r in table.rows() if r.get("failed")} if table else set()
        done -= failed
    pending = [c for c in cases if c.case_id not in done]
    if limit is not None:
        pending = pending[:limit]
    store.write_manifest(
        {
            "sweep": sweep.name,
            "source": sweep.source,
            "description": sweep.description,
            "base_scenario": to_dict(sweep.base),
            "grid": sweep.grid,
            "zip": sweep.zipped,
            "seeds": list(sweep.seed_indices),
            "seed": sweep.seed,
            "cases": len(cases),
            "claims": list(sweep.claims),
            "scheduler": scheduler or f"local ({workers or os.cpu_count()} workers)",
        }
    )
    stream = None if progress is True else (progress or None)
    bar = Progress(len(pending), stream, sweep.name) if progress is not False else None
    t0 = time.perf_counter()
    n_failed = 0
    tasks = _groups(pending)
    results = (
        _dask(tasks, group_fn, scheduler)
        if scheduler
        else _local(tasks, group_fn, workers or os.cpu_count() or 1)
    )
    for rows in results:
        for row in rows:
            store.write(row)
            n_failed += int(bool(row.get("failed")))
            if bar:
                bar.update(bool(row.get("failed")))
    store.consolidate()
    return SweepRun(
        store.table(), len(pending), len(cases) - len(pending), n_failed, time.perf_counter() - t0
    )
