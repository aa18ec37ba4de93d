"""Run a sweep: a local process pool (default) or a Dask cluster, resumable, with progress.

Cases run in worker processes; the parent writes each finished row atomically as it
arrives, so a crash or a kill loses only the cases in flight, and ``resume=True``
skips every case that already has a result. A failed case is recorded as a row with
``failed = True`` and the error message (the sweep goes on); rerun with ``resume`` and
``retry_failed`` to try failures again.

Resume is keyed on content: case ids hash everything that determines a result (see
:mod:`truckroad_sim.validation.sweep`). Finished rows whose id is not a case of the
current study (its seed, scenario, grid, or the code changed) are stale: the run is
refused with a list of what differs, or with ``force=True`` they are set aside under
``stale/`` and the cases recomputed.

Faults: the local pool is this module's own (not ``concurrent.futures``, whose pool
breaks as a whole when one worker dies). A worker that dies is replaced and its cases
retried, up to ``max_attempts`` times (a group of cases sharing one drive is split and
retried case by case), then recorded as failed rows naming the cause; the cases in
flight on other workers are unaffected. Workers die with the parent: on Linux the
kernel kills them when it exits (``PR_SET_PDEATHSIG``), elsewhere a watcher thread
notices the parent's disappearance within half a second; Ctrl-C stops them. On Dask,
the cluster retries tasks of lost workers itself (``distributed.scheduler.allowed-failures``);
a task that kills too many is recorded as failed, and a scheduler without workers is
reported and given up on after ``worker_timeout`` seconds.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from truckroad_sim.config import to_dict
from truckroad_sim.validation.case import run_group, simulation_key
from truckroad_sim.validation.results import ResultStore, Table
from truckroad_sim.validation.sweep import Case, Sweep

__all__ = ["NoWorkersError", "Progress", "StaleResultsError", "SweepRun", "run_sweep"]


class StaleResultsError(ValueError):
    """Resuming into a results folder written by a different version of the study."""


class NoWorkersError(RuntimeError):
    """A Dask scheduler that cannot be reached, or has no workers for longer than the wait."""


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
    failed_total : int
        Failed rows in the whole table (earlier runs' included): what the exit status
        of the command line reflects.
    pending : int
        Cases of the study still without a row (``limit`` left them out).
    set_aside : int
        Stale rows moved to ``stale/`` by a forced resume.
    """

    table: Table | None
    ran: int
    skipped: int
    failed: int
    wall: float
    failed_total: int = 0
    pending: int = 0
    set_aside: int = 0


