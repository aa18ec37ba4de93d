"""Closed-loop validation: sweep files, local and Dask runners, resume, claims, reports."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from truckroad_sim.config import ConfigError
from truckroad_sim.resources import scenarios_dir
from truckroad_sim.validation.claims import judge_all
from truckroad_sim.validation.report import write_report
from truckroad_sim.validation.results import load_results
from truckroad_sim.validation.runner import run_sweep
from truckroad_sim.validation.sweep import load_sweep

# Columns that legitimately differ between runs (wall-clock timings, the host name).
VOLATILE = {"t_road", "t_sim", "t_estimate", "t_total", "host"}

SMALL = """
name = "small"
scenario = "iso_c_1km"
seeds = 2
seed = 11
[grid]
"road.segments.0.length" = [400.0]
"road.segments.0.iso_class" = ["B", "D"]
"drive.speed" = [20.0]
"sensors.level_chain" = ["analog"]
"estimator.skip" = [10.0]
"""


def _write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _stable(table) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in table.rows()]


def test_every_bundled_study_is_valid():
    studies = sorted((scenarios_dir() / "studies").glob("*.toml"))
    assert {p.stem for p in studies} >= {
        "faithful_signal",
        "ecu_signal",
        "distance",
        "model_errors",
        "damper",
        "thesis_quick",
    }
    claims = set()
    for p in studies:
        sweep = load_sweep(p)
        assert sweep.n_cases == len(sweep.cases()) > 0
        claims |= set(sweep.claims)
    assert claims == {f"T{i}" for i in range(1, 9)}  # every thesis claim has a study


def test_case_ids_and_seeds_are_deterministic(tmp_path):
    a = load_sweep(_write(tmp_path, SMALL)).cases()
    b = load_sweep(_write(tmp_path, SMALL, "again.toml")).cases()
    assert [c.case_id for c in a] == [c.case_id for c in b]
    assert len({c.case_id for c in a}) == len(a)
    # common random numbers: one seed per seed index, shared by the grid points
    by_index = {}
    for c in a:
        by_index.setdefault(c.seed_index, set()).add(c.seed)
    assert all(len(s) == 1 for s in by_index.values())
    assert len({next(iter(s)) for s in by_index.values()}) == len(by_index)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            SMALL.replace('"drive.speed"', '"drive.sped"'),
            r"key 'drive\.sped': unknown key.*allowed keys here: duration",
        ),
        (
            SMALL.replace("[20.0]", "[-5.0]"),
            r"grid point .*drive\.speed=-5\.0.*speed must be a positive",
        ),
        (SMALL.replace('["B", "D"]', '["B", "Q"]'), r"unknown ISO 8608 road class 'Q'"),
        (SMALL.replace("seeds = 2", "seeds = 0"), r"key 'seeds'"),
        (SMALL.replace('"iso_c_1km"', '"no_such_base"'), r"no such file.*bundled"),
        ("colour = 1\n" + SMALL, r"key 'colour': unknown key"),
        (
            SMALL.replace('"road.segments.0.length"', '"road.segments.3.length"'),
            r"indexes a list of 1 items",
        ),
        (SMALL.replace('["analog"]', '["perfect"]'), r"'perfect' is not allowed"),
        (
            SMALL + '\n[zip]\n"drive.level" = ["normal", "NL2"]\n"estimator.skip" = [1.0]\n',
            r"key 'zip': lists must have equal lengths",
        ),
    ],
)
def test_bad_sweep_files_give_clear_errors(tmp_path, text, match):
    path = _write(tmp_path, text)
    with pytest.raises((ConfigError, FileNotFoundError), match=match) as exc:
        load_sweep(path)
    if isinstance(exc.value, ConfigError):
        assert str(path) in str(exc.value)  # the message names the file


@pytest.fixture(scope="module")
def small_local(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("small")
    sweep = load_sweep(_write(tmp, SMALL))
    run = run_sweep(sweep, tmp / "local", workers=2, progress=False)
    return sweep, run, tmp


def test_small_sweep_runs_locally(small_local):
    sweep, run, tmp = small_local
    assert run.ran == sweep.n_cases == 4 and run.failed == 0
    table = load_results(tmp / "local")
    assert len(table) == 4
    assert (tmp / "local" / "results.parquet").is_file()
    assert set(table["true_class"]) == {"B", "D"}
    manifest = json.loads((tmp / "local" / "sweep.json").read_text())
    assert manifest["cases"] == 4 and manifest["grid"]["drive.speed"] == [20.0]


def test_local_and_dask_cluster_give_identical_results(small_local):
    import dask.distributed as distributed  # in the test extra: required, never skipped

    sweep, _, tmp = small_local
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        run = run_sweep(sweep, tmp / "dask", scheduler=cluster.scheduler_address, progress=False)
    assert run.ran == 4 and run.failed == 0
    assert _stable(load_results(tmp / "dask")) == _stable(load_results(tmp / "local"))


def test_existing_results_are_never_overwritten_without_resume(small_local):
    sweep, _, tmp = small_local
    with pytest.raises(FileExistsError, match="resume"):
        run_sweep(sweep, tmp / "local", workers=1, progress=False)
    again = run_sweep(sweep, tmp / "local", resume=True, workers=1, progress=False)
    assert again.ran == 0 and again.skipped == 4


def test_a_killed_sweep_resumes_without_recomputing(tmp_path):
    path = _write(tmp_path, SMALL.replace("seeds = 2", "seeds = 3"))  # 6 cases
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "truckroad_sim",
        "sweep",
        str(path),
        "-o",
        str(out),
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    parts = out / "parts"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if parts.is_dir() and len(list(parts.glob("*.parquet"))) >= 2:
            break
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole process group, as a crash would
    proc.wait()
    finished = {p.name: p.stat().st_mtime_ns for p in parts.glob("*.parquet")}
    assert 2 <= len(finished) < 6
    run = run_sweep(load_sweep(path), out, resume=True, workers=1, progress=False)
    assert run.skipped == len(finished) and run.ran == 6 - len(finished)
    for name, mtime in finished.items():  # finished cases were not recomputed
        assert (parts / name).stat().st_mtime_ns == mtime
    assert len(load_results(out)) == 6
    assert not list(parts.glob(".*"))  # no temporaries of killed writes left behind


@pytest.fixture(scope="module")
def quick_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick") / "thesis_quick"
    sweep = load_sweep(scenarios_dir() / "studies" / "thesis_quick.toml")
    run = run_sweep(sweep, out, workers=2, progress=False)
    return sweep, run, out


def test_faithful_signals_recover_the_class_and_the_ecu_signal_breaks_method1(quick_study):
    sweep, run, out = quick_study
    assert run.failed == 0
    t = load_results(out)
    chain = np.array([str(c) for c in t["level_chain"]])
    est, true = np.array(t["m1_class"]), np.array(t["true_class"])
    err = np.array(t["m1_error_db"], dtype=float)
    analog = chain == "analog"
    # Faithful signal + matched model (T1), with bus-only information (CCVS1 speed, VW
    # load, data-sheet prior): at least 7 of 8 cases right, |error| < 1.5 dB against the
    # same bands of the road actually driven.
    assert set(t["information"]) == {"bus"} and set(t["model"]) == {"prior"}
    assert np.mean(est[analog] == true[analog]) >= 7 / 8
    assert np.nanmax(np.abs(err[analog])) < 1.5
    # Thesis-observed ECU signal via a CAN log (T5): Method 1 breaks (at most half right,
    # mean |error| above 3 dB) ...
    ecu = chain == "thesis_observed"
    assert np.all(np.array(t["can_log"])[ecu])
    assert np.mean(est[ecu] == true[ecu]) <= 0.5
    assert np.nanmean(np.abs(err[ecu])) > 3.0
    # ... while Method 2 still ranks the classes (T6): Spearman rho >= 0.9 on the ECU signal.
    from scipy.stats import spearmanr

    m2 = np.array(t["m2_rms"], dtype=float)[ecu]
    gd = np.array(t["true_gd_n0"], dtype=float)[ecu]
    assert spearmanr(m2, gd).statistic >= 0.9
    verdicts = {v.claim: v.status for v in judge_all(t, sweep.claims)}
    # T1's judge takes the declared data-sheet prior of the same truck as a matched model
    assert verdicts == {"T1": "confirmed", "T5": "confirmed", "T6": "confirmed"}


def test_report_is_self_contained(quick_study):
    _, _, out = quick_study
    page = write_report(out)
    text = page.read_text()
    assert "data:image/png;base64," in text and "<img src='http" not in text
    assert "T5" in text and "confirmed" in text
    for name in ("confusion_method1.png", "method2_vs_class.png"):
        assert (page.parent / name).stat().st_size > 1000
