"""The command line never shows a traceback, checks its inputs before simulating, and
documents every option."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from truckroad_sim.cli import road as road_cli
from truckroad_sim.cli.main import build_parser, main
from truckroad_sim.limits import MEMORY_ENV, drive_bytes, format_bytes, road_bytes
from truckroad_sim.road import RoadSpec, generate
from truckroad_sim.scenario import DriveScenario
from truckroad_sim.sim import Drive
from truckroad_sim.sim.render import gl_available

#: The physics step of a scenario that names no integrator (the model's own, RK4 2 ms).
STEP = DriveScenario().step

#: Options known to lack help, skipped (none left: every option of every command has it).
OTHERS_WITHOUT_HELP: set[tuple[tuple[str, ...], str]] = set()


def _options(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield (*path, name), f"subcommand {name}", helps.get(name)
                yield from _options(sub, (*path, name))
        elif not isinstance(action, argparse._HelpAction):
            name = action.option_strings[-1] if action.option_strings else action.dest
            yield path, name, action.help


def test_every_option_of_every_command_has_help() -> None:
    found = list(_options(build_parser()))
    assert len(found) > 80  # the whole tree was walked
    missing = [
        (path, name)
        for path, name, text in found
        if (not text or text == argparse.SUPPRESS) and (path, name) not in OTHERS_WITHOUT_HELP
    ]
    assert missing == []


def _scenario(tmp_path: Path, length: float = 200.0, iso: str = "C", extra: str = "") -> Path:
    p = tmp_path / "case.toml"
    p.write_text(
        f'name = "case"\nseed = 3\n[road]\n[[road.segments]]\nlength = {length}\n'
        f'iso_class = "{iso}"\n{extra}'
    )
    return p


def _err(capsys) -> tuple[str, str]:
    c = capsys.readouterr()
    return c.out, c.err


def test_unexpected_error_is_one_line_with_a_debug_hint(monkeypatch, tmp_path, capsys) -> None:
    def broken(args):
        raise RuntimeError("something internal\nsecond line")

    monkeypatch.setattr(road_cli, "_generate", broken)
    argv = ["road", "generate", "--class", "C", "-o", str(tmp_path / "r.npz")]
    assert main(argv) == 1
    _, err = _err(capsys)
    assert err.count("\n") == 1
    assert "unexpected error: RuntimeError: something internal" in err
    assert "truckroad --debug" in err
    with pytest.raises(RuntimeError, match="something internal"):
        main(["--debug", *argv])


def test_no_traceback_for_a_truncated_file(tmp_path, capsys) -> None:
    road = generate(RoadSpec.iso("C", 100.0), 1).save(tmp_path / "r.npz")
    road.write_bytes(road.read_bytes()[:500])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    # End to end, as a user runs it: stderr is the one line, nothing else.
    out = subprocess.run(
        [sys.executable, "-m", "truckroad_sim", "road", "classify", str(road)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert out.returncode == 2, out.stderr
    assert out.stderr.startswith(f"truckroad: error: {road}: not a readable .npz")
    assert out.stderr.count("\n") == 1
    for argv in (["estimate", str(road)], ["road", "plot", str(road)]):
        assert main(argv) == 2
        err = _err(capsys)[1]
        assert err.startswith(f"truckroad: error: {road}: ") and err.count("\n") == 1


def test_output_folder_is_checked_before_anything_runs(tmp_path, capsys) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    sc = _scenario(tmp_path)
    assert main(["drive", str(sc), "-o", str(afile / "sub")]) == 2
    out, err = _err(capsys)
    assert f"{afile} is a file, not a folder" in err
    assert "[1/4]" not in out  # nothing was generated or simulated
    assert main(["run", str(sc), "--road-only", "-o", str(afile)]) == 2
    assert "is a file" in _err(capsys)[1]


@pytest.mark.parametrize(
    ("argv", "length", "match"),
    [
        (["drive"], 2.0, r"road is 2 m long; a drive need\(s\) at least 4\.7 m"),
        (["run"], 5.0, r"road is 5 m long; truckroad run's estimate stage .* at least 513\.7 m"),
        (["run"], 24.0, r"road is 24 m long; .*--road-only needs no minimum.* at least 513\.7"),
    ],
)
def test_too_short_roads_say_the_minimum_and_why(tmp_path, capsys, argv, length, match) -> None:
    sc = _scenario(tmp_path, length)
    assert main([*argv, str(sc), "-o", str(tmp_path / "out")]) == 2
    out, err = _err(capsys)
    assert __import__("re").search(match, err), err
    assert "wheelbase (3.7 m" in err and str(tmp_path / "out") not in out


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (
            "1000000000",
            rf"record_every 1000000000 records every {1e9 * STEP:g} s; at most 0\.05 s".replace(
                "+", r"\+"
            ),
        ),
        ("1e9", "should be an integer"),
    ],
)
def test_record_every_that_leaves_no_drive_is_refused(tmp_path, capsys, value, match) -> None:
    sc = _scenario(tmp_path, extra=f"[drive]\nrecord_every = {value}\n")
    assert main(["drive", str(sc), "-o", str(tmp_path / "out")]) == 2
    assert __import__("re").search(match, _err(capsys)[1])
    assert main(["drive", str(_scenario(tmp_path)), "--record-every", "100"]) == 2
    assert "--record-every: record_every 100" in _err(capsys)[1]


def test_drive_size_guard_gives_estimate_and_limit(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setenv(MEMORY_ENV, "2")
    sc = _scenario(tmp_path, 1e6, "A", "[drive]\nspeed = 20.0\n")
    assert main(["drive", str(sc), "-o", str(tmp_path / "out")]) == 2
    out, err = _err(capsys)
    # 50,000 s at the model's step (2 ms: 2.5e7 records of about 1.1 kB) and a 2e7-sample road
    assert f"a 1e+06 m road and a 49999.8 s drive at {STEP * 1e3:g} ms steps" in err
    need = road_bytes(round(1e6 / 0.05) + 1) + drive_bytes(round(49999.8 / STEP), 1)
    assert f"needs about {format_bytes(need)} of memory, more than the limit of 2 GB" in err
    assert MEMORY_ENV in err and "[1/4]" not in out


def test_road_plot_writes_next_to_the_file_by_default(tmp_path, capsys) -> None:
    f = generate(RoadSpec.iso("B", 300.0), 2).save(tmp_path / "r.npz")
    assert main(["road", "plot", str(f)]) == 0
    assert (tmp_path / "r_psd.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["road", "plot", str(f), "--kind", "profile"]) == 0
    assert (tmp_path / "r_profile.png").stat().st_size > 1000
    assert f"wrote {tmp_path / 'r_profile.png'}" in _err(capsys)[0]


def test_implausible_drive_is_flagged_and_exits_1(tmp_path, capsys) -> None:
    sc = _scenario(tmp_path, 120.0, "H", "[drive]\nspeed = 40.0\n")
    assert main(["drive", str(sc), "-o", str(tmp_path / "out"), "--duration", "1"]) == 1
    out, err = _err(capsys)
    assert "IMPLAUSIBLE: wheel FL is off the ground" in out
    assert "physically implausible" in err
    summary = json.loads((tmp_path / "out" / "case" / "drive_summary.json").read_text())
    assert summary["health"]["ok"] is False and summary["health"]["flags"]
    # Outputs are still written (to look at), in float32 by default, with their size.
    d = Drive.load(tmp_path / "out" / "case" / "drive.npz")
    assert d.meta["storage"]["precision"] == "float32"
    n = round(1.0 / STEP)  # 1 s at the model's step
    assert f"drive.npz: {summary['drive_npz_bytes'] / 1e6:.1f} MB ({n} records" in out


def test_full_precision_option(tmp_path, capsys) -> None:
    sc = _scenario(tmp_path, 120.0)
    argv = ["drive", str(sc), "-o", str(tmp_path / "out"), "--duration", "0.5"]
    assert main([*argv, "--full-precision", "--record-every", "2"]) == 0
    d = Drive.load(tmp_path / "out" / "case" / "drive.npz")
    assert "storage" not in d.meta and d.t.size == round(0.5 / STEP / 2)
    assert np.all(np.diff(d.t) == pytest.approx(2 * STEP))
    assert "plausible: lift-off at most 0.0%" in _err(capsys)[0]


@pytest.mark.skipif(not gl_available()[0], reason=f"no offscreen OpenGL: {gl_available()[1]}")
def test_video_simulates_only_what_it_renders(tmp_path, capsys) -> None:
    from PIL import Image

    sc = _scenario(tmp_path, 2000.0)  # the whole road would be 100 s
    out = tmp_path / "out"
    argv = ["drive", str(sc), "-o", str(out), "--video", "--video-duration", "0.6"]
    assert main([*argv, "--fps", "15"]) == 0
    d = Drive.load(out / "case" / "drive.npz")
    assert d.meta["sim"]["duration"] == pytest.approx(0.61)
    assert "only what the GIF shows" in _err(capsys)[0]
    with Image.open(out / "case" / "drive.gif") as im:
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
    # 10 frames at 15 fps (t = 0 .. 0.6 s): 670 ms in 70/60 ms steps.
    assert sum(durations) == 670 and set(durations) <= {60, 70}


def test_error_kinds_map_to_statuses() -> None:
    from truckroad_sim.cli.main import _describe
    from truckroad_sim.sim import SimulationDivergedError

    assert _describe(SimulationDivergedError("bad qacc at 3 s")) == (
        1,
        "truckroad: error: the simulation diverged: bad qacc at 3 s",
    )
    code, text = _describe(FileNotFoundError(2, "No such file or directory", "x.toml"))
    assert code == 2 and text == "truckroad: error: x.toml: No such file or directory"
    code, text = _describe(MemoryError())
    assert code == 1 and "TRUCKROAD_MAX_MEMORY_GB" in text


def test_road_generate_checks_its_outputs_first(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setenv(MEMORY_ENV, "8")  # whatever the machine has
    afile = tmp_path / "afile"
    afile.write_text("x")
    argv = ["road", "generate", "--class", "C", "--length", "2e7"]
    # The output is refused before the (too large) road would be generated.
    assert main([*argv, "-o", str(afile / "r.npz")]) == 2
    assert f"{afile} is a file" in _err(capsys)[1]
    assert main([*argv, "-o", str(tmp_path / "r.txt")]) == 2
    assert "unknown road file type '.txt'" in _err(capsys)[1]
    assert main([*argv, "-o", str(tmp_path / "r.npz")]) == 2
    assert "2e+07 m road at dx = 0.05 m (400000000 samples) needs about 40 GB" in _err(capsys)[1]


def test_along_road_accuracy_counts_valid_independent_windows_only() -> None:
    from truckroad_sim.cli.run import along_road_accuracy

    def row(k, status, m1, true):
        return {"independent": k % 2 == 0, "status": status, "m1_class": m1, "true_class": true}

    # 7 half-overlapping windows: 4 independent (0, 2, 4, 6), of which 6 is refused; the
    # wrong class of window 1 and the refused window 3 are overlapping neighbours only.
    rows = [
        row(0, "valid", "A", "A"),
        row(1, "valid", "B", "A"),
        row(2, "valid", "B", "A"),
        row(3, "refused", "D", "D"),
        row(4, "valid", "C", "C"),
        row(5, "valid", "C", "C"),
        row(6, "refused", "D", "D"),
    ]
    acc = along_road_accuracy(rows)
    assert (acc["independent"], acc["independent_valid"], acc["independent_right"]) == (4, 3, 2)
    assert (acc["windows"], acc["valid"], acc["refused"]) == (7, 5, 2)
    assert acc["right_share"] == pytest.approx(2 / 3)
    assert acc["text"].startswith("2 of 3 valid independent windows right (1 of 4 independent")
    # a refused window's class does not count, right or wrong; nothing valid: no share
    assert along_road_accuracy([row(0, "refused", "A", "A")])["right_share"] is None
