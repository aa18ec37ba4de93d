"""Resume keyed on content: a changed study is recomputed or refused, never silently mixed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from truckroad_sim.cli.main import main
from truckroad_sim.validation import sweep as sweep_module
from truckroad_sim.validation.results import load_results
from truckroad_sim.validation.runner import StaleResultsError, run_sweep
from truckroad_sim.validation.sweep import load_sweep

# A local base scenario, so the test can change its speed (the 20 -> 10 m/s).
BASE = """
name = "tiny_base"
seed = 1
[road]
dx = 0.05
[[road.segments]]
length = 100.0
iso_class = "C"
[drive]
speed = {speed}
"""

STUDY = """
name = "tiny"
scenario = "base.toml"
seeds = {seeds}
seed = {seed}
[grid]
"road.segments.0.iso_class" = ["B", "D"]
"sensors.level_chain" = ["analog"]
"estimator.skip" = [5.0]
"estimator.distance" = {distance}
"""


def _study(folder: Path, *, seed=11, speed=20.0, seeds=1, distance=(80.0,)) -> Path:
    (folder / "base.toml").write_text(BASE.format(speed=speed))
    p = folder / "study.toml"
    p.write_text(STUDY.format(seed=seed, seeds=seeds, distance=list(distance)))
    return p


def _expected_seed(root: int, k: int) -> int:
    return int(np.random.SeedSequence([root, k]).generate_state(1, np.uint32)[0])


@pytest.fixture
def finished(tmp_path):
    """A finished 2-case sweep (seed 11, base speed 20 m/s)."""
    study = _study(tmp_path)
    out = tmp_path / "out"
    run = run_sweep(load_sweep(study), out, workers=1, progress=False)
    assert run.ran == 2 and run.failed_total == 0
    return study, out


def _snapshot(out: Path) -> dict[str, bytes]:
    return {
        p.relative_to(out).as_posix(): p.read_bytes()
        for p in out.rglob("*")
        if p.is_file() and p.name != "results.parquet"
    }


def test_case_ids_hash_the_resolved_scenario_seeds_and_code(tmp_path, monkeypatch):
    a = load_sweep(_study(tmp_path)).cases()
    assert [c.case_id for c in a] == [c.case_id for c in load_sweep(_study(tmp_path)).cases()]
    assert [c.case_id for c in load_sweep(_study(tmp_path, seed=12)).cases()] != [
        c.case_id for c in a
    ]
    b = load_sweep(_study(tmp_path, speed=10.0)).cases()  # base file changed, grid did not
    assert {c.case_id for c in a}.isdisjoint(c.case_id for c in b)
    # more seeds: the old cases keep their ids (a resume only adds the new ones)
    more = load_sweep(_study(tmp_path, seeds=2)).cases()
    assert {c.case_id for c in a} < {c.case_id for c in more}
    # another code version: every id changes
    monkeypatch.setattr(sweep_module, "code_version", lambda: "9.9 git deadbeef")
    assert {c.case_id for c in a}.isdisjoint(
        c.case_id for c in load_sweep(_study(tmp_path)).cases()
    )


@pytest.mark.parametrize(
    ("change", "differs"),
    [
        ({"seed": 12}, "seed: 11 -> 12"),
        ({"speed": 10.0}, "base_scenario.drive.speed: 20.0 -> 10.0"),
    ],
)
def test_resume_into_a_changed_study_is_refused_saying_what_differs(finished, change, differs):
    study, out = finished
    before = _snapshot(out)
    changed = load_sweep(_study(study.parent, **change))
    with pytest.raises(StaleResultsError) as exc:
        run_sweep(changed, out, resume=True, workers=1, progress=False)
    msg = str(exc.value)
    assert differs in msg and "2 of the 2 finished rows" in msg and "--force" in msg
    assert _snapshot(out) == before  # nothing rewritten, sweep.json included


@pytest.mark.parametrize(
    ("change", "seed", "speed"), [({"seed": 12}, 12, 20.0), ({"speed": 10.0}, 11, 10.0)]
)
def test_forced_resume_recomputes_the_changed_cases(finished, change, seed, speed):
    study, out = finished
    old = {r["case_id"]: r for r in load_results(out).rows()}
    changed = load_sweep(_study(study.parent, **change))
    run = run_sweep(changed, out, resume=True, force=True, workers=1, progress=False)
    assert run.ran == 2 and run.skipped == 0 and run.set_aside == 2
    rows = load_results(out).rows()
    assert {r["case_id"] for r in rows} == {c.case_id for c in changed.cases()}
    assert not {r["case_id"] for r in rows} & set(old)
    for r in rows:
        assert r["seed"] == _expected_seed(seed, r["seed_index"])
        assert r["speed"] == pytest.approx(speed, rel=1e-3)  # the new drive, not the old
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["seed"] == seed
    assert manifest["fingerprint"]["base_scenario"]["drive"]["speed"] == speed
    (stale,) = (out / "stale").iterdir()  # the old rows are kept aside, not deleted
    assert {p.stem for p in stale.glob("*.parquet")} == set(old)
    assert json.loads((stale / "sweep.json").read_text())["seed"] == 11


def test_resume_with_more_seeds_runs_only_the_new_cases(finished):
    study, out = finished
    mtimes = {p.name: p.stat().st_mtime_ns for p in (out / "parts").glob("*.parquet")}
    run = run_sweep(
        load_sweep(_study(study.parent, seeds=2)), out, resume=True, workers=1, progress=False
    )
    assert run.skipped == 2 and run.ran == 2 and run.set_aside == 0
    for name, mtime in mtimes.items():
        assert (out / "parts" / name).stat().st_mtime_ns == mtime


def test_resume_after_a_code_change_is_refused_naming_the_code(finished, monkeypatch):
    study, out = finished
    monkeypatch.setattr(sweep_module, "code_version", lambda: "9.9 git deadbeef")
    with pytest.raises(StaleResultsError, match=r"code: .* -> '9\.9 git deadbeef'"):
        run_sweep(load_sweep(study), out, resume=True, workers=1, progress=False)


def test_cli_resume_refuses_a_changed_seed_and_force_recomputes(finished, capsys):
    study, out = finished
    _study(study.parent, seed=12)
    assert main(["sweep", str(study), "-o", str(out), "--resume", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "seed: 11 -> 12" in err and "Traceback" not in err
    assert main(["sweep", str(study), "-o", str(out), "--resume", "--force", "--workers", "1"]) == 0
    assert "set aside 2 stale rows" in capsys.readouterr().out
    assert {r["seed"] for r in load_results(out).rows()} == {_expected_seed(12, 0)}


def test_exit_status_is_nonzero_while_failed_rows_remain_also_on_resume(tmp_path, capsys):
    # distance 500 m on a 100 m road: the estimator window exceeds the drive (a real failure)
    study = _study(tmp_path, distance=(80.0, 500.0))
    out = tmp_path / "out"
    args = ["sweep", str(study), "-o", str(out), "--workers", "1"]
    assert main(args) == 1
    rows = load_results(out).rows()
    failed = [r for r in rows if r["failed"]]
    assert len(rows) == 4 and len(failed) == 2
    assert all("exceeds the drive" in r["error"] for r in failed)
    capsys.readouterr()
    assert main([*args, "--resume"]) == 1  # nothing ran, but failed rows remain
    out_text = capsys.readouterr().out
    assert "ran 0 cases" in out_text and "2 failed rows" in out_text
    # fix the study: the failing grid value is gone, the finished good rows are still valid
    _study(tmp_path, distance=(80.0,))
    with pytest.raises(StaleResultsError, match="2 of the 4 finished rows"):
        run_sweep(load_sweep(study), out, resume=True, workers=1, progress=False)
    assert main([*args, "--resume", "--force"]) == 0
    assert not any(r["failed"] for r in load_results(out).rows())


def test_resume_of_results_from_before_content_ids_is_refused(finished):
    study, out = finished
    manifest = json.loads((out / "sweep.json").read_text())
    del manifest["fingerprint"], manifest["case_ids"]
    (out / "sweep.json").write_text(json.dumps(manifest))
    part = next((out / "parts").glob("*.parquet"))
    part.rename(part.with_name("0123456789ab.parquet"))  # an old-style 12-digit id
    with pytest.raises(StaleResultsError, match="not recorded: an older truckroad_sim"):
        run_sweep(load_sweep(study), out, resume=True, workers=1, progress=False)


def test_cli_without_resume_never_overwrites_and_flags_need_resume(finished, capsys):
    study, out = finished
    before = _snapshot(out)
    assert main(["sweep", str(study), "-o", str(out), "--workers", "1"]) == 2
    assert "already holds 2 finished cases" in capsys.readouterr().err
    assert main(["sweep", str(study), "-o", str(out), "--force"]) == 2
    assert "only apply with --resume" in capsys.readouterr().err
    assert _snapshot(out) == before


def test_temporaries_of_a_killed_write_are_not_rows_and_are_cleaned(finished):
    # A write killed between its temporary and the rename leaves a hidden file ending in
    # .parquet (io's naming: .<name>.<pid>.<random>.tmp.parquet); pathlib's glob sees it.
    study, out = finished
    part = next((out / "parts").glob("*.parquet"))
    debris = out / "parts" / f".{part.name}.999999999.k1ll3d.tmp.parquet"
    debris.write_bytes(part.read_bytes()[:100])  # half written
    run = run_sweep(load_sweep(study), out, resume=True, workers=1, progress=False)
    assert run.skipped == 2 and run.ran == 0 and len(run.table) == 2
    assert not debris.exists()
