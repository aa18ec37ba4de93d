"""Fault injection on sweeps: dying workers, a killed parent, a Dask cluster losing a worker.

The cases are real closed-loop cases (road, MuJoCo truck, level chain, estimator), made
cheap: 100 m roads at 25 m/s (4 s of driving, about 0.1 s of work each).
"""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from truckroad_sim.validation.case import run_group
from truckroad_sim.validation.results import load_results
from truckroad_sim.validation.runner import NoWorkersError, run_sweep
from truckroad_sim.validation.sweep import load_sweep

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="reads /proc to find the worker processes"
)

TINY = """
name = "tiny"
scenario = "iso_c_1km"
seeds = {seeds}
seed = 11
[grid]
"road.segments.0.length" = [100.0]
"road.segments.0.iso_class" = {classes}
"drive.speed" = [25.0]
"sensors.level_chain" = ["analog"]
"estimator.skip" = [5.0]
{extra}
"""


def _study(tmp_path: Path, seeds: int, classes=("C",), extra: str = "") -> Path:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY.format(seeds=seeds, classes=list(classes), extra=extra).replace("'", '"'))
    return p


# --- fault-injecting wrappers around the real case runner (module level: picklable) ---


def _die_on(cases, *, iso_class: str):
    """Kill the worker (SIGKILL, as the OOM killer would) on every case of one class."""
    if cases[0].scenario.road.segments[0].iso_class == iso_class:
        os.kill(os.getpid(), signal.SIGKILL)
    return run_group(cases)


def _die_once(cases, *, marker_dir: str):
    """Kill the worker the first time each case starts; run it normally the second time."""
    marker = Path(marker_dir) / cases[0].case_id
    if not marker.exists():
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return run_group(cases)


# --- /proc helpers ---