def _failed_row(case: Case, exc: BaseException | str, tb: str | None = None) -> dict[str, Any]:
    error = exc if isinstance(exc, str) else f"{type(exc).__name__}: {exc}"
    return {
        **case.columns(),
        "failed": True,
        "error": error,
        "traceback": tb if tb is not None else traceback.format_exc(limit=8),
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


def _die_with_parent(parent_pid: int) -> None:
    """Make this worker process end when its parent does (no orphans).

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` has the kernel kill this process when the
    parent exits, however it exits (SIGKILL included). Everywhere: a daemon thread
    watches the parent pid (a reparented process sees another ``getppid()``), the only
    option without prctl and a fallback if it failed.
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    if os.getppid() != parent_pid:  # the parent died before the prctl took effect
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _worker_main(conn, parent_pid: int) -> None:
    """A pool worker: run (task id, function, cases) messages until told to stop."""
    _die_with_parent(parent_pid)
    # Ctrl-C reaches the whole process group; the parent decides and stops the workers.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):  # the parent closed the pipe: nothing more to do
            return
        if msg is None:
            return
        task_id, fn, cases = msg
        rows = _safe(fn, cases)
        conn.send((task_id, rows))


def _death_cause(exitcode: int | None) -> str:
    if exitcode is None:
        return "vanished"
    if exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exited with status {exitcode}"


@dataclass
class _Worker:
    proc: Any
    conn: Any
    task: int | None = None


class _Pool:
    """Spawned worker processes, each with its own pipe; dead ones are replaced."""

    def __init__(self, n: int) -> None:
        # spawn, not fork: MuJoCo and BLAS thread pools do not survive a fork reliably
        self.ctx = multiprocessing.get_context("spawn")
        self.workers: list[_Worker] = []
        self.n = n

    def spawn(self) -> _Worker:
        parent, child = self.ctx.Pipe(duplex=True)
        proc = self.ctx.Process(
            target=_worker_main, args=(child, os.getpid()), daemon=True, name="truckroad-sweep"
        )
        with _main_hidden():
            proc.start()
        child.close()
        w = _Worker(proc, parent)
        self.workers.append(w)
        return w

    def remove(self, w: _Worker) -> None:
        with contextlib.suppress(OSError):
            w.conn.close()
        w.proc.join(timeout=5)
        self.workers.remove(w)

    def close(self, graceful: bool) -> None:
        for w in self.workers:
            if graceful:
                with contextlib.suppress(OSError):
                    w.conn.send(None)
            else:
                w.proc.terminate()
        deadline = time.monotonic() + (5.0 if graceful else 2.0)
        for w in self.workers:
            w.proc.join(timeout=max(0.0, deadline - time.monotonic()))
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join(timeout=2)
            with contextlib.suppress(OSError):
                w.conn.close()
        self.workers.clear()


def _local(
    tasks: list[list[Case]],
    fn,
    workers: int,
    max_attempts: int = 3,
    log: Callable[[str], None] | None = None,
) -> Iterable[tuple[list[dict[str, Any]], int]]:
    """Run tasks on ``workers`` processes; yields (rows, attempts) as tasks finish."""
    from multiprocessing.connection import wait

    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    if workers <= 1:  # in this process: no isolation, no start-up cost
        for group in tasks:
            yield _safe(fn, group), 1
        return
    tasks = list(tasks)
    attempts = [0] * len(tasks)
    queue = deque(range(len(tasks)))
    pool = _Pool(workers)
    graceful = False
    try:
        while True:
            # (Re)fill the pool, but only as far as there is work: a dead worker is
            # replaced when its successor has something to do.
            n_busy = sum(w.task is not None for w in pool.workers)
            for _ in range(min(workers, n_busy + len(queue)) - len(pool.workers)):
                pool.spawn()
            for w in pool.workers:
                if w.task is None and queue:
                    tid = queue.popleft()
                    attempts[tid] += 1
                    w.task = tid
                    with contextlib.suppress(OSError):  # a dead worker: seen below
                        w.conn.send((tid, fn, tasks[tid]))
            busy = [w for w in pool.workers if w.task is not None]
            if not busy and not queue:
                break
            ready = set(wait([w.conn for w in busy] + [w.proc.sentinel for w in pool.workers]))
            for w in list(pool.workers):
                if w.task is not None and w.conn in ready:
                    try:
                        tid, rows = w.conn.recv()
                    except (EOFError, OSError):
                        pass  # died mid-reply: handled as a death below
                    else:
                        w.task = None
                        yield rows, attempts[tid]
                        continue
                if w.proc.sentinel not in ready and w.proc.is_alive():
                    continue
                w.proc.join(timeout=5)
                cause = _death_cause(w.proc.exitcode)
                tid, pid = w.task, w.proc.pid
                pool.remove(w)
                if tid is None:
                    log(f"sweep: idle worker {pid} {cause}; replaced")
                    continue
                group = tasks[tid]
                ids = ", ".join(c.case_id for c in group)
                if attempts[tid] < max_attempts:
                    if len(group) > 1:  # isolate the culprit: retry the cases one by one
                        for c in group:
                            tasks.append([c])
                            attempts.append(attempts[tid])
                            queue.appendleft(len(tasks) - 1)
                    else:
                        queue.appendleft(tid)
                    log(
                        f"sweep: worker {pid} {cause} while running case(s) {ids}; replaced, "
                        f"retrying (attempt {attempts[tid] + 1} of {max_attempts})"
                    )
                else:
                    log(
                        f"sweep: worker {pid} {cause} while running case(s) {ids}, attempt "
                        f"{attempts[tid]} of {max_attempts}; recorded as failed"
                    )
                    msg = (
                        f"WorkerDied: the worker process {cause} while running this case, "
                        f"{attempts[tid]} times (out of memory, a crash in native code, or "
                        "killed from outside)"
                    )
                    yield [_failed_row(c, msg, "") for c in group], attempts[tid]
        graceful = True
    finally:
        pool.close(graceful)


def _dask(
    tasks: list[list[Case]],
    fn,
    scheduler: str,
    worker_timeout: float = 60.0,
    log: Callable[[str], None] | None = None,
) -> Iterable[tuple[list[dict[str, Any]], int]]:
    try:
        from distributed import Client, KilledWorker, wait
    except ImportError as exc:
        raise ImportError(
            "running on a Dask cluster needs dask.distributed: pip install 'truckroad_sim[cluster]'"
        ) from exc
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    try:
        client = Client(scheduler, timeout=f"{worker_timeout}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise NoWorkersError(
            f"cannot reach the Dask scheduler {scheduler} within {worker_timeout:g} s ({exc}); "
            "check the address (tcp://host:8786) and that the scheduler runs"
        ) from None
    with client:

        def has_workers() -> bool:
            return bool(client.nthreads())

        if not has_workers():
            log(
                f"sweep: the Dask scheduler {scheduler} has no workers; waiting up to "
                f"{worker_timeout:g} s for one (start them with `dask worker {scheduler}`)"
            )
            try:
                client.wait_for_workers(1, timeout=worker_timeout)
            except TimeoutError:
                raise NoWorkersError(
                    f"no worker joined the Dask scheduler {scheduler} within "
                    f"{worker_timeout:g} s; start workers (`dask worker {scheduler}`) or allow "
                    "a longer wait (--worker-timeout)"
                ) from None
        futures = client.map(_safe, [fn] * len(tasks), tasks, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        pending = set(futures)
        lonely_since: float | None = None
        while pending:
            try:
                done, pending = wait(
                    pending, timeout=min(5.0, worker_timeout), return_when="FIRST_COMPLETED"
                )
            except TimeoutError:
                done = set()
            for fut in done:
                tid = index[fut.key]
                try:
                    rows = fut.result()
                except KilledWorker as exc:
                    msg = (
                        f"WorkerDied: Dask workers died running this case too often ({exc}); "
                        "see distributed.scheduler.allowed-failures"
                    )
                    rows = [_failed_row(c, msg, "") for c in tasks[tid]]
                except Exception as exc:  # cancelled, lost connection: the cluster's doing
                    rows = [
                        _failed_row(c, f"DaskError: {type(exc).__name__}: {exc}", "")
                        for c in tasks[tid]
                    ]
                yield rows, 1
            if pending and not done:
                if has_workers():
                    lonely_since = None
                elif lonely_since is None:
                    lonely_since = time.monotonic()
                    log(
                        f"sweep: the Dask scheduler {scheduler} lost all its workers; waiting "
                        f"up to {worker_timeout:g} s for one"
                    )
                elif time.monotonic() - lonely_since > worker_timeout:
                    raise NoWorkersError(
                        f"the Dask scheduler {scheduler} has had no workers for "
                        f"{worker_timeout:g} s with {len(pending)} tasks left; finished cases "
                        "are saved, rerun with --resume once workers are back"
                    )


def _groups(cases: list[Case], max_group: int = 8) -> list[list[Case]]:
    """Cases sharing a drive, together (at most ``max_group`` per task, for balance)."""
    by_key: dict[str, list[Case]] = {}
    for c in cases:
        by_key.setdefault(simulation_key(c), []).append(c)
    return [g[i : i + max_group] for g in by_key.values() for i in range(0, len(g), max_group)]


def _flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(obj, dict):
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out |= _flatten(v, f"{prefix}.{k}" if prefix else str(k))
        return out
    return {prefix: obj}


def _differences(old: dict[str, Any], new: dict[str, Any], most: int = 8) -> list[str]:
    """What differs between two study fingerprints, as ``key: old -> new`` lines."""
    a, b = _flatten(old), _flatten(new)
    diffs = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key, "(absent)"), b.get(key, "(absent)")
        if json.dumps(va, sort_keys=True, default=str) != json.dumps(
            vb, sort_keys=True, default=str
        ):
            diffs.append(f"{key}: {va!r} -> {vb!r}")
    if len(diffs) > most:
        diffs = [*diffs[:most], f"... and {len(diffs) - most} more"]
    return diffs


def _stale_message(store: ResultStore, sweep: Sweep, stale: set[str], n_done: int) -> str:
    old = store.manifest() or {}
    recorded = old.get("fingerprint")
    if recorded is None:  # written before case ids were keyed on content
        recorded = {
            k: old[k]
            for k in ("sweep", "base_scenario", "grid", "zip", "seeds", "seed")
            if k in old
        }
        recorded["code"] = "(not recorded: an older truckroad_sim, other case ids)"
    new = sweep.fingerprint()
    diffs = _differences(recorded, new) or [
        "the study looks the same, but the rows' case ids differ (rows from another study?)"
    ]
    return (
        f"{store.root}: resuming would mix two versions of the study: {len(stale)} of the "
        f"{n_done} finished rows there are not cases of this study. What differs:\n  "
        + "\n  ".join(diffs)
        + f"\nPass --force (force=True) to set those rows aside under {store.root / 'stale'} "
        "and recompute them, or choose another output folder."
    )


def _check_parallel_memory(cases: list[Case], n_parallel: int, limit: int | None) -> None:
    """Refuse to start more workers than the memory limit holds cases at once."""
    from truckroad_sim.config import ConfigError
    from truckroad_sim.limits import MEMORY_ENV, format_bytes, max_memory_bytes
    from truckroad_sim.validation.sweep import case_memory

    if not cases or n_parallel < 1:
        return
    limit = limit if limit is not None else max_memory_bytes()
    peak = max(case_memory(c.scenario)[2] for c in cases)
    if n_parallel * peak > limit:
        fits = max(1, limit // max(peak, 1))
        raise ConfigError(
            f"{n_parallel} workers x about {format_bytes(peak)} per case = "
            f"{format_bytes(n_parallel * peak)}, more than the memory limit of "
            f"{format_bytes(limit)} ({MEMORY_ENV}, --max-memory); run with --workers {fits} "
            "(or fewer)"
        )


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    *,
    resume: bool = False,
    retry_failed: bool = False,
    force: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
    group_fn: Callable[[list[Case]], list[dict[str, Any]]] = run_group,
    progress: bool | TextIO = True,
    limit: int | None = None,
    max_attempts: int = 3,
    worker_timeout: float = 60.0,
    max_memory: int | None = None,
) -> SweepRun:
    """Run every case of ``sweep`` and store the rows under ``out``.

    Parameters
    ----------
    sweep : Sweep
        The expanded sweep.
    out : str or Path
        Results folder (see :mod:`truckroad_sim.validation.results`); checked (a
        writable folder, not a file) before anything runs.
    resume : bool
        Skip cases that already have a result; without it an existing results folder
        with finished cases is an error (nothing is overwritten silently).
    retry_failed : bool
        With ``resume``, run failed cases again.
    force : bool
        With ``resume``, set aside rows that are not cases of this study (its
        definition or the code changed) under ``stale/`` and recompute, instead of
        refusing.
    scheduler : str, optional
        Dask scheduler address (``tcp://host:8786``); local process pool when None.
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in this process).
    group_fn : callable
        Runs a list of cases that share one drive and returns their rows (default
        :func:`~truckroad_sim.validation.case.run_group`); must be importable
        (picklable) for the pool.
    progress : bool or text stream
        Progress bar and fault messages on stderr (or the given stream); False for
        no bar (fault messages still go to stderr).
    limit : int, optional
        Run at most this many of the pending cases (for smoke runs).
    max_attempts : int
        Local pool: how often a case is started before a dying worker makes it a
        failed row.
    worker_timeout : float
        Dask: how long [s] to wait for a worker when the scheduler has none.
    max_memory : int, optional
        Memory limit [bytes] for the cases the local workers run at once (default
        :func:`truckroad_sim.limits.max_memory_bytes`); more workers than fit is an error.

    Returns
    -------
    SweepRun

    Raises
    ------
    StaleResultsError
        Resuming into rows of a different version of the study without ``force``.
    FileExistsError
        Finished rows in ``out`` without ``resume``.
    NoWorkersError
        A Dask scheduler without workers for ``worker_timeout`` seconds.
    """
    if max_attempts < 1:
        raise ValueError(f"max_attempts must be >= 1, got {max_attempts!r}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    store = ResultStore(out)
    store.clean()  # debris of a killed earlier run
    cases = sweep.cases()
    done = store.done()
    if done and not resume:
        raise FileExistsError(
            f"{store.root} already holds {len(done)} finished cases; pass resume=True "
            "(--resume) to continue, or choose another output folder"
        )
    stale = done - {c.case_id for c in cases}
    set_aside = 0
    if stale:
        if not force:
            raise StaleResultsError(_stale_message(store, sweep, stale, len(done)))
        store.set_aside(stale)
        set_aside = len(stale)
        done -= stale
    if retry_failed and done:
        table = store.table()
        failed = {r["case_id"] for r in table.rows() if r.get("failed")} if table else set()
        done -= failed
    pending = [c for c in cases if c.case_id not in done]
    if limit is not None:
        pending = pending[:limit]
    if not scheduler:  # before anything is written
        n_tasks = len({simulation_key(c) for c in pending})
        _check_parallel_memory(pending, min(workers or os.cpu_count() or 1, n_tasks), max_memory)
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
            "fingerprint": sweep.fingerprint(),
            "case_ids": [c.case_id for c in cases],
        }
    )
    stream = None if progress is True else (progress or None)
    bar = Progress(len(pending), stream, sweep.name) if progress is not False else None
    out_stream = stream if stream is not None else sys.stderr

    def log(msg: str) -> None:
        print(("\n" if bar and bar.done < bar.total else "") + msg, file=out_stream, flush=True)

    t0 = time.perf_counter()
    n_failed = 0
    tasks = _groups(pending)
    results = (
        _dask(tasks, group_fn, scheduler, worker_timeout, log)
        if scheduler
        else _local(tasks, group_fn, workers or os.cpu_count() or 1, max_attempts, log)
    )
    code = sweep.fingerprint()["code"]
    with contextlib.closing(results):  # stop the workers whatever happens here
        for rows, attempts in results:
            for row in rows:
                row.setdefault("attempts", attempts)
                row.setdefault("code_version", code)
                store.write(row)
                n_failed += int(bool(row.get("failed")))
                if bar:
                    bar.update(bool(row.get("failed")))
    store.consolidate()
    table = store.table()
    failed_total = 0
    if table is not None and "failed" in table.columns:
        failed_total = sum(bool(r.get("failed")) for r in table.rows())
    have = {r["case_id"] for r in table.rows()} if table is not None else set()
    return SweepRun(
        table,
        len(pending),
        sum(c.case_id in done for c in cases),
        n_failed,
        time.perf_counter() - t0,
        failed_total,
        sum(c.case_id not in have for c in cases),
        set_aside,
    )
