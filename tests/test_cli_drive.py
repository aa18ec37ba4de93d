"""``truckroad drive SCENARIO``: Drive NPZ, signal plots, summary and GIF from a scenario."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from truckroad_sim.cli import drive as drive_cli
from truckroad_sim.sim import Drive
from truckroad_sim.sim.render import gl_available

SCENARIO = """
name = "short_drive"
description = "200 m of class C, laden, 20 m/s"
seed = 7

[road]
dx = 0.05

[[road.segments]]
length = 200.0
iso_class = "C"

[vehicle]
preset = "laden_40t"
charge_scale = 0.95

[drive]
speed = 20.0
level = "normal"
"""


def run_cli(argv: list[str]) -> int:
    """The command as main.py will register it (independent of main.py's wiring)."""
    parser = argparse.ArgumentParser(prog="truckroad")
    sub = parser.add_subparsers(dest="command", required=True)
    drive_cli.register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


@pytest.fixture
def scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "short_drive.toml"
    path.write_text(SCENARIO)
    return path


def test_drive_command_writes_drive_plots_and_summary(
    scenario_file: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "out"
    assert run_cli(["drive", str(scenario_file), "-o", str(out), "--duration", "3"]) == 0
    folder = out / "short_drive"
    d = Drive.load(folder / "drive.npz")
    # 3 s at the step the drive ran with (the model's own: no integrator in the scenario)
    assert d.t.size == round(3.0 / d.meta["sim"]["timestep"])
    assert d.meta["case"] == "short_drive"
    assert d.meta["seed"] == 7
    assert d.meta["scenario"]["vehicle"]["preset"] == "laden_40t"
    assert d.meta["vehicle"]["name"] == "laden_40t"
    assert np.isfinite(d.extension).all()
    png = (folder / "drive_signals.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    summary = json.loads((folder / "drive_summary.json").read_text())
    assert summary["simulated_s"] == pytest.approx(3.0)
    assert set(summary["rms_deflection_mm"]) == {"FL", "FR", "RL", "RR"}
    assert not (folder / "drive.gif").exists()
    # No temporary files are left behind by the atomic writes.
    assert sorted(p.name for p in folder.iterdir()) == [
        "drive.npz",
        "drive_signals.png",
        "drive_summary.json",
    ]
    text = capsys.readouterr().out
    assert "[1/4]" in text and "[4/4]" in text and "physics: 100.0 %" in text


@pytest.mark.skipif(not gl_available()[0], reason=f"no offscreen OpenGL: {gl_available()[1]}")
def test_drive_command_video(scenario_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    argv = ["drive", str(scenario_file), "-o", str(out), "--duration", "1", "--video"]
    assert run_cli([*argv, "--video-duration", "0.4", "--fps", "10"]) == 0
    from PIL import Image

    with Image.open(out / "short_drive" / "drive.gif") as im:
        assert im.n_frames == 5


def test_bad_duration_is_an_error(scenario_file: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="duration"):
        run_cli(["drive", str(scenario_file), "-o", str(tmp_path), "--duration", "-1"])
