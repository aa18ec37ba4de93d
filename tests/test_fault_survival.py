"""Fault survival of the commands: bad output paths, interruptions, resumes.

The project rule: a crash never loses finished work (outputs written atomically, long
runs resumable), and a bad output path is a one-line error naming the path, with exit
status 2, found before the long computation rather than after it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from truckroad_sim.cli.main import main


@pytest.fixture
def road_file(tmp_path: Path) -> Path:
    path = tmp_path / "c.npz"
    assert main(["road", "generate", "--class", "C", "--length", "200", "-o", str(path)]) == 0
    return path


def _bad_outputs(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """Output paths that cannot be written, with the words the error must contain."""
    (tmp_path / "folder.json").mkdir()
    (tmp_path / "plain").write_text("a file")
    return {
        "existing folder": (tmp_path / "folder.json", "is a folder"),
        "parent is a file": (tmp_path / "plain" / "x.json", "plain is a file"),
    }


@pytest.mark.parametrize("case", ["existing folder", "parent is a file"])
@pytest.mark.parametrize("option", ["--json", "--plot"])
def test_road_classify_output_errors_name_the_path_and_exit_2(
    road_file, tmp_path, capsys, case, option
):
    capsys.readouterr()
    path, words = _bad_outputs(tmp_path)[case]
    assert main(["road", "classify", str(road_file), option, str(path)]) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and f"{option} {path}: " in err and words in err, err
    assert ".tmp" not in err  # the temporary beside the target is not the user's path
    assert "record 200.0 m" not in out  # refused before the road was classified


def test_road_generate_onto_a_folder_names_the_folder(tmp_path, capsys):
    path = tmp_path / "folder.npz"
    path.mkdir()
    argv = ["road", "generate", "--class", "C", "--length", "200", "-o", str(path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}: is a folder" in err and ".tmp" not in err, err
    assert list(tmp_path.iterdir()) == [path]  # no temporary left beside it


@pytest.mark.parametrize("case", ["existing folder", "parent is a file"])
@pytest.mark.parametrize("writer", ["bytes", "path", "beside"])
def test_the_atomic_writers_name_the_target_not_their_temporary(tmp_path, case, writer):
    from truckroad_sim.io import OutputPathError, atomic_path, atomic_write_bytes, temp_beside

    path, words = _bad_outputs(tmp_path)[case]

    def write() -> None:
        if writer == "bytes":
            atomic_write_bytes(path, b"{}")
        elif writer == "path":
            with atomic_path(path) as tmp:
                tmp.write_text("{}")
        else:
            temp_beside(path)

    with pytest.raises(OutputPathError) as info:
        write()
    assert str(info.value).startswith(f"{path}: ") and words in str(info.value)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_named_as_not_writable(road_file, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert main(["road", "classify", str(road_file), "--json", str(ro / "x.json")]) == 2
    finally:
        ro.chmod(0o755)
    err = capsys.readouterr().err
    assert f"--json {ro / 'x.json'}: " in err and "not writable" in err and ".tmp" not in err


def test_env_evaluate_checks_its_outputs_before_evaluating(tmp_path, capsys, monkeypatch):
    import truckroad_sim.env.evaluate as evaluate_module

    def evaluate(*args, **kwargs):
        raise AssertionError("evaluated before the output paths were checked")

    monkeypatch.setattr(evaluate_module, "evaluate", evaluate)
    for path, words in _bad_outputs(tmp_path).values():
        for option in ("--json", "--plot"):
            argv = ["env", "evaluate", "--version", "v1", "--count", "1", option, str(path)]
            assert main([*argv, "--quiet"]) == 2, option
            err = capsys.readouterr().err
            assert f"{option} {path}: " in err and words in err, err


def test_estimate_checks_its_outputs_before_reading_the_input(tmp_path, capsys, monkeypatch):
    import truckroad_sim.cli.estimate as estimate_cli

    def load_signal(*args, **kwargs):
        raise AssertionError("read the input before the output paths were checked")

    monkeypatch.setattr(estimate_cli, "load_signal", load_signal)
    for path, words in _bad_outputs(tmp_path).values():
        for option in ("--json", "--plot", "--sensitivity-plot"):
            assert main(["estimate", str(tmp_path / "any.npz"), option, str(path)]) == 2
            err = capsys.readouterr().err
            assert f"{option} {path}: " in err and words in err, err


# --- interruptions ---

TINY = """
name = "tiny"
scenario = "iso_c_1km"
seeds = 4
seed = 11
[grid]
"road.segments.0.length" = [100.0]
"road.segments.0.iso_class" = ["C"]
"drive.speed" = [25.0]
"sensors.level_chain" = ["analog"]
"estimator.skip" = [5.0]
"""
#: Columns that measure the run, not its result.
TIMINGS = ("t_road", "t_sim", "t_estimate", "t_total")


def _finished(out: Path) -> list[Path]:
    return sorted(p for p in (out / "parts").glob("*.parquet") if not p.name.startswith("."))


def test_sigterm_stops_a_sweep_like_ctrl_c_and_resume_gives_the_same_table(tmp_path, capsys):
    import signal
    import subprocess
    import sys
    import time

    from truckroad_sim.validation.results import load_results

    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "truckroad_sim", "sweep", str(study), "-o", str(out)]
    # the child imports the package this test imported (the installed one under CI, the
    # source tree in a dev checkout): the resume below compares the code versions
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    # One worker: the cases run in the process that gets the signal.
    proc = subprocess.Popen(
        [*cmd, "--workers", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # a kill there reaches no test runner
        env=env,
    )
    try:
        deadline = time.monotonic() + 60
        while not (out / "parts").is_dir() or not _finished(out):
            assert proc.poll() is None and time.monotonic() < deadline, "no case finished"
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 143, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("truckroad: terminated; the finished cases are kept in "), err
    assert str(out / "parts") in last and "--resume" in last
    kept = {p.name: p.stat().st_mtime_ns for p in _finished(out)}
    assert 1 <= len(kept) < 4
    assert not [p for p in out.rglob(".*") if p.is_file()]  # no temporaries left behind
    capsys.readouterr()
    assert main(["sweep", str(study), "-o", str(out), "--workers", "1", "--resume"]) == 0
    assert f"skipped {len(kept)} finished" in capsys.readouterr().out
    for name, mtime in kept.items():  # finished cases were not recomputed
        assert (out / "parts" / name).stat().st_mtime_ns == mtime
    whole = tmp_path / "whole"
    assert main(["sweep", str(study), "-o", str(whole), "--workers", "1"]) == 0
    a, b = load_results(out), load_results(whole)
    ia, ib = np.argsort(a["case_id"]), np.argsort(b["case_id"])
    assert list(a["case_id"][ia]) == list(b["case_id"][ib])
    for column in a.columns:
        if column not in TIMINGS:  # bit for bit: the project claims reproducible cases
            va, vb = a[column][ia], b[column][ib]
            if va.dtype.kind == "f":
                assert va.tobytes() == vb.tobytes(), column
            else:
                assert list(va) == list(vb), column


def test_reproduce_into_a_folder_resumes_and_says_what_is_kept(tmp_path, capsys, monkeypatch):
    import truckroad_sim.validation.runner as runner

    seen = {}

    def run_sweep(sweep, out, **kwargs):
        seen.update(kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_sweep", run_sweep)
    results = Path(__file__).resolve().parents[1] / "results"
    argv = ["reproduce", "model_errors", "--results", str(results), "-o", str(tmp_path / "r")]
    assert main(argv) == 130
    assert seen["resume"] is True  # repeating the command continues the interrupted run
    err = capsys.readouterr().err
    assert err == (
        f"truckroad: interrupted; the finished cases are kept in {tmp_path / 'r' / 'parts'}; "
        "the same command continues\n"
    )


@pytest.mark.parametrize("text", ['{"routes": ["v1-val', "[1, 2]", '{"scores": 3}'])
def test_env_tune_names_an_unreadable_resume_file(tmp_path, capsys, text):
    path = tmp_path / "tune.json"
    path.write_text(text)
    assert main(["env", "tune", "--count", "1", "--rules", "speed_rule", "--json", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}: not a" in err and "--json" in err, err
    assert path.read_text() == text  # left for the user to look at


def test_env_tune_keeps_the_fixed_normal_score_before_the_grid(tmp_path, monkeypatch):
    import json

    import truckroad_sim.env.tune as tune_module

    def run_policy(pol, routes, seed, *, name, **kwargs):
        if name != "fixed_normal":
            raise KeyboardInterrupt  # interrupted on the first grid point
        return [type("Run", (), {"reward": -1.5})()]

    monkeypatch.setattr(tune_module, "run_policy", run_policy)
    path = tmp_path / "tune.json"
    with pytest.raises(KeyboardInterrupt):
        tune_module.tune(("speed_rule",), routes=("v1-validation-000",), resume=path)
    assert json.loads(path.read_text())["scores"] == {"fixed_normal": {"{}": -1.5}}


def test_a_full_disk_names_the_file_and_keeps_the_earlier_one(tmp_path, monkeypatch, capsys):
    # ENOSPC comes from the write of the temporary and names no file: the error said
    # "No space left on device" without saying what was being written
    import errno

    from truckroad_sim import io as tio

    target = tmp_path / "road.npz"
    target.write_bytes(b"the earlier result")

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tio.os, "fsync", full)
    with pytest.raises(OSError, match="No space left on device") as info:
        tio.atomic_write_bytes(target, b"new")
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(target)
    assert target.read_bytes() == b"the earlier result"
    assert sorted(tmp_path.iterdir()) == [target]  # the temporary is gone
    argv = ["road", "generate", "--class", "C", "--length", "100", "-o", str(target)]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"truckroad: error: {target}: No space left on device"), err
    assert target.read_bytes() == b"the earlier result"