def _state(pid: int) -> str | None:
    """Process state letter, or None when the process is gone (a zombie counts as gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    state = text.rsplit(")", 1)[1].split()[0]
    return None if state in "ZX" else state


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int(d.joinpath("stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(d.name))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return {p for p in out if _state(p) is not None}


def _wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.05)


def _parts(out: Path) -> list[Path]:
    """Finished result parts (not the hidden temporary of a write a kill interrupted)."""
    if not (out / "parts").is_dir():
        return []
    return sorted(p for p in (out / "parts").glob("*.parquet") if not p.name.startswith("."))


def _sweep_cmd(study: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "truckroad_sim", "sweep", str(study), "-o", str(out), *extra]


def _start_two_workers(study: Path, out: Path, stdout=subprocess.PIPE) -> subprocess.Popen:
    """Start a 2-worker sweep in its own session (a kill there reaches no test runner) and
    wait for its first finished cases: both workers are then busy."""
    proc = subprocess.Popen(
        _sweep_cmd(study, out, "--workers", "2"),
        stdout=stdout,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        _wait_for(lambda: len(_parts(out)) >= 2, 120, "the first finished cases")
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)  # the workers too
        proc.communicate()
        raise
    return proc


def _workers_of(pid: int) -> set[int]:
    """The sweep's worker processes (spawned: their command line names multiprocessing)."""
    found = set()
    for p in _descendants(pid):
        try:
            cmd = Path(f"/proc/{p}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd:
            found.add(p)
    return found


# --- local pool ---


def test_a_killed_worker_is_replaced_and_no_case_is_lost_or_duplicated(tmp_path):
    study = _study(tmp_path, seeds=16)
    out = tmp_path / "out"
    proc = _start_two_workers(study, out)
    try:
        victims = _workers_of(proc.pid)
        assert len(victims) == 2
        os.kill(min(victims), signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, stderr
    assert "killed by SIGKILL" in stderr and "replaced" in stderr
    table = load_results(out)
    expected = [c.case_id for c in load_sweep(study).cases()]
    ids = list(table["case_id"])
    assert sorted(ids) == sorted(expected)  # every case once: none lost, none duplicated
    assert not np.any(table["failed"])
    assert "ran 16 cases (0 failed)" in stdout


@pytest.mark.slow  # the CLI test above covers a retry; this one counts attempts
def test_a_worker_that_dies_is_retried_and_the_case_finishes(tmp_path):
    sweep = load_sweep(_study(tmp_path, seeds=3))
    markers = tmp_path / "markers"
    markers.mkdir()
    fn = functools.partial(_die_once, marker_dir=str(markers))
    log = tmp_path / "log.txt"
    with log.open("w") as stream:
        run = run_sweep(sweep, tmp_path / "out", workers=2, group_fn=fn, progress=stream)
    assert run.ran == 3 and run.failed == 0 and run.failed_total == 0
    rows = run.table.rows()
    assert sorted(r["case_id"] for r in rows) == sorted(c.case_id for c in sweep.cases())
    assert all(r["attempts"] == 2 for r in rows)  # each was killed once, then ran
    assert log.read_text().count("killed by SIGKILL") == 3


def test_a_case_that_always_kills_its_worker_becomes_a_failed_row(tmp_path):
    sweep = load_sweep(_study(tmp_path, seeds=2, classes=("B", "C")))
    fn = functools.partial(_die_on, iso_class="C")
    run = run_sweep(sweep, tmp_path / "out", workers=2, group_fn=fn, progress=False, max_attempts=2)
    assert run.ran == 4 and run.failed == 2 and run.failed_total == 2
    good = [r for r in run.table.rows() if not r["failed"]]
    bad = [r for r in run.table.rows() if r["failed"]]
    assert [r["requested_class"] for r in good] == ["B", "B"]
    assert len(bad) == 2 and all('"C"' in r["overrides"] for r in bad)
    for r in bad:
        assert r["error"].startswith("WorkerDied: the worker process killed by SIGKILL")
        assert "2 times" in r["error"] and r["attempts"] == 2


@pytest.mark.parametrize(
    "sig",
    [
        signal.SIGKILL,
        # the parent's Ctrl-C clean-up (SIGTERM takes the same path), and PR_SET_PDEATHSIG
        pytest.param(signal.SIGTERM, marks=pytest.mark.slow),
        pytest.param(signal.SIGINT, marks=pytest.mark.slow),
    ],
    ids=["SIGKILL", "SIGTERM", "SIGINT"],
)
def test_a_killed_parent_leaves_no_orphans_and_resume_completes(tmp_path, sig):
    study = _study(tmp_path, seeds=8)
    out = tmp_path / "out"
    proc = _start_two_workers(study, out, subprocess.DEVNULL)
    try:
        family = _descendants(proc.pid)  # workers and multiprocessing's resource tracker
        assert len(_workers_of(proc.pid)) == 2
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)  # Ctrl-C reaches the whole foreground group
        else:
            os.kill(proc.pid, sig)  # only the parent
        _, stderr = proc.communicate(timeout=60)
        _wait_for(lambda: not any(_state(p) for p in family), 10, f"orphans {family}")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "interrupted" in stderr
    elif sig == signal.SIGTERM:  # unwinds as Ctrl-C does
        assert proc.returncode == 143 and "terminated" in stderr
    else:
        assert proc.returncode == -sig
    finished = {p.name: p.stat().st_mtime_ns for p in _parts(out)}
    assert 2 <= len(finished) < 8
    run = run_sweep(load_sweep(study), out, resume=True, workers=1, progress=False)
    assert run.skipped == len(finished) and run.ran == 8 - len(finished)
    assert run.failed_total == 0 and run.pending == 0
    for name, mtime in finished.items():  # finished cases were not recomputed
        assert (out / "parts" / name).stat().st_mtime_ns == mtime
    assert sorted(load_results(out)["case_id"]) == sorted(
        c.case_id for c in load_sweep(study).cases()
    )


# --- Dask ---


def test_dask_200_cases_with_one_of_two_workers_killed_midway_loses_nothing(tmp_path):
    import dask.distributed as distributed  # in the test extra: required, never skipped

    # 25 drives x 8 signal/estimator variants = 200 cases (cases sharing a drive run
    # together, 8 to a task: 25 tasks)
    variants = (
        '"estimator.procedure" = ["iso", "thesis"]\n"estimator.smooth" = [true, false]\n'
        '[zip]\n"sensors.level_chain" = ["analog", "decimated"]'
    )
    text = _study(tmp_path, seeds=25, extra=variants).read_text()
    study = tmp_path / "dask.toml"
    study.write_text(text.replace('"sensors.level_chain" = ["analog"]\n', "", 1))
    sweep = load_sweep(study)
    assert sweep.n_cases == 200
    out = tmp_path / "dask"
    killed: dict[str, int] = {}
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        pids = client.run(os.getpid)
        assert len(pids) == 2

        def killer() -> None:
            deadline = time.monotonic() + 120
            while len(_parts(out)) < 40 and time.monotonic() < deadline:
                time.sleep(0.02)
            killed["parts"] = len(_parts(out))
            os.kill(min(pids.values()), signal.SIGKILL)

        thread = threading.Thread(target=killer, daemon=True)
        thread.start()
        run = run_sweep(sweep, out, scheduler=cluster.scheduler_address, progress=False)
        thread.join(timeout=5)
    assert 40 <= killed["parts"] < 200  # the worker died midway
    assert run.ran == 200 and run.failed == 0
    ids = list(load_results(out)["case_id"])
    assert len(ids) == len(set(ids)) == 200
    assert set(ids) == {c.case_id for c in sweep.cases()}


def test_dask_without_workers_says_so_and_gives_up(tmp_path, capsys):
    import dask.distributed as distributed  # in the test extra: required, never skipped

    sweep = load_sweep(_study(tmp_path, seeds=1))
    with (
        distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster,
        pytest.raises(NoWorkersError, match=r"no worker joined .* within 1 s"),
    ):
        run_sweep(
            sweep,
            tmp_path / "out",
            scheduler=cluster.scheduler_address,
            progress=False,
            worker_timeout=1.0,
        )
    assert "has no workers; waiting up to 1 s" in capsys.readouterr().err
    assert not _parts(tmp_path / "out")
